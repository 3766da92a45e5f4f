//! VectorNav binary throughput of the whole IMU decoder (sync search, length table, CRC, field
//! decode, frame conversion) on the default 68-byte Common-group packet, read in 4 KiB chunks.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use obqac_sensors::fake::output::{self, ImuOut};
use obqac_sensors::imu::ImuDecoder;

fn stream() -> Vec<u8> {
    let mut bytes = Vec::new();
    for i in 0..20_000usize {
        let m = ImuOut { ypr_deg: [(i % 360) as f64 - 180.0, 1.0, -2.0], ..ImuOut::at_rest_at(i, 0.01) };
        output::vn_binary(&m, 0x1139, &mut bytes);
    }
    bytes
}

fn bench(c: &mut Criterion) {
    let data = stream();
    let mut g = c.benchmark_group("vectornav");
    g.throughput(Throughput::Bytes(data.len() as u64));
    g.bench_function("imu_decoder_binary_0x1139", |b| {
        let mut d = ImuDecoder::new(0.0);
        b.iter(|| {
            let mut n = 0u64;
            for chunk in data.chunks(4096) {
                d.push(chunk, 1, |_| n += 1);
            }
            n
        })
    });
    g.bench_function("imu_decoder_binary_with_mounting_offset", |b| {
        let mut d = ImuDecoder::new(0.3);
        b.iter(|| {
            let mut n = 0u64;
            for chunk in data.chunks(4096) {
                d.push(chunk, 1, |_| n += 1);
            }
            n
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

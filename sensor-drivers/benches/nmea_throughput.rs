//! NMEA throughput of the whole GPS decoder (framing, checksum, field parsing, epoch assembly,
//! ENU conversion) on a realistic RTK stream: GGA + GST + RMC per epoch, read in 4 KiB chunks.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use obqac_sensors::fake::output::{self, Epoch};
use obqac_sensors::geodesy::Datum;
use obqac_sensors::gps::{Gate, GpsDecoder};

fn stream() -> Vec<u8> {
    let datum = Datum { lat_deg: 47.3, lon_deg: 8.5, height_m: 400.0 };
    let mut bytes = Vec::new();
    for i in 0..2000 {
        let lla = datum.to_geodetic([0.01 * i as f64, 0.02 * i as f64, 0.3]);
        let e = Epoch { sog_cog: (0.5, 30.0), ..Epoch::rtk_fixed_at(i, lla) };
        output::gga(&e, &mut bytes);
        output::gst(&e, &mut bytes);
        output::rmc(&e, &mut bytes);
    }
    bytes
}

fn bench(c: &mut Criterion) {
    let data = stream();
    let mut g = c.benchmark_group("nmea");
    g.throughput(Throughput::Bytes(data.len() as u64));
    g.bench_function("gps_decoder_gga_gst_rmc", |b| {
        let gate = Gate { min_quality: 4, max_correction_age_s: 5.0, require_correction_age: false };
        let mut d = GpsDecoder::with(gate, Datum { lat_deg: 47.3, lon_deg: 8.5, height_m: 400.0 }, 1.5);
        b.iter(|| {
            let mut n = 0u64;
            for chunk in data.chunks(4096) {
                d.push(chunk, 1, |f| n += f.seq & 1);
            }
            n
        })
    });
    g.bench_function("framer_only", |b| {
        b.iter(|| {
            let mut input = &data[..];
            let mut frames = 0u32;
            while !input.is_empty() {
                let n = match obqac_sensors::nmea::frame::extract(input) {
                    obqac_sensors::framing::Step::Frame { consumed, .. } => {
                        frames += 1;
                        consumed
                    }
                    obqac_sensors::framing::Step::Reject { consumed, .. }
                    | obqac_sensors::framing::Step::Skip { consumed, .. } => consumed,
                    obqac_sensors::framing::Step::NeedMore { .. } => break,
                };
                input = &input[n..];
            }
            frames
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

//! A DDS domain id that no other stack or test on this machine holds: what the iceoryx2 prefix is
//! for shared memory, the domain id is for DDS (a domain's ports are `7400 + 250 * id + ...`, so
//! two stacks on one domain would see each other's robot).

use std::ffi::CStr;
use std::fs::File;
use std::io;
use std::net::Ipv4Addr;
use std::os::fd::AsRawFd;

/// The ids handed out: the robot's 0 and Unitree's simulator's 1 are never taken.
pub const LEASED_IDS: std::ops::RangeInclusive<u16> = 100..=232;

/// A held domain id: an exclusive `flock` on a file per id in the temporary folder, across every
/// process of the machine, released when this drops (or the process dies).
#[derive(Debug)]
pub struct DomainLease {
    /// The domain id.
    pub id: u16,
    _file: File,
}

impl DomainLease {
    /// The first free id of [`LEASED_IDS`]; `None` when every one is held.
    pub fn take() -> Option<Self> {
        LEASED_IDS.into_iter().find_map(|id| {
            let path = std::env::temp_dir().join(format!("obqac-dds-domain-{id}.lock"));
            let file = File::create(path).ok()?;
            // SAFETY: flock on a descriptor we own; the lock lives as long as the file.
            let locked = unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX | libc::LOCK_NB) } == 0;
            locked.then_some(Self { id, _file: file })
        })
    }
}

/// The IPv4 addresses of network interface `name` (what a DDS participant is kept to: the NIC
/// facing the robot, `lo` in tests); empty when it has none or does not exist.
pub fn interface_ipv4(name: &str) -> io::Result<Vec<Ipv4Addr>> {
    let mut head: *mut libc::ifaddrs = std::ptr::null_mut();
    // SAFETY: getifaddrs fills `head` with a list we free below with freeifaddrs.
    if unsafe { libc::getifaddrs(&mut head) } != 0 {
        return Err(io::Error::last_os_error());
    }
    let mut out = Vec::new();
    let mut p = head;
    while !p.is_null() {
        // SAFETY: `p` is a node of the list getifaddrs returned, alive until freeifaddrs.
        let ifa = unsafe { &*p };
        // SAFETY: ifa_name is a NUL-terminated string owned by the list.
        let this = unsafe { CStr::from_ptr(ifa.ifa_name) };
        let addr = ifa.ifa_addr;
        // SAFETY: a non-null ifa_addr points to a sockaddr; AF_INET means a sockaddr_in.
        if this.to_bytes() == name.as_bytes()
            && !addr.is_null()
            && i32::from(unsafe { (*addr).sa_family }) == libc::AF_INET
        {
            let sin = unsafe { &*(addr as *const libc::sockaddr_in) };
            out.push(Ipv4Addr::from(u32::from_be(sin.sin_addr.s_addr)));
        }
        p = ifa.ifa_next;
    }
    // SAFETY: `head` came from getifaddrs and is freed once.
    unsafe { libc::freeifaddrs(head) };
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_leases_never_share_an_id_and_a_dropped_one_is_free_again() {
        let a = DomainLease::take().unwrap();
        let b = DomainLease::take().unwrap();
        assert_ne!(a.id, b.id);
        assert!(LEASED_IDS.contains(&a.id) && LEASED_IDS.contains(&b.id));
        drop(a);
        assert_ne!(DomainLease::take().unwrap().id, b.id);
    }

    #[test]
    fn the_loopback_interface_has_127_0_0_1_and_an_unknown_one_nothing() {
        assert!(interface_ipv4("lo").unwrap().contains(&Ipv4Addr::LOCALHOST));
        assert!(interface_ipv4("no-such-nic").unwrap().is_empty());
    }
}

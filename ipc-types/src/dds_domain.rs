//! A DDS domain id that no other stack or test on this machine holds: what the iceoryx2 prefix is
//! for shared memory, the domain id is for DDS (a domain's ports are `7400 + 250 * id + ...`, so
//! two stacks on one domain would see each other's robot).

use std::fs::File;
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
}

//! The shapes of iceoryx2's file names: the 40-digit hashes and the decimal ids that tell which
//! prefix made a name.

/// Length of iceoryx2's SHA-1 names (hex).
const HASH_LEN: usize = 40;

fn is_hash(s: &[u8]) -> bool {
    s.len() == HASH_LEN && s.iter().all(|c| c.is_ascii_digit() || (b'a'..=b'f').contains(c))
}

/// `H _…` after the prefix: a dynamic storage or shared memory segment (`/dev/shm`).
pub(super) fn is_typed_rest(rest: &[u8]) -> bool {
    rest.len() > HASH_LEN + 1 && is_hash(&rest[..HASH_LEN]) && rest[HASH_LEN] == b'_'
}

/// The prefix of a `P H _…` name: the one place where 40 hex digits are followed by `_` (ids are at
/// most 39 digits, so the first such place is the hash).
pub(super) fn typed_owner(name: &[u8]) -> Option<&[u8]> {
    (1..name.len().saturating_sub(HASH_LEN)).find(|&i| is_typed_rest(&name[i..])).map(|i| &name[..i])
}

/// The prefix of a `P H<suffix>` name (service static config, service tag).
pub(super) fn hash_suffix_owner<'a>(name: &'a [u8], suffix: &[u8]) -> Option<&'a [u8]> {
    let stem = name.strip_suffix(suffix)?;
    let split = stem.len().checked_sub(HASH_LEN).filter(|&i| i > 0)?;
    is_hash(&stem[split..]).then_some(&stem[..split])
}

/// One canonical `u128` in decimal (as `u128::to_string` writes it): its value and length.
pub(super) fn canonical_id(s: &[u8]) -> Option<(u128, usize)> {
    let n = s.iter().take_while(|c| c.is_ascii_digit()).count();
    if n == 0 || (n > 1 && s[0] == b'0') {
        return None;
    }
    let v = std::str::from_utf8(&s[..n]).ok()?.parse::<u128>().ok()?;
    Some((v, n))
}

/// `N(_N|__N)*.suffix`: the rest of an id-named file; returns its first id.
pub(super) fn decimal_rest(rest: &[u8]) -> Option<u128> {
    let (first, mut at) = canonical_id(rest)?;
    loop {
        let seps = rest[at..].iter().take_while(|&&c| c == b'_').count();
        if seps == 0 {
            break;
        }
        if seps > 2 {
            return None;
        }
        let (_, n) = canonical_id(&rest[at + seps..])?;
        at += seps + n;
    }
    let tail = rest[at..].strip_prefix(b".")?;
    let ok = !tail.is_empty() && tail.iter().all(|c| c.is_ascii_alphanumeric() || matches!(c, b'_' | b'.'));
    ok.then_some(first)
}

#[cfg(test)]
mod tests {
    use super::*;

    const H: &str = "0354a209029e7d094a819e2d4030ea331e6caaf0";

    #[test]
    fn typed_names_are_unambiguous() {
        let a = format!("t_a_1{H}_237684901971401113543896990830.data");
        assert!(is_typed_rest(&a.as_bytes()[5..]));
        assert_eq!(typed_owner(a.as_bytes()), Some(&b"t_a_1"[..]));
        // a longer prefix shifts the hash: `t_a_1` sees "2" + 39 hex digits, then a hex digit
        let b = format!("t_a_12{H}_5.dynamic");
        assert!(!is_typed_rest(&b.as_bytes()[5..]));
        assert_eq!(typed_owner(b.as_bytes()), Some(&b"t_a_12"[..]));
        let g = format!("t_a_1{H}_node.0_10_0.global_mgmt");
        assert_eq!(typed_owner(g.as_bytes()), Some(&b"t_a_1"[..]));
        // a prefix that ends in hex digits
        let c = format!("t_abc{H}_1.data");
        assert_eq!(typed_owner(c.as_bytes()), Some(&b"t_abc"[..]));
    }

    #[test]
    fn service_names_need_exactly_the_hash() {
        let s = format!("t_a_1{H}.service");
        assert_eq!(hash_suffix_owner(s.as_bytes(), b".service"), Some(&b"t_a_1"[..]));
        let t = format!("t_a_12{H}.service");
        assert_eq!(hash_suffix_owner(t.as_bytes(), b".service"), Some(&b"t_a_12"[..]));
        assert_eq!(hash_suffix_owner(format!("{H}.service").as_bytes(), b".service"), None);
    }

    #[test]
    fn id_names_follow_u128_to_string() {
        assert_eq!(
            decimal_rest(b"316913064504083719492078666862.event"),
            Some(316913064504083719492078666862)
        );
        assert_eq!(
            decimal_rest(b"414446961791046202164334.node_monitor_owner_lock"),
            Some(414446961791046202164334)
        );
        assert_eq!(decimal_rest(b"12_34.connection"), Some(12));
        assert_eq!(decimal_rest(b"12__3.data"), Some(12));
        assert_eq!(decimal_rest(b"0.port_tag"), Some(0));
        for bad in
            [&b"012.event"[..], b"12.", b"12", b"_12.event", b"12___3.data", b"12_03.connection", b"x1.event"]
        {
            assert_eq!(decimal_rest(bad), None, "{}", String::from_utf8_lossy(bad));
        }
        // more than u128
        assert_eq!(decimal_rest(b"999999999999999999999999999999999999999999.event"), None);
    }
}

//! Who the stack's services run as, and what that user may do: the `User=`, `Group=`,
//! `SupplementaryGroups=` and real-time grants (`LimitRTPRIO=`, `LimitMEMLOCK=`,
//! `AmbientCapabilities=`) of an installed `obqac-*.service` unit (and its `.d/*.conf` drop-ins),
//! or the user named by `--service-user`, or (neither) `obqac`, the `User=` of the shipped units;
//! and whether that user may read and write a device, judged from the file's owner, group and
//! mode bits the way the kernel does (for the user running doctor, by the kernel itself:
//! `access(2)`).

use std::ffi::CString;
use std::os::unix::ffi::OsStrExt;
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

/// A user account as the kernel sees a process of it: uid and every group.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Account {
    /// Login name.
    pub name: String,
    /// User id.
    pub uid: u32,
    /// Primary and supplementary group ids.
    pub groups: Vec<u32>,
}

/// Where the user checked comes from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Source {
    /// `--service-user NAME`.
    Flag,
    /// The `User=` of this installed unit file.
    Unit(PathBuf),
    /// [`DEFAULT_USER`]: no unit installed (or it names no user), no flag.
    Default,
}

/// The user the shipped units (`systemd/*.service`) run as, and `systemd/install.sh` creates.
pub const DEFAULT_USER: &str = "obqac";

/// The user a service runs as, and the unit that starts it (when installed).
#[derive(Debug, Clone)]
pub struct Subject {
    /// The account.
    pub account: Account,
    /// Why this account.
    pub source: Source,
    /// The installed unit, when there is one (also with `--service-user`: it gives the limits).
    pub unit: Option<Unit>,
}

impl Subject {
    /// `obqac (uid 998, User= of /etc/systemd/system/obqac-gps.service)`, for the check's line.
    pub fn describe(&self) -> String {
        let how = match &self.source {
            Source::Flag => "--service-user".to_string(),
            Source::Unit(p) => format!("User= of {}", p.display()),
            Source::Default => "the shipped units' User=; no unit installed".to_string(),
        };
        format!("{} (uid {}, {how})", self.account.name, self.account.uid)
    }

    /// True when this is the user doctor runs as (then the kernel can be asked directly).
    pub fn is_current(&self) -> bool {
        // SAFETY: getuid only reads the process's id.
        self.account.uid == unsafe { libc::getuid() }
    }
}

/// The keys of a unit file that decide who the service is and what it may do.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Unit {
    /// The unit file.
    pub path: PathBuf,
    /// `User=`.
    pub user: Option<String>,
    /// `Group=`.
    pub group: Option<String>,
    /// `SupplementaryGroups=`.
    pub supplementary_groups: Vec<String>,
    /// `AmbientCapabilities=`.
    pub ambient_capabilities: Vec<String>,
    /// `LimitRTPRIO=` (`None`: not set; `u64::MAX`: infinity).
    pub limit_rtprio: Option<u64>,
    /// `LimitMEMLOCK=` in bytes (`u64::MAX`: infinity).
    pub limit_memlock: Option<u64>,
}

/// A unit's size limit (`LimitMEMLOCK=64M`, `infinity`) in bytes; a soft:hard pair gives the soft.
fn limit_value(v: &str) -> Option<u64> {
    let v = v.split(':').next()?.trim();
    if v == "infinity" {
        return Some(u64::MAX);
    }
    let (digits, unit) = v.split_at(v.find(|c: char| !c.is_ascii_digit()).unwrap_or(v.len()));
    let n: u64 = digits.parse().ok()?;
    let scale: u64 = match unit {
        "" => 1,
        "K" => 1 << 10,
        "M" => 1 << 20,
        "G" => 1 << 30,
        "T" => 1 << 40,
        _ => return None,
    };
    n.checked_mul(scale)
}

impl Unit {
    /// Reads `dir/name` and its drop-ins `dir/name.d/*.conf` (in name order, later wins); `None`
    /// when the unit is not installed there.
    pub fn read(dir: &Path, name: &str) -> Option<Self> {
        let path = dir.join(name);
        let text = std::fs::read_to_string(&path).ok()?;
        let mut unit = Self { path, ..Self::default() };
        unit.apply(&text);
        let mut dropins: Vec<PathBuf> = std::fs::read_dir(dir.join(format!("{name}.d")))
            .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
            .unwrap_or_default();
        dropins.retain(|p| p.extension().is_some_and(|x| x == "conf"));
        dropins.sort();
        for d in dropins {
            if let Ok(t) = std::fs::read_to_string(&d) {
                unit.apply(&t);
            }
        }
        Some(unit)
    }

    /// Applies the `[Service]` keys of one file (an empty list value resets the list, as systemd does).
    fn apply(&mut self, text: &str) {
        let mut in_service = false;
        for line in text.lines().map(str::trim) {
            if line.starts_with('[') {
                in_service = line == "[Service]";
                continue;
            }
            let Some((key, value)) = line.split_once('=').filter(|_| in_service && !line.starts_with('#'))
            else {
                continue;
            };
            let value = value.trim();
            let list = |l: &mut Vec<String>| {
                if value.is_empty() {
                    l.clear();
                } else {
                    l.extend(value.split_whitespace().map(str::to_string));
                }
            };
            match key.trim() {
                "User" => self.user = Some(value.to_string()).filter(|v| !v.is_empty()),
                "Group" => self.group = Some(value.to_string()).filter(|v| !v.is_empty()),
                "SupplementaryGroups" => list(&mut self.supplementary_groups),
                "AmbientCapabilities" => list(&mut self.ambient_capabilities),
                "LimitRTPRIO" => self.limit_rtprio = limit_value(value),
                "LimitMEMLOCK" => self.limit_memlock = limit_value(value),
                _ => {}
            }
        }
    }

    /// True when the unit gives its process `cap` (e.g. `CAP_SYS_NICE`).
    pub fn grants(&self, cap: &str) -> bool {
        self.ambient_capabilities.iter().any(|c| c == cap)
    }
}

fn cstring(s: &str) -> Option<CString> {
    CString::new(s).ok()
}

/// `getpwnam_r`: (uid, primary gid) of `name`.
fn passwd_by_name(name: &str) -> Option<(u32, u32)> {
    let c = cstring(name)?;
    let mut pw: libc::passwd = unsafe { std::mem::zeroed() };
    let mut buf = vec![0 as libc::c_char; 16 * 1024];
    let mut out: *mut libc::passwd = std::ptr::null_mut();
    // SAFETY: every pointer refers to memory owned here, sized as passed.
    let rc = unsafe { libc::getpwnam_r(c.as_ptr(), &mut pw, buf.as_mut_ptr(), buf.len(), &mut out) };
    (rc == 0 && !out.is_null()).then_some((pw.pw_uid, pw.pw_gid))
}

/// `getpwuid_r`: the login name of `uid`.
#[cfg(test)]
fn name_by_uid(uid: u32) -> Option<String> {
    let mut pw: libc::passwd = unsafe { std::mem::zeroed() };
    let mut buf = vec![0 as libc::c_char; 16 * 1024];
    let mut out: *mut libc::passwd = std::ptr::null_mut();
    // SAFETY: as above.
    let rc = unsafe { libc::getpwuid_r(uid, &mut pw, buf.as_mut_ptr(), buf.len(), &mut out) };
    if rc != 0 || out.is_null() {
        return None;
    }
    // SAFETY: getpwuid_r filled pw_name with a NUL-terminated string inside buf.
    Some(unsafe { std::ffi::CStr::from_ptr(pw.pw_name) }.to_string_lossy().into_owned())
}

/// `getgrnam_r`: the id of group `name` (a number is taken as it is).
fn group_id(name: &str) -> Option<u32> {
    if let Ok(n) = name.parse() {
        return Some(n);
    }
    let c = cstring(name)?;
    let mut gr: libc::group = unsafe { std::mem::zeroed() };
    let mut buf = vec![0 as libc::c_char; 64 * 1024];
    let mut out: *mut libc::group = std::ptr::null_mut();
    // SAFETY: as above.
    let rc = unsafe { libc::getgrnam_r(c.as_ptr(), &mut gr, buf.as_mut_ptr(), buf.len(), &mut out) };
    (rc == 0 && !out.is_null()).then_some(gr.gr_gid)
}

/// `getgrouplist`: every group of `name` with primary group `gid`.
fn group_list(name: &str, gid: u32) -> Vec<u32> {
    let Some(c) = cstring(name) else { return vec![gid] };
    let mut n: libc::c_int = 64;
    loop {
        let mut groups = vec![0 as libc::gid_t; n as usize];
        let want = n;
        // SAFETY: groups holds n entries; getgrouplist writes at most n and sets n.
        let rc = unsafe { libc::getgrouplist(c.as_ptr(), gid, groups.as_mut_ptr(), &mut n) };
        if rc >= 0 {
            groups.truncate(n.max(0) as usize);
            return groups;
        }
        if n <= want || n > 65_536 {
            return vec![gid];
        }
    }
}

/// The account called `name` (its groups from the group database).
pub fn account(name: &str) -> Option<Account> {
    let (uid, gid) = passwd_by_name(name)?;
    Some(Account { name: name.to_string(), uid, groups: group_list(name, gid) })
}

/// The user running doctor, with this process's groups.
#[cfg(test)]
pub fn current_account() -> Account {
    // SAFETY: getuid/getgid/getgroups only read this process's credentials into our buffer.
    let (uid, gid) = unsafe { (libc::getuid(), libc::getgid()) };
    let mut groups = vec![0 as libc::gid_t; 256];
    let n = unsafe { libc::getgroups(groups.len() as libc::c_int, groups.as_mut_ptr()) };
    groups.truncate(n.max(0) as usize);
    groups.push(gid);
    Account { name: name_by_uid(uid).unwrap_or_else(|| uid.to_string()), uid, groups }
}

/// Who `unit` runs as: `flag` when given, else the installed unit's `User=` (its `Group=` and
/// `SupplementaryGroups=` added), else [`DEFAULT_USER`]. An unknown user is an error: (what, fix).
pub fn subject(flag: Option<&str>, units_dir: &Path, unit: &str) -> Result<Subject, (String, String)> {
    let installed = Unit::read(units_dir, unit);
    let (mut account, source) = match (flag, installed.as_ref().and_then(|u| u.user.clone())) {
        (Some(name), _) => (
            account(name).ok_or_else(|| {
                (format!("--service-user {name}: no such user"), "name an existing user".to_string())
            })?,
            Source::Flag,
        ),
        (None, Some(name)) => {
            let path = installed.as_ref().map(|u| u.path.clone()).unwrap_or_default();
            let a = account(&name).ok_or_else(|| {
                (
                    format!("User={name} of {}: no such user", path.display()),
                    format!("create {name} (systemd/install.sh creates {DEFAULT_USER}) or fix the unit's User="),
                )
            })?;
            (a, Source::Unit(path))
        }
        (None, None) => (
            account(DEFAULT_USER).ok_or_else(|| {
                (
                    format!(
                        "{DEFAULT_USER} (the shipped units' User=; no {unit} installed in {}): no such user",
                        units_dir.display()
                    ),
                    format!(
                        "run systemd/install.sh (it creates {DEFAULT_USER}), or name the user the services run as with --service-user"
                    ),
                )
            })?,
            Source::Default,
        ),
    };
    if let Some(u) = &installed {
        for g in u.group.iter().chain(&u.supplementary_groups) {
            account.groups.extend(group_id(g));
        }
    }
    Ok(Subject { account, source, unit: installed })
}

/// Why `who` may not read and write `path` (`None`: it may). The user running doctor (with no
/// unit adding groups) is asked of the kernel (`access(2)`, ACLs included); another user is
/// judged from the owner, group and mode bits of the file and the search bits of its folders
/// (uid 0 passes, as root does).
pub fn denied(who: &Subject, path: &Path) -> Option<String> {
    if who.is_current() && who.unit.is_none() {
        let c = CString::new(path.as_os_str().as_bytes()).ok()?;
        // SAFETY: access() only reads the NUL-terminated path we own.
        if unsafe { libc::access(c.as_ptr(), libc::R_OK | libc::W_OK) } != 0 {
            return Some(std::io::Error::last_os_error().to_string());
        }
        return None;
    }
    let a = &who.account;
    if a.uid == 0 {
        return None;
    }
    let bits = |m: &std::fs::Metadata| -> u32 {
        if m.uid() == a.uid {
            (m.mode() >> 6) & 7
        } else if a.groups.contains(&m.gid()) {
            (m.mode() >> 3) & 7
        } else {
            m.mode() & 7
        }
    };
    let owner = |m: &std::fs::Metadata| {
        let group = m.gid();
        format!("owner uid {}, group {group}, mode {:04o}", m.uid(), m.mode() & 0o7777)
    };
    for dir in path.ancestors().skip(1).filter(|d| !d.as_os_str().is_empty()) {
        if let Ok(m) = std::fs::metadata(dir)
            && bits(&m) & 1 == 0
        {
            return Some(format!("{} may not enter {} ({})", a.name, dir.display(), owner(&m)));
        }
    }
    let m = std::fs::metadata(path).ok()?;
    let b = bits(&m);
    if b & 6 != 6 {
        let acl = if has_acl(path) { "; it has an ACL, judged from the mode bits only" } else { "" };
        return Some(format!(
            "{} may not {} it ({}{acl})",
            a.name,
            if b & 4 == 0 { "read" } else { "write" },
            owner(&m)
        ));
    }
    None
}

/// True when `path` carries a POSIX access ACL (which the mode bits do not show).
fn has_acl(path: &Path) -> bool {
    let (Ok(p), Ok(name)) =
        (CString::new(path.as_os_str().as_bytes()), CString::new("system.posix_acl_access"))
    else {
        return false;
    };
    // SAFETY: a size query (null buffer, length 0) on NUL-terminated strings we own.
    unsafe { libc::getxattr(p.as_ptr(), name.as_ptr(), std::ptr::null_mut(), 0) > 0 }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    fn tmp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("obqac_doctor_{name}_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_unit_file_and_its_dropins_name_the_user_groups_and_grants() {
        let d = tmp("unit");
        std::fs::write(
            d.join("obqac-x.service"),
            "[Unit]\nUser=wrong\n[Service]\nUser=obqac\nGroup=obqac\nSupplementaryGroups=dialout\n\
             AmbientCapabilities=CAP_SYS_NICE\nLimitRTPRIO=90\nLimitMEMLOCK=infinity\n# User=commented\n",
        )
        .unwrap();
        std::fs::create_dir_all(d.join("obqac-x.service.d")).unwrap();
        std::fs::write(
            d.join("obqac-x.service.d/10-site.conf"),
            "[Service]\nUser=nobody\nSupplementaryGroups=\nSupplementaryGroups=tty\nAmbientCapabilities=CAP_IPC_LOCK\nLimitMEMLOCK=64M\n",
        )
        .unwrap();
        let u = Unit::read(&d, "obqac-x.service").unwrap();
        assert_eq!(u.user.as_deref(), Some("nobody"));
        assert_eq!(u.group.as_deref(), Some("obqac"));
        assert_eq!(u.supplementary_groups, ["tty"]);
        assert!(u.grants("CAP_SYS_NICE") && u.grants("CAP_IPC_LOCK"));
        assert_eq!(u.limit_rtprio, Some(90));
        assert_eq!(u.limit_memlock, Some(64 << 20));
        assert!(Unit::read(&d, "obqac-none.service").is_none());
        assert_eq!(limit_value("infinity"), Some(u64::MAX));
        assert_eq!(limit_value("8K:16K"), Some(8192));
        assert_eq!(limit_value("lots"), None);
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_file_of_mode_0600_is_denied_to_another_user_and_0666_is_not() {
        let Some(nobody) = account("nobody") else { return };
        if current_account().uid == nobody.uid {
            return; // the test needs a user other than the one running it
        }
        let d = tmp("mode");
        // the folders must be enterable by nobody for the file's own bits to decide
        std::fs::set_permissions(&d, std::fs::Permissions::from_mode(0o755)).unwrap();
        if !d.ancestors().skip(1).all(|a| std::fs::metadata(a).is_ok_and(|m| m.mode() & 1 != 0)) {
            return;
        }
        let f = d.join("tty");
        std::fs::write(&f, b"").unwrap();
        std::fs::set_permissions(&f, std::fs::Permissions::from_mode(0o600)).unwrap();
        let who = Subject { account: nobody.clone(), source: Source::Flag, unit: None };
        let why = denied(&who, &f).expect("0600 of another user is not readable by nobody");
        assert!(why.contains("nobody may not read it") && why.contains("mode 0600"), "{why}");
        std::fs::set_permissions(&f, std::fs::Permissions::from_mode(0o666)).unwrap();
        assert_eq!(denied(&who, &f), None);
        // the group's bits count for a member of the file's group
        std::fs::set_permissions(&f, std::fs::Permissions::from_mode(0o660)).unwrap();
        let gid = std::fs::metadata(&f).unwrap().gid();
        let member =
            Subject { account: Account { groups: vec![gid], ..nobody }, source: Source::Flag, unit: None };
        assert_eq!(denied(&member, &f), None);
        // the user running doctor is asked of the kernel
        let me = Subject { account: current_account(), source: Source::Flag, unit: None };
        assert_eq!(denied(&me, &f), None);
        std::fs::remove_dir_all(&d).unwrap();
    }
}

//! Finding the files of one prefix: the directory listings, the prefixes and ids they show, and
//! the attribution of every name (see the parent module's doc for the rules).

use std::collections::BTreeSet;
use std::ffi::OsStr;
use std::os::unix::ffi::OsStrExt;
use std::path::{Path, PathBuf};

use iceoryx2::prelude::{Config, SemanticString};

use super::CleanupError;
use super::names::{canonical_id, decimal_rest, hash_suffix_owner, is_typed_rest, typed_owner};

fn std_path(p: &iceoryx2::prelude::Path) -> PathBuf {
    PathBuf::from(OsStr::from_bytes(p.as_bytes()))
}

/// Where iceoryx2 keeps the files, and the configured names.
pub(super) struct Layout {
    pub(super) shm: PathBuf,
    pub(super) root: PathBuf,
    pub(super) services: PathBuf,
    pub(super) nodes: PathBuf,
    pub(super) service_suffix: Vec<u8>,
    pub(super) details_name: Vec<u8>,
    pub(super) service_tag_suffix: Vec<u8>,
    pub(super) monitor_suffix: Vec<u8>,
}

impl Layout {
    pub(super) fn of(config: &Config) -> Self {
        let shm = OsStr::from_bytes(iceoryx2_pal_configuration::SHARED_MEMORY_DIRECTORY);
        let mut details_name = b"node".to_vec();
        details_name.extend_from_slice(config.global.node.static_config_suffix.as_bytes());
        Self {
            shm: PathBuf::from(shm),
            root: std_path(config.global.root_path()),
            services: std_path(&config.global.service_dir()),
            nodes: std_path(&config.global.node_dir()),
            service_suffix: config.global.service.static_config_storage_suffix.as_bytes().to_vec(),
            details_name,
            service_tag_suffix: config.global.node.service_tag_suffix.as_bytes().to_vec(),
            monitor_suffix: config.global.node.monitor_suffix.as_bytes().to_vec(),
        }
    }
}

/// What belongs to one prefix.
#[derive(Debug, Default)]
pub(super) struct Scan {
    pub(super) ours: BTreeSet<PathBuf>,
    pub(super) ambiguous: BTreeSet<PathBuf>,
    pub(super) node_dirs: BTreeSet<PathBuf>,
}

impl Scan {
    pub(super) fn files(&self) -> Vec<PathBuf> {
        self.ours.iter().cloned().collect()
    }
}

/// A directory's entries: (name, is_dir). Missing directory: none.
fn list(dir: &Path) -> Result<Vec<(Vec<u8>, bool)>, CleanupError> {
    let rd = match std::fs::read_dir(dir) {
        Ok(rd) => rd,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(vec![]),
        Err(error) => return Err(CleanupError::Read { dir: dir.to_path_buf(), error }),
    };
    // Entries may vanish while we read (other stacks come and go): skip what fails.
    Ok(rd
        .filter_map(Result::ok)
        .map(|e| (e.file_name().as_bytes().to_vec(), e.file_type().is_ok_and(|t| t.is_dir())))
        .collect())
}

/// A directory's file names (not its subdirectories).
fn files_in(dir: &Path) -> Result<Vec<Vec<u8>>, CleanupError> {
    Ok(list(dir)?.into_iter().filter(|(_, d)| !d).map(|(n, _)| n).collect())
}

/// All of a directory's names.
fn names_in(dir: &Path) -> Result<Vec<Vec<u8>>, CleanupError> {
    Ok(list(dir)?.into_iter().map(|(n, _)| n).collect())
}

/// A node directory and who owns it.
struct NodeDir {
    name: Vec<u8>,
    path: PathBuf,
    files: Vec<Vec<u8>>,
    owner: Option<Vec<u8>>,
}

impl NodeDir {
    /// Reads the node directory `name`; its owner is the prefix of its `node.details` or of a
    /// service tag.
    fn read(layout: &Layout, name: Vec<u8>) -> Result<Self, CleanupError> {
        let path = layout.nodes.join(OsStr::from_bytes(&name));
        let files = names_in(&path)?;
        let owner = files.iter().find_map(|f| {
            f.strip_suffix(layout.details_name.as_slice())
                .filter(|x| !x.is_empty())
                .or_else(|| hash_suffix_owner(f, &layout.service_tag_suffix))
                .map(<[u8]>::to_vec)
        });
        Ok(Self { name, path, files, owner })
    }
}

/// Every name the scan looks at, read once.
struct Listing {
    shm: Vec<Vec<u8>>,
    root: Vec<Vec<u8>>,
    services: Vec<Vec<u8>>,
    monitors: Vec<Vec<u8>>,
    dirs: Vec<NodeDir>,
}

impl Listing {
    fn read(layout: &Layout) -> Result<Self, CleanupError> {
        let shm = files_in(&layout.shm)?;
        let root = files_in(&layout.root)?;
        let services = names_in(&layout.services)?;
        let mut monitors = vec![];
        let mut dirs = vec![];
        for (name, is_dir) in list(&layout.nodes)? {
            if is_dir {
                dirs.push(NodeDir::read(layout, name)?);
            } else {
                monitors.push(name);
            }
        }
        Ok(Self { shm, root, services, monitors, dirs })
    }
}

/// The prefixes present on the machine, and the node and port ids of each (from its node
/// directories): what decides whose a `P N…` name is.
struct Known {
    prefixes: BTreeSet<Vec<u8>>,
    /// (prefix, is a node id, id); monitors are named by node ids, the rest by port ids.
    ids: BTreeSet<(Vec<u8>, bool, u128)>,
}

impl Known {
    fn of(listing: &Listing, layout: &Layout) -> Self {
        let mut prefixes: BTreeSet<Vec<u8>> = BTreeSet::new();
        prefixes.extend(
            listing.shm.iter().chain(&listing.root).filter_map(|n| typed_owner(n)).map(<[u8]>::to_vec),
        );
        prefixes.extend(
            listing
                .services
                .iter()
                .filter_map(|n| hash_suffix_owner(n, &layout.service_suffix))
                .map(<[u8]>::to_vec),
        );
        let mut ids = BTreeSet::new();
        for dir in &listing.dirs {
            let Some(owner) = &dir.owner else { continue };
            prefixes.insert(owner.clone());
            if let Some((id, n)) = canonical_id(&dir.name)
                && n == dir.name.len()
            {
                ids.insert((owner.clone(), true, id));
            }
            for f in &dir.files {
                if let Some(first) = f.strip_prefix(owner.as_slice()).and_then(decimal_rest) {
                    ids.insert((owner.clone(), false, first));
                }
            }
        }
        Self { prefixes, ids }
    }

    fn has_id(&self, prefix: &[u8], node: bool, id: u128) -> bool {
        self.ids.contains(&(prefix.to_vec(), node, id))
    }
}

/// Whose a `P N…` name is.
enum Owner {
    Ours,
    Another,
    Ambiguous,
}

/// Attributes the names of one prefix.
struct Judge<'a> {
    prefix: &'a [u8],
    known: &'a Known,
    monitor_suffix: &'a [u8],
}

impl Judge<'_> {
    /// The owner of `name`, a `P N…` name of our prefix whose first id is `first`.
    fn owner(&self, name: &[u8], first: u128) -> Owner {
        let rivals = self.rivals(name);
        if rivals.is_empty() {
            return Owner::Ours;
        }
        let node = self.is_monitor(name);
        let mine = self.known.has_id(self.prefix, node, first);
        let theirs = rivals.iter().any(|(q, id)| self.known.has_id(q, node, *id));
        match (mine, theirs) {
            (true, false) => Owner::Ours,
            (false, true) => Owner::Another,
            _ => Owner::Ambiguous,
        }
    }

    /// Other present prefixes that start with ours, or that ours starts with, and that could also
    /// have made `name`, with the first id it would have for them.
    fn rivals<'k>(&'k self, name: &[u8]) -> Vec<(&'k [u8], u128)> {
        let p = self.prefix;
        self.known
            .prefixes
            .iter()
            .filter(|q| q.as_slice() != p && (q.starts_with(p) || p.starts_with(q)) && name.starts_with(q))
            .filter_map(|q| decimal_rest(&name[q.len()..]).map(|id| (q.as_slice(), id)))
            .collect()
    }

    fn is_monitor(&self, name: &[u8]) -> bool {
        name.windows(self.monitor_suffix.len()).any(|w| w == self.monitor_suffix)
    }
}

impl Scan {
    /// Files `P N…` named by id: ours, another prefix's (skipped) or ambiguous.
    fn add_id_named(&mut self, judge: &Judge<'_>, path: PathBuf, name: &[u8], first: u128) {
        match judge.owner(name, first) {
            Owner::Ours => {
                self.ours.insert(path);
            }
            Owner::Another => {}
            Owner::Ambiguous => {
                self.ambiguous.insert(path);
            }
        }
    }

    /// `/dev/shm` and the root directory: typed names are ours outright, id names are judged.
    fn add_flat(&mut self, judge: &Judge<'_>, dir: &Path, names: &[Vec<u8>]) {
        for name in names {
            let Some(rest) = name.strip_prefix(judge.prefix) else { continue };
            let path = dir.join(OsStr::from_bytes(name));
            if is_typed_rest(rest) {
                self.ours.insert(path);
            } else if let Some(first) = decimal_rest(rest) {
                self.add_id_named(judge, path, name, first);
            }
        }
    }

    /// Service static configs: ours when the hash follows our prefix exactly.
    fn add_services(&mut self, layout: &Layout, prefix: &[u8], names: &[Vec<u8>]) {
        for name in names {
            if hash_suffix_owner(name, &layout.service_suffix) == Some(prefix) {
                self.ours.insert(layout.services.join(OsStr::from_bytes(name)));
            }
        }
    }

    /// Node monitors, named by node id.
    fn add_monitors(&mut self, judge: &Judge<'_>, layout: &Layout, names: &[Vec<u8>]) {
        for name in names {
            if let Some(first) = name.strip_prefix(judge.prefix).and_then(decimal_rest) {
                self.add_id_named(judge, layout.nodes.join(OsStr::from_bytes(name)), name, first);
            }
        }
    }

    /// A node directory: all our files when it is ours, none when it is another's; without an
    /// owner (details already gone) its port tags `P N.port_tag` are judged like any id name.
    fn add_node_dir(&mut self, judge: &Judge<'_>, dir: &NodeDir) {
        let p = judge.prefix;
        match &dir.owner {
            Some(owner) if owner.as_slice() == p => {
                self.node_dirs.insert(dir.path.clone());
                for f in dir.files.iter().filter(|f| f.starts_with(p)) {
                    self.ours.insert(dir.path.join(OsStr::from_bytes(f)));
                }
            }
            Some(_) => {}
            None => {
                for f in &dir.files {
                    if let Some(first) = f.strip_prefix(p).and_then(decimal_rest) {
                        self.add_id_named(judge, dir.path.join(OsStr::from_bytes(f)), f, first);
                    }
                }
            }
        }
    }

    /// Node directories that held any of our files are emptied by the cleanup: removed too.
    fn add_emptied_node_dirs(&mut self, layout: &Layout) {
        let in_node_dir: Vec<PathBuf> = self
            .ours
            .iter()
            .filter_map(|f| f.parent())
            .filter(|d| d.parent() == Some(layout.nodes.as_path()))
            .map(Path::to_path_buf)
            .collect();
        self.node_dirs.extend(in_node_dir);
    }
}

/// What belongs to `prefix` in `layout`'s directories.
pub(super) fn scan(prefix: &str, layout: &Layout) -> Result<Scan, CleanupError> {
    let p = prefix.as_bytes();
    let listing = Listing::read(layout)?;
    let known = Known::of(&listing, layout);
    let judge = Judge { prefix: p, known: &known, monitor_suffix: &layout.monitor_suffix };
    let mut out = Scan::default();
    out.add_flat(&judge, &layout.shm, &listing.shm);
    out.add_flat(&judge, &layout.root, &listing.root);
    out.add_services(layout, p, &listing.services);
    out.add_monitors(&judge, layout, &listing.monitors);
    for dir in &listing.dirs {
        out.add_node_dir(&judge, dir);
    }
    out.add_emptied_node_dirs(layout);
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    const H: &str = "0354a209029e7d094a819e2d4030ea331e6caaf0";

    #[test]
    fn scan_attributes_digit_extended_prefixes() {
        let tmp = std::env::temp_dir().join(format!("obqac_cleanup_unit_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&tmp);
        let layout = Layout {
            shm: tmp.join("shm"),
            root: tmp.join("root"),
            services: tmp.join("root/services"),
            nodes: tmp.join("root/nodes"),
            service_suffix: b".service".to_vec(),
            details_name: b"node.details".to_vec(),
            service_tag_suffix: b".service_tag".to_vec(),
            monitor_suffix: b".node_monitor".to_vec(),
        };
        for d in [&layout.shm, &layout.services, &layout.nodes.join("77"), &layout.nodes.join("345")] {
            std::fs::create_dir_all(d).unwrap();
        }
        let touch = |dir: &PathBuf, name: &str| std::fs::write(dir.join(name), b"").unwrap();
        // prefix t_a_1 with node 77 and port 2345, prefix t_a_12 with node 345 and port 999
        touch(&layout.shm, &format!("t_a_1{H}_node.0_10_0.global_mgmt"));
        touch(&layout.shm, &format!("t_a_12{H}_node.0_10_0.global_mgmt"));
        touch(&layout.nodes.join("77"), "t_a_1node.details");
        touch(&layout.nodes.join("77"), "t_a_12345.port_tag");
        touch(&layout.nodes.join("345"), "t_a_12node.details");
        touch(&layout.nodes.join("345"), "t_a_12999.port_tag");
        touch(&layout.nodes, "t_a_177.node_monitor");
        touch(&layout.nodes, "t_a_12345.node_monitor"); // node 345 of t_a_12 (t_a_1 has no node 2345)
        touch(&layout.root, "t_a_12345.event"); // port 2345 of t_a_1 (t_a_12 has no port 345)
        touch(&layout.root, "t_a_12999.event"); // port 999 of t_a_12 (t_a_1 has no port 2999)
        touch(&layout.root, "t_a_12555.event"); // nobody's id: t_a_1 2555 or t_a_12 555
        touch(&layout.root, "t_a_1555.event"); // t_a_12 cannot make this name
        touch(&layout.root, "t_a_108.event"); // t_a_1 with id 08? ids have no leading zero
        touch(&layout.root, "t_a_1x.event"); // not an iceoryx2 name of t_a_1

        let names = |s: &BTreeSet<PathBuf>| -> Vec<String> {
            s.iter().map(|p| p.strip_prefix(&tmp).unwrap().display().to_string()).collect()
        };
        let a = scan("t_a_1", &layout).unwrap();
        assert_eq!(
            names(&a.ours),
            [
                "root/nodes/77/t_a_12345.port_tag",
                "root/nodes/77/t_a_1node.details",
                "root/nodes/t_a_177.node_monitor",
                "root/t_a_12345.event",
                "root/t_a_1555.event",
                &format!("shm/t_a_1{H}_node.0_10_0.global_mgmt"),
            ]
        );
        assert_eq!(names(&a.ambiguous), ["root/t_a_12555.event"]);
        assert_eq!(names(&a.node_dirs), ["root/nodes/77"]);
        let b = scan("t_a_12", &layout).unwrap();
        assert_eq!(
            names(&b.ours),
            [
                "root/nodes/345/t_a_12999.port_tag",
                "root/nodes/345/t_a_12node.details",
                "root/nodes/t_a_12345.node_monitor",
                "root/t_a_12999.event",
                &format!("shm/t_a_12{H}_node.0_10_0.global_mgmt"),
            ]
        );
        assert_eq!(names(&b.ambiguous), ["root/t_a_12555.event"]);
        assert_eq!(names(&b.node_dirs), ["root/nodes/345"]);
        std::fs::remove_dir_all(&tmp).unwrap();
    }
}

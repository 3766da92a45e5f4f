//! A scratch folder per test, removed when the test ends.

use std::path::PathBuf;

/// `$TMPDIR/obqac_{group}_{name}_{pid}`, empty at the start, removed on drop.
pub struct Dir(pub PathBuf);

impl Dir {
    pub fn new(group: &str, name: &str) -> Self {
        let d = std::env::temp_dir().join(format!("obqac_{group}_{name}_{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        Self(d)
    }

    /// Writes `text` to `name` in the folder.
    pub fn file(&self, name: &str, text: &str) -> PathBuf {
        let p = self.0.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

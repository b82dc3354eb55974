//! Where shipped datasets (and pretrained checkpoints beside them) are found, the way plugins
//! are: `$AUGUR_DATA_PATH` (a path list), `$AUGUR_DATASETS` (one folder, kept for old setups),
//! `./datasets`, beside the installed binary (`<exe>/datasets`, `<exe>/../share/augur/datasets`,
//! and the repository's `datasets/` for a binary in `target/<profile>/`), then the user data
//! folder (`$XDG_DATA_HOME/augur/datasets`, default `~/.local/share/augur/datasets`).

use std::path::{Path, PathBuf};

/// The folders searched, in order (duplicates removed; folders that do not exist are kept, so
/// an error message can name them).
pub fn search_dirs() -> Vec<PathBuf> {
    let mut dirs = Vec::new();
    if let Some(p) = std::env::var_os("AUGUR_DATA_PATH") {
        dirs.extend(std::env::split_paths(&p).filter(|p| !p.as_os_str().is_empty()));
    }
    if let Some(p) = std::env::var_os("AUGUR_DATASETS") {
        dirs.push(PathBuf::from(p));
    }
    dirs.push(PathBuf::from("datasets"));
    if let Ok(exe) = std::env::current_exe()
        && let Some(dir) = exe.parent()
    {
        dirs.push(dir.join("datasets"));
        dirs.push(dir.join("../share/augur/datasets"));
        // target/<profile>/augur (and target/<profile>/deps/* for tests) in a checkout.
        for up in [dir.join("../../datasets"), dir.join("../../../datasets")] {
            if up.join("README.md").is_file() {
                dirs.push(up);
            }
        }
    }
    if let Some(d) = user_data_dir() {
        dirs.push(d);
    }
    let mut seen = Vec::new();
    dirs.retain(|d| {
        let key = d.canonicalize().unwrap_or_else(|_| d.clone());
        let new = !seen.contains(&key);
        seen.push(key);
        new
    });
    dirs
}

/// `$XDG_DATA_HOME/augur/datasets` (an absolute XDG path only), else `~/.local/share/...`.
pub fn user_data_dir() -> Option<PathBuf> {
    Some(crate::xdg::augur_dir(crate::xdg::Base::Data)?.join("datasets"))
}

/// The shipped dataset `name` (`NAME.hdf5` or a Minari folder `NAME/`) in the first folder of
/// `dirs` that holds it.
pub fn find_in(dirs: &[PathBuf], name: &str) -> Option<PathBuf> {
    dirs.iter().flat_map(|d| [d.join(format!("{name}.hdf5")), d.join(name)]).find(|p| exists(p))
}

/// [`find_in`] over [`search_dirs`].
pub fn find(name: &str) -> Option<PathBuf> {
    find_in(&search_dirs(), name)
}

/// The shipped dataset for an env: its own id, else `<id>-small` (the reduced sets in the box).
pub fn for_env(dirs: &[PathBuf], env_id: &str) -> Option<PathBuf> {
    find_in(dirs, env_id).or_else(|| find_in(dirs, &format!("{env_id}-small")))
}

fn exists(p: &Path) -> bool {
    p.exists()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn finds_files_and_small_variants_in_order() {
        let a = tempfile::tempdir().unwrap();
        let b = tempfile::tempdir().unwrap();
        std::fs::write(b.path().join("x-v0.hdf5"), b"").unwrap();
        std::fs::write(a.path().join("y-v0-small.hdf5"), b"").unwrap();
        std::fs::write(b.path().join("y-v0-small.hdf5"), b"").unwrap();
        let dirs = vec![a.path().to_path_buf(), b.path().to_path_buf()];
        assert_eq!(find_in(&dirs, "x-v0"), Some(b.path().join("x-v0.hdf5")));
        assert_eq!(for_env(&dirs, "y-v0"), Some(a.path().join("y-v0-small.hdf5")));
        assert_eq!(for_env(&dirs, "z-v0"), None);
    }
}

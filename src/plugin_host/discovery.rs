//! Where plugin files are looked for, and which files count as plugins.

use std::path::{Path, PathBuf};

/// Colon-separated extra plugin folders (or files).
pub const PLUGIN_PATH_VAR: &str = "AUGUR_PLUGIN_PATH";

/// The folders searched, in order: the build's own output folder (beside the `augur` binary;
/// for test binaries in `deps/`, its parent), each entry of `$AUGUR_PLUGIN_PATH`, and the user
/// plugin folder (`$XDG_DATA_HOME/augur/plugins`, else `~/.local/share/augur/plugins`).
pub fn search_dirs() -> Vec<PathBuf> {
    let mut dirs = build_dirs();
    if let Some(paths) = std::env::var_os(PLUGIN_PATH_VAR) {
        dirs.extend(std::env::split_paths(&paths).filter(|p| !p.as_os_str().is_empty()));
    }
    if let Some(dir) = user_plugin_dir() {
        dirs.push(dir);
    }
    dirs
}

pub fn user_plugin_dir() -> Option<PathBuf> {
    Some(crate::xdg::augur_dir(crate::xdg::Base::Data)?.join("plugins"))
}

/// A plugin file is a shared library named `libaugur_*`, `augur_*`, or `*.augur.<ext>`.
/// The name filter keeps discovery from loading (and so running) unrelated libraries.
pub fn is_plugin_file_name(name: &str) -> bool {
    let ext_ok = [".so", ".dylib", ".dll"].iter().find(|e| name.ends_with(*e));
    let Some(ext) = ext_ok else { return false };
    let stem = &name[..name.len() - ext.len()];
    stem.starts_with("libaugur_") || stem.starts_with("augur_") || stem.ends_with(".augur")
}

/// Plugin files in `dirs` (entries that are files are taken as they are), sorted per folder,
/// without duplicates (by canonical path).
pub fn find_plugin_files(dirs: &[PathBuf]) -> Vec<PathBuf> {
    let mut seen = std::collections::HashSet::new();
    let mut out = Vec::new();
    let mut push = |p: PathBuf, out: &mut Vec<PathBuf>| {
        let key = p.canonicalize().unwrap_or_else(|_| p.clone());
        if seen.insert(key) {
            out.push(p);
        }
    };
    for dir in dirs {
        if dir.is_file() {
            push(dir.clone(), &mut out);
            continue;
        }
        let Ok(entries) = std::fs::read_dir(dir) else { continue };
        let mut files: Vec<PathBuf> = entries
            .filter_map(|e| e.ok())
            .map(|e| e.path())
            .filter(|p| p.is_file() && p.file_name().and_then(|n| n.to_str()).is_some_and(is_plugin_file_name))
            .collect();
        files.sort();
        for f in files {
            push(f, &mut out);
        }
    }
    out
}

/// The build's own output folder: beside the running executable, and for test binaries in
/// `deps/` (or examples in `examples/`) its parent. Plugins here are the shipped ones.
pub fn build_dirs() -> Vec<PathBuf> {
    let mut dirs = Vec::new();
    if let Ok(exe) = std::env::current_exe()
        && let Some(dir) = exe.parent()
    {
        dirs.push(dir.to_path_buf());
        if dir.file_name().is_some_and(|n| n == "deps" || n == "examples")
            && let Some(up) = dir.parent()
        {
            dirs.push(up.to_path_buf());
        }
    }
    dirs
}

/// Short display form of a plugin path: the file name.
pub fn file_label(path: &Path) -> String {
    path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| path.display().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plugin_file_names() {
        assert!(is_plugin_file_name("libaugur_env_antmaze.so"));
        assert!(is_plugin_file_name("augur_pcdt.dll"));
        assert!(is_plugin_file_name("pointmass.augur.so"));
        assert!(!is_plugin_file_name("libaugur_env_antmaze.rlib"));
        assert!(!is_plugin_file_name("libmujoco.so"));
        assert!(!is_plugin_file_name("libaugur_env_antmaze.d"));
    }
}

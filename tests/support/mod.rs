//! Helpers shared by the host's integration tests: the build's plugin folder and a C compiler
//! for plugins written against `augur_plugin.h`.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;

pub mod batch;
pub mod script;

pub fn repo_root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The folder where cargo puts the workspace's cdylib plugins (beside the `augur` binary).
pub fn build_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_augur")).parent().unwrap().to_path_buf()
}

pub fn augur() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_augur"));
    // Keep the user's own plugin folders out of the tests.
    c.env_remove("AUGUR_PLUGIN_PATH").env("XDG_DATA_HOME", std::env::temp_dir().join("augur-tests-no-user-plugins"));
    c
}

/// A plugin cdylib built by `cargo build --workspace` (which `make test` runs first).
pub fn built_plugin(file: &str) -> PathBuf {
    let p = build_dir().join(file);
    assert!(p.is_file(), "{} is missing: build the workspace first (`make test` does)", p.display());
    p
}

/// Compiles C sources against `augur_plugin.h` into a shared library `out_name` in `dir`.
pub fn compile_c_plugin(sources: &[&Path], dir: &Path, out_name: &str) -> PathBuf {
    let out = dir.join(out_name);
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let status = Command::new(&cc)
        .args(["-std=c99", "-Wall", "-Wextra", "-Werror", "-O1", "-shared", "-fPIC"])
        .arg("-I")
        .arg(repo_root().join("plugins/sdk/include"))
        .args(sources)
        .arg("-o")
        .arg(&out)
        .arg("-lm")
        .status()
        .unwrap_or_else(|e| panic!("cannot run the C compiler '{cc}': {e}"));
    assert!(status.success(), "compiling {sources:?} failed");
    out
}

pub fn c_example() -> PathBuf {
    repo_root().join("plugins/examples/c-pointmass/pointmass.c")
}

/// The C model example (plugins/examples/c-linear-policy).
pub fn c_model_example() -> PathBuf {
    repo_root().join("plugins/examples/c-linear-policy/linear.c")
}

pub fn c_fixture(name: &str) -> PathBuf {
    repo_root().join("tests/fixtures/c").join(name)
}

/// The keys every file written by `augur collect` has (collect/mod.rs's layout).
pub const COLLECTED_KEYS: [&str; 8] = [
    "observations",
    "actions",
    "rewards",
    "terminals",
    "timeouts",
    "next_observations",
    "infos/goal",
    "infos/episode_seed",
];

/// Asserts that a loaded file has [`COLLECTED_KEYS`] and `extra`.
pub fn assert_collected_keys(ds: &augur::data::Dataset, extra: &[&str]) {
    for key in COLLECTED_KEYS.iter().chain(extra) {
        assert!(ds.keys.iter().any(|k| k.key == *key), "missing {key}");
    }
}

/// Process output as text.
pub fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// A path as a command-line argument.
pub fn s(p: &std::path::Path) -> &str {
    p.to_str().unwrap()
}

//! Loading plugin files: the version gate and every way a file can fail to be a plugin.

use crate::support;

use augur::plugin_host::{LoadError, load_plugin};
use support::*;

#[test]
fn abi_major_mismatch_is_refused_naming_file_and_both_versions() {
    let dir = tempfile::tempdir().unwrap();
    let lib = compile_c_plugin(&[&c_fixture("abi_major_mismatch.c")], dir.path(), "libaugur_future.so");
    let err = load_plugin(&lib).unwrap_err();
    assert!(matches!(err, LoadError::AbiMajorMismatch { plugin: (99, 3), host: (1, 2), .. }), "{err:?}");
    let msg = err.to_string();
    assert!(msg.contains(&lib.display().to_string()), "{msg}");
    assert!(msg.contains("99.3") && msg.contains("1.2"), "{msg}");
}

#[test]
fn a_library_without_the_entry_symbol_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let lib = compile_c_plugin(&[&c_fixture("no_entry.c")], dir.path(), "libaugur_noentry.so");
    let err = load_plugin(&lib).unwrap_err();
    assert!(matches!(err, LoadError::MissingEntry { .. }), "{err:?}");
    assert!(err.to_string().contains("augur_plugin_entry"), "{err}");
}

#[test]
fn a_file_that_is_not_a_shared_library_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let fake = dir.path().join("libaugur_fake.so");
    std::fs::write(&fake, "this is a text file, not ELF\n").unwrap();
    let err = load_plugin(&fake).unwrap_err();
    assert!(matches!(err, LoadError::NotASharedLibrary { .. }), "{err:?}");
    assert!(err.to_string().contains("libaugur_fake.so"), "{err}");

    let missing = dir.path().join("libaugur_missing.so");
    assert!(matches!(load_plugin(&missing).unwrap_err(), LoadError::NotFound { .. }));
}

#[test]
fn the_cli_reports_a_bad_plugin_file_as_an_error_not_a_crash() {
    let dir = tempfile::tempdir().unwrap();
    let fake = dir.path().join("libaugur_fake.so");
    std::fs::write(&fake, "not a library").unwrap();
    let out = augur().args(["plugins", "validate"]).arg(&fake).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("not a loadable shared library") && stderr.contains("libaugur_fake.so"), "{stderr}");
}

#[test]
fn discovery_skips_broken_files_with_a_warning_and_keeps_the_rest() {
    let dir = tempfile::tempdir().unwrap();
    compile_c_plugin(&[&c_example()], dir.path(), "libaugur_c_pointmass.so");
    compile_c_plugin(&[&c_fixture("abi_major_mismatch.c")], dir.path(), "libaugur_future.so");
    let out = augur().env("AUGUR_PLUGIN_PATH", dir.path()).args(["plugins"]).output().unwrap();
    assert!(out.status.success());
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stdout.contains("c-pointmass-v0"), "{stdout}");
    assert!(stderr.contains("warning") && stderr.contains("libaugur_future.so") && stderr.contains("99.3"), "{stderr}");
}

//! The benches link several env crates as Rust libraries (to time them in-process beside the
//! ABI). Each is also a plugin and defines the C entry symbol `augur_plugin_entry`; the benches
//! never call those copies (they reach plugins through dlopen, where each library resolves its
//! own), so let the linker keep the first instead of failing. The `augur` host itself links no
//! env crate and needs no such flag.
fn main() {
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("linux") {
        println!("cargo::rustc-link-arg-benches=-Wl,--allow-multiple-definition");
    }
    println!("cargo::rerun-if-changed=build.rs");
}

//! Link settings for the `augur` binary, tests and benches.
//!
//! The host links some env crates as Rust libraries (collectors use their maze helpers and
//! scripted demonstrators; benchmarks call envs directly). Each of those crates is also a
//! plugin, so each defines the C entry symbol `augur_plugin_entry`. The host never calls those
//! copies (it reaches plugins only through dlopen, where each library resolves its own entry
//! first, and an executable exports no symbols), so the duplicates are dead code: let the
//! linker keep the first instead of failing.
fn main() {
    if std::env::var("CARGO_CFG_TARGET_OS").as_deref() == Ok("linux") {
        println!("cargo::rustc-link-arg=-Wl,--allow-multiple-definition");
    }
    println!("cargo::rerun-if-changed=build.rs");
}

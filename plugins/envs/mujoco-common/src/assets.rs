//! Where vendored assets (plugins/vendor/assets, filled by plugins/vendor/vendor.sh at setup)
//! are found at run time: a config key, then `$AUGUR_ASSETS_DIR`, then the build's own folder.

use augur_plugin::serde_json::Value;
use augur_plugin::{Error, Result};
use std::path::PathBuf;

pub const ASSETS_DIR_VAR: &str = "AUGUR_ASSETS_DIR";
/// The vendored assets of the tree this plugin was built from.
pub const BUILD_ASSETS_DIR: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../../vendor/assets");

/// The folder `sub` (e.g. `kitchen_franka`) under the first assets root that has it: the
/// config's `assets_dir`, `$AUGUR_ASSETS_DIR`, or the build's `plugins/vendor/assets`.
pub fn find(config: &Value, sub: &str) -> Result<PathBuf> {
    let mut tried = Vec::new();
    let candidates = [
        config.get("assets_dir").and_then(Value::as_str).map(PathBuf::from),
        std::env::var_os(ASSETS_DIR_VAR).map(PathBuf::from),
        Some(PathBuf::from(BUILD_ASSETS_DIR)),
    ];
    for root in candidates.into_iter().flatten() {
        let dir = root.join(sub);
        if dir.is_dir() {
            return Ok(dir);
        }
        tried.push(dir.display().to_string());
    }
    Err(Error::failed(format!(
        "assets '{sub}' not found (tried {}); run plugins/vendor/vendor.sh (make does) or set ${ASSETS_DIR_VAR}",
        tried.join(", ")
    )))
}

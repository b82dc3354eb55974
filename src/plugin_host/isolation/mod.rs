//! Plugin isolation (after Bitwig's sandbox modes): a plugin's instances can live in a child
//! process of their own, so a crash, abort or hang there becomes an error in the host instead of
//! the host's death.
//!
//! - `none`: the plugin is loaded into the host (fastest; a crash takes the host down).
//! - `plugin`: one child process per plugin file serves all its instances.
//! - `instance`: one child process per instance.
//!
//! The mode comes from `--isolation`, else `$AUGUR_ISOLATION`, else `isolation = "…"` in
//! `$XDG_CONFIG_HOME/augur/plugins.toml`, else the file's location: plugins from the build
//! folder (the shipped ones) run in-process, every other file in `plugin` mode. The child is the
//! `augur` binary itself (`augur plugin-server`), talking over a Unix socket ([`wire`]).

mod client;
pub mod server;
pub(crate) mod wire;

pub use client::FORWARD_STDERR;
pub(crate) use client::{Channel, Failure, IsolatedPlugin, describe as client_describe};

use std::path::Path;
use std::sync::RwLock;
use std::time::Duration;

/// Where a plugin's instances run.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Isolation {
    None,
    Plugin,
    Instance,
}

impl std::str::FromStr for Isolation {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "none" => Ok(Self::None),
            "plugin" => Ok(Self::Plugin),
            "instance" => Ok(Self::Instance),
            other => Err(format!("unknown isolation mode '{other}' (expected none, plugin or instance)")),
        }
    }
}

impl std::fmt::Display for Isolation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::None => "none",
            Self::Plugin => "plugin",
            Self::Instance => "instance",
        })
    }
}

/// The environment variable that picks the mode for every plugin.
pub const ISOLATION_VAR: &str = "AUGUR_ISOLATION";
/// Seconds an isolated call may take before the watchdog kills its process.
pub const WATCHDOG_VAR: &str = "AUGUR_WATCHDOG_S";
/// Default watchdog: generous, since one training step of a large model can take seconds.
const DEFAULT_WATCHDOG: Duration = Duration::from_secs(120);

#[derive(Clone, Copy, Debug, Default)]
struct Overrides {
    mode: Option<Isolation>,
    watchdog: Option<Duration>,
}

static OVERRIDES: RwLock<Overrides> = RwLock::new(Overrides { mode: None, watchdog: None });

/// `plugins.toml` in the config folder.
#[derive(serde::Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct FileConfig {
    isolation: Option<Isolation>,
    watchdog_s: Option<f64>,
}

fn file_config() -> Result<FileConfig, String> {
    let Some(path) = crate::xdg::augur_dir(crate::xdg::Base::Config).map(|d| d.join("plugins.toml")) else {
        return Ok(FileConfig::default());
    };
    match std::fs::read_to_string(&path) {
        Ok(text) => toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display())),
        Err(_) => Ok(FileConfig::default()),
    }
}

/// Sets the mode for every plugin (the `--isolation` flag), overriding the environment and file.
pub fn set_mode(mode: Option<Isolation>) {
    OVERRIDES.write().unwrap_or_else(|e| e.into_inner()).mode = mode;
}

/// Sets the watchdog limit for isolated calls.
pub fn set_watchdog(limit: Option<Duration>) {
    OVERRIDES.write().unwrap_or_else(|e| e.into_inner()).watchdog = limit;
}

/// The mode asked for by flag, environment or config file; `None` means "by location".
pub fn configured_mode() -> Result<Option<Isolation>, String> {
    if let Some(m) = OVERRIDES.read().unwrap_or_else(|e| e.into_inner()).mode {
        return Ok(Some(m));
    }
    if let Some(v) = std::env::var_os(ISOLATION_VAR) {
        let v = v.to_string_lossy();
        return v.parse().map(Some).map_err(|e: String| format!("${ISOLATION_VAR}: {e}"));
    }
    Ok(file_config()?.isolation)
}

/// How long an isolated call may run before its process is killed as hung.
pub fn watchdog() -> Duration {
    if let Some(w) = OVERRIDES.read().unwrap_or_else(|e| e.into_inner()).watchdog {
        return w;
    }
    let secs = std::env::var(WATCHDOG_VAR)
        .ok()
        .and_then(|v| v.parse::<f64>().ok())
        .or_else(|| file_config().ok().and_then(|c| c.watchdog_s));
    match secs {
        Some(s) if s.is_finite() && s > 0.0 => Duration::from_secs_f64(s),
        _ => DEFAULT_WATCHDOG,
    }
}

/// The mode for one plugin file: the configured one, else in-process for files in the build
/// folder (the shipped plugins) and `plugin` for the rest.
pub fn mode_for(path: &Path, configured: Option<Isolation>) -> Isolation {
    if let Some(m) = configured {
        return m;
    }
    let dir = path.canonicalize().ok().and_then(|p| p.parent().map(Path::to_path_buf));
    let shipped =
        dir.is_some_and(|d| super::discovery::build_dirs().iter().any(|b| b.canonicalize().is_ok_and(|b| b == d)));
    if shipped { Isolation::None } else { Isolation::Plugin }
}

/// The name of a fatal signal, for messages ("SIGSEGV").
pub fn signal_name(sig: i32) -> String {
    match sig {
        libc::SIGSEGV => "SIGSEGV".into(),
        libc::SIGABRT => "SIGABRT".into(),
        libc::SIGBUS => "SIGBUS".into(),
        libc::SIGFPE => "SIGFPE".into(),
        libc::SIGILL => "SIGILL".into(),
        libc::SIGKILL => "SIGKILL".into(),
        libc::SIGTERM => "SIGTERM".into(),
        libc::SIGTRAP => "SIGTRAP".into(),
        other => format!("signal {other}"),
    }
}

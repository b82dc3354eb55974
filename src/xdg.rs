//! The XDG base directories augur uses, in one place (the XDG Base Directory Specification: a
//! relative `$XDG_*_HOME` is ignored, the defaults live under `$HOME`).

use std::path::PathBuf;

/// Which base directory.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Base {
    /// `$XDG_CONFIG_HOME`, default `~/.config`: tui.toml, key maps.
    Config,
    /// `$XDG_DATA_HOME`, default `~/.local/share`: user plugins, datasets.
    Data,
    /// `$XDG_STATE_HOME`, default `~/.local/state`: REPL history.
    State,
}

/// `<base>/augur`, or `None` when neither the variable (absolute) nor `$HOME` is set.
pub fn augur_dir(base: Base) -> Option<PathBuf> {
    let (var, default) = match base {
        Base::Config => ("XDG_CONFIG_HOME", ".config"),
        Base::Data => ("XDG_DATA_HOME", ".local/share"),
        Base::State => ("XDG_STATE_HOME", ".local/state"),
    };
    std::env::var_os(var)
        .map(PathBuf::from)
        .filter(|p| p.is_absolute())
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(default)))
        .map(|d| d.join("augur"))
}

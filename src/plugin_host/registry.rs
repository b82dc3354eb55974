//! Every plugin the host knows, by factory id.

use super::discovery;
use super::isolation::{self, Isolation};
use super::loader::{EnvFactory, LoadError, ModelFactory, PluginLibrary, load_plugin_as};
use std::path::{Path, PathBuf};

/// Something that went wrong while building the registry; shown as a warning, never fatal.
#[derive(Debug, Clone, thiserror::Error)]
pub enum RegistryProblem {
    #[error(transparent)]
    Load(LoadError),
    /// A factory id offered by two files: the first one found wins.
    #[error("{}: id '{id}' is already provided by {}; ignored", ignored.display(), kept.display())]
    DuplicateId { id: String, kept: PathBuf, ignored: PathBuf },
    /// The isolation setting could not be read; plugins use their per-location default.
    #[error("{0}; using the default isolation (in-process for the build folder, `plugin` elsewhere)")]
    Isolation(String),
}

/// Loaded plugins and their factories.
#[derive(Default, Debug)]
pub struct Registry {
    pub plugins: Vec<PluginLibrary>,
    pub problems: Vec<RegistryProblem>,
}

impl Registry {
    /// Discovers plugins in the standard folders, then loads `explicit` files (`--plugin`).
    /// Explicit files that fail are errors; discovered files that fail are problems.
    pub fn discover(explicit: &[PathBuf]) -> Result<Self, LoadError> {
        let mut reg = Self::default();
        let configured = reg.configured_isolation();
        for file in explicit {
            reg.add(load_plugin_as(file, isolation::mode_for(file, configured))?);
        }
        for file in discovery::find_plugin_files(&discovery::search_dirs()) {
            if reg.contains_file(&file) {
                continue;
            }
            match load_plugin_as(&file, isolation::mode_for(&file, configured)) {
                Ok(p) => reg.add(p),
                Err(e) => reg.problems.push(RegistryProblem::Load(e)),
            }
        }
        Ok(reg)
    }

    /// Only the given files, no discovery.
    pub fn from_files(files: &[PathBuf]) -> Result<Self, LoadError> {
        let mut reg = Self::default();
        let configured = reg.configured_isolation();
        for f in files {
            reg.add(load_plugin_as(f, isolation::mode_for(f, configured))?);
        }
        Ok(reg)
    }

    /// The isolation mode asked for (flag, environment, config file); a bad setting becomes a
    /// problem and the per-location default.
    fn configured_isolation(&mut self) -> Option<Isolation> {
        isolation::configured_mode().unwrap_or_else(|e| {
            self.problems.push(RegistryProblem::Isolation(e));
            None
        })
    }

    fn contains_file(&self, file: &Path) -> bool {
        let key = file.canonicalize().ok();
        self.plugins.iter().any(|p| p.path == file || (key.is_some() && p.path.canonicalize().ok() == key))
    }

    /// Adds a plugin, dropping factories whose id is already taken (with a problem recorded).
    pub fn add(&mut self, mut plugin: PluginLibrary) {
        let mut problems = Vec::new();
        let taken = |id: &str, reg: &Registry| {
            reg.find_env(id).map(|f| f.path.to_path_buf()).or_else(|| reg.find_model(id).map(|f| f.path.to_path_buf()))
        };
        plugin.envs.retain(|f| match taken(&f.id, self) {
            Some(kept) => {
                problems.push(RegistryProblem::DuplicateId { id: f.id.clone(), kept, ignored: plugin.path.clone() });
                false
            }
            None => true,
        });
        plugin.models.retain(|f| match taken(&f.id, self) {
            Some(kept) => {
                problems.push(RegistryProblem::DuplicateId { id: f.id.clone(), kept, ignored: plugin.path.clone() });
                false
            }
            None => true,
        });
        self.problems.extend(problems);
        self.plugins.push(plugin);
    }

    pub fn envs(&self) -> impl Iterator<Item = &EnvFactory> {
        self.plugins.iter().flat_map(|p| p.envs.iter())
    }

    pub fn models(&self) -> impl Iterator<Item = &ModelFactory> {
        self.plugins.iter().flat_map(|p| p.models.iter())
    }

    pub fn find_env(&self, id: &str) -> Option<&EnvFactory> {
        self.envs().find(|f| f.id == id)
    }

    pub fn find_model(&self, id: &str) -> Option<&ModelFactory> {
        self.models().find(|f| f.id == id)
    }

    /// The env factory `id`, or an error listing the ids that exist.
    pub fn env(&self, id: &str) -> Result<&EnvFactory, UnknownFactory> {
        self.find_env(id).ok_or_else(|| UnknownFactory::new("env", id, self.envs().map(|f| f.id.as_str())))
    }

    /// The model factory `id`, or an error listing the ids that exist.
    pub fn model(&self, id: &str) -> Result<&ModelFactory, UnknownFactory> {
        self.find_model(id).ok_or_else(|| UnknownFactory::new("model", id, self.models().map(|f| f.id.as_str())))
    }
}

/// No loaded plugin provides the asked factory id.
#[derive(Debug, Clone, thiserror::Error)]
#[error("no {kind} plugin provides '{id}' (known {kind}s: {})", if known.is_empty() { "none".to_string() } else { known.join(", ") })]
pub struct UnknownFactory {
    /// "env" or "model".
    pub kind: &'static str,
    pub id: String,
    /// The ids of that kind that are loaded.
    pub known: Vec<String>,
}

impl UnknownFactory {
    fn new<'a>(kind: &'static str, id: &str, known: impl Iterator<Item = &'a str>) -> Self {
        Self { kind, id: id.to_string(), known: known.map(str::to_string).collect() }
    }
}

// Script and TUI callers report errors as text.
impl From<UnknownFactory> for String {
    fn from(e: UnknownFactory) -> String {
        e.to_string()
    }
}

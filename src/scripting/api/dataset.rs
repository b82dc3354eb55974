//! `dataset(name)` and the `Dataset` object.

use super::host::Host;
use crate::data::{Dataset, LoadOptions};
use crate::runs::{self};
use crate::scripting::convert::*;
use rhai::{Dynamic, Engine, ImmutableString, Map};
use std::cell::RefCell;
use std::path::PathBuf;
use std::rc::Rc;
use std::sync::Arc;

pub const DS_FIELDS: &[&str] =
    &["path", "name", "transitions", "episodes", "max_return", "obs_dim", "action_dim", "env", "hash"];

pub struct DsObj {
    pub ds: Arc<Dataset>,
    pub path: PathBuf,
    pub name: String,
    pub env_id: RefCell<Option<String>>,
    pub hash: RefCell<Option<String>>,
}

#[derive(Clone)]
pub struct Ds(pub Rc<DsObj>);

impl DsObj {
    pub(crate) fn hash(&self) -> Option<String> {
        if self.hash.borrow().is_none() && self.path.is_file() {
            *self.hash.borrow_mut() = runs::file_hash(&self.path).ok();
        }
        self.hash.borrow().clone()
    }
}

pub(crate) fn register_dataset(engine: &mut Engine, host: Rc<Host>) {
    let h = host.clone();
    let load = move |name: &str, env: Option<String>| -> RR<Ds> {
        let direct = PathBuf::from(name);
        let path = if direct.exists() {
            direct
        } else if !name.contains('/')
            && let Some(p) = crate::core::data_paths::find_in(&h.datasets_dirs, name)
        {
            p
        } else {
            let dirs: Vec<String> = h.datasets_dirs.iter().map(|d| d.display().to_string()).collect();
            return fail(format!(
                "no dataset '{name}': not a file, and no {name}.hdf5 or {name}/ in the dataset folders ({}; $AUGUR_DATA_PATH adds more)",
                dirs.join(", ")
            ));
        };
        let stem = path.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
        let stem = stem.strip_suffix(".hdf5").unwrap_or(&stem).to_string();
        // The env: given, else the one the file records (`augur collect` writes it), else the
        // file's name when it is an env id.
        let explicit = env.is_some();
        let env_id = env
            .or_else(|| crate::data::d4rl::recorded_env_id(&path))
            .or_else(|| h.registry.find_env(&stem).map(|_| stem.clone()));
        let opts = env_id.as_deref().map(LoadOptions::for_env).unwrap_or_default();
        let ds = crate::data::load(&path, &opts).map_err(|e| e.to_string())?;
        // A file whose meaning differs from the env it is paired with is refused, not loaded.
        if let Some(id) = env_id.as_deref().filter(|_| explicit || ds.format == crate::data::Format::Minari) {
            ds.check_meaning(id).map_err(|e| e.to_string())?;
        }
        Ok(Ds(Rc::new(DsObj {
            ds: Arc::new(ds),
            path,
            name: stem,
            env_id: RefCell::new(env_id),
            hash: RefCell::new(None),
        })))
    };
    let load = Rc::new(load);
    let l1 = load.clone();
    engine.register_fn("dataset", move |name: &str| l1(name, None));
    let l2 = load.clone();
    engine.register_fn("dataset", move |name: &str, opts: Map| -> RR<Ds> {
        check_keys("dataset", &opts, &["env"])?;
        l2(name, opts.get("env").map(|e| want_str("env", e)).transpose()?)
    });
    engine.register_indexer_get(|d: &mut Ds, prop: ImmutableString| -> RR<Dynamic> {
        let o = &d.0;
        Ok(match prop.as_str() {
            "path" => o.path.display().to_string().into(),
            "name" => o.name.clone().into(),
            "transitions" => (o.ds.len() as i64).into(),
            "episodes" => (o.ds.episodes.len() as i64).into(),
            // The best episode return in the data (what DT_R's target return is picked from).
            "max_return" => {
                o.ds.episodes
                    .iter()
                    .map(|e| o.ds.rewards[e.clone()].iter().sum::<f64>())
                    .fold(None, |m: Option<f64>, r| Some(m.map_or(r, |m| m.max(r))))
                    .map(Dynamic::from_float)
                    .unwrap_or(Dynamic::UNIT)
            }
            "obs_dim" => (o.ds.observation_dim as i64).into(),
            "action_dim" => (o.ds.action_dim as i64).into(),
            "env" => o.env_id.borrow().clone().map(Dynamic::from).unwrap_or(Dynamic::UNIT),
            "hash" => o.hash().map(Dynamic::from).unwrap_or(Dynamic::UNIT),
            other => return Err(unknown_field("Dataset", other, DS_FIELDS)),
        })
    });
    engine.register_indexer_set(|d: &mut Ds, prop: ImmutableString, v: Dynamic| -> RR<()> {
        match prop.as_str() {
            "env" => {
                let id = want_str("env", &v)?;
                d.0.ds.check_meaning(&id).map_err(|e| e.to_string())?;
                *d.0.env_id.borrow_mut() = Some(id);
                Ok(())
            }
            p if DS_FIELDS.contains(&p) => fail(format!("Dataset field '{p}' is read-only (only 'env' can be set)")),
            other => Err(unknown_field("Dataset", other, DS_FIELDS)),
        }
    });
    engine.register_fn("to_string", |d: &mut Ds| {
        format!(
            "Dataset({}: {} transitions, {} episodes, obs {} act {})",
            d.0.name,
            d.0.ds.len(),
            d.0.ds.episodes.len(),
            d.0.ds.observation_dim,
            d.0.ds.action_dim
        )
    });
    engine.register_fn("to_debug", |d: &mut Ds| format!("Dataset({})", d.0.name));
}

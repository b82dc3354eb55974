//! The flat D4RL HDF5 layout: reading (with `hdf5-reader`) and writing (with `hdf5-pure`).
//!
//! Layout: `observations` `[N, obs]` f32, `actions` `[N, act]` f32, `rewards` `[N]`,
//! `terminals` `[N]`, `timeouts` `[N]`, `infos/<key>` `[N, ...]`. Booleans are HDF5 enums of
//! int8 `{FALSE = 0, TRUE = 1}` (what h5py writes for `np.bool_`); rewards and terminals may be
//! f32, f64, bool or integers.

use super::error::{DataError, DataErrorKind, Result};
use super::{Array, Dataset, Format, LoadOptions, h5};
use hdf5_pure::{EnumTypeBuilder, FileBuilder, make_i8_type};
use std::collections::BTreeMap;
use std::path::Path;

fn rows_of(path: &Path, key: &str, shape: &[usize]) -> Result<usize> {
    shape.first().copied().ok_or_else(|| DataError::shape(path, Some(key), "a scalar, expected one row per transition"))
}

fn check_rows(path: &Path, key: &str, found: usize, expected: usize) -> Result<()> {
    if found != expected {
        return Err(DataError::new(
            path,
            Some(key),
            DataErrorKind::LengthMismatch { expected, found, against: "observations".into() },
        ));
    }
    Ok(())
}

/// A 1-D array, or `[N, 1]` (some relabelled files), as N values.
fn vector_rows(path: &Path, key: &str, shape: &[usize]) -> Result<usize> {
    match shape {
        [n] => Ok(*n),
        [n, 1] => Ok(*n),
        _ => Err(DataError::shape(path, Some(key), format!("{shape:?}, expected [N] or [N, 1]"))),
    }
}

/// Reads a D4RL file; episodes from `opts.segment`.
pub fn read(path: &Path, opts: &LoadOptions) -> Result<Dataset> {
    let file = h5::open(path)?;
    let mut keys = Vec::new();
    h5::walk(&file, "", path, 64, &mut keys)?;
    let mut dtypes = BTreeMap::new();

    let obs_ds = h5::require(&file, path, "observations")?;
    let obs_shape = h5::shape(&obs_ds);
    if obs_shape.len() != 2 || obs_shape[1] == 0 {
        return Err(DataError::shape(
            path,
            Some("observations"),
            format!("{obs_shape:?}, expected [N, observation_dim]"),
        ));
    }
    let (n, obs_dim) = (obs_shape[0], obs_shape[1]);
    let act_ds = h5::require(&file, path, "actions")?;
    let act_shape = h5::shape(&act_ds);
    if act_shape.len() != 2 || act_shape[1] == 0 {
        return Err(DataError::shape(path, Some("actions"), format!("{act_shape:?}, expected [N, action_dim]")));
    }
    check_rows(path, "actions", act_shape[0], n)?;
    let rew_ds = h5::require(&file, path, "rewards")?;
    check_rows(path, "rewards", vector_rows(path, "rewards", &h5::shape(&rew_ds))?, n)?;
    let term_ds = h5::require(&file, path, "terminals")?;
    check_rows(path, "terminals", vector_rows(path, "terminals", &h5::shape(&term_ds))?, n)?;
    let tout_ds = h5::dataset(&file, path, "timeouts")?;
    if let Some(t) = &tout_ds {
        check_rows(path, "timeouts", vector_rows(path, "timeouts", &h5::shape(t))?, n)?;
    }

    // Side arrays: `infos/*` (or a flat `infos` dataset, as in Kitchen) and `next_observations`.
    let mut side: Vec<(String, String)> = Vec::new(); // (file key, info name)
    for k in &keys {
        if let Some(rest) = k.key.strip_prefix("infos/") {
            side.push((k.key.clone(), rest.to_string()));
        } else if k.key == "infos" || k.key == "next_observations" {
            side.push((k.key.clone(), k.key.clone()));
        }
    }

    // Read the big arrays in parallel with the small ones.
    let (observations, rest) = std::thread::scope(|s| {
        let obs = s.spawn(|| h5::read_f32(&obs_ds, path, "observations"));
        let rest = (|| -> Result<_> {
            let actions = h5::read_f32(&act_ds, path, "actions")?;
            let rewards = h5::read_f64(&rew_ds, path, "rewards")?;
            let terminals = h5::read_flags(&term_ds, path, "terminals")?;
            let timeouts = match &tout_ds {
                Some(t) => h5::read_flags(t, path, "timeouts")?,
                None => vec![0; n],
            };
            let mut infos = BTreeMap::new();
            for (key, name) in &side {
                let Some(ds) = h5::dataset(&file, path, key)? else { continue };
                let shape = h5::shape(&ds);
                if h5::dtype_name(ds.dtype()) == "string"
                    || !matches!(
                        ds.dtype(),
                        hdf5_reader::Datatype::FloatingPoint { .. }
                            | hdf5_reader::Datatype::FixedPoint { .. }
                            | hdf5_reader::Datatype::Enum { .. }
                    )
                {
                    continue; // non-numeric infos are listed in `keys` but not loaded
                }
                check_rows(path, key, rows_of(path, key, &shape)?, n)?;
                let data = h5::read_f32(&ds, path, key)?;
                infos.insert(name.clone(), Array { shape, data });
            }
            Ok((actions, rewards, terminals, timeouts, infos))
        })();
        (
            obs.join().unwrap_or_else(|_| Err(DataError::format(path, Some("observations"), "reader thread failed"))),
            rest,
        )
    });
    let observations = observations?;
    let (actions, rewards, terminals, timeouts, infos) = rest?;
    for (k, ds) in [("observations", &obs_ds), ("actions", &act_ds), ("rewards", &rew_ds), ("terminals", &term_ds)] {
        dtypes.insert(k.to_string(), h5::dtype_name(ds.dtype()));
    }
    dtypes.insert(
        "timeouts".into(),
        tout_ds.as_ref().map(|t| h5::dtype_name(t.dtype())).unwrap_or_else(|| "absent".into()),
    );

    if opts.check_finite {
        h5::check_finite32(&observations, obs_dim, path, "observations")?;
        h5::check_finite32(&actions, act_shape[1], path, "actions")?;
        h5::check_finite64(&rewards, path, "rewards")?;
        for (name, a) in &infos {
            let key =
                if name == "infos" || name == "next_observations" { name.clone() } else { format!("infos/{name}") };
            h5::check_finite32(&a.data, a.row_len(), path, &key)?;
        }
    }

    let mut ds = Dataset {
        source: path.to_path_buf(),
        format: Format::D4rl,
        observation_dim: obs_dim,
        action_dim: act_shape[1],
        observations,
        actions,
        rewards,
        terminals,
        timeouts,
        infos,
        episodes: Vec::new(),
        keys,
        stored_dtypes: dtypes,
        metadata: file_attributes(&file, path)?,
    };
    ds.resegment(&opts.segment);
    Ok(ds)
}

/// The root attribute naming the env a file was collected in (written by `augur collect`).
pub const ENV_ID_ATTR: &str = "env_id";
/// The root attribute holding the collection's settings as JSON (written by `augur collect`).
pub const COLLECTION_ATTR: &str = "augur_collection";

/// The file's augur attributes as `{"env_id": ..., "collection": {...}}` (null when it has
/// neither, as D4RL's own files).
fn file_attributes(file: &hdf5_reader::Hdf5File, path: &Path) -> Result<serde_json::Value> {
    let root = h5::guard(path, Some("/"), || file.root_group().map_err(h5::fe(path, Some("/"))))?;
    let string_attr = |name: &str| -> Option<String> { root.attribute(name).ok()?.read_string().ok() };
    let mut meta = serde_json::Map::new();
    if let Some(id) = string_attr(ENV_ID_ATTR) {
        meta.insert("env_id".into(), id.into());
    }
    if let Some(text) = string_attr(COLLECTION_ATTR) {
        let v = serde_json::from_str(&text)
            .map_err(|e| DataError::format(path, Some(COLLECTION_ATTR), format!("attribute is not JSON: {e}")))?;
        meta.insert("collection".into(), v);
    }
    Ok(if meta.is_empty() { serde_json::Value::Null } else { serde_json::Value::Object(meta) })
}

/// The env id a D4RL file records in its `env_id` attribute (files written by `augur collect`),
/// without reading its arrays; `None` for files without one (D4RL's own) or that cannot be read.
pub fn recorded_env_id(path: &Path) -> Option<String> {
    let file = h5::open(path).ok()?;
    file_attributes(&file, path).ok()?.get("env_id")?.as_str().map(str::to_string)
}

/// The dtype `rewards` (and optionally `terminals`) are written with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RewardDtype {
    F32,
    F64,
}

/// How [`write`] lays the file out.
#[derive(Clone, Debug)]
pub struct WriteOptions {
    /// gzip level (None = uncompressed, contiguous).
    pub gzip: Option<u32>,
    /// Rows per chunk when compressed.
    pub chunk_rows: usize,
    pub rewards: RewardDtype,
    /// Terminals as an enum bool (D4RL AntMaze) instead of f32 0/1 (D4RL Kitchen).
    pub bool_terminals: bool,
    /// Write `timeouts` (Kitchen's original files lack it).
    pub timeouts: bool,
}

impl Default for WriteOptions {
    /// The D4RL AntMaze layout: gzip, f32 rewards, enum-bool terminals and timeouts.
    fn default() -> Self {
        Self { gzip: Some(4), chunk_rows: 8192, rewards: RewardDtype::F32, bool_terminals: true, timeouts: true }
    }
}

fn bool_type() -> hdf5_pure::Datatype {
    EnumTypeBuilder::with_base(make_i8_type()).value("FALSE", 0).value("TRUE", 1).build().expect("0 and 1 fit an i8")
}

fn layout(b: &mut hdf5_pure::DatasetBuilder, shape: &[u64], opts: &WriteOptions) {
    b.with_shape(shape);
    if let (Some(level), true) = (opts.gzip, shape[0] > 0) {
        let mut chunk = shape.to_vec();
        chunk[0] = (opts.chunk_rows.max(1) as u64).min(shape[0]);
        b.with_chunks(&chunk).with_deflate(level);
    }
}

/// Writes `ds` in the D4RL layout (readable by h5py and by [`read`]).
pub fn write(path: &Path, ds: &Dataset, opts: &WriteOptions) -> Result<()> {
    ds.validate()?;
    let n = ds.len() as u64;
    let mut fb = FileBuilder::new();
    layout(fb.create_dataset("observations").with_f32_data(&ds.observations), &[n, ds.observation_dim as u64], opts);
    layout(fb.create_dataset("actions").with_f32_data(&ds.actions), &[n, ds.action_dim as u64], opts);
    match opts.rewards {
        RewardDtype::F64 => layout(fb.create_dataset("rewards").with_f64_data(&ds.rewards), &[n], opts),
        RewardDtype::F32 => {
            let r: Vec<f32> = ds.rewards.iter().map(|&x| x as f32).collect();
            layout(fb.create_dataset("rewards").with_f32_data(&r), &[n], opts)
        }
    }
    if opts.bool_terminals {
        layout(fb.create_dataset("terminals").with_enum_u8_data(bool_type(), &ds.terminals), &[n], opts);
    } else {
        let t: Vec<f32> = ds.terminals.iter().map(|&x| x as f32).collect();
        layout(fb.create_dataset("terminals").with_f32_data(&t), &[n], opts);
    }
    if opts.timeouts {
        layout(fb.create_dataset("timeouts").with_enum_u8_data(bool_type(), &ds.timeouts), &[n], opts);
    }
    if !ds.infos.is_empty() {
        let mut g = fb.create_group("infos");
        for (k, a) in &ds.infos {
            if k == "next_observations" {
                continue;
            }
            let shape: Vec<u64> = a.shape.iter().map(|&d| d as u64).collect();
            layout(g.create_dataset(k).with_f32_data(&a.data), &shape, opts);
        }
        fb.add_group(g.finish());
    }
    if let Some(a) = ds.infos.get("next_observations") {
        let shape: Vec<u64> = a.shape.iter().map(|&d| d as u64).collect();
        layout(fb.create_dataset("next_observations").with_f32_data(&a.data), &shape, opts);
    }
    if let Some(id) = ds.metadata.get("env_id").and_then(|v| v.as_str()) {
        fb.set_attr(ENV_ID_ATTR, hdf5_pure::AttrValue::String(id.to_string()));
    }
    if let Some(c) = ds.metadata.get("collection").filter(|c| !c.is_null()) {
        fb.set_attr(COLLECTION_ATTR, hdf5_pure::AttrValue::String(c.to_string()));
    }
    fb.write(path).map_err(|e| DataError::io(path, format!("writing HDF5: {e}")))
}

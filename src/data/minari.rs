//! Minari datasets: a folder with `metadata.json` and `data/main_data.hdf5`, one group
//! `episode_{k}` per episode holding T+1 `observations` (a group of datasets for Dict spaces),
//! T `actions`, `rewards`, `terminations`, `truncations`, and `infos/*` (T+1 rows).
//!
//! Episodes are flattened into a [`Dataset`]: the first T observations of each episode (the
//! final one is dropped), `terminals` = terminations, `timeouts` = truncations. For Dict
//! observations the flat observation is `achieved_goal ‖ observation` when both exist (for
//! Gymnasium-Robotics AntMaze that is exactly D4RL's 29-D qpos[0:15] ‖ qvel order) or
//! `observation` alone; `desired_goal` becomes `infos/goal`, other dict members
//! `infos/obs.<name>`.

use super::error::{DataError, DataErrorKind, Result};
use super::{Array, Dataset, Format, LoadOptions, h5};
use hdf5_pure::{AttrValue, EnumTypeBuilder, FileBuilder, make_i8_type};
use hdf5_reader::Dataset as H5Dataset;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A folder with `metadata.json` or `data/main_data.hdf5`, or a file named `main_data.hdf5`.
pub fn looks_like_minari(path: &Path) -> bool {
    if path.is_dir() {
        return path.join("metadata.json").exists() || path.join("data/main_data.hdf5").exists();
    }
    path.file_name().is_some_and(|n| n == "main_data.hdf5")
}

fn locate(path: &Path) -> (PathBuf, Option<PathBuf>) {
    if path.is_dir() {
        let meta = path.join("metadata.json");
        (path.join("data/main_data.hdf5"), meta.exists().then_some(meta))
    } else {
        let meta = path.parent().and_then(|d| d.parent()).map(|d| d.join("metadata.json")).filter(|m| m.exists());
        (path.to_path_buf(), meta)
    }
}

fn episode_number(name: &str) -> Option<u64> {
    name.strip_prefix("episode_")?.parse().ok()
}

struct Ctx<'a> {
    path: &'a Path,
    file: &'a hdf5_reader::Hdf5File,
}

enum Member {
    Data(Box<H5Dataset>),
    Group,
}

impl Ctx<'_> {
    fn names(&self, group: &str) -> Result<(Vec<String>, Vec<String>)> {
        Ok(h5::members(self.file, self.path, group)?.unwrap_or_default())
    }

    fn member(&self, group: &str, name: &str) -> Result<Option<Member>> {
        let key = format!("{group}/{name}");
        let (groups, dsets) = self.names(group)?;
        if dsets.iter().any(|d| d == name) {
            let d =
                h5::guard(self.path, Some(&key), || self.file.dataset(&key).map_err(h5::fe(self.path, Some(&key))))?;
            return Ok(Some(Member::Data(Box::new(d))));
        }
        Ok(groups.iter().any(|d| d == name).then_some(Member::Group))
    }

    fn require_data(&self, group: &str, name: &str) -> Result<H5Dataset> {
        let key = format!("{group}/{name}");
        match self.member(group, name)? {
            Some(Member::Data(d)) => Ok(*d),
            Some(Member::Group) => Err(DataError::shape(self.path, Some(&key), "is a group, expected a dataset")),
            None => Err(DataError::missing(self.path, &key)),
        }
    }

    /// Reads `[rows, ...]` f32 and checks the row count.
    fn rows_f32(&self, d: &H5Dataset, key: &str, rows: usize) -> Result<(Vec<usize>, Vec<f32>)> {
        let shape = h5::shape(d);
        let found = shape.first().copied().unwrap_or(0);
        if found != rows {
            return Err(DataError::new(
                self.path,
                Some(key),
                DataErrorKind::LengthMismatch {
                    expected: rows,
                    found,
                    against: "actions (+1 for observations)".into(),
                },
            ));
        }
        Ok((shape, h5::read_f32(d, self.path, key)?))
    }
}

fn width(shape: &[usize]) -> usize {
    shape.iter().skip(1).product::<usize>()
}

/// Appends the first `t` rows of a `[t+1, ...]` array.
fn take_rows(dst: &mut Vec<f32>, data: &[f32], w: usize, t: usize) {
    dst.extend_from_slice(&data[..t * w]);
}

/// Reads a Minari dataset into one flat [`Dataset`] with explicit episodes.
pub fn read(path: &Path, opts: &LoadOptions) -> Result<Dataset> {
    let (h5path, meta_path) = locate(path);
    let metadata = match &meta_path {
        Some(m) => {
            let text = std::fs::read_to_string(m).map_err(|e| DataError::io(m, e))?;
            serde_json::from_str(&text)
                .map_err(|e| DataError::format(m, None, format!("metadata.json is not JSON: {e}")))?
        }
        None => serde_json::Value::Null,
    };
    let p = h5path.as_path();
    let file = h5::open(p)?;
    let ctx = Ctx { path: p, file: &file };
    let (groups, _) = ctx.names("")?;
    let mut names: Vec<(u64, String)> =
        groups.iter().filter_map(|g| episode_number(g).map(|k| (k, g.clone()))).collect();
    names.sort();
    if names.is_empty() {
        return Err(DataError::missing(p, "episode_0"));
    }
    let mut keys = Vec::new();
    h5::walk(&file, "", p, 2, &mut keys)?;

    let mut obs_dim = None;
    let mut act_dim = None;
    let (mut observations, mut actions, mut rewards, mut terminals, mut timeouts) =
        (vec![], vec![], vec![], vec![], vec![]);
    let mut infos: BTreeMap<String, Array> = BTreeMap::new();
    let mut episodes = Vec::new();
    let mut dtypes = BTreeMap::new();

    for (_, gname) in &names {
        let g = gname.as_str();
        let act = ctx.require_data(g, "actions")?;
        let ashape = h5::shape(&act);
        if ashape.len() < 2 {
            return Err(DataError::shape(
                p,
                Some(&format!("{gname}/actions")),
                format!("{ashape:?}, expected [T, action_dim]"),
            ));
        }
        let t = ashape[0];
        let aw = width(&ashape);
        if *act_dim.get_or_insert(aw) != aw {
            return Err(DataError::shape(
                p,
                Some(&format!("{gname}/actions")),
                format!("action dim {aw}, earlier episodes have {}", act_dim.unwrap()),
            ));
        }
        actions.extend(h5::read_f32(&act, p, &format!("{gname}/actions"))?);
        dtypes.entry("actions".to_string()).or_insert_with(|| h5::dtype_name(act.dtype()));

        // Observations: a dataset, or a Dict group.
        let okey = format!("{gname}/observations");
        let mut parts: Vec<(Vec<usize>, Vec<f32>)> = Vec::new();
        let mut extra: Vec<(String, Vec<usize>, Vec<f32>)> = Vec::new();
        match ctx.member(g, "observations")? {
            None => return Err(DataError::missing(p, &okey)),
            Some(Member::Data(d)) => parts.push(ctx.rows_f32(&d, &okey, t + 1)?),
            Some(Member::Group) => {
                let (_, members) = ctx.names(&okey)?;
                let has = |n: &str| members.iter().any(|m| m == n);
                let order: Vec<&str> = if has("observation") {
                    if has("achieved_goal") { vec!["achieved_goal", "observation"] } else { vec!["observation"] }
                } else {
                    members.iter().map(String::as_str).collect()
                };
                for m in &members {
                    let key = format!("{okey}/{m}");
                    let d = ctx.require_data(&okey, m)?;
                    let (shape, data) = ctx.rows_f32(&d, &key, t + 1)?;
                    if order.contains(&&**m) {
                        parts.push((shape, data));
                    } else {
                        let name = if m == "desired_goal" { "goal".to_string() } else { format!("obs.{m}") };
                        extra.push((name, shape, data));
                    }
                }
                // Keep `order` (the member listing order may differ).
                let mut ordered = Vec::new();
                for o in &order {
                    let i = members.iter().filter(|m| order.contains(&&***m)).position(|m| m == o).expect("listed");
                    ordered.push(i);
                }
                let mut sorted: Vec<(Vec<usize>, Vec<f32>)> = Vec::new();
                for i in ordered {
                    sorted.push(std::mem::take(&mut parts[i]));
                }
                parts = sorted;
            }
        }
        let ow: usize = parts.iter().map(|(s, _)| width(s)).sum();
        if ow == 0 {
            return Err(DataError::shape(p, Some(&okey), "observations have no columns"));
        }
        if *obs_dim.get_or_insert(ow) != ow {
            return Err(DataError::shape(
                p,
                Some(&okey),
                format!("observation dim {ow}, earlier episodes have {}", obs_dim.unwrap()),
            ));
        }
        for row in 0..t {
            for (s, d) in &parts {
                let w = width(s);
                observations.extend_from_slice(&d[row * w..(row + 1) * w]);
            }
        }

        let start = rewards.len();
        let r = ctx.require_data(g, "rewards")?;
        let rkey = format!("{gname}/rewards");
        if h5::shape(&r).first().copied() != Some(t) {
            return Err(DataError::new(
                p,
                Some(&rkey),
                DataErrorKind::LengthMismatch {
                    expected: t,
                    found: h5::shape(&r).first().copied().unwrap_or(0),
                    against: "actions".into(),
                },
            ));
        }
        rewards.extend(h5::read_f64(&r, p, &rkey)?);
        dtypes.entry("rewards".to_string()).or_insert_with(|| h5::dtype_name(r.dtype()));
        for (name, dst) in [("terminations", &mut terminals), ("truncations", &mut timeouts)] {
            let key = format!("{gname}/{name}");
            let d = ctx.require_data(g, name)?;
            let found = h5::shape(&d).first().copied().unwrap_or(0);
            if found != t {
                return Err(DataError::new(
                    p,
                    Some(&key),
                    DataErrorKind::LengthMismatch { expected: t, found, against: "actions".into() },
                ));
            }
            dst.extend(h5::read_flags(&d, p, &key)?);
            dtypes.entry(name.to_string()).or_insert_with(|| h5::dtype_name(d.dtype()));
        }

        // infos/* (T+1 or T rows; the first T are kept), plus the extra dict observation parts.
        if let Some(Member::Group) = ctx.member(g, "infos")? {
            let ikey = format!("{gname}/infos");
            let (_, members) = ctx.names(&ikey)?;
            for m in members {
                let key = format!("{ikey}/{m}");
                let d = ctx.require_data(&ikey, &m)?;
                if !matches!(
                    d.dtype(),
                    hdf5_reader::Datatype::FloatingPoint { .. }
                        | hdf5_reader::Datatype::FixedPoint { .. }
                        | hdf5_reader::Datatype::Enum { .. }
                ) {
                    continue;
                }
                let shape = h5::shape(&d);
                let rows = shape.first().copied().unwrap_or(0);
                let rows = if rows == t + 1 || rows == t { rows } else { t + 1 };
                let (shape, data) = ctx.rows_f32(&d, &key, rows)?;
                extra.push((m.clone(), shape, data));
            }
        }
        for (name, shape, data) in extra {
            let w = width(&shape);
            let a = infos.entry(name.clone()).or_insert_with(|| {
                let mut s = shape.clone();
                s[0] = 0;
                Array { shape: s, data: Vec::new() }
            });
            if a.row_len() != w || a.shape[0] != start {
                return Err(DataError::shape(
                    p,
                    Some(&format!("{gname}/infos/{name}")),
                    "differs in width or presence from earlier episodes",
                ));
            }
            take_rows(&mut a.data, &data, w, t);
            a.shape[0] += t;
        }
        if t > 0 {
            episodes.push(start..start + t);
        }
    }
    let n = rewards.len();
    if let Some((k, a)) = infos.iter().find(|(_, a)| a.shape[0] != n) {
        return Err(DataError::new(
            p,
            Some(&format!("infos/{k}")),
            DataErrorKind::LengthMismatch { expected: n, found: a.shape[0], against: "rewards".into() },
        ));
    }
    let obs_dim = obs_dim.unwrap_or(0);
    let act_dim = act_dim.unwrap_or(0);
    if opts.check_finite {
        h5::check_finite32(&observations, obs_dim, p, "observations")?;
        h5::check_finite32(&actions, act_dim, p, "actions")?;
        h5::check_finite64(&rewards, p, "rewards")?;
    }
    dtypes.insert("observations".into(), "f32".into());
    Ok(Dataset {
        source: h5path.clone(),
        format: Format::Minari,
        observation_dim: obs_dim,
        action_dim: act_dim,
        observations,
        actions,
        rewards,
        terminals,
        timeouts,
        infos,
        episodes,
        keys,
        stored_dtypes: dtypes,
        metadata,
    })
}

/// One episode to write: T+1 observations (one entry for a Box space, named entries for a Dict
/// space), T actions, rewards, terminations, truncations, and infos with T+1 rows.
#[derive(Clone, Debug, Default)]
pub struct EpisodeData {
    /// `(name, width, rows × width values)`; a single entry named `""` is a Box observation.
    pub observations: Vec<(String, usize, Vec<f32>)>,
    pub action_dim: usize,
    pub actions: Vec<f32>,
    pub rewards: Vec<f64>,
    pub terminations: Vec<bool>,
    pub truncations: Vec<bool>,
    pub infos: Vec<(String, usize, Vec<f32>)>,
}

/// Writes a Minari folder (`metadata.json`, `data/main_data.hdf5`) in Minari's layout
/// (uncompressed, one group per episode with `id` and `total_steps` attributes). Arrays are
/// written as given (rows = values / width), so tests can also write malformed episodes.
pub fn write(dir: &Path, episodes: &[EpisodeData], metadata: &serde_json::Value) -> Result<()> {
    let data_dir = dir.join("data");
    std::fs::create_dir_all(&data_dir).map_err(|e| DataError::io(&data_dir, e))?;
    let h5path = data_dir.join("main_data.hdf5");
    let bool_t =
        || EnumTypeBuilder::with_base(make_i8_type()).value("FALSE", 0).value("TRUE", 1).build().expect("fits");
    let mut fb = FileBuilder::new();
    for (i, ep) in episodes.iter().enumerate() {
        let t = ep.rewards.len() as u64;
        let mut g = fb.create_group(&format!("episode_{i}"));
        g.set_attr("id", AttrValue::I64(i as i64));
        g.set_attr("total_steps", AttrValue::I64(t as i64));
        match ep.observations.as_slice() {
            [(name, w, data)] if name.is_empty() => {
                g.create_dataset("observations")
                    .with_f32_data(data)
                    .with_shape(&[(data.len() / (*w).max(1)) as u64, *w as u64]);
            }
            parts => {
                let mut og = g.create_group("observations");
                for (name, w, data) in parts {
                    og.create_dataset(name)
                        .with_f32_data(data)
                        .with_shape(&[(data.len() / (*w).max(1)) as u64, *w as u64]);
                }
                g.add_group(og.finish());
            }
        }
        g.create_dataset("actions").with_f32_data(&ep.actions).with_shape(&[t, ep.action_dim as u64]);
        g.create_dataset("rewards").with_f64_data(&ep.rewards);
        let flags = |v: &[bool]| v.iter().map(|&b| b as u8).collect::<Vec<u8>>();
        g.create_dataset("terminations").with_enum_u8_data(bool_t(), &flags(&ep.terminations));
        g.create_dataset("truncations").with_enum_u8_data(bool_t(), &flags(&ep.truncations));
        if !ep.infos.is_empty() {
            let mut ig = g.create_group("infos");
            for (name, w, data) in &ep.infos {
                ig.create_dataset(name).with_f32_data(data).with_shape(&[(data.len() / (*w).max(1)) as u64, *w as u64]);
            }
            g.add_group(ig.finish());
        }
        fb.add_group(g.finish());
    }
    fb.write(&h5path).map_err(|e| DataError::io(&h5path, format!("writing HDF5: {e}")))?;
    let meta = dir.join("metadata.json");
    std::fs::write(&meta, serde_json::to_string_pretty(metadata).expect("JSON")).map_err(|e| DataError::io(&meta, e))
}

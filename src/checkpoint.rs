//! Checkpoint files: one self-contained file per trained model.
//!
//! The file is a valid **safetensors** file (Python's `safetensors` reads its tensors): the
//! model plugin's `save` stream (weights, optimiser state, its own metadata) with augur's JSON
//! header added under the `__metadata__` key `augur.checkpoint`. The header says what the
//! weights are (plugin id and version, full config, env id and dims, normalisation statistics,
//! training step, dataset hash), so the file loads with nothing else. Writes are atomic (temp
//! file in the same folder, fsync, rename).

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use std::io::Write;
use std::path::{Path, PathBuf};

pub const FORMAT: &str = "augur-checkpoint/1";
pub const METADATA_KEY: &str = "augur.checkpoint";
/// A header larger than this is refused (safetensors itself caps headers at 100 MB).
const MAX_HEADER: u64 = 100 * 1024 * 1024;

/// Per-dimension observation (and goal) statistics the host normalises with
/// ([`crate::data::normalize`]).
pub use crate::data::normalize::Normalization;
use crate::data::normalize::StateNormalization;

/// What augur records about a checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CheckpointHeader {
    pub format: String,
    pub plugin_id: String,
    pub plugin_version: String,
    /// The model's resolved config (`describe().config`).
    pub config: Value,
    pub env_id: String,
    pub observation_dim: usize,
    pub action_dim: usize,
    pub goal_dim: usize,
    /// Present exactly when the config's `state_normalization` is `mean_std` (checked on read).
    #[serde(default)]
    pub normalization: Option<Normalization>,
    pub training_step: u64,
    /// The phase trained last (e.g. `policy`).
    #[serde(default)]
    pub phase: Option<String>,
    #[serde(default)]
    pub dataset_hash: Option<String>,
    /// The state mask pattern it was trained with, as its description reads (e.g. `random 0.3`);
    /// `None` when unknown or when no phase reads a keep mask.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mask: Option<String>,
    /// A state of the training data that full-state goals are written into at evaluation
    /// (AntMaze: a dataset state with xy set to the target); `None` for env-goal models.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal_template: Option<Vec<f32>>,
    /// The model's last evaluation before it was saved (what the model picker shows beside a
    /// pretrained checkpoint).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub evaluation: Option<EvaluationNote>,
}

/// An evaluation's headline numbers, as recorded in a checkpoint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EvaluationNote {
    pub env_id: String,
    /// Episodes over all evaluation seeds.
    pub episodes: usize,
    /// Mean normalised score (success × 100 for goal reaching).
    pub score: f64,
    pub success_rate: f64,
    /// The model's training step when it was evaluated.
    pub training_step: u64,
}

#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("{}: {source}", path.display())]
    Io { path: PathBuf, source: std::io::Error },
    /// The bytes are not a usable checkpoint; `reason` says what is wrong.
    #[error("{}: not a valid augur checkpoint: {reason}", path.display())]
    Invalid { path: PathBuf, reason: String },
}

/// A parsed safetensors layout: its header object and where the data section starts.
struct Layout {
    header: Map<String, Value>,
    data_start: usize,
}

/// Checks that `bytes` is a well-formed safetensors stream (header, offsets inside the data).
pub fn check_safetensors(bytes: &[u8]) -> Result<(), String> {
    parse_layout(bytes).map(|_| ())
}

fn parse_layout(bytes: &[u8]) -> Result<Layout, String> {
    if bytes.len() < 8 {
        return Err(format!("{} bytes is too short for a safetensors header", bytes.len()));
    }
    let n = u64::from_le_bytes(bytes[..8].try_into().unwrap());
    if n > MAX_HEADER || 8 + n as usize > bytes.len() {
        return Err(format!("header length {n} does not fit in {} bytes (truncated file?)", bytes.len()));
    }
    let data_start = 8 + n as usize;
    let header: Map<String, Value> =
        serde_json::from_slice(&bytes[8..data_start]).map_err(|e| format!("header is not a JSON object: {e}"))?;
    let data_len = bytes.len() - data_start;
    for (name, entry) in &header {
        if name == "__metadata__" {
            continue;
        }
        let offsets = entry
            .get("data_offsets")
            .and_then(Value::as_array)
            .filter(|a| a.len() == 2)
            .and_then(|a| Some((a[0].as_u64()?, a[1].as_u64()?)))
            .ok_or_else(|| format!("tensor '{name}' has no valid data_offsets"))?;
        if offsets.0 > offsets.1 || offsets.1 as usize > data_len {
            return Err(format!(
                "tensor '{name}' spans bytes {}..{} but the data section has {data_len} (truncated file?)",
                offsets.0, offsets.1
            ));
        }
    }
    Ok(Layout { header, data_start })
}

/// Adds augur's header to a plugin's safetensors stream.
pub fn wrap(model_bytes: &[u8], header: &CheckpointHeader) -> Result<Vec<u8>, String> {
    let mut layout = parse_layout(model_bytes).map_err(|e| format!("the plugin's save stream: {e}"))?;
    let meta = layout.header.entry("__metadata__").or_insert_with(|| Value::Object(Map::new()));
    let Value::Object(meta) = meta else {
        return Err("the plugin's save stream has a non-object __metadata__".into());
    };
    meta.insert(METADATA_KEY.into(), Value::String(serde_json::to_string(header).expect("header serialises")));
    let mut json = serde_json::to_vec(&Value::Object(layout.header)).expect("header serialises");
    // Keep the data section 8-byte aligned, as safetensors writers do.
    while !(8 + json.len()).is_multiple_of(8) {
        json.push(b' ');
    }
    let mut out = Vec::with_capacity(8 + json.len() + model_bytes.len() - layout.data_start);
    out.extend_from_slice(&(json.len() as u64).to_le_bytes());
    out.extend_from_slice(&json);
    out.extend_from_slice(&model_bytes[layout.data_start..]);
    Ok(out)
}

/// Reads augur's header out of checkpoint bytes (which stay a valid safetensors stream).
pub fn parse_header(bytes: &[u8]) -> Result<CheckpointHeader, String> {
    let layout = parse_layout(bytes)?;
    let text =
        layout.header.get("__metadata__").and_then(|m| m.get(METADATA_KEY)).and_then(Value::as_str).ok_or_else(
            || format!("no '{METADATA_KEY}' metadata (a plain safetensors file, not an augur checkpoint?)"),
        )?;
    let h: CheckpointHeader = serde_json::from_str(text).map_err(|e| format!("'{METADATA_KEY}' metadata: {e}"))?;
    if h.format != FORMAT {
        return Err(format!("format '{}', this augur reads '{FORMAT}'", h.format));
    }
    let mut h = h;
    // Written before state normalisation existed: the model was trained on raw states, so its
    // config says so explicitly (a plugin's default could now be mean_std, e.g. DT).
    if let Value::Object(c) = &mut h.config
        && !c.contains_key(crate::data::normalize::CONFIG_KEY)
        && h.normalization.is_none()
    {
        c.insert(crate::data::normalize::CONFIG_KEY.into(), Value::String("none".into()));
    }
    h.check_normalization()?;
    if let Some(t) = &h.goal_template
        && t.len() != h.observation_dim
    {
        return Err(format!("goal_template has {} values, the observation has {}", t.len(), h.observation_dim));
    }
    Ok(h)
}

impl CheckpointHeader {
    /// The header of a model as its description says (id, resolved config, dims; the goal dim
    /// from the config's `goal_dim`), trained for `env_id`; the caller fills in the training
    /// state (step, phase, statistics, mask, dataset hash). The one place headers are built.
    pub fn for_model(desc: &augur_plugin::spec::ModelDescription, plugin_version: &str, env_id: &str) -> Self {
        Self {
            format: FORMAT.into(),
            plugin_id: desc.id.clone(),
            plugin_version: plugin_version.to_string(),
            config: desc.config.clone(),
            env_id: env_id.to_string(),
            observation_dim: desc.observation_dim,
            action_dim: desc.action_dim,
            goal_dim: desc.config.get("goal_dim").and_then(serde_json::Value::as_u64).unwrap_or(0) as usize,
            normalization: None,
            training_step: 0,
            phase: None,
            dataset_hash: None,
            mask: None,
            goal_template: None,
            evaluation: None,
        }
    }

    /// The normalisation the config asks for and the statistics stored must agree: `mean_std`
    /// needs statistics of the header's observation / goal dims; `none` must have none. Fills
    /// missing goal statistics of old full-state-goal files (see [`Normalization::check`]).
    pub fn check_normalization(&mut self) -> Result<(), String> {
        let mode = StateNormalization::from_config(&self.plugin_id, &self.config)?;
        match (mode, self.normalization.as_mut()) {
            (StateNormalization::None, None) => Ok(()),
            (StateNormalization::None, Some(_)) => Err(format!(
                "the header has state normalisation statistics but the config of '{}' says state_normalization = \"none\" (or does not set it)",
                self.plugin_id
            )),
            (StateNormalization::MeanStd, None) => Err(format!(
                "the config of '{}' says state_normalization = \"mean_std\" but the header has no normalisation statistics (the model cannot be used without the dataset mean/std it was trained with)",
                self.plugin_id
            )),
            (StateNormalization::MeanStd, Some(n)) => {
                n.check(self.observation_dim, self.goal_dim).map_err(|e| format!("normalisation statistics: {e}"))
            }
        }
    }
}

/// Writes a checkpoint atomically: a temp file beside `path`, fsync, then rename over it.
///
/// A header that [`read`] would refuse (normalisation statistics missing for a `mean_std`
/// model, or of the wrong size) is refused here, before anything is written.
pub fn write(path: &Path, model_bytes: &[u8], header: &CheckpointHeader) -> Result<(), CheckpointError> {
    header.clone().check_normalization().map_err(|reason| CheckpointError::Invalid { path: path.into(), reason })?;
    let bytes = wrap(model_bytes, header).map_err(|reason| CheckpointError::Invalid { path: path.into(), reason })?;
    let io = |source| CheckpointError::Io { path: path.into(), source };
    let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(io)?;
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "checkpoint".into());
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    let result = (|| {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(&bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io)
}

/// Reads and checks a checkpoint; returns its header and the bytes to hand to the plugin's
/// `load`.
pub fn read(path: &Path) -> Result<(CheckpointHeader, Vec<u8>), CheckpointError> {
    let bytes = std::fs::read(path).map_err(|source| CheckpointError::Io { path: path.into(), source })?;
    let header = parse_header(&bytes).map_err(|reason| CheckpointError::Invalid { path: path.into(), reason })?;
    Ok((header, bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A minimal safetensors stream with one f32 tensor [2].
    fn plugin_stream() -> Vec<u8> {
        let header = br#"{"w":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},"__metadata__":{"model":"toy"}}"#;
        let mut v = (header.len() as u64).to_le_bytes().to_vec();
        v.extend_from_slice(header);
        v.extend_from_slice(&1.5f32.to_le_bytes());
        v.extend_from_slice(&(-2.0f32).to_le_bytes());
        v
    }

    fn header() -> CheckpointHeader {
        CheckpointHeader {
            format: FORMAT.into(),
            plugin_id: "toy".into(),
            plugin_version: "0.1.0".into(),
            config: serde_json::json!({"k": 3, "state_normalization": "none"}),
            env_id: "sawyer-reach-v0".into(),
            observation_dim: 6,
            action_dim: 3,
            goal_dim: 3,
            normalization: None,
            training_step: 42,
            phase: Some("policy".into()),
            dataset_hash: Some("abc".into()),
            mask: Some("random 0.3".into()),
            goal_template: Some(vec![0.5, -1.0, 0.0, 0.0, 0.0, 0.0]),
            evaluation: Some(EvaluationNote {
                env_id: "sawyer-reach-v0".into(),
                episodes: 30,
                score: 96.7,
                success_rate: 0.967,
                training_step: 42,
            }),
        }
    }

    #[test]
    fn wrap_keeps_tensors_and_plugin_metadata_and_adds_the_header() {
        let bytes = wrap(&plugin_stream(), &header()).unwrap();
        assert_eq!(parse_header(&bytes).unwrap(), header());
        let layout = parse_layout(&bytes).unwrap();
        assert_eq!(layout.header["__metadata__"]["model"], "toy");
        assert_eq!(layout.data_start % 8, 0);
        assert_eq!(&bytes[layout.data_start..layout.data_start + 4], &1.5f32.to_le_bytes());
    }

    #[test]
    fn atomic_write_then_read_and_truncation_is_refused() {
        let dir = std::env::temp_dir().join(format!("augur-ckpt-test-{}", std::process::id()));
        let path = dir.join("model.augur");
        write(&path, &plugin_stream(), &header()).unwrap();
        let (h, bytes) = read(&path).unwrap();
        assert_eq!(h.training_step, 42);
        assert!(std::fs::read_dir(&dir).unwrap().all(|e| !e.unwrap().file_name().to_string_lossy().contains(".tmp-")));
        std::fs::write(&path, &bytes[..bytes.len() - 3]).unwrap();
        let err = read(&path).unwrap_err().to_string();
        assert!(err.contains("model.augur") && err.contains("truncated"), "{err}");
        assert!(parse_header(&plugin_stream()).unwrap_err().contains("not an augur checkpoint"));
        let _ = std::fs::remove_dir_all(&dir);
    }

    fn stats() -> Normalization {
        Normalization {
            observation_mean: vec![0.5, -1.0, 2.0, 0.0, 3.0, 1.0],
            observation_std: vec![1.0, 2.0, 0.5, 1.0, 4.0, 1.0],
            goal_mean: vec![0.5, -1.0, 2.0],
            goal_std: vec![1.0, 2.0, 0.5],
        }
    }

    fn normalising() -> CheckpointHeader {
        let mut h = header();
        h.config = serde_json::json!({"k": 3, "state_normalization": "mean_std"});
        h.normalization = Some(stats());
        h
    }

    #[test]
    fn normalisation_statistics_round_trip_exactly() {
        let dir = tempfile_dir("norm");
        let path = dir.join("dt.augur");
        write(&path, &plugin_stream(), &normalising()).unwrap();
        let (h, _) = read(&path).unwrap();
        assert_eq!(h.normalization, Some(stats()));
        assert_eq!(h, normalising());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn missing_or_mis_sized_statistics_are_refused_on_write_and_read() {
        let dir = tempfile_dir("badnorm");
        let path = dir.join("dt.augur");
        // mean_std without statistics: refused before anything is written.
        let mut h = normalising();
        h.normalization = None;
        let e = write(&path, &plugin_stream(), &h).unwrap_err().to_string();
        assert!(e.contains("dt.augur") && e.contains("mean_std") && e.contains("no normalisation statistics"), "{e}");
        assert!(!path.exists());
        // ... and a file that has that header anyway (hand-edited, another writer) is refused on read.
        std::fs::write(&path, wrap(&plugin_stream(), &h).unwrap()).unwrap();
        let e = read(&path).unwrap_err().to_string();
        assert!(e.contains("not a valid augur checkpoint") && e.contains("no normalisation statistics"), "{e}");
        // Wrong length: the vector and both sizes are named.
        let mut h = normalising();
        h.normalization.as_mut().unwrap().observation_std.pop();
        std::fs::write(&path, wrap(&plugin_stream(), &h).unwrap()).unwrap();
        let e = read(&path).unwrap_err().to_string();
        assert!(e.contains("observation_std has 5 entries") && e.contains("observation dim is 6"), "{e}");
        // A zero std.
        let mut h = normalising();
        h.normalization.as_mut().unwrap().goal_std[2] = 0.0;
        assert!(write(&path, &plugin_stream(), &h).unwrap_err().to_string().contains("goal_std[2] is 0"));
        // Statistics for a model that says "none".
        let mut h = header();
        h.normalization = Some(stats());
        assert!(
            write(&path, &plugin_stream(), &h).unwrap_err().to_string().contains("says state_normalization = \"none\"")
        );
        // An unknown mode.
        let mut h = normalising();
        h.config["state_normalization"] = serde_json::json!("minmax");
        assert!(write(&path, &plugin_stream(), &h).unwrap_err().to_string().contains("\"none\" or \"mean_std\""));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn checkpoints_from_before_normalisation_read_as_raw_state_models() {
        let mut h = header();
        h.config = serde_json::json!({"k": 3});
        let back = parse_header(&wrap(&plugin_stream(), &h).unwrap()).unwrap();
        assert_eq!(back.config, serde_json::json!({"k": 3, "state_normalization": "none"}));
        // With statistics but no key the file is inconsistent, not legacy: refused.
        h.normalization = Some(stats());
        assert!(
            parse_header(&wrap(&plugin_stream(), &h).unwrap()).unwrap_err().contains("state_normalization = \"none\"")
        );
    }

    fn tempfile_dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!(
            "augur-ckpt-{tag}-{}-{:?}",
            std::process::id(),
            std::thread::current().id()
        ));
        std::fs::create_dir_all(&d).unwrap();
        d
    }
}

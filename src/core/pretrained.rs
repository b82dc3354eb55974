//! Pretrained checkpoints in the box: `pretrained/*.augur` in the data folders
//! ([`super::data_paths`]), made by scripts/pretrain.rhai. The model picker lists the ones
//! trained for the env on the panes, labelled with the evaluation each recorded.

use crate::checkpoint::{self, CheckpointHeader};
use std::path::{Path, PathBuf};

/// The sub-folder of a data folder that holds pretrained checkpoints.
pub const FOLDER: &str = "pretrained";

/// A checkpoint found on disk, with its header.
#[derive(Clone, Debug)]
pub struct Pretrained {
    pub path: PathBuf,
    pub header: CheckpointHeader,
}

impl Pretrained {
    /// e.g. `pcdt · pretrained · umaze 90 %` (the env id's family word and the success rate),
    /// `pcdt · pretrained · mixed score 42` where the score is not the success rate (Kitchen:
    /// tasks completed / 4 × 100), or `… · not evaluated` when the checkpoint recorded none.
    pub fn label(&self) -> String {
        let h = &self.header;
        let what = match &h.evaluation {
            Some(e) if (e.score - 100.0 * e.success_rate).abs() < 1e-6 => {
                format!("{} {:.0} %", short_env(&e.env_id), e.score)
            }
            Some(e) => format!("{} score {:.0}", short_env(&e.env_id), e.score),
            None => "not evaluated".into(),
        };
        format!("{} · pretrained · {what}", h.plugin_id)
    }

    /// What the picker prints beside the label: steps trained, episodes evaluated, the file.
    pub fn description(&self) -> String {
        let h = &self.header;
        let eval = h.evaluation.as_ref().map(|e| format!(", {} eval episodes", e.episodes)).unwrap_or_default();
        format!("{} steps{eval}: {}", h.training_step, self.path.display())
    }
}

/// `antmaze-umaze-v2` → `umaze`, `sawyer-reach-v0` → `reach`: the word that names the task.
fn short_env(id: &str) -> &str {
    id.split('-').nth(1).unwrap_or(id)
}

/// The pretrained checkpoints for `env_id` in `dirs` (first folder first, files by name).
/// Files that do not read as checkpoints are skipped (`augur checkpoint` style tools report
/// them; the picker only offers what loads).
pub fn for_env(dirs: &[PathBuf], env_id: &str) -> Vec<Pretrained> {
    let mut found = Vec::new();
    for d in dirs {
        let mut files: Vec<PathBuf> = match std::fs::read_dir(d.join(FOLDER)) {
            Ok(rd) => rd.flatten().map(|e| e.path()).filter(|p| is_checkpoint(p)).collect(),
            Err(_) => continue,
        };
        files.sort();
        for path in files {
            if let Ok((header, _)) = checkpoint::read(&path)
                && header.env_id == env_id
            {
                found.push(Pretrained { path, header });
            }
        }
    }
    found
}

fn is_checkpoint(p: &Path) -> bool {
    p.extension().is_some_and(|e| e == "augur") && p.is_file()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_names_take_the_task_word() {
        assert_eq!(short_env("antmaze-umaze-v2"), "umaze");
        assert_eq!(short_env("kitchen-mixed-v0"), "mixed");
        assert_eq!(short_env("gridreach"), "gridreach");
    }

    #[test]
    fn labels_show_the_success_rate_or_the_score() {
        let mut header: CheckpointHeader = serde_json::from_value(serde_json::json!({
            "format": "augur-checkpoint", "plugin_id": "pcdt", "plugin_version": "0", "config": {},
            "env_id": "antmaze-umaze-v2", "observation_dim": 29, "action_dim": 8, "goal_dim": 29, "training_step": 10
        }))
        .unwrap();
        let note = |env: &str, score: f64, success_rate: f64| crate::checkpoint::EvaluationNote {
            env_id: env.into(),
            episodes: 50,
            score,
            success_rate,
            training_step: 10,
        };
        header.evaluation = Some(note("antmaze-umaze-v2", 96.7, 0.967));
        let p = Pretrained { path: "x.augur".into(), header: header.clone() };
        assert_eq!(p.label(), "pcdt · pretrained · umaze 97 %");
        header.evaluation = Some(note("kitchen-mixed-v0", 42.5, 0.0));
        assert_eq!(Pretrained { path: "x.augur".into(), header }.label(), "pcdt · pretrained · mixed score 42");
    }
}

//! A scripting session over chosen plugins that records what scripts print, and a small
//! goal-reaching point-mass dataset for scripts to train on.

use augur::data::d4rl::{self, WriteOptions};
use augur::data::{DatasetBuilder, SegmentOptions};
use augur::plugin_host::{EnvInstance, Registry};
use augur::scripting::{OutputKind, Session, SessionOptions};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// A PCDT small enough to train in a test in seconds.
pub const TINY_PCDT: &str = r#"#{ k: 3, L: 4, hidden: 16, encoder_layers: 1, decoder_layers: 1, ae_heads: 2, policy_layers: 1, ae_dropout: 0.0, policy_dropout: 0.0 }"#;

/// A session with the point-mass env and PCDT plugins, limited to `max_ops` operations.
pub fn pointmass_pcdt_session(max_ops: u64) -> ScriptSession {
    script_session(&["libaugur_env_mujoco_pointmass.so", "libaugur_model_pcdt.so"], Some(max_ops), None)
}

pub struct ScriptSession {
    pub s: Session,
    pub out: Arc<Mutex<Vec<String>>>,
    pub dir: tempfile::TempDir,
}

impl ScriptSession {
    /// Everything the scripts printed so far, one line per `print`.
    pub fn printed(&self) -> String {
        self.out.lock().unwrap().join("\n")
    }
}

/// A session with only these build-folder plugins (no user folders), runs in a fresh temp
/// folder, datasets from `datasets_dir` (default: the temp folder's `datasets`), and
/// `max_operations` when given.
pub fn script_session(plugins: &[&str], max_operations: Option<u64>, datasets_dir: Option<PathBuf>) -> ScriptSession {
    let dir = tempfile::tempdir().unwrap();
    let out = Arc::new(Mutex::new(Vec::new()));
    let o = out.clone();
    let mut opts = SessionOptions {
        runs_dir: dir.path().join("runs"),
        datasets_dir: datasets_dir.unwrap_or_else(|| dir.path().join("datasets")),
        mask_pool: 64,
        output: Arc::new(move |k, s| {
            if k == OutputKind::Print {
                o.lock().unwrap().push(s.to_string())
            }
        }),
        progress: Some(Arc::new(|_| {})),
        ..Default::default()
    };
    if let Some(n) = max_operations {
        opts.max_operations = n;
    }
    let files: Vec<PathBuf> = plugins.iter().map(|f| super::built_plugin(f)).collect();
    let reg = Registry::from_files(&files).unwrap();
    ScriptSession { s: Session::with_registry(reg, opts), out, dir }
}

/// `episodes` goal-reaching episodes of `steps` steps in the point-mass env (a P-controller
/// towards each episode's goal), written as D4RL under the env's name so a session finds the
/// env (and its 2-D goal) from the file name. `timeout_at_end` marks each episode's last step.
pub fn pointmass_dataset(dir: &Path, episodes: u64, steps: usize, timeout_at_end: bool) -> PathBuf {
    let reg = Registry::from_files(&[super::built_plugin("libaugur_env_mujoco_pointmass.so")]).unwrap();
    let mut env = EnvInstance::create(reg.env("mujoco-pointmass-v0").unwrap(), &json!({})).unwrap();
    let mut b = DatasetBuilder::new(4, 2);
    for ep in 0..episodes {
        let (mut obs, _) = env.reset(ep, &json!(null)).unwrap();
        let goal = env.goal().unwrap();
        for step in 0..steps {
            let a: Vec<f32> = (0..2).map(|i| (3.0 * (goal[i] - obs[i]) - obs[2 + i]).clamp(-1.0, 1.0)).collect();
            let t = env.step(&a).unwrap();
            b.push(&obs, &a, t.reward, false, timeout_at_end && step + 1 == steps, &[]);
            obs = t.observation;
        }
        b.end_episode();
    }
    let ds = b.finish(&SegmentOptions::default());
    let path = dir.join("mujoco-pointmass-v0.hdf5");
    d4rl::write(&path, &ds, &WriteOptions::default()).unwrap();
    path
}

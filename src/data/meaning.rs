//! Whether a dataset means what the chosen env means. Dims alone cannot tell: a Minari AntMaze
//! dataset (Gymnasium-Robotics) has D4RL AntMaze's dims (29 / 8 / 2) but another frame (the
//! maze centred on the origin with y flipped), another ant (torque 150·a at dt 0.05 s, where
//! D4RL's ant applies 30·a at dt 0.1 s) and another success radius (0.45 m, D4RL's is 0.5 m),
//! so its observations and actions mean something else (D4RL, Fu et al. 2020; Gymnasium-Robotics'
//! maze_v4 and ant_maze_v4).

use super::{DataError, Dataset, Result};
use serde_json::Value;

/// The env spec a Minari dataset records: `env_spec` is a JSON string (or object) with `id`
/// and `entry_point`.
fn minari_env_spec(meta: &Value) -> Option<Value> {
    match meta.get("env_spec")? {
        Value::String(s) => serde_json::from_str(s).ok(),
        v @ Value::Object(_) => Some(v.clone()),
        _ => None,
    }
}

/// The Gymnasium-Robotics AntMaze env a Minari dataset was recorded in ("AntMaze_UMaze-v4"),
/// from its env spec or, failing that, its dataset id ("D4RL/antmaze/umaze-v1").
pub fn gymnasium_robotics_antmaze(meta: &Value) -> Option<String> {
    if let Some(spec) = minari_env_spec(meta) {
        let id = spec.get("id").and_then(Value::as_str).unwrap_or_default();
        let entry = spec.get("entry_point").and_then(Value::as_str).unwrap_or_default();
        if id.starts_with("AntMaze") || (entry.contains("gymnasium_robotics") && entry.contains("ant_maze")) {
            return Some(if id.is_empty() { entry.to_string() } else { id.to_string() });
        }
    }
    let dataset_id = meta.get("dataset_id").and_then(Value::as_str)?;
    dataset_id.to_ascii_lowercase().contains("antmaze").then(|| format!("dataset {dataset_id}"))
}

/// A D4RL AntMaze env id, as the antmaze plugin offers them ("antmaze-umaze-v2").
fn is_d4rl_antmaze(env_id: &str) -> bool {
    env_id.starts_with("antmaze-")
}

impl Dataset {
    /// The env id the file records (`augur collect` writes it as an HDF5 attribute).
    pub fn recorded_env_id(&self) -> Option<&str> {
        self.metadata.get("env_id").and_then(Value::as_str)
    }

    /// Refuses data whose meaning differs from `env_id`'s: a Minari (Gymnasium-Robotics) AntMaze
    /// dataset for a D4RL AntMaze env, or a file that records another env id.
    pub fn check_meaning(&self, env_id: &str) -> Result<()> {
        if is_d4rl_antmaze(env_id)
            && let Some(source) = gymnasium_robotics_antmaze(&self.metadata)
        {
            return Err(DataError::format(
                &self.source,
                None,
                format!(
                    "this is Minari / Gymnasium-Robotics AntMaze data ({source}), not D4RL's: its maze is centred \
                     on the origin with y flipped, its ant is driven by torque 150·a at dt 0.05 s and success is at \
                     0.45 m, so its observations and actions mean something else than in '{env_id}' (D4RL's \
                     frame, 30·a at dt 0.1 s, 0.5 m). Use a D4RL file (or `augur collect {env_id}`)"
                ),
            ));
        }
        if let Some(recorded) = self.recorded_env_id()
            && recorded != env_id
        {
            return Err(DataError::format(
                &self.source,
                None,
                format!(
                    "the file was recorded in env '{recorded}' (its env_id attribute), not '{env_id}'; \
                     use it with '{recorded}' (or leave the env out: the recorded one is used)"
                ),
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    #[test]
    fn minari_antmaze_is_recognised_from_its_spec_or_its_dataset_id() {
        let spec = json!({"env_spec": "{\"id\": \"AntMaze_UMaze-v4\", \"entry_point\": \"gymnasium_robotics.envs.maze.ant_maze_v4:AntMazeEnv\"}"});
        assert_eq!(gymnasium_robotics_antmaze(&spec).as_deref(), Some("AntMaze_UMaze-v4"));
        let by_id = json!({"dataset_id": "D4RL/antmaze/medium-play-v1"});
        assert_eq!(gymnasium_robotics_antmaze(&by_id).as_deref(), Some("dataset D4RL/antmaze/medium-play-v1"));
        assert_eq!(gymnasium_robotics_antmaze(&json!({"dataset_id": "D4RL/pointmaze/umaze-v2"})), None);
        assert_eq!(gymnasium_robotics_antmaze(&Value::Null), None);
    }
}

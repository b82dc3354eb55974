//! The `kitchen-*` collector: scripted multi-task FrankaKitchen episodes from the demonstrator
//! of plugins/envs/kitchen/src/demo.rs (Jacobian-based Cartesian control through waypoint
//! scripts per subtask, N(0, 0.1²) action noise), in the env plugin through the ABI.
//!
//! D4RL's Kitchen data are relabelled teleoperation demonstrations (D4RL, arXiv:2004.07219, §5 FrankaKitchen): each
//! demonstration performs a sequence of subtasks, and the files differ in which sequences they
//! hold. Here each episode performs a sequence of 4 distinct subtasks (elements of [`ELEMENTS`]
//! with a script; the hinge cabinet has none yet), one after another:
//!
//! - **complete** (`kitchen-complete-v0`): every episode performs the env's 4 target tasks in
//!   D4RL's order (microwave, kettle, light switch, slide cabinet for complete/partial;
//!   microwave, kettle, bottom burner, light switch for mixed).
//! - **partial** (`kitchen-partial-v0`): every 4th episode (index 0, 4, 8, …) performs the 4
//!   target tasks in a random order; the others a random sequence of 4 of the 7 elements that
//!   is not the target set.
//! - **mixed** (`kitchen-mixed-v0`): every episode is such a random non-target sequence, so no
//!   episode attempts all 4 target tasks (as in D4RL's mixed data, where no demonstration
//!   solves the whole task).
//!
//! Episode kinds (`infos/episode_kind`): 0 `target` (the target set), 1 `other`. The sequence
//! is recorded per row in `infos/demo_tasks` (4 indices into [`ELEMENTS`]), the subtask the
//! action serves in `infos/subtask` (its index, −1 once the script is done).
//!
//! **Env and episodes**: the env is created with `{"obs_noise": false, "max_steps": 450}`:
//! no observation noise (the replay check compares noise-free observations; the demonstrator
//! reads the observation, so D4RL's ±0.01 rad noise would also change the behaviour) and room
//! for 4 subtasks (each has a 120-step budget; 450 is the horizon of the Minari re-creations
//! of partial/mixed, the evaluation horizon is 280). The env's goal and reward are the env id's
//! (`obs[30:60]` = the target tasks' goal, whatever the episode performs): reward = number of
//! *target* tasks completed on that step (each counts once), `terminals` = 1 when all 4 are
//! done (the episode ends there, as D4RL's complete demonstrations do). An episode also ends
//! — with a timeout — on the step after which the demonstrator has finished its sequence, or at
//! the 450-step limit. (D4RL's own rewards count the target tasks *in* their goal state at each
//! step, not the ones completed on it: recompute them from the observations if needed.)

use super::{Collector, EpisodeContext, EpisodePlan};
use crate::plugin_host::EnvInstance;
use anyhow::{Result, anyhow, bail};
use augur_env_kitchen::demo::Demonstrator;
use augur_env_kitchen::{ACT_DIM, ELEMENTS, GOAL_DIM, OBS_DIM, TaskSet};
use augur_plugin::Rng;
use serde_json::{Value, json};

pub const VARIANTS: &[&str] = &["complete", "partial", "mixed"];
/// Episode kinds (`infos/episode_kind`).
pub const KINDS: &[&str] = &["target", "other"];
pub const TARGET: usize = 0;
pub const OTHER: usize = 1;
/// Subtasks per episode.
pub const TASKS_PER_EPISODE: usize = 4;
/// The collection's episode limit (env config `max_steps`).
pub const MAX_STEPS: u32 = 450;
/// σ of the demonstrator's Gaussian action noise (action units).
pub const ACTION_NOISE: f64 = 0.1;

/// `complete`, `partial` or `mixed` from the env id.
pub fn default_variant(env_id: &str) -> &'static str {
    VARIANTS.iter().copied().find(|v| env_id.contains(v)).unwrap_or("mixed")
}

/// The kind of episode `index` in `variant`.
pub fn kind_of(variant: &str, index: usize) -> usize {
    match variant {
        "complete" => TARGET,
        "partial" if index.is_multiple_of(4) => TARGET,
        _ => OTHER,
    }
}

/// The element index of a task name.
fn element(name: &str) -> usize {
    ELEMENTS.iter().position(|e| e.name == name).expect("a kitchen element name")
}

/// Random order of `items` (Fisher–Yates).
fn shuffle(items: &mut [usize], rng: &mut Rng) {
    for i in (1..items.len()).rev() {
        let j = rng.below(i as u64 + 1) as usize;
        items.swap(i, j);
    }
}

/// Elements the demonstrator has no script for; random sequences leave them out.
pub const UNSCRIPTED: &[&str] = &["hinge cabinet"];

/// A random sequence of [`TASKS_PER_EPISODE`] distinct scripted elements whose set is not
/// `target`'s.
pub fn other_sequence(target: &[usize], rng: &mut Rng) -> Vec<usize> {
    let mut sorted_target = target.to_vec();
    sorted_target.sort_unstable();
    loop {
        let mut all: Vec<usize> = (0..ELEMENTS.len()).filter(|&i| !UNSCRIPTED.contains(&ELEMENTS[i].name)).collect();
        shuffle(&mut all, rng);
        all.truncate(TASKS_PER_EPISODE);
        let mut set = all.clone();
        set.sort_unstable();
        if set != sorted_target {
            return all;
        }
    }
}

pub struct KitchenCollector {
    env_id: String,
    variant: &'static str,
    /// The env id's target tasks, in D4RL's order (element indices).
    target: Vec<usize>,
    /// Built on the first episode (it loads its own copy of the kitchen model).
    demo: Option<Demonstrator>,
    /// This episode's sequence.
    sequence: Vec<usize>,
    started: bool,
    checked: bool,
}

pub fn create(env_id: &str, variant: &str) -> Result<Box<dyn Collector>> {
    let target =
        TaskSet::for_id(env_id).map_err(|e| anyhow!("no Kitchen collector for '{env_id}': {e}"))?.iter().collect();
    let variant = VARIANTS
        .iter()
        .copied()
        .find(|v| *v == variant)
        .ok_or_else(|| anyhow!("unknown variant '{variant}' for {env_id} (known: {})", VARIANTS.join(", ")))?;
    Ok(Box::new(KitchenCollector {
        env_id: env_id.to_string(),
        variant,
        target,
        demo: None,
        sequence: Vec::new(),
        started: false,
        checked: false,
    }))
}

impl KitchenCollector {
    fn check_spec(&self, spec: &augur_plugin::spec::EnvSpec) -> Result<()> {
        if spec.observation.dim != OBS_DIM || spec.action.dim != ACT_DIM || spec.goal.dim != GOAL_DIM {
            bail!(
                "the {} spec has obs/action/goal dims {}/{}/{}, the Kitchen collector expects {OBS_DIM}/{ACT_DIM}/{GOAL_DIM}",
                spec.id,
                spec.observation.dim,
                spec.action.dim,
                spec.goal.dim
            );
        }
        let tasks: Option<Vec<usize>> =
            spec.extra["tasks"].as_array().map(|a| a.iter().filter_map(Value::as_str).map(element).collect());
        if tasks.as_deref() != Some(self.target.as_slice()) {
            bail!(
                "the {} env's tasks are {}, the collector's target set is {:?}; collect with the env's default tasks",
                spec.id,
                spec.extra["tasks"],
                self.target.iter().map(|&i| ELEMENTS[i].name).collect::<Vec<_>>()
            );
        }
        Ok(())
    }
}

impl Collector for KitchenCollector {
    fn env_id(&self) -> &str {
        &self.env_id
    }
    fn variant(&self) -> &str {
        self.variant
    }
    fn describe(&self) -> String {
        format!(
            "scripted Cartesian demonstrator (damped least squares, waypoint scripts per subtask), action noise N(0, {ACTION_NOISE}²); {TASKS_PER_EPISODE} subtasks per episode ({}), up to {MAX_STEPS} steps",
            match self.variant {
                "complete" => "the target tasks in D4RL's order",
                "partial" =>
                    "every 4th episode the target tasks in a random order, the others random non-target sequences",
                _ => "random sequences, never the whole target set",
            }
        )
    }
    fn kinds(&self) -> &'static [&'static str] {
        KINDS
    }
    fn reset_options(&self) -> &'static [(&'static str, usize)] {
        &[]
    }
    fn env_config(&self) -> Value {
        json!({ "obs_noise": false, "max_steps": MAX_STEPS })
    }
    fn extra_infos(&self) -> &'static [(&'static str, usize)] {
        &[("demo_tasks", TASKS_PER_EPISODE), ("subtask", 1)]
    }

    fn plan(&mut self, ctx: &EpisodeContext, rng: &mut Rng) -> Result<EpisodePlan> {
        if !self.checked {
            self.check_spec(ctx.spec)?;
            self.checked = true;
        }
        if self.demo.is_none() {
            self.demo = Some(
                Demonstrator::new(&json!({ "action_noise": ACTION_NOISE }))
                    .map_err(|e| anyhow!("building the Kitchen demonstrator: {e}"))?,
            );
        }
        let kind = kind_of(self.variant, ctx.index);
        self.sequence = match (kind, self.variant) {
            (TARGET, "complete") => self.target.clone(),
            (TARGET, _) => {
                let mut s = self.target.clone();
                shuffle(&mut s, rng);
                s
            }
            _ => other_sequence(&self.target, rng),
        };
        self.started = false;
        Ok(EpisodePlan { kind, options: Vec::new() })
    }

    fn act(
        &mut self,
        _env: &mut EnvInstance,
        obs: &[f32],
        _step: usize,
        rng: &mut Rng,
        action: &mut [f32],
    ) -> Result<()> {
        if obs.len() != OBS_DIM || action.len() != ACT_DIM {
            bail!(
                "the Kitchen collector needs a {OBS_DIM}-D observation and a {ACT_DIM}-D action (got {} and {})",
                obs.len(),
                action.len()
            );
        }
        let demo = self.demo.as_mut().ok_or_else(|| anyhow!("the Kitchen demonstrator is not built"))?;
        if !self.started {
            // The first action's observation is the reset observation.
            let names: Vec<&str> = self.sequence.iter().map(|&i| ELEMENTS[i].name).collect();
            demo.begin_episode(&names, obs, rng).map_err(|e| anyhow!("{e}"))?;
            self.started = true;
        }
        action.copy_from_slice(&demo.action(obs, rng));
        Ok(())
    }

    fn record(&mut self, _env: &mut EnvInstance, _obs: &[f32], out: &mut [Vec<f32>]) -> Result<()> {
        out[0].iter_mut().for_each(|v| *v = -1.0);
        for (slot, &e) in out[0].iter_mut().zip(&self.sequence) {
            *slot = e as f32;
        }
        let current = self.demo.as_ref().and_then(|d| d.current_subtask()).map(element);
        out[1][0] = current.map_or(-1.0, |i| i as f32);
        Ok(())
    }

    fn episode_over(&self) -> bool {
        self.demo.as_ref().is_some_and(|d| d.finished())
    }
}

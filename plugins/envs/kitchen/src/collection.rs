//! The Kitchen demonstrator offered through the ABI (1.1, for `augur collect kitchen-*`):
//! scripted multi-task FrankaKitchen episodes from [`crate::demo`] (Jacobian-based Cartesian
//! control through waypoint scripts per subtask, N(0, 0.1²) action noise).
//!
//! D4RL's Kitchen data are relabelled teleoperation demonstrations (D4RL, arXiv:2004.07219, §5
//! FrankaKitchen): each demonstration performs 4 subtasks in one of a few consistent orders;
//! `partial` and `mixed` are *the same* demonstrations, relabelled with different target sets
//! (some of them solve partial's targets, none solves mixed's), and `complete` holds only
//! demonstrations of its target order. This demonstrator does the same:
//!
//! - **Orders** ([`ORDERS`]): ten 4-subtask sequences in the style of D4RL's human data
//!   (microwave or kettle first, burners in the middle, light switch / slide cabinet / hinge
//!   cabinet last). Exactly one order is partial's target set and none holds all of mixed's
//!   (microwave, kettle, bottom burner, light switch).
//! - **complete** (`kitchen-complete-v0`): every episode performs microwave, kettle, light
//!   switch, slide cabinet (D4RL's complete order).
//! - **partial** and **mixed**: episode `i` performs an order drawn from [`ORDERS`] by the
//!   collection's random stream, identically for both variants, so with the same seed both files
//!   hold the same demonstrations (the same robot and object states, the same actions); they
//!   differ in the goal part of the observation (`obs[30:60]`, the env id's targets), in the
//!   rewards, and where partial's env ends an episode on completing its 4 targets. So partial
//!   is also made the D4RL way, from a mixed file without simulating (ABI 1.2 `relabel`,
//!   `augur collect kitchen-partial-v0 --relabel-from MIXED.hdf5`; the suite does this): the
//!   result is the file a partial collection with the same seed writes, array for array.
//!
//! Episode kinds (`infos/episode_kind`): 0 `target` (the order is the env's target set), 1
//! `other`. The order is recorded per row in `infos/demo_tasks` (4 indices into [`ELEMENTS`]),
//! the subtask the action serves in `infos/subtask` (its index, −1 once the script is done). An
//! episode succeeds (the summary's count) when all 4 of its own subtasks are done within the
//! evaluation horizon of 280 steps.
//!
//! **Env and episodes**: the env is created with `{"max_steps": 450}` and D4RL's observation
//! noise (the env's own, drawn from its seeded stream, so replay reproduces it; the
//! demonstrator acts on the noisy observation as D4RL's teleoperators saw the real one): room
//! for 4 subtasks (450 is the horizon of the Minari re-creations of partial/mixed; most orders
//! finish within 250–300 steps). The env's goal and reward are the env id's (`obs[30:60]` = the
//! target tasks' goal, whatever the episode performs): reward = number of *target* tasks
//! completed on that step (each counts once), `terminals` = 1 when all 4 are done (the episode
//! ends there, as D4RL's complete demonstrations do). An episode also ends — with a timeout —
//! on the step after which the demonstrator has finished its sequence, or at the 450-step
//! limit. (D4RL's own rewards count the target tasks *in* their goal state at each step, not
//! the ones completed on it: recompute them from the observations if needed.)

use crate::demo::{Demonstrator as Script, element_done};
use crate::{ELEMENTS, GOAL_DIM, OBS_DIM, TaskSet};
use augur_plugin::serde_json::{Value, json};
use augur_plugin::{
    Demonstrator, DemonstratorConfig, DemonstratorInfo, DemonstratorOffer, DemonstratorRegistration, EpisodePlan,
    Error, Observed, RelabelEpisode, RelabelSource, Relabelled, Result, Rng,
};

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
/// The demonstrator's speed scale: at 3 (measured with D4RL observation noise, seeds 0–7) the
/// complete order finishes all 4 subtasks within 280 steps in 4 of 8 episodes (3 of 8 at 2,
/// 2 of 8 at 1.5, 0 at 1) and 3 tasks in the others; it is bound by the arm's ±2 rad/s joint
/// speed, not the Cartesian limits.
pub const SPEED: f64 = 3.0;
/// The evaluation horizon (D4RL's `max_episode_steps`) an episode must finish its subtasks in
/// to count as a success in the summary.
pub const HORIZON: usize = 280;

/// The 4-subtask orders of partial and mixed (see the module docs).
pub const ORDERS: [[&str; 4]; 10] = [
    ["microwave", "kettle", "light switch", "slide cabinet"],
    ["microwave", "kettle", "top burner", "light switch"],
    ["microwave", "kettle", "bottom burner", "slide cabinet"],
    ["microwave", "bottom burner", "light switch", "slide cabinet"],
    ["kettle", "bottom burner", "top burner", "slide cabinet"],
    ["kettle", "bottom burner", "top burner", "light switch"],
    ["microwave", "kettle", "bottom burner", "top burner"],
    ["kettle", "light switch", "top burner", "slide cabinet"],
    // The hinge cabinet takes ~110 of the 280 steps, so these rarely finish all 4 within the
    // evaluation horizon (they do within the collection's 450).
    ["microwave", "kettle", "bottom burner", "hinge cabinet"],
    ["microwave", "kettle", "hinge cabinet", "slide cabinet"],
];

/// `complete`, `partial` or `mixed` from the env id.
pub fn default_variant(env_id: &str) -> &'static str {
    VARIANTS.iter().copied().find(|v| env_id.contains(v)).unwrap_or("mixed")
}

/// The element index of a task name.
fn element(name: &str) -> usize {
    ELEMENTS.iter().position(|e| e.name == name).expect("a kitchen element name")
}

/// Whether `order` performs exactly the element set `target` (any order).
pub fn is_target_set(order: &[usize], target: &[usize]) -> bool {
    let (mut a, mut b) = (order.to_vec(), target.to_vec());
    a.sort_unstable();
    b.sort_unstable();
    a == b
}

/// The registration every Kitchen `EnvRegistration` offers.
pub static REGISTRATION: DemonstratorRegistration = DemonstratorRegistration { offer, create };

fn offer(env_id: &str) -> DemonstratorOffer {
    DemonstratorOffer {
        variants: VARIANTS.iter().map(|v| v.to_string()).collect(),
        default_variant: default_variant(env_id).into(),
        description: "scripted multi-task demonstrator: Jacobian end-effector control through per-subtask waypoint scripts, 4 subtasks per episode".into(),
        env_config: json!({ "max_steps": MAX_STEPS }),
    }
}

fn create(env_id: &str, config: &DemonstratorConfig) -> Result<Box<dyn Demonstrator>> {
    let target: Vec<usize> = TaskSet::for_id(env_id)?.iter().collect();
    let variant = VARIANTS
        .iter()
        .copied()
        .find(|v| *v == config.variant)
        .ok_or_else(|| Error::invalid(format!("unknown variant '{}'", config.variant)))?;
    let spec = &config.spec;
    let tasks: Option<Vec<usize>> = spec.extra["tasks"].as_array().map(|a| {
        a.iter().filter_map(Value::as_str).filter_map(|n| ELEMENTS.iter().position(|e| e.name == n)).collect()
    });
    if tasks.as_deref() != Some(target.as_slice()) {
        return Err(Error::invalid(format!(
            "the {env_id} env's tasks are {}, the demonstrator's target set is {:?}; collect with the env's default tasks",
            spec.extra["tasks"],
            target.iter().map(|&i| ELEMENTS[i].name).collect::<Vec<_>>()
        )));
    }
    let script = Script::new(&json!({ "action_noise": ACTION_NOISE, "speed": SPEED }))
        .map_err(|e| e.prefixed("building the Kitchen demonstrator"))?;
    let target_goal = TaskSet::for_id(env_id)?.goal().map(|g| g as f32);
    Ok(Box::new(KitchenDemonstrator {
        variant,
        relabels_mixed: env_id == "kitchen-partial-v0" && variant != "complete",
        target_goal,
        target,
        script,
        sequence: Vec::new(),
        started: false,
        rng: Rng::new(config.seed),
        episode_rng: Rng::new(0),
        steps: 0,
        all_done_at: None,
    }))
}

pub struct KitchenDemonstrator {
    variant: &'static str,
    /// Whether this collection can be made by relabelling a kitchen-mixed file (partial's
    /// demonstrations are mixed's, as in D4RL).
    relabels_mixed: bool,
    /// The env id's goal vector (obs[30:60]).
    target_goal: [f32; GOAL_DIM],
    /// The env id's target tasks, in D4RL's order (element indices).
    target: Vec<usize>,
    script: Script,
    /// This episode's sequence.
    sequence: Vec<usize>,
    started: bool,
    /// The collection's stream: picks each episode's order and seeds its own stream.
    rng: Rng,
    /// The episode's own random stream (action noise), seeded when it is planned: an episode
    /// that partial's env ends early then leaves the later episodes unchanged, so partial and
    /// mixed keep the same demonstrations.
    episode_rng: Rng,
    /// Steps taken this episode, and the step after which all of `sequence` was done.
    steps: usize,
    all_done_at: Option<usize>,
}

impl Demonstrator for KitchenDemonstrator {
    fn info(&self) -> DemonstratorInfo {
        DemonstratorInfo {
            variant: self.variant.into(),
            description: format!(
                "scripted Cartesian demonstrator (damped least squares, waypoint scripts per subtask, speed {SPEED}), action noise N(0, {ACTION_NOISE}²), D4RL observation noise; {TASKS_PER_EPISODE} subtasks per episode ({}), up to {MAX_STEPS} steps; success = all own subtasks done within {HORIZON} steps",
                match self.variant {
                    "complete" => "the target tasks in D4RL's order",
                    _ => "one of 10 D4RL-style orders, the same demonstrations for partial and mixed",
                }
            ),
            kinds: KINDS.iter().map(|k| k.to_string()).collect(),
            reset_options: vec![],
            extra_infos: vec![("demo_tasks".into(), TASKS_PER_EPISODE), ("subtask".into(), 1)],
            default_episodes: None,
            default_obs_noise: 0.0,
            relabel: None,
            continue_after_terminal: false,
            relabel_source: self
                .relabels_mixed
                .then(|| RelabelSource { env_id: "kitchen-mixed-v0".into(), variant: "mixed".into() }),
            // Each episode's order and stream come from one collection-wide stream.
            independent_episodes: false,
        }
    }

    fn plan(&mut self, _index: usize, _planned: usize) -> Result<EpisodePlan> {
        self.sequence = if self.variant == "complete" {
            self.target.clone()
        } else {
            ORDERS[self.rng.below(ORDERS.len() as u64) as usize].iter().map(|n| element(n)).collect()
        };
        let kind = if is_target_set(&self.sequence, &self.target) { TARGET } else { OTHER };
        self.episode_rng = Rng::new(self.rng.next_u64());
        self.started = false;
        self.steps = 0;
        self.all_done_at = None;
        Ok(EpisodePlan { kind, options: Vec::new() })
    }

    fn act(&mut self, obs: &[f32], _clean: &[f32], _step: usize, action: &mut [f32], extras: &mut [f32]) -> Result<()> {
        let rng = &mut self.episode_rng;
        if !self.started {
            // The first action's observation is the reset observation.
            let names: Vec<&str> = self.sequence.iter().map(|&i| ELEMENTS[i].name).collect();
            self.script.begin_episode(&names, obs, rng)?;
            self.started = true;
        }
        action.copy_from_slice(&self.script.action(obs, rng));
        // infos/demo_tasks (4, −1 past the sequence), then infos/subtask (−1 once done).
        let (tasks, subtask) = extras.split_at_mut(TASKS_PER_EPISODE);
        tasks.iter_mut().for_each(|v| *v = -1.0);
        for (slot, &e) in tasks.iter_mut().zip(&self.sequence) {
            *slot = e as f32;
        }
        subtask[0] = self.script.current_subtask().map(element).map_or(-1.0, |i| i as f32);
        Ok(())
    }

    fn observe(&mut self, next_obs: &[f32], _ended: bool) -> Result<Observed> {
        self.steps += 1;
        if self.all_done_at.is_none() && self.sequence.iter().all(|&i| element_done(next_obs, i)) {
            self.all_done_at = Some(self.steps);
        }
        Ok(Observed { new_goal: None, episode_over: self.script.finished() })
    }

    fn end_episode(&mut self) -> Result<Option<bool>> {
        Ok(Some(self.all_done_at.is_some_and(|t| t <= HORIZON)))
    }

    /// A mixed episode as partial's: the same demonstration with partial's goal in obs[30:60]
    /// and `infos/goal`, partial's rewards (target tasks newly done on each step, judged on the
    /// observed next state as the env does) and its terminal, where the episode then ends.
    fn relabel(&mut self, ep: RelabelEpisode<'_>) -> Result<Relabelled> {
        if !self.relabels_mixed {
            return Err(Error::unsupported(format!("the {} demonstrator relabels no other collection", self.variant)));
        }
        let goal = self.target_goal;
        for row in ep.obs.chunks_mut(OBS_DIM).chain(ep.next_obs.chunks_mut(OBS_DIM)) {
            row[OBS_DIM - GOAL_DIM..].copy_from_slice(&goal);
        }
        for row in ep.goals.chunks_mut(GOAL_DIM) {
            row.copy_from_slice(&goal);
        }
        if ep.extras.len() / ep.rows < TASKS_PER_EPISODE {
            return Err(Error::invalid("the episode's extra infos hold no infos/demo_tasks"));
        }
        let sequence: Vec<usize> =
            ep.extras[..TASKS_PER_EPISODE].iter().filter(|&&v| v >= 0.0).map(|&v| v as usize).collect();
        if sequence.iter().any(|&i| i >= ELEMENTS.len()) {
            return Err(Error::invalid(format!("infos/demo_tasks of the episode is not a task order: {sequence:?}")));
        }
        let (mut completed, mut rows, mut all_done_at) = (0u8, ep.rows, None);
        for (t, next) in ep.next_obs.chunks(OBS_DIM).enumerate() {
            if all_done_at.is_none() && sequence.iter().all(|&i| element_done(next, i)) {
                all_done_at = Some(t + 1);
            }
            let newly = self.target.iter().filter(|&&i| completed & (1 << i) == 0 && element_done(next, i));
            let newly = newly.fold(0u8, |m, &i| m | (1 << i));
            completed |= newly;
            ep.rewards[t] = newly.count_ones() as f32;
            if self.target.iter().all(|&i| completed & (1 << i) != 0) {
                ep.terminals[t] = 1.0;
                rows = t + 1;
                break;
            }
        }
        let kind = if is_target_set(&sequence, &self.target) { TARGET } else { OTHER };
        Ok(Relabelled { kind, rows, success: Some(all_done_at.is_some_and(|t| t <= HORIZON)) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Exactly one order is partial's target set, none holds all of mixed's targets, every
    /// element the demonstrator scripts (all seven, the hinge cabinet included) is in some order.
    #[test]
    fn orders_are_d4rl_style() {
        let idx = |names: &[&str]| -> Vec<usize> { names.iter().map(|n| element(n)).collect() };
        let partial = idx(&["microwave", "kettle", "light switch", "slide cabinet"]);
        let mixed = idx(&["microwave", "kettle", "bottom burner", "light switch"]);
        assert_eq!(ORDERS.iter().filter(|o| is_target_set(&idx(&o[..]), &partial)).count(), 1);
        for o in ORDERS {
            let o = idx(&o);
            assert!(!mixed.iter().all(|m| o.contains(m)), "{o:?} does all of mixed's targets");
        }
        for e in ELEMENTS.iter() {
            assert!(ORDERS.iter().any(|o| o.contains(&e.name)), "no order uses the {}", e.name);
        }
        assert_eq!(offer("kitchen-partial-v0").default_variant, "partial");
        assert_eq!(offer("kitchen-complete-v0").env_config, json!({ "max_steps": MAX_STEPS }));
    }
}

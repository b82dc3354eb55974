//! Scripted demonstrators (ABI 1.1): the safe trait an env plugin implements to offer data
//! collection, its registration beside the env's, and the `extern "C"` thunks.
//!
//! The host runs the collection loop (resets, steps, observation noise, the D4RL file and its
//! replay bookkeeping); a demonstrator only plans episodes and picks actions, so an env author
//! writes the part that needs to know the env and nothing else.

use crate::abi::*;
use crate::buffers::write_to;
use crate::error::{Error, Result, expect_len};
use crate::guard::{guarded, parse_json_arg};
use crate::spec::{DemonstratorInfo, DemonstratorOffer, EnvSpec, EpisodePlan};
use serde_json::Value;

/// What a demonstrator returns after each step.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Observed {
    /// A new goal for the env (e.g. AntMaze retargeting after a reach).
    pub new_goal: Option<Vec<f32>>,
    /// Done with the episode: the host ends it on this step, as a timeout.
    pub episode_over: bool,
}

/// A scripted demonstrator for one collection (one env id, one variant, one seed). Slices have
/// the sizes the env's spec and [`Demonstrator::info`] promise: the thunks check them.
pub trait Demonstrator: Send + 'static {
    /// Called once, after creation; the thunks cache it.
    fn info(&self) -> DemonstratorInfo;
    /// Plans episode `index` of about `planned` (exact with an episode count, an estimate with a
    /// step count).
    fn plan(&mut self, index: usize, planned: usize) -> Result<EpisodePlan>;
    /// The env was reset: the first observation (as the policy sees it), the env's goal, the
    /// reset's info object.
    fn begin(&mut self, obs: &[f32], goal: &[f32], info: &Value) -> Result<()> {
        let _ = (obs, goal, info);
        Ok(())
    }
    /// Writes the action for step `step` of observation `obs` (`clean_obs`: without the host's
    /// observation noise), and the step's extra infos (the widths of `info().extra_infos`,
    /// concatenated) into `extras`.
    fn act(
        &mut self,
        obs: &[f32],
        clean_obs: &[f32],
        step: usize,
        action: &mut [f32],
        extras: &mut [f32],
    ) -> Result<()>;
    /// After each step: the next observation (as the policy sees it); `ended` when the episode
    /// ends on this step (a new goal is then ignored).
    fn observe(&mut self, next_obs: &[f32], ended: bool) -> Result<Observed> {
        let _ = (next_obs, ended);
        Ok(Observed::default())
    }
    /// The episode ended: whether it succeeded, or `None` for the host's rule (some step had
    /// reward > 0 or `info.success`).
    fn end_episode(&mut self) -> Result<Option<bool>> {
        Ok(None)
    }
    /// ABI 1.2, for a variant whose info names a `relabel_source`: rewrites one episode of a file
    /// of that source as this variant's (see [`RelabelEpisode`]), without simulating.
    fn relabel(&mut self, episode: RelabelEpisode<'_>) -> Result<Relabelled> {
        let _ = episode;
        Err(Error::unsupported("this demonstrator relabels no other collection"))
    }
}

/// One episode of a `relabel_source` file, lent to [`Demonstrator::relabel`]. Row-major arrays
/// of `rows` rows; the first four are rewritten in place, the last two are outputs.
pub struct RelabelEpisode<'a> {
    pub rows: usize,
    /// The observations as recorded (with any noise), and the ones after each step.
    pub obs: &'a mut [f32],
    pub next_obs: &'a mut [f32],
    /// The env's goal per step (`infos/goal`).
    pub goals: &'a mut [f32],
    /// The demonstrator's extra infos per step, in its `extra_infos` layout.
    pub extras: &'a mut [f32],
    /// The episode kind in the source file.
    pub source_kind: usize,
    pub rewards: &'a mut [f32],
    /// 1 where the env would have reported `terminated`.
    pub terminals: &'a mut [f32],
}

/// What [`Demonstrator::relabel`] decided about an episode.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Relabelled {
    /// The episode kind under this variant.
    pub kind: usize,
    /// Steps kept (1..=rows): fewer where this variant's env would have ended the episode earlier.
    pub rows: usize,
    /// As [`Demonstrator::end_episode`].
    pub success: Option<bool>,
}

/// What a demonstrator is created from.
#[derive(Clone, Debug)]
pub struct DemonstratorConfig {
    /// One of the offer's variants (the host resolved the default).
    pub variant: String,
    /// The collection's seed: the demonstrator's own random stream starts from it.
    pub seed: u64,
    /// The spec of the env instance it will drive (created with the offer's `env_config`).
    pub spec: EnvSpec,
}

/// How an env registration builds its demonstrator (`EnvRegistration::with_demonstrator`).
#[derive(Clone, Copy)]
pub struct DemonstratorRegistration {
    /// The static offer for an env id (called once per id, when the plugin's descriptor is built).
    pub offer: fn(env_id: &str) -> DemonstratorOffer,
    pub create: fn(env_id: &str, config: &DemonstratorConfig) -> Result<Box<dyn Demonstrator>>,
}

/// What an SDK demonstrator instance pointer points to.
struct DemoCell {
    demo: Box<dyn Demonstrator>,
    info_json: String,
    obs_dim: usize,
    action_dim: usize,
    goal_dim: usize,
    extras: usize,
    poisoned: bool,
}

impl crate::guard::Poison for DemoCell {
    fn poisoned(&mut self) -> &mut bool {
        &mut self.poisoned
    }
}

/// Which env id a demonstrator factory serves, and how it builds demonstrators (its factory's
/// `user_data`).
struct DemoEntry {
    env_id: &'static str,
    reg: &'static DemonstratorRegistration,
}

/// The factory entry of env `env_id`'s demonstrator `d` (leaked; built once per env id in
/// `Plugin::new`).
pub(crate) fn factory(env_id: &'static str, d: &'static DemonstratorRegistration) -> &'static AugurDemonstratorFactory {
    let offer = (d.offer)(env_id);
    let json: &'static str = Box::leak(serde_json::to_string(&offer).expect("an offer serialises").into_boxed_str());
    let entry: &'static DemoEntry = Box::leak(Box::new(DemoEntry { env_id, reg: d }));
    Box::leak(Box::new(AugurDemonstratorFactory {
        struct_size: struct_size_of::<AugurDemonstratorFactory>(),
        offer: AugurStr::from_static(json),
        user_data: (entry as *const DemoEntry).cast(),
        create,
    }))
}

unsafe extern "C" fn create(
    factory: *const AugurDemonstratorFactory,
    _env_factory: *const AugurEnvFactory,
    config: AugurStr,
    instance_out: *mut AugurInstance,
    vtable_out: *mut *const AugurDemonstratorVtable,
    error: *const AugurWriter,
) -> AugurStatus {
    crate::guard::guarded_free(error, || {
        // SAFETY: `factory` is null or the host's pointer to an entry `factory()` leaked, whose `user_data` is the
        // leaked `&'static DemoEntry` it was built with; `as_ref` maps null to `None` in both.
        let entry = unsafe { factory.as_ref() }
            .and_then(|f| unsafe { (f.user_data as *const DemoEntry).as_ref() })
            .ok_or_else(|| Error::invalid("null demonstrator factory"))?;
        let (env_id, d) = (entry.env_id, entry.reg);
        if instance_out.is_null() || vtable_out.is_null() {
            return Err(Error::invalid("null out pointer"));
        }
        let config = parse_json_arg("config", config)?;
        let variant = config["variant"].as_str().ok_or_else(|| Error::invalid("config.variant is missing"))?;
        let offer = (d.offer)(env_id);
        if !offer.variants.iter().any(|v| v == variant) {
            return Err(Error::invalid(format!(
                "unknown variant '{variant}' for {} (known: {})",
                env_id,
                offer.variants.join(", ")
            )));
        }
        let seed = config["seed"].as_u64().ok_or_else(|| Error::invalid("config.seed is missing"))?;
        let spec: EnvSpec = serde_json::from_value(config["spec"].clone())
            .map_err(|e| Error::invalid(format!("config.spec is not an env spec: {e}")))?;
        let (obs_dim, action_dim, goal_dim) = (spec.observation.dim, spec.action.dim, spec.goal.dim);
        let cfg = DemonstratorConfig { variant: variant.to_string(), seed, spec };
        let demo = (d.create)(env_id, &cfg)?;
        let info = demo.info();
        if info.kinds.is_empty() {
            return Err(Error::failed(format!("the {} demonstrator names no episode kinds", env_id)));
        }
        let extras = info.extra_infos.iter().map(|(_, w)| w).sum();
        let info_json = serde_json::to_string(&info)?;
        let cell = Box::new(DemoCell { demo, info_json, obs_dim, action_dim, goal_dim, extras, poisoned: false });
        // SAFETY: both out pointers are non-null (checked above) and host-owned, writable for this call; the instance
        // is a fresh `Box<DemoCell>` that the host frees through our `destroy`.
        unsafe {
            *instance_out = Box::into_raw(cell).cast();
            *vtable_out = &VTABLE;
        }
        Ok(())
    })
}

static VTABLE: AugurDemonstratorVtable = AugurDemonstratorVtable {
    struct_size: struct_size_of::<AugurDemonstratorVtable>(),
    destroy,
    describe,
    plan,
    begin,
    act,
    observe,
    end_episode,
    relabel: Some(relabel),
};

unsafe extern "C" fn destroy(demo: AugurInstance) {
    if !demo.is_null() {
        let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            // SAFETY: `demo` is non-null and came from `Box::into_raw` in `create`; the ABI allows destroy once and no
            // call on the instance afterwards, so we own it.
            drop(unsafe { Box::from_raw(demo as *mut DemoCell) })
        }));
    }
}

unsafe extern "C" fn describe(demo: AugurInstance, out: *const AugurWriter, error: *const AugurWriter) -> AugurStatus {
    // SAFETY: `demo` is a `DemoCell` from our `create`, never used concurrently ([instance]); `out` and `error` are
    // null or host writers valid for this call.
    unsafe {
        guarded(demo, error, |c: &mut DemoCell| {
            write_to(out, c.info_json.as_bytes());
            Ok(())
        })
    }
}

unsafe extern "C" fn plan(
    demo: AugurInstance,
    index: u64,
    planned: u64,
    out: *const AugurWriter,
    error: *const AugurWriter,
) -> AugurStatus {
    // SAFETY: as in `describe`.
    unsafe {
        guarded(demo, error, |c: &mut DemoCell| {
            let plan = c.demo.plan(index as usize, planned as usize)?;
            write_to(out, serde_json::to_string(&plan)?.as_bytes());
            Ok(())
        })
    }
}

unsafe extern "C" fn begin(
    demo: AugurInstance,
    obs: AugurF32View,
    goal: AugurF32View,
    info: AugurStr,
    error: *const AugurWriter,
) -> AugurStatus {
    // SAFETY: as in `describe`; `obs`, `goal` and `info` are views the host lends for this call.
    unsafe {
        guarded(demo, error, |c: &mut DemoCell| {
            let (obs, goal) = (obs.as_slice(), goal.as_slice());
            expect_len("observation", obs.len(), c.obs_dim)?;
            expect_len("goal", goal.len(), c.goal_dim)?;
            let info = parse_json_arg("info", info)?;
            c.demo.begin(obs, goal, &info)
        })
    }
}

unsafe extern "C" fn act(
    demo: AugurInstance,
    obs: AugurF32View,
    clean_obs: AugurF32View,
    step: u64,
    action_out: AugurF32Mut,
    extras_out: AugurF32Mut,
    error: *const AugurWriter,
) -> AugurStatus {
    // SAFETY: as in `describe`; the views are lent for this call and the two outputs are distinct host buffers.
    unsafe {
        guarded(demo, error, |c: &mut DemoCell| {
            let (obs, clean) = (obs.as_slice(), clean_obs.as_slice());
            let (action, extras) = (action_out.as_mut_slice(), extras_out.as_mut_slice());
            expect_len("observation", obs.len(), c.obs_dim)?;
            expect_len("clean observation", clean.len(), c.obs_dim)?;
            expect_len("action buffer", action.len(), c.action_dim)?;
            expect_len("extras buffer", extras.len(), c.extras)?;
            c.demo.act(obs, clean, step as usize, action, extras)
        })
    }
}

unsafe extern "C" fn observe(
    demo: AugurInstance,
    next_obs: AugurF32View,
    ended: u8,
    goal_out: AugurF32Mut,
    flags_out: *mut u32,
    error: *const AugurWriter,
) -> AugurStatus {
    // SAFETY: as in `describe`; `flags_out` is null or a host-owned word for this call.
    unsafe {
        guarded(demo, error, |c: &mut DemoCell| {
            let obs = next_obs.as_slice();
            expect_len("observation", obs.len(), c.obs_dim)?;
            let goal = goal_out.as_mut_slice();
            expect_len("goal buffer", goal.len(), c.goal_dim)?;
            let flags = flags_out.as_mut().ok_or_else(|| Error::invalid("null flags pointer"))?;
            let seen = c.demo.observe(obs, ended != 0)?;
            *flags = 0;
            if let Some(g) = seen.new_goal {
                expect_len("the demonstrator's new goal", g.len(), c.goal_dim)?;
                goal.copy_from_slice(&g);
                *flags |= AUGUR_DEMO_NEW_GOAL;
            }
            if seen.episode_over {
                *flags |= AUGUR_DEMO_EPISODE_OVER;
            }
            Ok(())
        })
    }
}

unsafe extern "C" fn end_episode(demo: AugurInstance, success_out: *mut i32, error: *const AugurWriter) -> AugurStatus {
    // SAFETY: as in `describe`; `success_out` is null or a host-owned word for this call.
    unsafe {
        guarded(demo, error, |c: &mut DemoCell| {
            let out = success_out.as_mut().ok_or_else(|| Error::invalid("null success pointer"))?;
            *out = match c.demo.end_episode()? {
                Some(true) => 1,
                Some(false) => 0,
                None => -1,
            };
            Ok(())
        })
    }
}

unsafe extern "C" fn relabel(
    demo: AugurInstance,
    episode: *mut AugurRelabelEpisode,
    error: *const AugurWriter,
) -> AugurStatus {
    // SAFETY: as in `describe`; `episode` is null or the host's struct for this call, whose six arrays are distinct
    // host buffers.
    unsafe {
        guarded(demo, error, |c: &mut DemoCell| {
            let e = episode.as_mut().ok_or_else(|| Error::invalid("null episode pointer"))?;
            let n = e.rows as usize;
            if n == 0 {
                return Err(Error::invalid("an episode to relabel has no rows"));
            }
            let (obs, next_obs, goals) = (e.obs.as_mut_slice(), e.next_obs.as_mut_slice(), e.goals.as_mut_slice());
            let (extras, rewards, terminals) =
                (e.extras.as_mut_slice(), e.rewards.as_mut_slice(), e.terminals.as_mut_slice());
            expect_len("observations", obs.len(), n * c.obs_dim)?;
            expect_len("next observations", next_obs.len(), n * c.obs_dim)?;
            expect_len("goals", goals.len(), n * c.goal_dim)?;
            expect_len("extras", extras.len(), n * c.extras)?;
            expect_len("rewards buffer", rewards.len(), n)?;
            expect_len("terminals buffer", terminals.len(), n)?;
            let source_kind = e.kind as usize;
            let lent = RelabelEpisode { rows: n, obs, next_obs, goals, extras, source_kind, rewards, terminals };
            let r = c.demo.relabel(lent)?;
            if r.rows == 0 || r.rows > n {
                return Err(Error::failed(format!("relabel kept {} of {n} rows (must be 1..={n})", r.rows)));
            }
            e.kind = r.kind as u32;
            e.rows_kept = r.rows as u64;
            e.success = match r.success {
                Some(true) => 1,
                Some(false) => 0,
                None => -1,
            };
            Ok(())
        })
    }
}

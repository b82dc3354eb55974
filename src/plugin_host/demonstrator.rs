//! A safe handle to one scripted-demonstrator instance an env plugin offers (ABI 1.1), in this
//! process or in the env's isolated plugin process.

use super::call::{Backend, CallError, Health, checked, create_checked};
use super::env::{FaultSite, SiteName, create_remote};
use super::isolation::server::tag;
use super::isolation::wire::{Fields, Frame};
use super::loader::{EnvFactory, FactoryHandle, abi_vtable, demonstrator_factory};
use augur_plugin::abi::*;
use augur_plugin::buffers::VecWriter;
use augur_plugin::spec::EnvSpec;
use augur_plugin::{DemonstratorInfo, EpisodePlan, Observed, Relabelled};
use serde_json::{Value, json};

/// A demonstrator instance for one collection. [instance]: any thread, one at a time.
pub struct DemonstratorInstance {
    backend: Backend<AugurDemonstratorVtable>,
    info: DemonstratorInfo,
    target: String,
    health: Health,
    site: Site,
    goal_dim: usize,
    action_dim: usize,
    extras: usize,
}

// SAFETY: the ABI's demonstrator functions (destroy too) are [instance]: any thread, never concurrently; every
// plugin call here takes `&mut self` or runs in drop, and the type is not `Sync`. A remote instance is a socket.
unsafe impl Send for DemonstratorInstance {}

/// Where the collection is, for fault messages.
#[derive(Default)]
struct Site {
    name: SiteName,
    episode: u64,
    step: u64,
}

impl FaultSite for Site {
    fn name(&self) -> &SiteName {
        &self.name
    }
    fn at(&self, function: &str) -> String {
        match function {
            "create" | "describe" => "while creating the demonstrator".into(),
            "plan" => format!("planning episode {}", self.episode),
            _ => format!("at episode {} step {}", self.episode, self.step),
        }
    }
}

abi_vtable!(
    AugurDemonstratorVtable,
    "demonstrator",
    DEMONSTRATOR_VTABLE_V1_1_SIZE,
    [destroy, describe, plan, begin, act, observe, end_episode]
);

/// One episode of a `relabel_source` file, as the host lends it to
/// [`DemonstratorInstance::relabel`]: row-major arrays of `rows` rows, the first four rewritten
/// in place, `rewards` and `terminals` filled.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RelabelArrays {
    pub rows: usize,
    pub obs: Vec<f32>,
    pub next_obs: Vec<f32>,
    pub goals: Vec<f32>,
    pub extras: Vec<f32>,
    /// The episode kind in the source file.
    pub source_kind: usize,
    pub rewards: Vec<f32>,
    pub terminals: Vec<f32>,
}

impl DemonstratorInstance {
    /// Creates `factory`'s demonstrator for one collection of `variant` seeded with `seed`, in an
    /// env instance whose spec is `spec`. Fails when the factory offers none.
    pub fn create(factory: &EnvFactory, variant: &str, seed: u64, spec: &EnvSpec) -> Result<Self, CallError> {
        let config = json!({ "variant": variant, "seed": seed, "spec": spec });
        Self::create_from(factory, &config)
    }

    /// As [`create`](Self::create), from the config object itself (the isolated server's path).
    pub(crate) fn create_from(factory: &EnvFactory, config: &Value) -> Result<Self, CallError> {
        let target = format!("demonstrator of env '{}' ({})", factory.id, factory.path.display());
        let site =
            Site { name: SiteName::of(&format!("{} demonstrator", factory.id), &factory.path), ..Site::default() };
        let bad = |function: &'static str, message: String| CallError {
            target: target.clone(),
            function,
            status: AugurStatus::ERROR,
            message,
        };
        if factory.demonstrator.is_none() {
            return Err(bad("create", format!("env '{}' offers no demonstrator", factory.id)));
        }
        let config_text = config.to_string();
        let (backend, text) = match &factory.handle {
            FactoryHandle::Isolated(plugin) => {
                let (ch, text) = create_remote(plugin, 2, &target, &site, &factory.id, &config_text)?;
                (Backend::Remote(ch), text)
            }
            FactoryHandle::Local(ptr) => {
                let env_entry = ptr.0;
                // SAFETY: `env_entry` is a checked entry of a never-unloaded plugin; the loader found and checked its
                // demonstrator entry (size, non-null `create`) since `factory.demonstrator` is set.
                let d = unsafe { demonstrator_factory(env_entry) }
                    .ok_or_else(|| bad("create", "the env factory's demonstrator pointer is gone".into()))?;
                // SAFETY: `d` covers the 1.1 layout with a non-null `create` (checked at load); `create` is
                // [thread-safe]; the config, out pointers and `err` outlive the call.
                let (inst, vt) = create_checked::<AugurDemonstratorVtable>(&target, |inst, vt, err| unsafe {
                    ((*d).create)(d, env_entry, AugurStr::from_str(&config_text), inst, vt, err)
                })?;
                let backend = Backend::Local { inst, vt };
                let mut out = VecWriter::new();
                // SAFETY: `inst` is a fresh instance of `vt`, used only here; `out` and `err` outlive the call.
                checked(&target, "describe", |err| unsafe { (vt.describe)(inst, &out.as_abi(), err) })?;
                (backend, out.into_string_lossy())
            }
        };
        let info: DemonstratorInfo =
            serde_json::from_str(&text).map_err(|e| bad("describe", format!("the info JSON is malformed: {e}")))?;
        if info.kinds.is_empty() {
            return Err(bad("describe", "the demonstrator names no episode kinds".into()));
        }
        let spec: EnvSpec = serde_json::from_value(config["spec"].clone())
            .map_err(|e| bad("create", format!("the env spec does not parse: {e}")))?;
        let extras = info.extra_infos.iter().map(|(_, w)| w).sum();
        Ok(Self {
            backend,
            info,
            target,
            health: Health::default(),
            site,
            goal_dim: spec.goal.dim,
            action_dim: spec.action.dim,
            extras,
        })
    }

    /// The (action, extras) buffer lengths `act` fills.
    pub(crate) fn buffer_sizes(&self) -> (usize, usize) {
        (self.action_dim, self.extras)
    }

    pub(crate) fn goal_dim(&self) -> usize {
        self.goal_dim
    }

    /// What the demonstrator does (its `describe`, read once at creation).
    pub fn info(&self) -> &DemonstratorInfo {
        &self.info
    }

    fn local(
        &mut self,
        function: &'static str,
        call: impl FnOnce(AugurInstance, &AugurDemonstratorVtable, *const AugurWriter) -> AugurStatus,
    ) -> Result<(), CallError> {
        self.health.check(&self.target, function)?;
        let Backend::Local { inst, vt } = self.backend else { unreachable!("local call on a remote instance") };
        let r = checked(&self.target, function, |err| call(inst, vt, err));
        self.health.observe(r)
    }

    fn remote<T>(
        &mut self,
        function: &'static str,
        request: Frame,
        read: impl FnOnce(&mut Fields) -> Result<T, String>,
    ) -> Result<T, CallError> {
        self.health.check(&self.target, function)?;
        let r = self.backend.remote(&self.target, &self.site, function, request, read);
        self.health.observe(r)
    }

    fn bad(&self, function: &'static str, message: String) -> CallError {
        CallError { target: self.target.clone(), function, status: AugurStatus::ERROR, message }
    }

    /// Plans episode `index` of about `planned`.
    pub fn plan(&mut self, index: usize, planned: usize) -> Result<EpisodePlan, CallError> {
        self.site.episode = index as u64;
        self.site.step = 0;
        let text = if self.backend.is_remote() {
            let req = Frame::new(tag::DEMO_PLAN).u64(index as u64).u64(planned as u64);
            self.remote("plan", req, |f| f.str())?
        } else {
            let mut out = VecWriter::new();
            // SAFETY: an instance of `vt` used by this thread only ([instance]); `out` and `err` outlive the call.
            self.local("plan", |inst, vt, err| unsafe {
                (vt.plan)(inst, index as u64, planned as u64, &out.as_abi(), err)
            })?;
            out.into_string_lossy()
        };
        serde_json::from_str(&text).map_err(|e| self.bad("plan", format!("the plan JSON is malformed: {e}: {text}")))
    }

    /// The env was reset: its first observation (as the policy sees it), goal and reset info.
    pub fn begin(&mut self, obs: &[f32], goal: &[f32], info: &Value) -> Result<(), CallError> {
        let info = info.to_string();
        if self.backend.is_remote() {
            let req = Frame::new(tag::DEMO_BEGIN).f32s(obs).f32s(goal).str(&info);
            return self.remote("begin", req, |_| Ok(()));
        }
        // SAFETY: as in `plan`; the views borrow slices that outlive the call.
        self.local("begin", |inst, vt, err| unsafe {
            (vt.begin)(
                inst,
                AugurF32View::from_slice(obs),
                AugurF32View::from_slice(goal),
                AugurStr::from_str(&info),
                err,
            )
        })
    }

    /// The action for step `step` into `action`, the step's extra infos into `extras`.
    pub fn act(
        &mut self,
        obs: &[f32],
        clean: &[f32],
        step: usize,
        action: &mut [f32],
        extras: &mut [f32],
    ) -> Result<(), CallError> {
        self.site.step = step as u64;
        if action.len() != self.action_dim || extras.len() != self.extras {
            return Err(self.bad(
                "act",
                format!(
                    "buffers of {} and {} values where {} and {} are needed",
                    action.len(),
                    extras.len(),
                    self.action_dim,
                    self.extras
                ),
            ));
        }
        if self.backend.is_remote() {
            let req = Frame::new(tag::DEMO_ACT).f32s(obs).f32s(clean).u64(step as u64);
            return self.remote("act", req, |f| {
                f.f32s_into(action)?;
                f.f32s_into(extras)
            });
        }
        // SAFETY: as in `plan`; the two output views are distinct, writable host buffers of the checked sizes.
        self.local("act", |inst, vt, err| unsafe {
            (vt.act)(
                inst,
                AugurF32View::from_slice(obs),
                AugurF32View::from_slice(clean),
                step as u64,
                AugurF32Mut::from_slice(action),
                AugurF32Mut::from_slice(extras),
                err,
            )
        })
    }

    /// After a step: the next observation, and whether the episode ends on it.
    pub fn observe(&mut self, next_obs: &[f32], ended: bool) -> Result<Observed, CallError> {
        let mut goal = vec![0.0f32; self.goal_dim];
        let flags = if self.backend.is_remote() {
            let req = Frame::new(tag::DEMO_OBSERVE).f32s(next_obs).u8(ended as u8);
            let g = &mut goal;
            self.remote("observe", req, |f| {
                let flags = f.u32()?;
                f.f32s_into(g)?;
                Ok(flags)
            })?
        } else {
            let mut flags = 0u32;
            let g = &mut goal;
            // SAFETY: as in `plan`; `goal` and `flags` are host-owned outputs of the right sizes.
            self.local("observe", |inst, vt, err| unsafe {
                (vt.observe)(
                    inst,
                    AugurF32View::from_slice(next_obs),
                    ended as u8,
                    AugurF32Mut::from_slice(g),
                    &mut flags,
                    err,
                )
            })?;
            flags
        };
        let new_goal = (flags & AUGUR_DEMO_NEW_GOAL != 0).then_some(goal);
        if let Some(g) = &new_goal
            && let Some(bad) = super::env::first_non_finite(g)
        {
            return Err(self.bad("observe", format!("the demonstrator's new goal is not finite: {bad}")));
        }
        Ok(Observed { new_goal, episode_over: flags & AUGUR_DEMO_EPISODE_OVER != 0 })
    }

    /// Relabels one episode of a `relabel_source` file (ABI 1.2) in place; `rewards` and
    /// `terminals` are resized to the rows and filled.
    pub fn relabel(&mut self, a: &mut RelabelArrays) -> Result<Relabelled, CallError> {
        let n = a.rows;
        a.rewards = vec![0.0; n];
        a.terminals = vec![0.0; n];
        let (kind, rows, success) = if self.backend.is_remote() {
            let req = Frame::new(tag::DEMO_RELABEL)
                .u64(n as u64)
                .f32s(&a.obs)
                .f32s(&a.next_obs)
                .f32s(&a.goals)
                .f32s(&a.extras)
                .u32(a.source_kind as u32);
            self.remote("relabel", req, |f| {
                for buf in [&mut a.obs, &mut a.next_obs, &mut a.goals, &mut a.extras, &mut a.rewards, &mut a.terminals]
                {
                    f.f32s_into(buf)?;
                }
                Ok((f.u32()?, f.u64()?, f.i32()?))
            })?
        } else {
            let Backend::Local { vt, .. } = self.backend else { unreachable!("a local instance") };
            let end = core::mem::offset_of!(AugurDemonstratorVtable, relabel) + core::mem::size_of::<usize>();
            // SAFETY: `vt` is the plugin's static vtable; its leading u32 is its size, and the `relabel` word is read
            // only when that size covers it (an ABI 1.1 table ends before it).
            let f = (vt.struct_size as usize >= end)
                .then(|| unsafe { core::ptr::addr_of!(vt.relabel).read() })
                .flatten()
                .ok_or_else(|| self.bad("relabel", "the plugin's demonstrator offers no relabel (ABI 1.2)".into()))?;
            let mut e = AugurRelabelEpisode {
                rows: n as u64,
                obs: AugurF32Mut::from_slice(&mut a.obs),
                next_obs: AugurF32Mut::from_slice(&mut a.next_obs),
                goals: AugurF32Mut::from_slice(&mut a.goals),
                extras: AugurF32Mut::from_slice(&mut a.extras),
                rewards: AugurF32Mut::from_slice(&mut a.rewards),
                terminals: AugurF32Mut::from_slice(&mut a.terminals),
                kind: a.source_kind as u32,
                rows_kept: 0,
                success: -1,
            };
            // SAFETY: as in `plan`; `e` is host-owned for the call and its six views are distinct host buffers of
            // the sizes the ABI documents.
            self.local("relabel", |inst, _, err| unsafe { f(inst, &mut e, err) })?;
            (e.kind, e.rows_kept, e.success)
        };
        if rows == 0 || rows as usize > n {
            return Err(self.bad("relabel", format!("it kept {rows} of {n} rows (must be 1..={n})")));
        }
        let success = match success {
            1 => Some(true),
            0 => Some(false),
            _ => None,
        };
        Ok(Relabelled { kind: kind as usize, rows: rows as usize, success })
    }

    /// The episode ended: its success by the demonstrator's rule, `None` for the host's.
    pub fn end_episode(&mut self) -> Result<Option<bool>, CallError> {
        let code = if self.backend.is_remote() {
            self.remote("end_episode", Frame::new(tag::DEMO_END), |f| f.i32())?
        } else {
            let mut code = -1i32;
            // SAFETY: as in `plan`; `code` is a host-owned word.
            self.local("end_episode", |inst, vt, err| unsafe { (vt.end_episode)(inst, &mut code, err) })?;
            code
        };
        Ok(match code {
            1 => Some(true),
            0 => Some(false),
            _ => None,
        })
    }
}

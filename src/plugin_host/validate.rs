//! Conformance checks for plugin factories (after Gymnasium's `check_env` and clap-validator):
//! each check is run, recorded, and never allowed to take the host down with it.

use super::demonstrator::DemonstratorInstance;
use super::env::{EnvInstance, StepOutcome};
use super::loader::{EnvFactory, ModelFactory};
use super::model::ModelInstance;
use augur_plugin::spec::{Dim, FieldSpec, ModelDescription};
use augur_plugin::{DemonstratorInfo, Rng};
use augur_plugin::{Tensor, TensorData};
use serde::{Deserialize, Serialize};
use serde_json::{Value, json};

/// The outcome of one check.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", tag = "result", content = "detail")]
pub enum Outcome {
    Pass(String),
    Fail(String),
    Skip(String),
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Check {
    pub name: String,
    pub outcome: Outcome,
}

/// All checks of one factory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FactoryReport {
    /// `env` or `model`.
    pub kind: String,
    pub id: String,
    pub checks: Vec<Check>,
}

impl FactoryReport {
    pub fn passed(&self) -> bool {
        self.checks.iter().all(|c| !matches!(c.outcome, Outcome::Fail(_)))
    }
}

/// A validator progress event, for callers that show rows as they finish (and for the parent of
/// a check process, which must know the check a crash interrupted).
pub enum RowEvent<'a> {
    Start(&'a str),
    Done(&'a Check),
}

/// Where progress events go.
pub type RowSink<'a> = Option<&'a mut dyn FnMut(RowEvent)>;

struct Recorder<'a> {
    checks: Vec<Check>,
    sink: RowSink<'a>,
}

impl Recorder<'_> {
    fn start(&mut self, name: &str) {
        if let Some(sink) = &mut self.sink {
            sink(RowEvent::Start(name));
        }
    }
    fn push(&mut self, check: Check) {
        self.checks.push(check);
        if let Some(sink) = &mut self.sink {
            sink(RowEvent::Done(self.checks.last().expect("just pushed")));
        }
    }
    fn record(&mut self, name: &str, r: Result<String, String>) -> bool {
        let ok = r.is_ok();
        let outcome = match r {
            Ok(d) => Outcome::Pass(d),
            Err(e) => Outcome::Fail(e),
        };
        self.push(Check { name: name.into(), outcome });
        ok
    }
    /// Announces the check, runs it, records its row.
    fn check(&mut self, name: &str, run: impl FnOnce() -> Result<String, String>) -> bool {
        self.start(name);
        let r = run();
        self.record(name, r)
    }
    fn skip(&mut self, name: &str, why: &str) {
        self.push(Check { name: name.into(), outcome: Outcome::Skip(why.into()) });
    }
}

const STEPS: usize = 20;
/// Training steps per phase in the model checks.
const TRAIN_STEPS: usize = 8;

fn all_finite(xs: &[f32]) -> Result<(), String> {
    match xs.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(i) => Err(format!("value [{i}] is {}", xs[i])),
    }
}

/// Deterministic actions inside the action box (unbounded sides use ±1).
fn action_sequence(env: &EnvInstance, seed: u64, n: usize) -> Vec<Vec<f32>> {
    let space = &env.spec().action;
    let mut rng = Rng::new(seed);
    (0..n)
        .map(|_| {
            (0..space.dim)
                .map(|i| {
                    let lo = if space.low(i).is_finite() { space.low(i) } else { -1.0 };
                    let hi = if space.high(i).is_finite() { space.high(i) } else { 1.0 };
                    rng.uniform(lo as f64, hi as f64) as f32
                })
                .collect()
        })
        .collect()
}

/// Resets with `seed` and plays `actions`, returning every observation and step outcome.
fn trajectory(
    env: &mut EnvInstance,
    seed: u64,
    actions: &[Vec<f32>],
) -> Result<(Vec<Vec<f32>>, Vec<StepOutcome>), String> {
    let (first, _) = env.reset(seed, &Value::Null).map_err(|e| e.to_string())?;
    let mut obs = vec![first];
    let mut outs = Vec::new();
    for a in actions {
        let mut o = vec![0.0; env.spec().observation.dim];
        let s = env.step_into(a, &mut o).map_err(|e| e.to_string())?;
        obs.push(o);
        outs.push(s);
        if s.terminated || s.truncated {
            break;
        }
    }
    Ok((obs, outs))
}

fn same_bits(a: &[Vec<f32>], b: &[Vec<f32>]) -> Option<String> {
    for (t, (x, y)) in a.iter().zip(b).enumerate() {
        for (i, (p, q)) in x.iter().zip(y).enumerate() {
            if p.to_bits() != q.to_bits() {
                return Some(format!("observation {t}[{i}]: {p} vs {q}"));
            }
        }
    }
    (a.len() != b.len()).then(|| format!("{} vs {} observations", a.len(), b.len()))
}

/// Runs every env check on `factory` (config `{}`).
pub fn validate_env(factory: &EnvFactory) -> FactoryReport {
    validate_env_streaming(factory, None)
}

/// [`validate_env`], telling `sink` as each check starts and ends.
pub fn validate_env_streaming(factory: &EnvFactory, sink: RowSink) -> FactoryReport {
    let mut r = Recorder { checks: vec![], sink };
    let id = factory.id.clone();
    let report = |r: Recorder| FactoryReport { kind: "env".into(), id: id.clone(), checks: r.checks };
    let create = || EnvInstance::create(factory, &json!({})).map_err(|e| e.to_string());

    r.start("create + spec");
    let mut env = match create() {
        Ok(e) => {
            let s = e.spec();
            r.record(
                "create + spec",
                Ok(format!(
                    "obs {}, action {}, goal {}, max_steps {}, dt {}",
                    s.observation.dim, s.action.dim, s.goal.dim, s.max_steps, s.dt
                )),
            );
            e
        }
        Err(e) => {
            r.record("create + spec", Err(e));
            return report(r);
        }
    };
    let spec = env.spec().clone();
    r.check("spec id is the factory id", || {
        if spec.id == factory.id {
            Ok(spec.id.clone())
        } else {
            Err(format!(
                "the spec says '{}', the factory is '{}' (runs and datasets record the spec id)",
                spec.id, factory.id
            ))
        }
    });

    // reset: the buffer starts as NaN, so unwritten entries show up as non-finite.
    let mut obs = vec![f32::NAN; spec.observation.dim];
    r.start("reset fills a finite observation");
    let reset = env.reset_into(0, &Value::Null, &mut obs).map_err(|e| e.to_string());
    let reset_ok = r.record(
        "reset fills a finite observation",
        reset.and_then(|info| {
            all_finite(&obs)?;
            if info.is_object() {
                Ok(format!("{} values", obs.len()))
            } else {
                Err(format!("info is not a JSON object: {info}"))
            }
        }),
    );
    if reset_ok {
        let out_of_space: Vec<usize> = (0..obs.len())
            .filter(|&i| obs[i] < spec.observation.low(i) - 1e-4 || obs[i] > spec.observation.high(i) + 1e-4)
            .collect();
        r.record(
            "observation inside its space",
            if out_of_space.is_empty() {
                Ok(String::new())
            } else {
                Err(format!("dims {out_of_space:?} are outside the declared bounds"))
            },
        );
    }

    let actions = action_sequence(&env, 7, STEPS);
    r.check("steps give finite outputs", || {
        let mut res = Ok(format!("{STEPS} steps"));
        for (t, a) in actions.iter().enumerate() {
            let out = env.step(a).map_err(|e| format!("step {t}: {e}")).and_then(|tr| {
                all_finite(&tr.observation).map_err(|e| format!("step {t}: observation {e}"))?;
                if !tr.reward.is_finite() {
                    return Err(format!("step {t}: reward is {}", tr.reward));
                }
                if !tr.info.is_object() {
                    return Err(format!("step {t}: info is not a JSON object"));
                }
                Ok(tr.terminated || tr.truncated)
            });
            match out {
                Ok(true) => {
                    res = Ok(format!("episode ended after {} steps", t + 1));
                    break;
                }
                Ok(false) => {}
                Err(e) => {
                    res = Err(e);
                    break;
                }
            }
        }
        res
    });

    r.check("same seed gives the same trajectory", || {
        create().and_then(|mut other| {
            let (a, ra) = trajectory(&mut env, 123, &actions)?;
            let (b, rb) = trajectory(&mut other, 123, &actions)?;
            let (c, _) = trajectory(&mut env, 123, &actions)?;
            if let Some(d) = same_bits(&a, &b) {
                return Err(format!("two instances differ at {d}"));
            }
            if let Some(d) = same_bits(&a, &c) {
                return Err(format!("a second reset of one instance differs at {d}"));
            }
            if ra != rb {
                return Err("rewards or termination flags differ".into());
            }
            Ok(format!("{} steps compared bit for bit", a.len() - 1))
        })
    });

    r.check("wrong-sized action is rejected", || {
        let _ = env.reset(1, &Value::Null);
        let mut o = vec![0.0; spec.observation.dim];
        let mut bad = || -> Result<String, String> {
            // Both probes are views into one buffer longer than the action, so a plugin that ignores the
            // length still reads valid memory: the check finds the bug instead of crashing the host.
            let backing = vec![0.0f32; spec.action.dim + 1];
            for len in [spec.action.dim + 1, 0] {
                let a = &backing[..len];
                // SAFETY: `o` has the observation dim; `a` starts a live buffer of action dim + 1 floats, so even
                // a plugin that reads `action dim` floats regardless of the view's length stays inside it.
                match unsafe { env.step_unchecked(a, &mut o) } {
                    Ok(_) => return Err(format!("an action of {len} values (want {}) was accepted", spec.action.dim)),
                    Err(e) if e.is_panic() => {
                        return Err(format!("an action of {len} values crashed the instance: {e}"));
                    }
                    Err(_) => {}
                }
            }
            let a = vec![0.0f32; spec.action.dim];
            env.step_into(&a, &mut o).map_err(|e| format!("after rejecting, a valid step failed: {e}"))?;
            Ok("errors, and the instance stays usable".into())
        };
        bad()
    });

    if spec.goal.dim > 0 {
        r.check("goal set/get round-trips", || {
            let g: Vec<f32> = (0..spec.goal.dim)
                .map(|i| {
                    let (lo, hi) = (spec.goal.low(i), spec.goal.high(i));
                    if lo.is_finite() && hi.is_finite() { lo + 0.25 * (hi - lo) } else { 0.25 }
                })
                .collect();
            env.set_goal(&g)
                .and_then(|()| env.goal())
                .map_err(|e| e.to_string())
                .and_then(|got| if got == g { Ok(format!("{g:?}")) } else { Err(format!("set {g:?}, got {got:?}")) })
        });
        // The rollout goal arrives as the reset option {"goal": [...]}: the env must take it.
        r.check("reset takes options.goal", || {
            env.reset(1, &Value::Null).map_err(|e| e.to_string())?;
            let g = env.goal().map_err(|e| e.to_string())?;
            env.reset(2, &Value::Null).map_err(|e| e.to_string())?;
            let other = env.goal().map_err(|e| e.to_string())?;
            env.reset(2, &json!({ "goal": g })).map_err(|e| format!("reset with {{\"goal\": {g:?}}}: {e}"))?;
            let got = env.goal().map_err(|e| e.to_string())?;
            if got == g {
                Ok(format!("{g:?}"))
            } else if got == other {
                Err(format!("the option was ignored: asked {g:?}, the goal stayed the seed's own {got:?}"))
            } else {
                Err(format!("asked {g:?}, got {got:?}"))
            }
        });
    } else {
        r.skip("goal set/get round-trips", "goal dim is 0");
        r.skip("reset takes options.goal", "goal dim is 0");
    }

    if spec.state {
        r.check("state save/restore replays exactly", || {
            (|| {
                env.reset(5, &Value::Null).map_err(|e| e.to_string())?;
                let warmup = action_sequence(&env, 11, 3);
                for a in &warmup {
                    env.step(a).map_err(|e| e.to_string())?;
                }
                let saved = env.state().map_err(|e| e.to_string())?;
                let play = |env: &mut EnvInstance| -> Result<Vec<Vec<f32>>, String> {
                    let mut out = vec![];
                    for a in &actions[..10.min(actions.len())] {
                        let t = env.step(a).map_err(|e| e.to_string())?;
                        out.push(t.observation);
                        if t.terminated || t.truncated {
                            break;
                        }
                    }
                    Ok(out)
                };
                let first = play(&mut env)?;
                env.set_state(&saved).map_err(|e| e.to_string())?;
                let second = play(&mut env)?;
                if let Some(d) = same_bits(&first, &second) {
                    return Err(format!("replay differs at {d}"));
                }
                match env.set_state(&[0xAB; 3]) {
                    Ok(()) => Err("set_state accepted 3 garbage bytes".into()),
                    Err(e) if e.is_panic() => Err(format!("garbage state crashed the instance: {e}")),
                    Err(_) => Ok(format!("{} state bytes, {} steps replayed", saved.len(), first.len())),
                }
            })()
        });
    } else {
        r.skip("state save/restore replays exactly", "the spec says the env has no state access");
    }

    r.check("batched stepping matches single steps", || {
        (|| {
            let n = 3;
            let mut batch: Vec<EnvInstance> = (0..n).map(|_| create()).collect::<Result<_, _>>()?;
            let mut single: Vec<EnvInstance> = (0..n).map(|_| create()).collect::<Result<_, _>>()?;
            for (i, (b, s)) in batch.iter_mut().zip(single.iter_mut()).enumerate() {
                b.reset(40 + i as u64, &Value::Null).map_err(|e| e.to_string())?;
                s.reset(40 + i as u64, &Value::Null).map_err(|e| e.to_string())?;
            }
            let (ad, od) = (spec.action.dim, spec.observation.dim);
            let acts: Vec<f32> = action_sequence(&batch[0], 3, n).concat();
            let mut obs_b = vec![0.0; n * od];
            let mut res_b = vec![StepOutcome::default(); n];
            EnvInstance::step_batch(&mut batch, &acts, &mut obs_b, &mut res_b).map_err(|e| e.to_string())?;
            for i in 0..n {
                let mut o = vec![0.0; od];
                let s = single[i].step_into(&acts[i * ad..(i + 1) * ad], &mut o).map_err(|e| e.to_string())?;
                if let Some(d) = same_bits(&[o], &[obs_b[i * od..(i + 1) * od].to_vec()]) {
                    return Err(format!("instance {i}: {d}"));
                }
                if s != res_b[i] {
                    return Err(format!("instance {i}: outcome {s:?} vs batched {:?}", res_b[i]));
                }
            }
            Ok(format!("{n} instances"))
        })()
    });

    if spec.render_text {
        r.check("render_text fits the requested size", || {
            (|| {
                for (cols, rows) in [(40u32, 12u32), (7, 3), (1, 1), (0, 0)] {
                    let text = env.render_text(cols, rows, &[]).map_err(|e| format!("{cols}x{rows}: {e}"))?;
                    let lines: Vec<&str> = if text.is_empty() { vec![] } else { text.split('\n').collect() };
                    if lines.len() > rows as usize {
                        return Err(format!("{cols}x{rows}: {} lines", lines.len()));
                    }
                    if let Some(l) = lines.iter().find(|l| l.chars().count() > cols as usize) {
                        return Err(format!("{cols}x{rows}: a line of {} characters", l.chars().count()));
                    }
                }
                Ok("40x12, 7x3, 1x1, 0x0".into())
            })()
        });
    } else {
        r.skip("render_text fits the requested size", "the spec says the env does not render text");
    }
    drop(env);
    const DEMO_CHECK: &str = "demonstrator plans and acts deterministically";
    match &factory.demonstrator {
        Some(_) => {
            r.check(DEMO_CHECK, || demonstrator_check(factory));
        }
        None => r.skip(DEMO_CHECK, "the env offers no demonstrator (collections use the generic fallback)"),
    }
    report(r)
}

/// Steps of the demonstrator check's episode at most.
const DEMO_STEPS: usize = 40;

/// One episode of the env's demonstrator (its default variant, env config and a fixed seed),
/// twice from fresh instances: plans within the declared kinds and options, finite actions, the
/// same actions both times.
fn demonstrator_check(factory: &EnvFactory) -> Result<String, String> {
    let offer = factory.demonstrator.clone().ok_or("no demonstrator")?;
    let variant = offer.resolve(None)?;
    let run = || -> Result<(Vec<Vec<f32>>, DemonstratorInfo), String> {
        let mut env = EnvInstance::create(factory, &offer.env_config).map_err(|e| e.to_string())?;
        let spec = env.spec().clone();
        let mut demo = DemonstratorInstance::create(factory, &variant, 7, &spec).map_err(|e| e.to_string())?;
        let info = demo.info().clone();
        let plan = demo.plan(0, 2).map_err(|e| e.to_string())?;
        if plan.kind >= info.kinds.len() {
            return Err(format!("plan kind {} but only {} kinds {:?}", plan.kind, info.kinds.len(), info.kinds));
        }
        for (key, values) in &plan.options {
            match info.reset_options.iter().find(|(k, _)| k == key) {
                Some((_, n)) if *n == values.len() => {}
                Some((_, n)) => return Err(format!("reset option '{key}' has {} values, declared {n}", values.len())),
                None => return Err(format!("reset option '{key}' is not declared in reset_options")),
            }
        }
        let (mut obs, reset_info) = env.reset(3, &plan.options_json()).map_err(|e| e.to_string())?;
        let goal = env.goal().map_err(|e| e.to_string())?;
        demo.begin(&obs, &goal, &reset_info).map_err(|e| e.to_string())?;
        let mut extras = vec![0.0; info.extra_infos.iter().map(|(_, w)| w).sum()];
        let mut actions = Vec::new();
        for step in 0..DEMO_STEPS {
            let mut a = vec![0.0; spec.action.dim];
            demo.act(&obs, &obs, step, &mut a, &mut extras).map_err(|e| format!("act at step {step}: {e}"))?;
            all_finite(&a).map_err(|e| format!("action at step {step}: {e}"))?;
            let t = env.step(&a).map_err(|e| e.to_string())?;
            let ended = t.terminated || t.truncated || step + 1 == DEMO_STEPS;
            let seen = demo.observe(&t.observation, ended).map_err(|e| format!("observe at step {step}: {e}"))?;
            actions.push(a);
            obs = t.observation;
            if ended || seen.episode_over {
                break;
            }
            if let Some(g) = seen.new_goal {
                env.set_goal(&g).map_err(|e| format!("set_goal of the demonstrator's new goal {g:?}: {e}"))?;
            }
        }
        demo.end_episode().map_err(|e| e.to_string())?;
        Ok((actions, info))
    };
    let (a, info) = run()?;
    let (b, _) = run()?;
    if let Some(d) = same_bits(&a, &b) {
        return Err(format!("the same seed gave other actions: {d}"));
    }
    Ok(format!("variant {variant}: {} steps, kinds {:?}", a.len(), info.kinds))
}

/// Dims the validator builds models with.
const MODEL_OBS: usize = 4;
const MODEL_ACT: usize = 2;
const MODEL_GOAL: usize = 2;

fn resolve_dim(d: &Dim, batch: usize, desc: &ModelDescription) -> Result<usize, String> {
    match d {
        Dim::Fixed(n) if *n >= 0 => Ok(*n as usize),
        Dim::Fixed(n) => Err(format!("negative dim {n}")),
        Dim::Symbol(s) => match s.as_str() {
            "B" | "batch" => Ok(batch),
            "observation_dim" | "obs" => Ok(desc.observation_dim),
            "action_dim" | "act" => Ok(desc.action_dim),
            "goal_dim" | "goal" => {
                Ok(desc.config.get("goal_dim").and_then(Value::as_u64).unwrap_or(MODEL_GOAL as u64) as usize)
            }
            other => desc
                .config
                .get(other)
                .and_then(Value::as_u64)
                .map(|n| n as usize)
                .ok_or_else(|| format!("dim '{other}' is neither B nor a key of the model's config")),
        },
    }
}

/// Random tensors for `fields` of a model description (batch size `batch`), for the checks and
/// for benchmarks.
pub fn synthetic_fields(
    fields: &[FieldSpec],
    batch: usize,
    desc: &ModelDescription,
    seed: u64,
) -> Result<Vec<(String, Tensor)>, String> {
    let mut rng = Rng::new(seed);
    fields
        .iter()
        .map(|f| {
            let shape: Vec<usize> = f
                .shape
                .iter()
                .map(|d| resolve_dim(d, batch, desc))
                .collect::<Result<_, _>>()
                .map_err(|e| format!("field '{}': {e}", f.name))?;
            let n: usize = shape.iter().product();
            let data = match f.dtype.as_str() {
                "f32" => TensorData::F32((0..n).map(|_| (0.5 * rng.normal()) as f32).collect()),
                "i64" => TensorData::I64((0..n).map(|i| i as i64 % 2).collect()),
                "bool" => TensorData::Bool(vec![1; n]),
                other => return Err(format!("field '{}' has unknown dtype '{other}'", f.name)),
            };
            Ok((f.name.clone(), Tensor { shape: shape.iter().map(|&d| d as i64).collect(), data }))
        })
        .collect()
}

/// Runs every model check on `factory`, built for a small synthetic env.
pub fn validate_model(factory: &ModelFactory) -> FactoryReport {
    validate_model_streaming(factory, None)
}

/// [`validate_model`], telling `sink` as each check starts and ends.
pub fn validate_model_streaming(factory: &ModelFactory, sink: RowSink) -> FactoryReport {
    let mut r = Recorder { checks: vec![], sink };
    let config = json!({ "observation_dim": MODEL_OBS, "action_dim": MODEL_ACT, "goal_dim": MODEL_GOAL });
    let create = || ModelInstance::create(factory, &config).map_err(|e| e.to_string());
    let done = |r: Recorder| FactoryReport { kind: "model".into(), id: factory.id.clone(), checks: r.checks };
    r.start("create + describe");
    let mut model = match create() {
        Ok(m) => {
            let d = m.description();
            let phases: Vec<&str> = d.phases.iter().map(|p| p.name.as_str()).collect();
            r.record("create + describe", Ok(format!("phases {phases:?}, action dim {}", d.action_dim)));
            m
        }
        Err(e) => {
            r.record("create + describe", Err(e));
            return done(r);
        }
    };
    let desc = model.description().clone();
    // Scripts create a probe with unit dims before any data exists (model(...) in rhai).
    r.check("creates with placeholder dims 1/1/1", || {
        let unit = json!({ "observation_dim": 1, "action_dim": 1, "goal_dim": 1 });
        let m = ModelInstance::create(factory, &unit).map_err(|e| e.to_string())?;
        let d = m.description();
        if (d.observation_dim, d.action_dim) != (1, 1) {
            return Err(format!("it describes dims {}/{} for a 1/1 config", d.observation_dim, d.action_dim));
        }
        Ok("observation, action and goal dims of 1".into())
    });
    // goal_dim is the env's goal where the goal is a position (Sawyer), the whole state where it is
    // a state (AntMaze's 29-D goals): a model must take either.
    r.check("takes a full-state goal (goal_dim = observation_dim)", || {
        let full = json!({ "observation_dim": MODEL_OBS, "action_dim": MODEL_ACT, "goal_dim": MODEL_OBS });
        let mut m = ModelInstance::create(factory, &full).map_err(|e| e.to_string())?;
        let d = m.description().clone();
        let ctx = synthetic_fields(&d.context, 2, &d, 5)?;
        if let Some((_, g)) = ctx.iter().find(|(n, _)| n == augur_plugin::fields::GOALS)
            && g.shape.last() != Some(&(MODEL_OBS as i64))
        {
            return Err(format!("its goals field has shape {:?} for goal_dim {MODEL_OBS}", g.shape));
        }
        let a = m.act(&ctx, 2).map_err(|e| e.to_string())?;
        all_finite(&a).map(|()| format!("goal_dim {MODEL_OBS}: {} actions", a.len()))
    });
    r.check("batch and context fields are ones the host fills", || {
        let listed = desc.phases.iter().flat_map(|p| p.fields.iter().map(move |f| (p.name.as_str(), f)));
        let listed = listed.chain(desc.context.iter().map(|f| ("act/predict context", f)));
        let mut names = Vec::new();
        for (what, f) in listed {
            if !augur_plugin::fields::ALL.contains(&f.name.as_str()) {
                return Err(format!(
                    "{what} asks for field '{}', which the host does not know (it fills: {})",
                    f.name,
                    augur_plugin::fields::ALL.join(", ")
                ));
            }
            if !names.contains(&f.name.as_str()) {
                names.push(f.name.as_str());
            }
        }
        Ok(names.join(", "))
    });
    for phase in &desc.phases {
        // Several steps, so a model that fails only after its first updates does not pass.
        r.check(&format!("{TRAIN_STEPS} train_steps of '{}' give finite losses", phase.name), || {
            let batch = synthetic_fields(&phase.fields, 8, &desc, 1)?;
            let mut losses = Vec::new();
            for step in 1..=TRAIN_STEPS {
                let metrics = model.train_step(&phase.name, &batch).map_err(|e| format!("step {step}: {e}"))?;
                match metrics.iter().find(|(n, _)| n == "loss") {
                    Some((_, v)) if v.is_finite() => losses.push(*v),
                    Some((_, v)) => return Err(format!("step {step}: loss is {v}")),
                    None => return Err(format!("step {step}: no 'loss' metric reported")),
                }
            }
            Ok(format!("loss {:.4} → {:.4}", losses[0], losses[losses.len() - 1]))
        });
    }
    let context = synthetic_fields(&desc.context, 3, &desc, 2);
    r.check("act gives N × action_dim finite actions", || {
        context.clone().and_then(|ctx| {
            let a = model.act(&ctx, 3).map_err(|e| e.to_string())?;
            all_finite(&a).map(|()| format!("{} values", a.len()))
        })
    });
    r.check("predict gives finite tensors", || {
        context.clone().and_then(|ctx| {
            let out = model.predict(&ctx).map_err(|e| e.to_string())?;
            for (name, t) in &out {
                if let Some(v) = t.as_f32() {
                    all_finite(v).map_err(|e| format!("'{name}': {e}"))?;
                }
            }
            let names: Vec<&str> = out.iter().map(|(n, _)| n.as_str()).collect();
            Ok(format!("{names:?}"))
        })
    });
    r.check("save → checkpoint → load reproduces actions", || {
        context.clone().and_then(|ctx| {
            let before = model.act(&ctx, 3).map_err(|e| e.to_string())?;
            let bytes = model.save().map_err(|e| e.to_string())?;
            // Checkpoints embed the stream, so it must be safetensors.
            crate::checkpoint::check_safetensors(&bytes)
                .map_err(|e| format!("save must write a safetensors stream (checkpoints embed it): {e}"))?;
            // Loading gets the stream as a checkpoint file holds it: augur's header added to
            // `__metadata__` (so the plugin must find its tensors by name, not by header bytes).
            let header =
                crate::checkpoint::CheckpointHeader::for_model(model.description(), &factory.version, "validate");
            let wrapped = crate::checkpoint::wrap(&bytes, &header)
                .map_err(|e| format!("the save stream cannot be embedded in a checkpoint: {e}"))?;
            for (what, stream) in [("its own stream", &bytes), ("the checkpoint's stream", &wrapped)] {
                let mut fresh = create()?;
                fresh.load(stream).map_err(|e| format!("load of {what}: {e}"))?;
                let after = fresh.act(&ctx, 3).map_err(|e| e.to_string())?;
                if !before.iter().zip(&after).all(|(a, b)| a.to_bits() == b.to_bits()) {
                    return Err(format!("after load of {what}, actions {before:?} became {after:?}"));
                }
            }
            Ok(format!("{} bytes; also from a checkpoint ({} bytes)", bytes.len(), wrapped.len()))
        })
    });
    r.check("bad input is rejected", || {
        let unknown = model.train_step("no-such-phase", &[]);
        let missing = model.act(&[], 3);
        match (unknown, missing) {
            (Ok(_), _) => Err("an unknown phase was accepted".into()),
            (_, Ok(_)) => Err("act without its context fields was accepted".into()),
            (Err(e), _) | (_, Err(e)) if e.is_panic() => Err(format!("bad input crashed the instance: {e}")),
            _ => Ok("unknown phase and missing fields give errors".into()),
        }
    });
    done(r)
}

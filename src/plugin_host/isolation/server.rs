//! The child side of isolation (`augur plugin-server`): loads one plugin file in-process and
//! serves its instances over a Unix socket, one thread per connection. If the plugin crashes,
//! only this process dies; the host sees the connection close and reports the fault.

use super::client::{ANSWER_OK, ANSWER_STATUS};
use super::wire::{Fields, Frame, recv};
use crate::plugin_host::{CallError, DemonstratorInstance, EnvInstance, ModelInstance, PluginLibrary, load_plugin};
use augur_plugin::abi::{AugurOverlayKind, AugurOverlayPoint, AugurStatus};
use serde::{Deserialize, Serialize};
use std::io::{BufReader, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::Path;
use std::process::ExitCode;
use std::sync::Arc;

/// Request tags. Env and model requests never mix on one connection.
pub(crate) mod tag {
    pub const CREATE: u8 = 1;
    pub const RESET: u8 = 10;
    pub const STEP: u8 = 11;
    pub const SET_GOAL: u8 = 12;
    pub const GET_GOAL: u8 = 13;
    pub const GET_STATE: u8 = 14;
    pub const SET_STATE: u8 = 15;
    pub const RENDER_TEXT: u8 = 16;
    pub const TRAIN_STEP: u8 = 20;
    pub const ACT: u8 = 21;
    pub const PREDICT: u8 = 22;
    pub const SAVE: u8 = 23;
    pub const LOAD: u8 = 24;
    pub const DEMO_PLAN: u8 = 30;
    pub const DEMO_BEGIN: u8 = 31;
    pub const DEMO_ACT: u8 = 32;
    pub const DEMO_OBSERVE: u8 = 33;
    pub const DEMO_END: u8 = 34;
    pub const DEMO_RELABEL: u8 = 35;
}

/// What a plugin file offers, as `--describe` prints it.
#[derive(Serialize, Deserialize, Debug, Clone)]
pub struct PluginSummary {
    pub name: String,
    pub version: String,
    pub abi: (u16, u16),
    pub envs: Vec<FactorySummary>,
    pub models: Vec<FactorySummary>,
}

#[derive(Serialize, Deserialize, Debug, Clone)]
pub struct FactorySummary {
    pub id: String,
    pub version: String,
    pub description: String,
    /// Env factories of ABI 1.1 plugins: the demonstrator they offer.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub demonstrator: Option<augur_plugin::DemonstratorOffer>,
}

/// `augur plugin-server --describe FILE`: prints the plugin's summary as JSON, or `error: …`.
pub fn describe(plugin: &Path) -> ExitCode {
    match load_plugin(plugin) {
        Ok(lib) => {
            let f = |id: &str, version: &str, description: &str, demonstrator: &Option<_>| FactorySummary {
                id: id.into(),
                version: version.into(),
                description: description.into(),
                demonstrator: demonstrator.clone(),
            };
            let summary = PluginSummary {
                name: lib.name.clone(),
                version: lib.version.clone(),
                abi: lib.abi,
                envs: lib.envs.iter().map(|e| f(&e.id, &e.version, &e.description, &e.demonstrator)).collect(),
                models: lib.models.iter().map(|m| f(&m.id, &m.version, &m.description, &None)).collect(),
            };
            // On a line of its own, after anything the plugin printed while loading.
            println!("\n{}", serde_json::to_string(&summary).expect("a summary serialises"));
            ExitCode::SUCCESS
        }
        Err(e) => {
            println!("\nerror: {e}");
            ExitCode::from(3)
        }
    }
}

/// `augur plugin-server --socket PATH FILE`: serves until the host closes our stdin.
pub fn serve(plugin: &Path, socket: &Path) -> ExitCode {
    // No PR_SET_PDEATHSIG: it fires when the spawning *thread* ends, which in the host may be a
    // short-lived worker. The host's end of our stdin closes only when the host process dies.
    let lib = match load_plugin(plugin) {
        Ok(lib) => Arc::new(lib),
        Err(e) => {
            println!("\nerror: {e}");
            return ExitCode::from(3);
        }
    };
    let _ = std::fs::remove_file(socket);
    let listener = match UnixListener::bind(socket) {
        Ok(l) => l,
        Err(e) => {
            println!("\nerror: cannot listen on {}: {e}", socket.display());
            return ExitCode::from(3);
        }
    };
    println!("ready");
    let _ = std::io::stdout().flush();
    // From here on stdout is not read by the host: send what the plugin prints there to stderr,
    // which the host drains (and shows or keeps), so a chatty plugin never blocks on a full pipe.
    // SAFETY: dup2 on the process's own standard descriptors.
    unsafe { libc::dup2(libc::STDERR_FILENO, libc::STDOUT_FILENO) };
    // The host holds our stdin open; when it goes (the host exited or died), so do we.
    let socket_owned = socket.to_path_buf();
    std::thread::spawn(move || {
        let mut sink = Vec::new();
        let _ = std::io::Read::read_to_end(&mut std::io::stdin(), &mut sink);
        let _ = std::fs::remove_file(&socket_owned);
        std::process::exit(0);
    });
    for stream in listener.incoming() {
        let Ok(stream) = stream else { continue };
        let lib = lib.clone();
        std::thread::spawn(move || connection(&lib, stream));
    }
    ExitCode::SUCCESS
}

enum Instance {
    Env(EnvInstance),
    Model(ModelInstance),
    Demonstrator(Box<DemonstratorInstance>),
}

fn answer_error(out: &mut UnixStream, e: &CallError) -> std::io::Result<()> {
    Frame::new(ANSWER_STATUS).i32(e.status.0).str(&e.message).send(out)
}

fn protocol_error(out: &mut UnixStream, message: String) -> std::io::Result<()> {
    Frame::new(ANSWER_STATUS).i32(AugurStatus::INVALID_ARGUMENT.0).str(&message).send(out)
}

/// Serves one instance: `create` first, then its calls, until the host hangs up.
fn connection(lib: &PluginLibrary, stream: UnixStream) {
    let Ok(mut out) = stream.try_clone() else { return };
    let mut input = BufReader::with_capacity(64 * 1024, stream);
    let mut buf = Vec::new();
    let mut instance: Option<Instance> = None;
    while recv(&mut input, &mut buf).is_ok() {
        let mut f = Fields::new(&buf);
        let sent = match (f.u8(), instance.as_mut()) {
            (Ok(tag::CREATE), None) => match create(lib, &mut f) {
                Ok((inst, description)) => {
                    instance = Some(inst);
                    Frame::new(ANSWER_OK).str(&description).send(&mut out)
                }
                Err(Ok(e)) => answer_error(&mut out, &e),
                Err(Err(m)) => protocol_error(&mut out, m),
            },
            (Ok(t), Some(Instance::Env(env))) => match env_call(env, t, &mut f) {
                Ok(Ok(answer)) => answer.send(&mut out),
                Ok(Err(e)) => answer_error(&mut out, &e),
                Err(m) => protocol_error(&mut out, m),
            },
            (Ok(t), Some(Instance::Model(model))) => match model_call(model, t, &mut f) {
                Ok(Ok(answer)) => answer.send(&mut out),
                Ok(Err(e)) => answer_error(&mut out, &e),
                Err(m) => protocol_error(&mut out, m),
            },
            (Ok(t), Some(Instance::Demonstrator(demo))) => match demonstrator_call(demo, t, &mut f) {
                Ok(Ok(answer)) => answer.send(&mut out),
                Ok(Err(e)) => answer_error(&mut out, &e),
                Err(m) => protocol_error(&mut out, m),
            },
            (t, _) => protocol_error(&mut out, format!("unexpected request {t:?}")),
        };
        if sent.is_err() {
            break;
        }
    }
}

type Created = Result<(Instance, String), Result<CallError, String>>;

fn create(lib: &PluginLibrary, f: &mut Fields) -> Created {
    let kind = f.u8().map_err(Err)?;
    let id = f.str().map_err(Err)?;
    let config: serde_json::Value = serde_json::from_str(&f.str().map_err(Err)?).map_err(|e| Err(e.to_string()))?;
    if kind == 2 {
        let factory = lib.envs.iter().find(|e| e.id == id).ok_or_else(|| Err(format!("no env factory '{id}'")))?;
        let demo = DemonstratorInstance::create_from(factory, &config).map_err(Ok)?;
        let info = serde_json::to_string(demo.info()).expect("an info serialises");
        return Ok((Instance::Demonstrator(Box::new(demo)), info));
    }
    if kind == 0 {
        let factory = lib.envs.iter().find(|e| e.id == id).ok_or_else(|| Err(format!("no env factory '{id}'")))?;
        let env = EnvInstance::create(factory, &config).map_err(Ok)?;
        let spec = serde_json::to_string(env.spec()).expect("a spec serialises");
        Ok((Instance::Env(env), spec))
    } else {
        let factory = lib.models.iter().find(|m| m.id == id).ok_or_else(|| Err(format!("no model factory '{id}'")))?;
        let model = ModelInstance::create(factory, &config).map_err(Ok)?;
        let description = serde_json::to_string(model.description()).expect("a description serialises");
        Ok((Instance::Model(model), description))
    }
}

/// Runs one env request. The outer `Err` is a malformed request, the inner one the plugin's.
fn env_call(env: &mut EnvInstance, t: u8, f: &mut Fields) -> Result<Result<Frame, CallError>, String> {
    let ok = || Frame::new(ANSWER_OK);
    Ok(match t {
        tag::RESET => {
            let seed = f.u64()?;
            let options = f.str()?;
            let options: serde_json::Value = if options.is_empty() {
                serde_json::Value::Null
            } else {
                serde_json::from_str(&options).map_err(|e| e.to_string())?
            };
            let mut obs = vec![0.0; env.spec().observation.dim];
            env.reset_into(seed, &options, &mut obs).map(|info| ok().f32s(&obs).str(&info.to_string()))
        }
        tag::STEP => {
            let action = f.f32s()?;
            let obs_len = f.u64()? as usize;
            let want_info = f.u8()? != 0;
            let unchecked = f.u8()? != 0;
            if obs_len > 1 << 24 {
                return Err(format!("observation buffer of {obs_len} values"));
            }
            let mut obs = vec![0.0; obs_len];
            let r = if unchecked {
                // SAFETY: `obs` is a valid buffer of `obs_len` values; the unchecked path exists for the validator's
                // probes of the plugin's own size checks, as in-process.
                unsafe { env.step_unchecked(&action, &mut obs) }
            } else {
                env.step_into(&action, &mut obs)
            };
            r.map(|s| {
                let info =
                    if want_info { String::from_utf8_lossy(env.last_info_raw()).into_owned() } else { String::new() };
                ok().f32s(&obs).f64(s.reward).u8(s.terminated as u8).u8(s.truncated as u8).str(&info)
            })
        }
        tag::SET_GOAL => env.set_goal(&f.f32s()?).map(|()| ok()),
        tag::GET_GOAL => env.goal().map(|g| ok().f32s(&g)),
        tag::GET_STATE => env.state().map(|s| ok().bytes(&s)),
        tag::SET_STATE => env.set_state(f.bytes()?).map(|()| ok()),
        tag::RENDER_TEXT => {
            let (cols, rows, n) = (f.u32()?, f.u32()?, f.u32()? as usize);
            let mut overlay = Vec::with_capacity(n.min(4096));
            for _ in 0..n {
                let (x, y, z, kind) = (f.f64()? as f32, f.f64()? as f32, f.f64()? as f32, f.u32()?);
                overlay.push(AugurOverlayPoint { x, y, z, kind: AugurOverlayKind(kind) });
            }
            env.render_text(cols, rows, &overlay).map(|s| ok().str(&s))
        }
        other => return Err(format!("request {other} is not an env request")),
    })
}

fn demonstrator_call(
    demo: &mut DemonstratorInstance,
    t: u8,
    f: &mut Fields,
) -> Result<Result<Frame, CallError>, String> {
    let ok = || Frame::new(ANSWER_OK);
    Ok(match t {
        tag::DEMO_PLAN => {
            let (index, planned) = (f.u64()? as usize, f.u64()? as usize);
            demo.plan(index, planned).map(|p| ok().str(&serde_json::to_string(&p).expect("a plan serialises")))
        }
        tag::DEMO_BEGIN => {
            let (obs, goal, info) = (f.f32s()?, f.f32s()?, f.str()?);
            let info: serde_json::Value = serde_json::from_str(&info).map_err(|e| e.to_string())?;
            demo.begin(&obs, &goal, &info).map(|()| ok())
        }
        tag::DEMO_ACT => {
            let (obs, clean, step) = (f.f32s()?, f.f32s()?, f.u64()? as usize);
            let (ad, ed) = demo.buffer_sizes();
            let (mut action, mut extras) = (vec![0.0; ad], vec![0.0; ed]);
            demo.act(&obs, &clean, step, &mut action, &mut extras).map(|()| ok().f32s(&action).f32s(&extras))
        }
        tag::DEMO_OBSERVE => {
            let (obs, ended) = (f.f32s()?, f.u8()? != 0);
            let goal_dim = demo.goal_dim();
            demo.observe(&obs, ended).map(|o| {
                let flags = o.new_goal.is_some() as u32 * augur_plugin::abi::AUGUR_DEMO_NEW_GOAL
                    + o.episode_over as u32 * augur_plugin::abi::AUGUR_DEMO_EPISODE_OVER;
                ok().u32(flags).f32s(&o.new_goal.unwrap_or_else(|| vec![0.0; goal_dim]))
            })
        }
        tag::DEMO_END => demo.end_episode().map(|s| ok().i32(s.map_or(-1, |b| b as i32))),
        tag::DEMO_RELABEL => {
            let rows = f.u64()? as usize;
            let (obs, next_obs, goals, extras) = (f.f32s()?, f.f32s()?, f.f32s()?, f.f32s()?);
            let source_kind = f.u32()? as usize;
            let mut a = super::super::demonstrator::RelabelArrays {
                rows,
                obs,
                next_obs,
                goals,
                extras,
                source_kind,
                ..Default::default()
            };
            demo.relabel(&mut a).map(|r| {
                ok().f32s(&a.obs)
                    .f32s(&a.next_obs)
                    .f32s(&a.goals)
                    .f32s(&a.extras)
                    .f32s(&a.rewards)
                    .f32s(&a.terminals)
                    .u32(r.kind as u32)
                    .u64(r.rows as u64)
                    .i32(r.success.map_or(-1, |b| b as i32))
            })
        }
        other => return Err(format!("request {other} is not a demonstrator request")),
    })
}

thread_local! {
    /// Whether this connection's thread has run a train step (and so was lowered in priority).
    static TRAINING_THREAD: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

fn model_call(model: &mut ModelInstance, t: u8, f: &mut Fields) -> Result<Result<Frame, CallError>, String> {
    let ok = || Frame::new(ANSWER_OK);
    Ok(match t {
        tag::TRAIN_STEP => {
            // This connection's thread serves a training instance from now on: as the host's job
            // thread, it yields to interactive work (once; the priority cannot be raised back).
            if !TRAINING_THREAD.with(|t| t.replace(true)) {
                crate::priority::lower_for_training();
            }
            let phase = f.str()?;
            let batch = f.tensors()?;
            model.train_step(&phase, &batch).map(|metrics| {
                let mut a = ok().u32(metrics.len() as u32);
                for (name, v) in &metrics {
                    a = a.str(name).f64(*v);
                }
                a
            })
        }
        tag::ACT => {
            let context = f.tensors()?;
            let n = f.u64()? as usize;
            model.act(&context, n).map(|a| ok().f32s(&a))
        }
        tag::PREDICT => model.predict(&f.tensors()?).map(|ts| ok().tensors(&ts)),
        tag::SAVE => model.save().map(|b| ok().bytes(&b)),
        tag::LOAD => model.load(f.bytes()?).map(|()| ok()),
        other => return Err(format!("request {other} is not a model request")),
    })
}

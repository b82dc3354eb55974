//! `show(x)`: puts a scripted value on the workbench panes. A model is stepped in the Rollout
//! pane and watched in Predictions (a job training it streams its weights there); a dataset, a
//! mask or a goal sampler becomes what the train key (`t`) uses; a job is selected in the
//! Training pane; mask patterns are drawn as the encoder sees them. In a headless run there are
//! no panes: mask patterns are printed, anything else says so.

use super::api::{Ds, Env, Host, Model, Rollout};
use super::convert::*;
use super::goals::GoalSampler;
use super::jobs::{self, JobRef};
use super::masks::Mask;
use crate::core::WorkbenchCmd;
use crate::core::command::{GoalChoice, MaskChoice, MirrorStep, ShownModel};
use crate::data::Rng;
use rhai::{Array, Dynamic, Engine, NativeCallContext};
use std::rc::Rc;
use std::sync::Arc;

/// The k a mask is previewed and pooled for when no model was shown: the workbench PCDT's.
const DEFAULT_K: usize = 3;
/// Windows drawn in a mask preview.
const PREVIEW_ROWS: usize = 8;

fn model_cmd(host: &Host, m: &Model) -> RR<ShownModel> {
    let mut mo = m.0.borrow_mut();
    jobs::reap(host, &mut mo);
    let desc = mo.description().cloned().ok_or_else(|| {
        format!("show: model '{}' has no dims yet; train it (start/train) or load a checkpoint first", mo.id)
    })?;
    let trained = mo.trained;
    let weights = match mo.inst.as_mut() {
        Some(i) if trained => Some(i.save().map_err(|e| e.to_string())?),
        _ => None,
    };
    let k = Some(desc.context_length());
    host.shown_k.set(k);
    Ok(ShownModel {
        uid: mo.uid,
        plugin_id: mo.id.clone(),
        config: desc.config.clone(),
        normalization: if weights.is_some() { mo.normalization.clone() } else { None },
        weights,
        step: mo.step,
        env_id: mo.env_id.clone(),
        mask: mo.pending.as_ref().map(|p| p.run_mask.clone()).unwrap_or(mo.mask.clone()),
        goal: mo.pending.as_ref().map(|p| Some(p.goal.clone())).unwrap_or(mo.goal.clone()),
        label: format!("{} {}", mo.id, mo.summary().split_once(' ').map(|x| x.1).unwrap_or("")),
        template: mo.template.clone(),
    })
}

/// Puts a script rollout on the panes: its env, model, seed and goal, the steps it has taken
/// replayed, and from now on every `ro.step()` mirrored there.
pub(crate) fn mirror_rollout(host: &Host, r: &Rollout) -> RR<()> {
    let Some(panes) = &host.panes else { return Ok(()) };
    let mut ro = r.0.borrow_mut();
    let shown = model_cmd(host, &ro.model)?;
    host.shown_model.set(Some(shown.uid));
    panes(WorkbenchCmd::Env(ro.env.0.borrow().id.clone()));
    panes(WorkbenchCmd::ShowModel(Box::new(shown)));
    panes(WorkbenchCmd::Reset(Some(ro.seed)));
    panes(WorkbenchCmd::Goal(ro.env_goal.clone()));
    let n = ro.actions.len();
    let saves_state = ro.env.0.borrow().inst.spec().state;
    for (i, a) in ro.actions.iter().enumerate() {
        // The last replayed step also carries the env's state, so the pane lands exactly here.
        let state = if i + 1 == n && saves_state { ro.env.0.borrow_mut().inst.state().ok() } else { None };
        let observation = if i + 1 == n { ro.env.0.borrow().obs.clone() } else { Vec::new() };
        panes(WorkbenchCmd::Mirror(Box::new(MirrorStep { action: a.clone(), state, observation })));
    }
    ro.mirrored = true;
    Ok(())
}

fn mask_cmd(host: &Host, ctx: &NativeCallContext, m: &Mask) -> RR<MaskChoice> {
    let k = host.shown_k.get().unwrap_or(DEFAULT_K);
    let plain = m.0.plain(ctx, k, host.mask_pool, 0)?;
    let mut g = plain.build();
    let mut rng = Rng::new(0);
    let valid = vec![true; k];
    g.begin_batch(PREVIEW_ROWS, &mut rng);
    let preview = (0..PREVIEW_ROWS).map(|_| g.sample(k, &valid, &mut rng)).collect();
    let label = m.0.label();
    let pool_k = plain.pool_k();
    let name = label.clone();
    let build = Arc::new(move |want: usize, _seed: u64| match pool_k {
        Some(have) if have != want => Err(format!(
            "the mask {name} was sampled for k = {have}; the model has k = {want} (show the model, then the mask)"
        )),
        _ => Ok(plain.build()),
    });
    Ok(MaskChoice { label, k: pool_k, build, preview })
}

fn goal_cmd(host: &Host, g: &GoalSampler) -> GoalChoice {
    match g {
        GoalSampler::Builtin(strategy) => GoalChoice::Builtin { label: g.describe(), strategy: strategy.clone() },
        GoalSampler::Script(f) => {
            let (_, build) = host.goal_server(f.clone(), 0);
            GoalChoice::Script { label: g.describe(), build }
        }
    }
}

/// Rows of `preview_mask(...)` (strings of `#` kept and `.` hidden) as patterns.
fn preview_rows(a: &Array) -> Option<Vec<Vec<bool>>> {
    a.iter()
        .map(|r| {
            let s = r.clone().into_string().ok()?;
            s.chars().map(|c| matches!(c, '#' | '.').then_some(c == '#')).collect::<Option<Vec<bool>>>()
        })
        .collect()
}

fn print_rows(host: &Host, label: &str, rows: &[Vec<bool>]) {
    host.say(&format!("{label} (# kept, . hidden):"));
    for r in rows {
        host.say(&r.iter().map(|&b| if b { '#' } else { '.' }).collect::<String>());
    }
}

fn show(host: &Host, ctx: &NativeCallContext, x: Dynamic) -> RR<String> {
    let mut cmds = Vec::new();
    let what;
    if let Some(m) = x.clone().try_cast::<Model>() {
        let shown = model_cmd(host, &m)?;
        host.shown_model.set(Some(shown.uid));
        what = format!("showing {}", shown.label);
        cmds.push(WorkbenchCmd::ShowModel(Box::new(shown)));
    } else if let Some(r) = x.clone().try_cast::<Rollout>() {
        let ro = r.0.borrow();
        what = format!(
            "showing the rollout of {} on seed {} at t = {}",
            ro.model.0.borrow().id,
            ro.seed,
            ro.actions.len()
        );
        drop(ro);
        if host.panes.is_some() {
            mirror_rollout(host, &r)?;
            return Ok(what);
        }
    } else if let Some(d) = x.clone().try_cast::<Ds>() {
        what = format!("t trains on {}", d.0.name);
        cmds.push(WorkbenchCmd::UseDataset { label: d.0.name.clone(), path: d.0.path.clone(), data: d.0.ds.clone() });
    } else if let Some(m) = x.clone().try_cast::<Mask>() {
        let choice = mask_cmd(host, ctx, &m)?;
        if host.panes.is_none() {
            print_rows(host, &choice.label, &choice.preview);
        }
        what = format!("t trains with {}", choice.label);
        cmds.push(WorkbenchCmd::UseMask(choice));
    } else if let Some(g) = x.clone().try_cast::<GoalSampler>() {
        let choice = goal_cmd(host, &g);
        what = format!("t trains with goal sampler {}", choice.label());
        cmds.push(WorkbenchCmd::UseGoal(choice));
    } else if let Some(e) = x.clone().try_cast::<Env>() {
        let id = e.0.borrow().id.clone();
        what = format!("showing {id}");
        cmds.push(WorkbenchCmd::Env(id));
    } else if let Some(j) = x.clone().try_cast::<JobRef>() {
        what = format!("the Training pane shows job {}", j.0.job.id);
        cmds.push(WorkbenchCmd::SelectJob(j.0.job.id));
    } else if let Some(rows) = x.clone().into_array().ok().as_ref().and_then(preview_rows) {
        if host.panes.is_none() {
            print_rows(host, "mask preview", &rows);
        }
        what = "mask preview".into();
        cmds.push(WorkbenchCmd::PreviewMask { label: "preview_mask".into(), rows });
    } else {
        return fail(format!(
            "show takes a model, rollout, dataset, mask, goal sampler, env, job or preview_mask(...) rows; got {}",
            x.type_name()
        ));
    }
    match &host.panes {
        Some(panes) => {
            for c in cmds {
                panes(c);
            }
            Ok(what)
        }
        None => {
            if !matches!(cmds.first(), Some(WorkbenchCmd::UseMask(_) | WorkbenchCmd::PreviewMask { .. })) {
                host.say("show: no workbench panes in a headless run (run `augur` for the workbench)");
            }
            Ok(what)
        }
    }
}

pub(crate) fn register(engine: &mut Engine, host: Rc<Host>) {
    let h = host;
    engine.register_fn("show", move |ctx: NativeCallContext, x: Dynamic| show(&h, &ctx, x));
}

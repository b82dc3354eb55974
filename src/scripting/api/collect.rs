//! `collect(env_id, opts)`: the env's scripted demonstrator (or the generic fallback) into a D4RL file.

use super::dataset::{Ds, DsObj};
use super::host::Host;
use super::options::opt_bool;
use crate::data::LoadOptions;
use crate::runs::progress::Progress;
use crate::scripting::convert::*;
use rhai::{Engine, Map};
use std::cell::RefCell;
use std::path::PathBuf;
use std::rc::Rc;
use std::sync::Arc;

pub const COLLECT_OPTS: &[&str] = &["episodes", "steps", "seed", "variant", "out", "force", "quiet"];

/// `collect(env_id, #{ out, episodes | steps, seed, variant, force, quiet })`: runs the env's
/// scripted demonstrator (as `augur collect`), writes `out` in the D4RL layout and returns it loaded.
pub(crate) fn do_collect(host: &Host, env_id: &str, opts: Map) -> RR<Ds> {
    use crate::collect::{self, Amount, CollectOptions};
    check_keys("collect", &opts, COLLECT_OPTS)?;
    let out = PathBuf::from(want_str(
        "out",
        opts.get("out")
            .ok_or("collect needs an output file, e.g. collect(\"sawyer-reach-v0\", #{ out: \"sawyer.hdf5\" })")?,
    )?);
    let count = |key: &str| -> RR<Option<usize>> {
        match opts.get(key).map(|v| want_u64(key, v)).transpose()? {
            Some(0) => fail(format!("collect: '{key}' must be at least 1")),
            n => Ok(n.map(|n| n as usize)),
        }
    };
    let amount = match (count("episodes")?, count("steps")?) {
        (Some(_), Some(_)) => return fail("give collect either episodes or steps, not both"),
        (Some(n), None) => Amount::Episodes(n),
        (None, Some(n)) => Amount::Steps(n),
        (None, None) => Amount::Default,
    };
    let seed = opts.get("seed").map(|s| want_u64("seed", s)).transpose()?.unwrap_or(0);
    let variant = opts.get("variant").map(|v| want_str("variant", v)).transpose()?;
    let quiet = opt_bool(&opts, "quiet")?;
    if out.exists() && !opt_bool(&opts, "force")? {
        return fail(format!("{} already exists (pass force: true to overwrite it)", out.display()));
    }
    collect::check_writable(&out, true).map_err(|e| e.to_string())?;
    let factory = host.registry.env(env_id)?;
    if collect::uses_generic(factory) && !quiet {
        host.say(&format!("{env_id} offers no demonstrator of its own: collecting with the generic fallback"));
    }
    let collect::Setup { mut env, mut demonstrator } =
        collect::setup(factory, variant.as_deref(), seed).map_err(|e| format!("{e:#}"))?;
    let label = format!("collect {env_id}");
    let mut on_progress = |p: &collect::Progress| {
        let (done, total) = match p.planned_transitions {
            Some(n) => (p.transitions as u64, n as u64),
            None => (p.episodes as u64, p.planned_episodes as u64),
        };
        host.report(
            quiet,
            &Progress {
                label: label.clone(),
                done,
                total,
                elapsed: p.elapsed,
                metrics: vec![],
                finished: done >= total,
            },
        );
    };
    let options = CollectOptions { amount, seed, ..Default::default() };
    let collection =
        collect::collect(&mut env, demonstrator.as_mut(), &options, &mut on_progress).map_err(|e| format!("{e:#}"))?;
    if host.cancelled() {
        return fail("collect cancelled");
    }
    collect::write(&out, &collection).map_err(|e| format!("{e:#}"))?;
    if !quiet {
        host.say(&format!(
            "collect {env_id}: {} episodes, {} transitions (variant {}, seed {seed}) in {:.1} s -> {}",
            collection.episodes.len(),
            collection.dataset.len(),
            collection.variant,
            collection.elapsed.as_secs_f64(),
            out.display()
        ));
    }
    let ds = crate::data::load(&out, &LoadOptions::for_env(env_id)).map_err(|e| e.to_string())?;
    let name = out.file_name().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default();
    let name = name.strip_suffix(".hdf5").unwrap_or(&name).to_string();
    Ok(Ds(Rc::new(DsObj {
        ds: Arc::new(ds),
        path: out,
        name,
        env_id: RefCell::new(Some(env_id.to_string())),
        hash: RefCell::new(None),
    })))
}

pub(crate) fn register_collect(engine: &mut Engine, host: Rc<Host>) {
    let h = host.clone();
    engine.register_fn("collect", move |env_id: &str, opts: Map| do_collect(&h, env_id, opts));
}

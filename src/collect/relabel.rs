//! A collection made from another without simulating (ABI 1.2 `relabel`): D4RL's kitchen
//! partial and mixed are one set of teleoperated demonstrations labelled for two target sets
//! (D4RL, arXiv:2004.07219, §5), and a demonstrator whose info names a `relabel_source` makes
//! its variant the same way, from a file `augur collect` wrote for that source.
//!
//! The host reads each episode of the source file, lends its observations, goals and the
//! demonstrator's extra infos to the plugin's `relabel`, which rewrites them for its own env id
//! and says the rewards, terminals, episode kind and where its env would have ended the episode.
//! Actions, reset seeds, options and noise are the source's, so the result replays in this
//! variant's env (`augur dataset verify`) like a collection of its own.

use super::{Collection, Demonstrator, EpisodeSummary, Progress, finish};
use crate::data::{Dataset, DatasetBuilder};
use crate::plugin_host::RelabelArrays;
use anyhow::{Context, Result, bail};
use augur_plugin::EnvSpec;
use serde_json::{Value, json};
use std::time::Instant;

/// Infos the relabelling rewrites or the host writes itself; every other info is copied.
const REWRITTEN: &[&str] = &["goal", "next_observations", "episode_kind"];

/// `source` (a file of `demo`'s `relabel_source`) relabelled as `demo`'s variant in an env of
/// `spec`. `progress` is called after every episode.
pub fn relabel(
    source: &Dataset,
    spec: &EnvSpec,
    demo: &mut dyn Demonstrator,
    progress: &mut dyn FnMut(&Progress),
) -> Result<Collection> {
    let info = demo.info().clone();
    let Some(want) = info.relabel_source.clone() else {
        bail!("the {} demonstrator ({}) relabels no other collection", spec.id, info.variant)
    };
    let from = source.source.display();
    let env_id = source.metadata["env_id"].as_str().unwrap_or("");
    let meta = &source.metadata["collection"];
    let variant = meta["variant"].as_str().unwrap_or("");
    if env_id != want.env_id || variant != want.variant {
        bail!(
            "{from} holds {} ({}); {} ({}) is made from a file `augur collect {}` wrote (variant {})",
            if env_id.is_empty() { "no augur collection" } else { env_id },
            if variant.is_empty() { "no variant" } else { variant },
            spec.id,
            info.variant,
            want.env_id,
            want.variant
        );
    }
    if info.relabel.is_some() || !meta["relabel"].is_null() {
        bail!("{from}: relabelling files whose rewards follow a relabel rule is not supported");
    }
    let (od, ad, gd) = (spec.observation.dim, spec.action.dim, spec.goal.dim);
    if (source.observation_dim, source.action_dim) != (od, ad) {
        bail!(
            "{from}: observations of {} and actions of {} values, the {} env has {od} and {ad}",
            source.observation_dim,
            source.action_dim,
            spec.id
        );
    }
    let width = |key: &str, want: usize| -> Result<()> {
        match source.infos.get(key) {
            Some(a) if a.row_len() == want => Ok(()),
            Some(a) => bail!("{from}: infos/{key} has {} values per row, {} expected", a.row_len(), want),
            None => bail!("{from}: infos/{key} is missing"),
        }
    };
    width("goal", gd)?;
    width("next_observations", od)?;
    width("episode_kind", 1)?;
    for (key, w) in &info.extra_infos {
        width(key, *w)?;
    }
    let copied: Vec<&str> = source
        .infos
        .keys()
        .map(String::as_str)
        .filter(|k| !REWRITTEN.contains(k) && !info.extra_infos.iter().any(|(e, _)| e == k))
        .collect();

    let start = Instant::now();
    let mut builder = DatasetBuilder::new(od, ad);
    let mut summaries = Vec::new();
    let extras_width: usize = info.extra_infos.iter().map(|(_, w)| w).sum();
    let goes_on = info.continue_after_terminal;
    for (index, ep) in source.episodes.iter().enumerate() {
        let rows = ep.len();
        let rows_of = |key: &str| {
            source.infos[key].data[ep.start * source.infos[key].row_len()..][..rows * source.infos[key].row_len()]
                .to_vec()
        };
        let mut extras = Vec::with_capacity(rows * extras_width);
        for r in ep.clone() {
            for (key, _) in &info.extra_infos {
                extras.extend_from_slice(source.infos[key.as_str()].row(r));
            }
        }
        let mut a = RelabelArrays {
            rows,
            obs: source.observations[ep.start * od..ep.end * od].to_vec(),
            next_obs: rows_of("next_observations"),
            goals: rows_of("goal"),
            extras,
            source_kind: source.infos["episode_kind"].row(ep.start)[0] as usize,
            ..Default::default()
        };
        let r = demo.relabel(&mut a).with_context(|| format!("{from}: relabelling episode {index}"))?;
        if r.kind >= info.kinds.len() {
            bail!(
                "episode {index}: relabelled as kind {} but the demonstrator has only {} kinds",
                r.kind,
                info.kinds.len()
            );
        }
        let bad_flag = a.terminals[..r.rows].iter().position(|&t| t != 0.0 && t != 1.0);
        let bad_reward = a.rewards[..r.rows].iter().position(|v| !v.is_finite());
        if let Some(t) = bad_flag.or(bad_reward) {
            bail!("episode {index}, step {t}: the relabelled terminal or reward is not 0/1 or finite");
        }
        let last = r.rows - 1;
        if !goes_on {
            if let Some(t) = a.terminals[..last].iter().position(|&t| t == 1.0) {
                bail!("episode {index}: relabelled terminal at step {t}, but the episode goes on to step {last}");
            }
            if r.rows < rows && a.terminals[last] != 1.0 {
                bail!("episode {index}: relabelling cut it at {} of {rows} steps without a terminal", r.rows);
            }
        }
        if r.rows == rows && source.terminals[ep.end - 1] == 1 && a.terminals[last] == 0.0 && !goes_on {
            bail!(
                "episode {index} ended at its source env's terminal; this variant's env would have gone on, which \
                 relabelling cannot reproduce"
            );
        }
        let kind = [r.kind as f32];
        for t in 0..r.rows {
            let row = ep.start + t;
            let mut infos: Vec<(&str, &[f32])> = copied.iter().map(|&k| (k, source.infos[k].row(row))).collect();
            infos.push(("goal", &a.goals[t * gd..(t + 1) * gd]));
            infos.push(("next_observations", &a.next_obs[t * od..(t + 1) * od]));
            infos.push(("episode_kind", &kind));
            let mut at = t * extras_width;
            for (key, w) in &info.extra_infos {
                infos.push((key, &a.extras[at..at + w]));
                at += w;
            }
            let terminal = a.terminals[t] == 1.0;
            // The source's cut (its last row's timeout) stands unless this env terminates there.
            let timeout = t == last && source.timeouts[row] == 1 && (goes_on || !terminal);
            builder.push(
                &a.obs[t * od..(t + 1) * od],
                source.action(row),
                a.rewards[t] as f64,
                terminal,
                timeout,
                &infos,
            );
        }
        builder.end_episode();
        let success = r.success.unwrap_or_else(|| a.rewards[..r.rows].iter().any(|&v| v > 0.0));
        summaries.push(EpisodeSummary { kind: r.kind, length: r.rows, success, final_distance: None });
        progress(&Progress {
            episodes: index + 1,
            planned_episodes: source.episodes.len(),
            transitions: builder.len(),
            planned_transitions: None,
            elapsed: start.elapsed(),
        });
    }
    let collection = json!({
        "variant": info.variant,
        "seed": meta["seed"],
        "obs_noise": meta["obs_noise"],
        "demonstrator": info.description,
        "relabel": Value::Null,
        "relabelled_from": { "env_id": env_id, "variant": variant, "file": from.to_string() },
    });
    finish(builder, &spec.id, &info, collection, summaries, start)
}

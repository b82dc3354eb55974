//! Joins the parts of one collection, collected apart (`augur collect ENV --first-episode A
//! --episodes N`, one process per range), into the file one process would have written: the
//! suite collects each AntMaze dataset's halves on both cores this way.
//!
//! The parts must come from one collection (the same env, variant, seed, noise and
//! demonstrator) and hold consecutive episode ranges, in order. Rows are concatenated as they
//! are; the result's `first_episode` is the first part's (absent, i.e. 0, for a whole
//! collection).

use super::FIRST_EPISODE_KEY;
use crate::data::Dataset;
use anyhow::{Result, bail};
use serde_json::Value;

/// The first episode index a part's file records (0 when absent).
fn first_episode(ds: &Dataset) -> u64 {
    ds.metadata["collection"].get(FIRST_EPISODE_KEY).and_then(Value::as_u64).unwrap_or(0)
}

/// The collection attribute without the part's own range, to compare parts.
fn collection_without_range(ds: &Dataset) -> Value {
    let mut c = ds.metadata["collection"].clone();
    if let Some(m) = c.as_object_mut() {
        m.remove(FIRST_EPISODE_KEY);
    }
    c
}

/// The episode indices a part holds (`infos/episode` of its first and last rows).
fn episode_span(ds: &Dataset) -> Result<(u64, u64)> {
    let Some(ep) = ds.info("episode").filter(|a| a.row_len() == 1 && !a.data.is_empty()) else {
        bail!("{} has no infos/episode (it was not written by `augur collect`)", ds.source.display());
    };
    Ok((ep.data[0] as u64, *ep.data.last().expect("non-empty") as u64))
}

/// Joins `parts` (loaded files, in episode order) into one dataset.
pub fn join(parts: Vec<Dataset>) -> Result<Dataset> {
    let Some(head) = parts.first() else { bail!("nothing to join: give the parts' files") };
    let env_id = head.metadata.get("env_id").and_then(Value::as_str).map(str::to_string);
    let Some(env_id) = env_id else {
        bail!("{} records no env id: only files written by `augur collect` can be joined", head.source.display());
    };
    let collection = collection_without_range(head);
    let mut next_episode = first_episode(head);
    for part in &parts {
        let name = part.source.display();
        let id = part.metadata.get("env_id").and_then(Value::as_str);
        if id != Some(env_id.as_str()) {
            bail!("{name} is a collection for {}, the first part's is {env_id}", id.unwrap_or("no env id"));
        }
        if collection_without_range(part) != collection {
            bail!(
                "{name} is not a part of the first part's collection: its variant, seed, noise or demonstrator differ ({} against {})",
                collection_without_range(part),
                collection
            );
        }
        if part.observation_dim != head.observation_dim || part.action_dim != head.action_dim {
            bail!(
                "{name} has {}-D observations and {}-D actions, the first part {}-D and {}-D",
                part.observation_dim,
                part.action_dim,
                head.observation_dim,
                head.action_dim
            );
        }
        let keys = |d: &Dataset| d.infos.iter().map(|(k, a)| (k.clone(), a.shape[1..].to_vec())).collect::<Vec<_>>();
        if keys(part) != keys(head) {
            bail!("{name}'s infos {:?} are not the first part's {:?}", keys(part), keys(head));
        }
        let first = first_episode(part);
        let (lo, hi) = episode_span(part)?;
        if lo != first {
            bail!("{name} records first_episode {first} but its first row is of episode {lo}");
        }
        if first != next_episode {
            bail!(
                "{name} starts at episode {first}, but the part before it ends at episode {}: give the parts in episode order, none missing",
                next_episode as i64 - 1
            );
        }
        next_episode = hi + 1;
    }

    let mut parts = parts.into_iter();
    let mut joined = parts.next().expect("checked non-empty");
    for part in parts {
        let offset = joined.len();
        joined.observations.extend_from_slice(&part.observations);
        joined.actions.extend_from_slice(&part.actions);
        joined.rewards.extend_from_slice(&part.rewards);
        joined.terminals.extend_from_slice(&part.terminals);
        joined.timeouts.extend_from_slice(&part.timeouts);
        for (k, a) in part.infos {
            let into = joined.infos.get_mut(&k).expect("the keys were checked equal");
            into.data.extend_from_slice(&a.data);
            into.shape[0] += a.shape[0];
        }
        joined.episodes.extend(part.episodes.into_iter().map(|r| r.start + offset..r.end + offset));
    }
    joined.validate().map_err(|e| anyhow::anyhow!("the joined dataset is inconsistent: {e}"))?;
    Ok(joined)
}

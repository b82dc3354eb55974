//! What PCDT tells the host in its description besides the config: script-key aliases and
//! named presets (the host applies them; it knows no PCDT key by name).

use augur_plugin::serde_json::{Value, json};
use std::collections::BTreeMap;

/// Script keys shared with the other models that PCDT splits per phase.
pub fn aliases() -> BTreeMap<String, Vec<String>> {
    [("layers", vec!["policy_layers"]), ("dropout", vec!["policy_dropout"]), ("lr", vec!["ae_lr", "policy_lr"])]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v.into_iter().map(String::from).collect()))
        .collect()
}

/// `workbench`: small and fast enough to train in seconds on a laptop CPU (k and L of the
/// paper's Sawyer setting; inputs scaled by the data's mean/std, which decides whether a small
/// budget learns: see scripts/tutorial.rhai). `paper:<env family>`: the paper's k and L per
/// benchmark (METHOD.md §4).
pub fn presets() -> BTreeMap<String, Value> {
    BTreeMap::from([
        (
            "workbench".to_string(),
            json!({"k": 3, "L": 8, "hidden": 32, "encoder_layers": 1, "decoder_layers": 1, "ae_heads": 2,
                "policy_layers": 1, "ae_dropout": 0.0, "policy_dropout": 0.0, "ae_lr": 3e-3, "policy_lr": 3e-3,
                "state_normalization": "mean_std"}),
        ),
        ("paper:antmaze".to_string(), json!({"k": 10, "L": 100})),
        ("paper:kitchen".to_string(), json!({"k": 5, "L": 40})),
        ("paper:sawyer".to_string(), json!({"k": 3, "L": 8})),
    ])
}

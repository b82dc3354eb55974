//! Prints PCDT's parameter counts per component for a JSON config given as the first argument
//! (default: the paper's AntMaze setting, obs 29, act 8, goal 29, k 10, L 100, hidden 256).
//!
//! `cargo run -p augur-model-pcdt --example param_counts -- '{"observation_dim":29,...}'`

fn main() {
    let arg =
        std::env::args().nth(1).unwrap_or_else(|| r#"{"observation_dim":29,"action_dim":8,"goal_dim":29}"#.into());
    let value: augur_plugin::serde_json::Value = augur_plugin::serde_json::from_str(&arg).expect("config must be JSON");
    let cfg = augur_model_pcdt::PcdtConfig::from_json("pcdt", &value).unwrap_or_else(|e| panic!("{e}"));
    for (name, n) in augur_model_pcdt::parameter_counts(&cfg) {
        println!("{name:8} {n:>10}");
    }
}

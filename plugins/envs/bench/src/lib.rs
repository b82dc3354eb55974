//! Benchmarks only (see `benches/`): env plugin calls through the ABI beside the same work done
//! in-process on the env crates and raw MuJoCo. A crate of its own so that the `augur` host links
//! no env crate (it reaches envs only through the plugin ABI).

//! `augur`: a terminal workbench for goal-conditioned offline RL. The binary only parses the
//! command line; everything lives in the library.

fn main() -> std::process::ExitCode {
    augur::cli::main()
}

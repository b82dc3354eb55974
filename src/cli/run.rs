//! `augur run SCRIPT.rhai [--runs-dir DIR]`: runs a script headless. Errors print with the
//! file, line, column and a caret, and exit non-zero; a summary table of the runs ends it.

use crate::scripting::{Session, SessionOptions};
use clap::Args;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Args, Debug)]
pub struct RunArgs {
    /// The rhai script to run.
    pub script: PathBuf,
    /// Root folder of run directories.
    #[arg(long, value_name = "DIR", default_value = crate::runs::DEFAULT_ROOT)]
    pub runs_dir: PathBuf,
    /// Folder of shipped datasets (`dataset("name")`); default $AUGUR_DATASETS or ./datasets.
    #[arg(long, value_name = "DIR")]
    pub datasets_dir: Option<PathBuf>,
    /// rhai operation limit (0 = unlimited).
    #[arg(long, value_name = "N")]
    pub max_operations: Option<u64>,
}

pub fn run(plugins: &[PathBuf], args: RunArgs) -> anyhow::Result<ExitCode> {
    let mut opts = SessionOptions { plugins: plugins.to_vec(), runs_dir: args.runs_dir, ..Default::default() };
    if let Some(d) = args.datasets_dir {
        opts.datasets_dir = d;
    }
    if let Some(n) = args.max_operations {
        opts.max_operations = n;
    }
    let cancel = opts.cancel.clone();
    install_ctrl_c(cancel);
    let mut session = Session::new(opts).map_err(|e| anyhow::anyhow!(e))?;
    let result = session.run_file(&args.script);
    // Jobs the script started and did not wait for finish before the summary.
    session.finish_jobs();
    let table = session.summary_table();
    if !table.is_empty() {
        eprintln!("\nruns:\n{table}");
    }
    match result {
        Ok(_) => Ok(ExitCode::SUCCESS),
        Err(e) => {
            eprintln!("augur: error: {e}");
            Ok(ExitCode::from(1))
        }
    }
}

/// Ctrl-C sets the session's cancel flag (a second Ctrl-C kills the process as usual).
fn install_ctrl_c(flag: std::sync::Arc<std::sync::atomic::AtomicBool>) {
    #[cfg(unix)]
    {
        use std::sync::OnceLock;
        use std::sync::atomic::Ordering;
        static FLAG: OnceLock<std::sync::Arc<std::sync::atomic::AtomicBool>> = OnceLock::new();
        let _ = FLAG.set(flag);
        extern "C" fn on_sigint(_: i32) {
            if let Some(f) = FLAG.get()
                && f.swap(true, Ordering::SeqCst)
            {
                // SAFETY: `signal` and `raise` are async-signal-safe; restoring SIG_DFL and re-raising SIGINT (2)
                // ends the process, as a second Ctrl-C should.
                unsafe {
                    signal(2, SIG_DFL);
                    raise(2);
                }
            }
        }
        const SIG_DFL: usize = 0;
        unsafe extern "C" {
            fn signal(sig: i32, handler: usize) -> usize;
            fn raise(sig: i32) -> i32;
        }
        // SAFETY: the handler has the C `void (*)(int)` ABI (passed as a pointer-sized integer, as `sighandler_t` is)
        // and only does a lock-free `OnceLock::get`, an atomic swap and async-signal-safe calls.
        unsafe {
            signal(2, on_sigint as extern "C" fn(i32) as usize);
        }
    }
    #[cfg(not(unix))]
    let _ = flag;
}

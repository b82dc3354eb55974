//! The interactive workbench (`augur` with no subcommand): ratatui + crossterm.
//!
//! Threads: the UI thread only reads input, drains worker mailboxes and draws on a frame tick;
//! a rollout worker owns the env and the rollout model; a training worker (one per job) owns
//! its model and sampler; a script worker owns the REPL engine. See [`worker`] and [`script`].

pub mod app;
pub mod goal_pick;
pub mod keys;
pub mod layout;
pub mod panes;
pub mod script;
pub mod state;
pub mod theme;
pub mod worker;

use app::{App, AppConfig};
use keys::Keymap;
use ratatui::Terminal;
use ratatui::backend::{Backend, CrosstermBackend};
use ratatui::crossterm::event::{
    self, DisableBracketedPaste, DisableMouseCapture, EnableBracketedPaste, EnableMouseCapture,
};
use ratatui::crossterm::execute;
use ratatui::crossterm::terminal::{EnterAlternateScreen, LeaveAlternateScreen, disable_raw_mode, enable_raw_mode};
use std::io;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, LazyLock};
use std::time::{Duration, Instant};
use theme::Theme;

/// Frame tick: at most one redraw per 16 ms for worker updates, only when something changed.
pub const FRAME: Duration = Duration::from_millis(16);
/// How often the UI thread looks at worker mailboxes between inputs: a worker's answer to a key
/// (a rollout step, say) reaches the screen within this, not within a whole frame.
pub const MAILBOX_POLL: Duration = Duration::from_millis(4);

#[derive(Clone, Debug, Default)]
pub struct Options {
    pub theme: Option<String>,
    pub keys: Option<PathBuf>,
    pub no_mouse: bool,
    pub plugins: Vec<PathBuf>,
    pub train_steps: Option<u64>,
    pub runs_dir: Option<PathBuf>,
    /// Start on Sawyer reach with a PCDT training on the shipped dataset.
    pub demo: bool,
}

fn config_dir() -> Option<PathBuf> {
    crate::xdg::augur_dir(crate::xdg::Base::Config)
}

fn state_dir() -> Option<PathBuf> {
    crate::xdg::augur_dir(crate::xdg::Base::State)
}

/// `tui.toml` in the config folder: `theme = "light"`, `mouse = false`, `keys = "file"`,
/// `train_steps = 200`, and/or a `[keys]` table.
#[derive(Default, serde::Deserialize)]
struct FileConfig {
    theme: Option<String>,
    mouse: Option<bool>,
    keys: Option<toml::Value>,
    train_steps: Option<u64>,
}

/// Builds the app config from flags, the config file and the environment.
pub fn resolve(opts: &Options, registry: crate::plugin_host::Registry) -> Result<AppConfig, String> {
    let file: FileConfig = match config_dir().map(|d| d.join("tui.toml")).filter(|p| p.is_file()) {
        Some(p) => toml::from_str(&std::fs::read_to_string(&p).map_err(|e| e.to_string())?)
            .map_err(|e| format!("{}: {e}", p.display()))?,
        None => FileConfig::default(),
    };
    let no_color = theme::no_color_env();
    let theme_name =
        opts.theme.clone().or(std::env::var("AUGUR_THEME").ok()).or(file.theme).unwrap_or_else(|| "dark".into());
    let theme = Theme::load(&theme_name, no_color).map_err(|e| e.to_string())?;
    let mut keymap = Keymap::default();
    match &file.keys {
        // The keys table of tui.toml, or the file it names.
        Some(toml::Value::Table(t)) => keymap
            .apply_toml(&toml::to_string(&toml::Value::Table(t.clone())).unwrap_or_default())
            .map_err(|e| format!("tui.toml: {e}"))?,
        Some(toml::Value::String(p)) if opts.keys.is_none() => keymap
            .apply_toml(&std::fs::read_to_string(p).map_err(|e| format!("{p}: {e}"))?)
            .map_err(|e| format!("{p}: {e}"))?,
        _ => {}
    }
    let keys_file = opts.keys.clone().or_else(|| config_dir().map(|d| d.join("keys.toml")).filter(|p| p.is_file()));
    if let Some(p) = keys_file {
        keymap
            .apply_toml(&std::fs::read_to_string(&p).map_err(|e| format!("{}: {e}", p.display()))?)
            .map_err(|e| format!("{}: {e}", p.display()))?;
    }
    let history_path =
        std::env::var_os("AUGUR_HISTORY").map(PathBuf::from).or_else(|| state_dir().map(|d| d.join("repl_history")));
    let runs_root = opts.runs_dir.clone().unwrap_or_else(|| PathBuf::from(crate::runs::DEFAULT_ROOT));
    Ok(AppConfig {
        registry: std::sync::Arc::new(registry),
        theme,
        keymap,
        mouse: !opts.no_mouse && file.mouse.unwrap_or(true) && std::env::var_os("AUGUR_NO_MOUSE").is_none(),
        backend: script::default_backend_with(opts.plugins.clone(), runs_root.clone()),
        history_path,
        workers: true,
        train_steps: opts.train_steps.or(file.train_steps).unwrap_or(200),
        runs_root,
    })
}

/// Inputs handled between two looks at workers, signals and the terminal.
const MAX_EVENTS_PER_FRAME: usize = 256;

/// How long the terminal watcher waits for running jobs to stop before it ends the process.
const SHUTDOWN_GRACE: Duration = Duration::from_millis(1000);

/// How often the event loop checks that its terminal still exists.
const TTY_CHECK: Duration = Duration::from_millis(250);

/// False once stdin's terminal has hung up: its termios can no longer be read (EIO/ENOTTY).
fn terminal_alive() -> bool {
    // SAFETY: `termios` is plain data that `tcgetattr` fills; fd 0 stays open for the process's
    // life, and a hung-up or closed terminal only makes the call fail.
    unsafe {
        let mut t: libc::termios = std::mem::zeroed();
        libc::tcgetattr(libc::STDIN_FILENO, &mut t) == 0
    }
}

/// Ends the process when its terminal goes away (tmux session killed, SSH dropped): the
/// hung-up tty then reads as EOF forever inside the input reader, which spins instead of
/// returning, and no SIGHUP may come. Checked from a thread of its own every 250 ms: the
/// terminal's termios can no longer be read, or the parent (the shell) has gone. Exiting is
/// what SIGHUP's default action would do; jobs keep their last checkpoints.
fn watch_terminal(board: Arc<crate::core::jobs::JobBoard>) {
    // SAFETY: getppid has no preconditions.
    let parent = unsafe { libc::getppid() };
    let _ = std::thread::Builder::new().name("augur-tty-watch".into()).spawn(move || {
        loop {
            std::thread::sleep(TTY_CHECK);
            // SAFETY: getppid has no preconditions.
            let orphaned = unsafe { libc::getppid() } != parent;
            if orphaned || !terminal_alive() {
                // The event loop may be stuck in the input reader, so stop the jobs from here:
                // each writes its checkpoint and marks its run cancelled at its next step.
                let jobs = board.jobs();
                for j in &jobs {
                    j.request_cancel();
                }
                let deadline = Instant::now() + SHUTDOWN_GRACE;
                while jobs.iter().any(|j| !j.is_done()) && Instant::now() < deadline {
                    std::thread::sleep(Duration::from_millis(5));
                }
                std::process::exit(129);
            }
        }
    });
}

static MOUSE_ON: AtomicBool = AtomicBool::new(false);
/// The last termination signal received (0: none), set by signal-hook's handler.
static SIGNAL: LazyLock<Arc<AtomicUsize>> = LazyLock::new(|| Arc::new(AtomicUsize::new(0)));

/// Leaves raw mode and the alternate screen; safe to call more than once.
pub fn restore_terminal() {
    crate::plugin_host::fatal::forget_terminal();
    let _ = disable_raw_mode();
    let mut out = io::stdout();
    if MOUSE_ON.swap(false, Ordering::SeqCst) {
        let _ = execute!(out, DisableMouseCapture);
    }
    let _ = execute!(out, DisableBracketedPaste, LeaveAlternateScreen, ratatui::crossterm::cursor::Show);
}

/// Records SIGTERM, SIGHUP, SIGINT and SIGQUIT in [`SIGNAL`] (signal-hook's flag handler, in
/// place of a hand-written `libc::signal` handler); the event loop acts on it.
fn install_signal_handlers() -> io::Result<()> {
    for sig in [libc::SIGTERM, libc::SIGHUP, libc::SIGINT, libc::SIGQUIT] {
        signal_hook::flag::register_usize(sig, SIGNAL.clone(), sig as usize)?;
    }
    Ok(())
}

/// Runs the workbench on the real terminal until the user quits or a signal arrives; returns the
/// terminating signal (SIGTERM, SIGHUP, SIGQUIT), if one ended it.
pub fn run(opts: Options) -> anyhow::Result<Option<i32>> {
    let registry = crate::plugin_host::Registry::discover(&opts.plugins).map_err(|e| anyhow::anyhow!("{e}"))?;
    let cfg = resolve(&opts, registry).map_err(|e| anyhow::anyhow!(e))?;
    let mouse = cfg.mouse;
    let prev = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        restore_terminal();
        prev(info);
    }));
    install_signal_handlers()?;
    // Isolated plugins' stderr would land on the screen; it is kept for crash messages instead.
    crate::plugin_host::isolation::FORWARD_STDERR.store(false, Ordering::Relaxed);
    crate::plugin_host::fatal::save_terminal();
    enable_raw_mode()?;
    let mut out = io::stdout();
    execute!(out, EnterAlternateScreen, EnableBracketedPaste)?;
    if mouse {
        execute!(out, EnableMouseCapture)?;
        MOUSE_ON.store(true, Ordering::SeqCst);
    }
    let result = (|| -> anyhow::Result<()> {
        let mut terminal = Terminal::new(CrosstermBackend::new(io::stdout()))?;
        terminal.clear()?;
        let mut app = App::new(cfg);
        watch_terminal(app.core.board.clone());
        if opts.demo {
            app.start_demo();
        }
        let r = event_loop(&mut terminal, &mut app);
        app.shutdown();
        r
    })();
    restore_terminal();
    let sig = SIGNAL.load(Ordering::SeqCst);
    if sig != 0 && sig != libc::SIGINT as usize {
        eprintln!("augur: terminated by signal {sig}");
        result?;
        return Ok(Some(sig as i32));
    }
    result.map(|()| None)
}

fn event_loop<B: Backend>(terminal: &mut Terminal<B>, app: &mut App) -> anyhow::Result<()>
where
    B::Error: Send + Sync + 'static,
{
    // Only draws for worker updates count against the frame budget, so a worker's answer to a
    // key is not held back by the draw the key itself caused.
    let mut last_update_draw = Instant::now() - FRAME;
    let mut last_tty_check = Instant::now();
    loop {
        // A terminal that went away (tmux session killed, SSH dropped) does not always send
        // SIGHUP, and its input then polls ready forever: leave instead of spinning orphaned.
        if last_tty_check.elapsed() >= TTY_CHECK {
            last_tty_check = Instant::now();
            if !terminal_alive() {
                app.quit = true;
                break;
            }
        }
        let mut had_input = false;
        if event::poll(MAILBOX_POLL)? {
            // Handle the pending input (at most a burst of it) before drawing once; a hung-up
            // terminal that reports input forever still reaches the checks above.
            for _ in 0..MAX_EVENTS_PER_FRAME {
                app.handle_event(event::read()?);
                if app.quit || !event::poll(Duration::ZERO)? {
                    break;
                }
            }
            had_input = true;
        }
        match SIGNAL.load(Ordering::SeqCst) {
            0 => {}
            s if s == libc::SIGINT as usize => {
                // Outside raw mode Ctrl-C arrives as a signal; treat it like the key.
                SIGNAL.store(0, Ordering::SeqCst);
                app.act(keys::Action::Interrupt);
            }
            _ => break,
        }
        if app.quit {
            break;
        }
        app.pump();
        // Input draws at once; a stream of worker updates coalesces to one frame per tick.
        if app.dirty && (had_input || last_update_draw.elapsed() >= FRAME) {
            terminal.draw(|f| app.draw(f))?;
            if !had_input {
                last_update_draw = Instant::now();
            }
        }
    }
    Ok(())
}

//! The host side of isolation: starting plugin processes, and calls that survive their death.

use super::wire::{Fields, Frame, recv};
use super::{Isolation, signal_name, watchdog};
use augur_plugin::abi::AugurStatus;
use std::collections::VecDeque;
use std::io::{BufRead, BufReader};
use std::os::unix::net::UnixStream;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Whether an isolated plugin's stderr is copied to ours (the TUI turns this off: the lines would
/// land on its screen; they are still kept for crash messages).
pub static FORWARD_STDERR: AtomicBool = AtomicBool::new(true);

/// The executable that serves plugins: `$AUGUR_PLUGIN_SERVER`, else this process when it is
/// `augur`, else the `augur` binary in the build folder (test binaries run from `deps/`).
fn server_exe() -> Result<PathBuf, String> {
    if let Some(p) = std::env::var_os("AUGUR_PLUGIN_SERVER") {
        return Ok(PathBuf::from(p));
    }
    if let Ok(exe) = std::env::current_exe()
        && exe.file_stem().is_some_and(|s| s == "augur")
    {
        return Ok(exe);
    }
    crate::plugin_host::discovery::build_dirs()
        .into_iter()
        .map(|d| d.join("augur"))
        .find(|p| p.is_file())
        .ok_or_else(|| "cannot find the augur executable to host isolated plugins (set $AUGUR_PLUGIN_SERVER)".into())
}

/// A fresh socket path in a folder only this user can enter.
fn socket_path() -> Result<PathBuf, String> {
    static NEXT: AtomicU64 = AtomicU64::new(0);
    // SAFETY: getuid has no preconditions and cannot fail.
    let uid = unsafe { libc::getuid() };
    let dir = std::env::temp_dir().join(format!("augur-{uid}"));
    if !dir.is_dir() {
        use std::os::unix::fs::DirBuilderExt;
        std::fs::DirBuilder::new()
            .mode(0o700)
            .recursive(true)
            .create(&dir)
            .map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    }
    let n = NEXT.fetch_add(1, Ordering::Relaxed);
    if n == 0 {
        remove_stale_sockets(&dir);
    }
    Ok(dir.join(format!("{}-{n}.sock", std::process::id())))
}

/// Removes sockets left by hosts that died (`<pid>-<n>.sock` of a pid that is gone): a plugin
/// process killed with its host cannot remove its own.
fn remove_stale_sockets(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(pid) =
            name.strip_suffix(".sock").and_then(|s| s.split('-').next()).and_then(|p| p.parse::<u32>().ok())
        else {
            continue;
        };
        if !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// How a call into an isolated plugin failed.
#[derive(Debug, Clone)]
pub(crate) enum Failure {
    /// The plugin answered with a non-OK status (as it would in-process).
    Status { status: AugurStatus, message: String },
    /// The process died during the call: "crashed (SIGSEGV)", plus its last stderr line.
    Died { how: String, last_words: Option<String> },
    /// No answer within the watchdog limit; the process was killed.
    Hung { limit: Duration },
}

impl Failure {
    /// The end of a fault message after "<id>.<call> ": "crashed (SIGSEGV)".
    pub(crate) fn describe(&self) -> String {
        match self {
            Failure::Status { message, .. } => message.clone(),
            Failure::Died { how, .. } => how.clone(),
            Failure::Hung { limit } => {
                format!("hung (no answer within {:.0} s; the watchdog killed its process)", limit.as_secs_f64())
            }
        }
    }
    pub(crate) fn last_words(&self) -> Option<&str> {
        match self {
            Failure::Died { last_words, .. } => last_words.as_deref(),
            _ => None,
        }
    }
}

/// One child process serving a plugin file.
pub(crate) struct PluginProcess {
    child: Mutex<Child>,
    /// Held open for the child's life: when the host dies the pipe closes and the child exits.
    _stdin: Mutex<Option<ChildStdin>>,
    exit: Mutex<Option<ExitStatus>>,
    socket: PathBuf,
    stderr_tail: Arc<Mutex<VecDeque<String>>>,
    stderr_closed: Arc<AtomicBool>,
}

const STDERR_LINES: usize = 20;

impl PluginProcess {
    fn spawn(path: &Path) -> Result<Arc<Self>, String> {
        let exe = server_exe()?;
        let socket = socket_path()?;
        let mut child = Command::new(&exe)
            .arg("plugin-server")
            .arg("--socket")
            .arg(&socket)
            .arg(path)
            .env_remove(super::ISOLATION_VAR)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| format!("cannot start {} to host {}: {e}", exe.display(), path.display()))?;
        let stdin = child.stdin.take();
        let stdout = child.stdout.take().expect("stdout is piped");
        let stderr = child.stderr.take().expect("stderr is piped");
        let tail = Arc::new(Mutex::new(VecDeque::new()));
        let closed = Arc::new(AtomicBool::new(false));
        {
            let (tail, closed) = (tail.clone(), closed.clone());
            let _ = std::thread::Builder::new().name("augur-plugin-stderr".into()).spawn(move || {
                for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                    if FORWARD_STDERR.load(Ordering::Relaxed) {
                        eprintln!("{line}");
                    }
                    let mut t = tail.lock().unwrap_or_else(|e| e.into_inner());
                    if t.len() == STDERR_LINES {
                        t.pop_front();
                    }
                    t.push_back(line);
                }
                closed.store(true, Ordering::SeqCst);
            });
        }
        let this = Arc::new(Self {
            child: Mutex::new(child),
            _stdin: Mutex::new(stdin),
            exit: Mutex::new(None),
            socket,
            stderr_tail: tail,
            stderr_closed: closed,
        });
        // The server answers "ready" once the plugin is loaded and the socket listens.
        let (tx, rx) = std::sync::mpsc::channel();
        // "ready" or "error: …" ends the start-up; lines a plugin printed while loading come before.
        std::thread::spawn(move || {
            let mut reader = BufReader::new(stdout);
            loop {
                let mut line = String::new();
                let n = reader.read_line(&mut line).unwrap_or(0);
                if n == 0 || line.trim() == "ready" || line.starts_with("error: ") {
                    let _ = tx.send(line);
                    break;
                }
            }
        });
        match rx.recv_timeout(watchdog()) {
            Ok(line) if line.trim() == "ready" => Ok(this),
            Ok(line) if line.starts_with("error: ") => Err(line["error: ".len()..].trim().to_string()),
            Ok(_) => Err(format!("the plugin process for {} {}", path.display(), this.death())),
            Err(_) => {
                this.kill();
                Err(format!("loading {} hung; its process was killed", path.display()))
            }
        }
    }

    fn kill(&self) {
        let mut c = self.child.lock().unwrap_or_else(|e| e.into_inner());
        let _ = c.kill();
        if let Ok(s) = c.wait() {
            self.exit.lock().unwrap_or_else(|e| e.into_inner()).get_or_insert(s);
        }
    }

    /// The exit status once the process has ended, waiting at most `limit` for it.
    fn exit_status(&self, limit: Duration) -> Option<ExitStatus> {
        let start = Instant::now();
        loop {
            if let Some(s) = *self.exit.lock().unwrap_or_else(|e| e.into_inner()) {
                return Some(s);
            }
            if let Ok(Some(s)) = self.child.lock().unwrap_or_else(|e| e.into_inner()).try_wait() {
                *self.exit.lock().unwrap_or_else(|e| e.into_inner()) = Some(s);
                return Some(s);
            }
            if start.elapsed() >= limit {
                return None;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    fn known_dead(&self) -> bool {
        self.exit.lock().unwrap_or_else(|e| e.into_inner()).is_some()
    }

    fn is_dead(&self) -> bool {
        self.exit_status(Duration::ZERO).is_some()
    }

    /// "crashed (SIGSEGV)", "exited with status 3", ...
    fn death(&self) -> String {
        match self.exit_status(Duration::from_secs(2)) {
            Some(s) => match (s.signal(), s.code()) {
                (Some(sig), _) => format!("crashed ({})", signal_name(sig)),
                (None, Some(code)) => format!("exited with status {code}"),
                _ => "ended".into(),
            },
            None => "closed its connection".into(),
        }
    }

    fn last_words(&self) -> Option<String> {
        // The stderr reader may still be draining the pipe of a process that just died.
        let start = Instant::now();
        while !self.stderr_closed.load(Ordering::SeqCst) && start.elapsed() < Duration::from_millis(300) {
            std::thread::sleep(Duration::from_millis(5));
        }
        self.stderr_tail.lock().unwrap_or_else(|e| e.into_inner()).iter().rev().find(|l| !l.trim().is_empty()).cloned()
    }
}

impl Drop for PluginProcess {
    fn drop(&mut self) {
        self.kill();
        let _ = std::fs::remove_file(&self.socket);
    }
}

/// A plugin file whose instances run in child processes.
pub(crate) struct IsolatedPlugin {
    pub path: Arc<PathBuf>,
    pub mode: Isolation,
    shared: Mutex<Option<Arc<PluginProcess>>>,
}

impl std::fmt::Debug for IsolatedPlugin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "IsolatedPlugin({}, {})", self.path.display(), self.mode)
    }
}

impl IsolatedPlugin {
    pub fn new(path: Arc<PathBuf>, mode: Isolation) -> Arc<Self> {
        Arc::new(Self { path, mode, shared: Mutex::new(None) })
    }

    /// A process for a new instance: the shared one in `plugin` mode (restarted if it died), a
    /// fresh one in `instance` mode.
    fn process(&self) -> Result<Arc<PluginProcess>, String> {
        if self.mode == Isolation::Instance {
            return PluginProcess::spawn(&self.path);
        }
        let mut shared = self.shared.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(p) = shared.as_ref()
            && !p.is_dead()
        {
            return Ok(p.clone());
        }
        let p = PluginProcess::spawn(&self.path)?;
        *shared = Some(p.clone());
        Ok(p)
    }

    /// Opens a connection for one instance; `create` is its first request.
    pub fn connect(&self) -> Result<Channel, String> {
        let process = self.process()?;
        let stream = UnixStream::connect(&process.socket)
            .map_err(|e| format!("cannot reach the plugin process for {}: {e}", self.path.display()))?;
        let reader = BufReader::with_capacity(64 * 1024, stream.try_clone().map_err(|e| e.to_string())?);
        // The watchdog limit is read once per instance: reading it per call (environment,
        // config file) would cost more than the call's round trip.
        let limit = watchdog();
        reader.get_ref().set_read_timeout(Some(limit)).map_err(|e| e.to_string())?;
        Ok(Channel { stream, reader, process, buf: Vec::new(), limit })
    }
}

/// One instance's connection to its plugin process. Requests and answers alternate.
pub(crate) struct Channel {
    stream: UnixStream,
    reader: BufReader<UnixStream>,
    process: Arc<PluginProcess>,
    buf: Vec<u8>,
    /// The watchdog: how long an answer may take.
    limit: Duration,
}

/// Answer tags.
pub(crate) const ANSWER_OK: u8 = 0;
pub(crate) const ANSWER_STATUS: u8 = 1;

impl Channel {
    fn died(&self) -> Failure {
        Failure::Died { how: self.process.death(), last_words: self.process.last_words() }
    }

    /// Sends `request` and returns the answer's fields after the OK tag.
    pub fn call(&mut self, request: Frame) -> Result<Fields<'_>, Failure> {
        self.send(request)?;
        self.receive()
    }

    /// Sends a request without waiting for its answer: requests on several channels then run
    /// at the same time in their plugin process(es). Each must be followed by [`Channel::receive`].
    pub fn send(&mut self, request: Frame) -> Result<(), Failure> {
        // Only a death already seen is checked here (no syscall): a fresh one shows as a
        // failed write or read below.
        if self.process.known_dead() {
            return Err(self.died());
        }
        if request.send(&mut self.stream).is_err() {
            return Err(self.died());
        }
        Ok(())
    }

    /// The answer to the request sent last.
    pub fn receive(&mut self) -> Result<Fields<'_>, Failure> {
        let limit = self.limit;
        if let Err(e) = recv(&mut self.reader, &mut self.buf) {
            if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut) {
                self.process.kill();
                return Err(Failure::Hung { limit });
            }
            return Err(self.died());
        }
        let mut f = Fields::new(&self.buf);
        match f.u8() {
            Ok(ANSWER_OK) => Ok(f),
            Ok(ANSWER_STATUS) => {
                let status = AugurStatus(f.i32().unwrap_or(AugurStatus::ERROR.0));
                let message = f.str().unwrap_or_default();
                Err(Failure::Status { status, message })
            }
            _ => Err(Failure::Status {
                status: AugurStatus::ERROR,
                message: "the plugin process sent a malformed answer".into(),
            }),
        }
    }
}

/// Loads `path` in a short-lived child process and returns what it offers, so the host lists an
/// isolated plugin without running any of its code. `Err` carries a one-line message.
pub(crate) fn describe(path: &Path) -> Result<super::server::PluginSummary, String> {
    let exe = server_exe()?;
    let mut child = Command::new(&exe)
        .arg("plugin-server")
        .arg("--describe")
        .arg(path)
        .env_remove(super::ISOLATION_VAR)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| format!("cannot start {} to describe {}: {e}", exe.display(), path.display()))?;
    let mut stdout = child.stdout.take().expect("stdout is piped");
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        let _ = std::io::Read::read_to_string(&mut stdout, &mut s);
        s
    });
    let limit = watchdog().min(Duration::from_secs(30));
    let start = Instant::now();
    let status = loop {
        if let Ok(Some(s)) = child.try_wait() {
            break s;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!(
                "{}: loading it hung for {:.0} s; its process was killed",
                path.display(),
                limit.as_secs_f64()
            ));
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    let out = reader.join().unwrap_or_default();
    if let Some(sig) = status.signal() {
        return Err(format!("{}: loading it crashed its process ({})", path.display(), signal_name(sig)));
    }
    if let Some(msg) = out.lines().find_map(|l| l.strip_prefix("error: ")) {
        return Err(msg.to_string());
    }
    // The summary is the last line; a plugin may have printed before it.
    let last = out.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or_default();
    serde_json::from_str(last)
        .map_err(|e| format!("{}: its plugin process gave an unreadable description ({e})", path.display()))
}

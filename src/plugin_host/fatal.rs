//! The last word of a process that an in-process plugin crashed: a fatal-signal handler that
//! restores the terminal (when the workbench had it in raw mode and the alternate screen),
//! names the plugin call that was running, and exits with [`PLUGIN_CRASH_EXIT`]. Isolation
//! (`--isolation plugin`) contains such faults instead; this handler only makes them legible.
//!
//! Everything the handler touches is async-signal-safe: a thread-local pair of raw pointers
//! (the call in flight on the faulting thread), a saved `termios`, `write(2)`, `tcsetattr`,
//! `_exit`.

use std::cell::Cell;
use std::sync::atomic::{AtomicBool, Ordering};

/// The exit status after a plugin crashed the process (distinct from errors, 2, and signals).
pub const PLUGIN_CRASH_EXIT: i32 = 70;

thread_local! {
    /// The target ("env 'x' (file)") and function of the plugin call running on this thread.
    static IN_FLIGHT: Cell<(*const u8, usize, *const u8, usize)> = const { Cell::new((core::ptr::null(), 0, core::ptr::null(), 0)) };
}

/// Marks a plugin call as running on this thread until the guard drops.
pub(crate) struct InFlight;

impl InFlight {
    pub(crate) fn enter(target: &str, function: &'static str) -> Self {
        IN_FLIGHT.with(|c| c.set((target.as_ptr(), target.len(), function.as_ptr(), function.len())));
        InFlight
    }
}

impl Drop for InFlight {
    fn drop(&mut self) {
        IN_FLIGHT.with(|c| c.set((core::ptr::null(), 0, core::ptr::null(), 0)));
    }
}

static TERMINAL_SAVED: AtomicBool = AtomicBool::new(false);
static mut SAVED_TERMIOS: core::mem::MaybeUninit<libc::termios> = core::mem::MaybeUninit::uninit();

/// Saves the terminal's current mode, to be restored by the handler; call before raw mode.
pub fn save_terminal() {
    let mut t = core::mem::MaybeUninit::<libc::termios>::uninit();
    // SAFETY: tcgetattr fills `t` on success; fd 0 stays open for the process's life.
    if unsafe { libc::tcgetattr(libc::STDIN_FILENO, t.as_mut_ptr()) } == 0 {
        // SAFETY: written once here, before TERMINAL_SAVED publishes it; the handler only reads it after.
        unsafe { (*core::ptr::addr_of_mut!(SAVED_TERMIOS)).write(t.assume_init()) };
        TERMINAL_SAVED.store(true, Ordering::SeqCst);
    }
}

/// The terminal no longer needs restoring (the workbench left raw mode itself).
pub fn forget_terminal() {
    TERMINAL_SAVED.store(false, Ordering::SeqCst);
}

fn write_fd(fd: i32, bytes: &[u8]) {
    // SAFETY: write(2) on a borrowed buffer; a failed write is ignored.
    unsafe { libc::write(fd, bytes.as_ptr().cast(), bytes.len()) };
}

/// Appends `s` to `buf` at `*len`, truncating at the buffer's end.
fn push(buf: &mut [u8], len: &mut usize, s: &[u8]) {
    let n = s.len().min(buf.len() - *len);
    buf[*len..*len + n].copy_from_slice(&s[..n]);
    *len += n;
}

fn signal_name(sig: i32) -> &'static [u8] {
    match sig {
        libc::SIGSEGV => b"SIGSEGV",
        libc::SIGBUS => b"SIGBUS",
        libc::SIGILL => b"SIGILL",
        libc::SIGFPE => b"SIGFPE",
        libc::SIGABRT => b"SIGABRT",
        _ => b"a fatal signal",
    }
}

extern "C" fn on_fatal(sig: libc::c_int) {
    if TERMINAL_SAVED.swap(false, Ordering::SeqCst) {
        // Mouse off, bracketed paste off, leave the alternate screen, show the cursor.
        write_fd(1, b"\x1b[?1000l\x1b[?1002l\x1b[?1003l\x1b[?1006l\x1b[?2004l\x1b[?1049l\x1b[?25h");
        // SAFETY: SAVED_TERMIOS was written before TERMINAL_SAVED became true.
        unsafe { libc::tcsetattr(libc::STDIN_FILENO, libc::TCSANOW, (*core::ptr::addr_of!(SAVED_TERMIOS)).as_ptr()) };
    }
    let (tp, tl, fp, fl) = IN_FLIGHT.with(|c| c.get());
    let mut buf = [0u8; 1024];
    let mut len = 0;
    push(&mut buf, &mut len, b"\naugur: ");
    push(&mut buf, &mut len, signal_name(sig));
    if tp.is_null() {
        push(&mut buf, &mut len, b" outside any plugin call (an augur bug, or a stack overflow)\n");
        write_fd(2, &buf[..len]);
        // Let the default action run (core dump, the shell's "Segmentation fault").
        // SAFETY: resetting a handler and re-raising are async-signal-safe.
        unsafe {
            libc::signal(sig, libc::SIG_DFL);
            libc::raise(sig);
        }
        return;
    }
    push(&mut buf, &mut len, b" in ");
    // SAFETY: the pointers were set by `InFlight::enter` from a live `&str` and a `&'static str`, and the call they
    // describe is still running on this thread (the guard clears them when it returns).
    unsafe {
        push(&mut buf, &mut len, core::slice::from_raw_parts(tp, tl));
        push(&mut buf, &mut len, b" during ");
        push(&mut buf, &mut len, core::slice::from_raw_parts(fp, fl));
    }
    push(
        &mut buf,
        &mut len,
        b": the plugin crashed the process. Run with --isolation plugin to contain such faults.\n",
    );
    write_fd(2, &buf[..len]);
    // SAFETY: _exit is async-signal-safe and ends the process at once.
    unsafe { libc::_exit(PLUGIN_CRASH_EXIT) };
}

/// Runs at `exit`: a plugin that calls `exit()` during a call ends the process too, so say so
/// (restoring the terminal) and end with the plugin-crash status.
extern "C" fn on_exit() {
    let (tp, tl, fp, fl) = IN_FLIGHT.with(|c| c.get());
    if tp.is_null() {
        return;
    }
    if TERMINAL_SAVED.swap(false, Ordering::SeqCst) {
        write_fd(1, b"\x1b[?1000l\x1b[?1002l\x1b[?1003l\x1b[?1006l\x1b[?2004l\x1b[?1049l\x1b[?25h");
        // SAFETY: SAVED_TERMIOS was written before TERMINAL_SAVED became true.
        unsafe { libc::tcsetattr(libc::STDIN_FILENO, libc::TCSANOW, (*core::ptr::addr_of!(SAVED_TERMIOS)).as_ptr()) };
    }
    let mut buf = [0u8; 1024];
    let mut len = 0;
    push(&mut buf, &mut len, b"\naugur: the plugin called exit() in ");
    // SAFETY: as in `on_fatal`: set by `InFlight::enter` for the call still running on this thread.
    unsafe {
        push(&mut buf, &mut len, core::slice::from_raw_parts(tp, tl));
        push(&mut buf, &mut len, b" during ");
        push(&mut buf, &mut len, core::slice::from_raw_parts(fp, fl));
    }
    push(&mut buf, &mut len, b". Run with --isolation plugin to contain such faults.\n");
    write_fd(2, &buf[..len]);
    // SAFETY: _exit ends the process at once, skipping the remaining exit handlers.
    unsafe { libc::_exit(PLUGIN_CRASH_EXIT) };
}

/// Installs the handler for SIGSEGV, SIGBUS, SIGILL, SIGFPE and SIGABRT, on the alternate signal
/// stack Rust's runtime sets up for each thread (so a stack overflow still reaches it), and the
/// exit handler for plugins that call `exit()`.
pub fn install() {
    // SAFETY: atexit registers a plain extern "C" function that only calls async-signal-safe functions.
    unsafe { libc::atexit(on_exit) };
    for sig in [libc::SIGSEGV, libc::SIGBUS, libc::SIGILL, libc::SIGFPE, libc::SIGABRT] {
        // SAFETY: a zeroed sigaction is a valid starting point; the handler is an `extern "C" fn(c_int)` as
        // sa_handler expects (no SA_SIGINFO), and it only calls async-signal-safe functions.
        unsafe {
            let mut action: libc::sigaction = core::mem::zeroed();
            action.sa_sigaction = on_fatal as extern "C" fn(libc::c_int) as usize;
            action.sa_flags = libc::SA_ONSTACK;
            libc::sigemptyset(&mut action.sa_mask);
            libc::sigaction(sig, &action, core::ptr::null_mut());
        }
    }
}

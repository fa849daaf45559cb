//! A crash in native code (MuJoCo, Mesa's rasteriser, libwebp) ends the process by a signal,
//! which prints nothing: a run that dies so leaves its user, and a test's log, an empty output.
//! [`report`] makes such a death say which signal it was and where: the signal's name, then the
//! stack as glibc's `backtrace_symbols_fd` writes it (shared libraries' functions by name, this
//! binary's frames as offsets that `addr2line -e aurl` resolves), and then the signal ends the
//! process as it would have, with the same exit status.
//!
//! Written by hand: signal-hook refuses these signals by design, and a plain handler would
//! replace Rust's own, which reports a thread's stack overflow; this one calls the handler it
//! replaces first, so that report stays.

/// The signals a fault raises, with their names.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
const FAULTS: [(libc::c_int, &str); 4] = [
    (libc::SIGSEGV, "SIGSEGV"),
    (libc::SIGBUS, "SIGBUS"),
    (libc::SIGILL, "SIGILL"),
    (libc::SIGFPE, "SIGFPE"),
];

/// The handler each of [`FAULTS`] had before [`report`], in the same order.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
static PREVIOUS: std::sync::OnceLock<[libc::sigaction; 4]> = std::sync::OnceLock::new();

/// Installs the report for every signal of a fault (once; later calls change nothing).
#[cfg(all(target_os = "linux", target_env = "gnu"))]
pub fn report() {
    // SAFETY: sigaction only reads `action` and writes the zeroed structs it is given;
    // backtrace fills at most the one slot it is given. The handler is async-signal-safe but
    // for glibc's backtrace, whose first call loads libgcc_s (allocating): made here, once.
    unsafe {
        let mut frame = [std::ptr::null_mut(); 1];
        libc::backtrace(frame.as_mut_ptr(), 1);
        let mut previous: [libc::sigaction; 4] = std::mem::zeroed();
        for (slot, (signal, _)) in previous.iter_mut().zip(FAULTS) {
            libc::sigaction(signal, std::ptr::null(), slot);
        }
        if PREVIOUS.set(previous).is_err() {
            return;
        }
        let mut action: libc::sigaction = std::mem::zeroed();
        action.sa_sigaction = on_fault as *const () as usize;
        // On the alternate stack Rust gives each thread, so that an overflow is reported too.
        action.sa_flags = libc::SA_SIGINFO | libc::SA_ONSTACK;
        libc::sigemptyset(&mut action.sa_mask);
        for (signal, _) in FAULTS {
            libc::sigaction(signal, &action, std::ptr::null_mut());
        }
    }
}

/// Elsewhere the process ends as the signal ends it, unreported.
#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
pub fn report() {}

#[cfg(all(target_os = "linux", target_env = "gnu"))]
extern "C" fn on_fault(
    signal: libc::c_int,
    info: *mut libc::siginfo_t,
    context: *mut libc::c_void,
) {
    type Action = extern "C" fn(libc::c_int, *mut libc::siginfo_t, *mut libc::c_void);
    type Handler = extern "C" fn(libc::c_int);
    let index = FAULTS.iter().position(|(s, _)| *s == signal);
    // Rust's handler first: on a guard page it reports the stack overflow and aborts; on any
    // other fault it restores the default action and returns.
    if let (Some(i), Some(previous)) = (index, PREVIOUS.get()) {
        let before = previous[i];
        if before.sa_sigaction != libc::SIG_DFL && before.sa_sigaction != libc::SIG_IGN {
            // SAFETY: sigaction gave this address as the handler of `signal`, of the type its
            // flags say.
            unsafe {
                if before.sa_flags & libc::SA_SIGINFO != 0 {
                    std::mem::transmute::<usize, Action>(before.sa_sigaction)(
                        signal, info, context,
                    );
                } else {
                    std::mem::transmute::<usize, Handler>(before.sa_sigaction)(signal);
                }
            }
        }
    }
    let name = index.map_or("a fatal signal", |i| FAULTS[i].1);
    let write = |text: &[u8]| {
        // SAFETY: write(2) of a live buffer; nothing to do if it fails.
        unsafe { libc::write(libc::STDERR_FILENO, text.as_ptr().cast(), text.len()) };
    };
    write(b"aurl: killed by ");
    write(name.as_bytes());
    write(b" (a crash, in aurl or a library it calls); the stack:\n");
    let mut frames = [std::ptr::null_mut(); 64];
    // SAFETY: backtrace fills at most the 64 slots it is given; backtrace_symbols_fd reads
    // the `depth` of them it filled and writes to stderr without allocating.
    unsafe {
        let depth = libc::backtrace(frames.as_mut_ptr(), frames.len() as libc::c_int);
        libc::backtrace_symbols_fd(frames.as_ptr(), depth, libc::STDERR_FILENO);
    }
    // End as the signal would have: blocked while this runs, it is delivered on return.
    // SAFETY: both are async-signal-safe.
    unsafe {
        libc::signal(signal, libc::SIG_DFL);
        libc::raise(signal);
    }
}

#[cfg(all(test, target_os = "linux", target_env = "gnu"))]
mod tests {
    use std::os::unix::process::ExitStatusExt;
    use std::process::Command;

    /// Which crash the test process below, started again by [`crash`], is to have.
    const CRASH: &str = "AURL_TEST_CRASH";

    /// This test binary again, running only `test` with `CRASH` set to `how`.
    fn crash(test: &str, how: &str) -> std::process::Output {
        Command::new(std::env::current_exe().unwrap())
            .args(["--exact", test, "--nocapture", "--test-threads", "1"])
            .env(CRASH, how)
            .output()
            .unwrap()
    }

    /// The crashing half of the tests: does nothing unless started by [`crash`].
    #[test]
    fn crash_when_asked() {
        match std::env::var(CRASH).as_deref() {
            Ok("segfault") => {
                super::report();
                // SAFETY: a fault on purpose, delivered to this thread as a real one is.
                unsafe { libc::raise(libc::SIGSEGV) };
            }
            Ok("overflow") => {
                super::report();
                std::thread::spawn(|| {
                    fn deeper(depth: u64) -> u64 {
                        let frame = std::hint::black_box([depth; 512]);
                        if frame[7] == u64::MAX {
                            return 0;
                        }
                        deeper(frame[7] + 1) + frame[3]
                    }
                    deeper(0)
                })
                .join()
                .unwrap();
            }
            _ => {}
        }
    }

    #[test]
    fn a_fault_names_its_signal_and_the_stack_then_ends_the_process_by_it() {
        let out = crash("fatal_signal::tests::crash_when_asked", "segfault");
        let said = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.signal(), Some(libc::SIGSEGV), "{said}");
        assert!(said.contains("aurl: killed by SIGSEGV"), "{said}");
        // The stack names the handler's caller's frames (libc's raise, at least).
        let stack = said.split("the stack:\n").nth(1).unwrap_or("");
        assert!(stack.lines().count() >= 3, "{said}");
    }

    #[test]
    fn a_stack_overflow_is_still_reported_as_rust_reports_it() {
        let out = crash("fatal_signal::tests::crash_when_asked", "overflow");
        let said = String::from_utf8_lossy(&out.stderr);
        assert!(said.contains("has overflowed its stack"), "{said}");
        assert_eq!(out.status.signal(), Some(libc::SIGABRT), "{said}");
    }
}

//! SIGINT, SIGTERM and SIGHUP while a command writes its outputs: the partial files and folders it
//! has not finished are removed (`files::remove_partials`), and it exits with 128 + the signal.
//! The signals are blocked in every thread and taken by one that waits for them, so the removal
//! runs as ordinary code, not in a signal handler. Commands that run on tokio (acquisition, the
//! viewer, the instruments) handle Ctrl-C themselves and do not install this.

/// Blocks the signals in this thread (and so in every thread it starts from now on) and starts
/// the thread that takes them. Call before any other thread exists.
pub fn install() {
    // SAFETY: a zeroed sigset_t is a valid argument to sigemptyset, which initializes it; the
    // set is only read afterwards.
    let set = unsafe {
        let mut set: libc::sigset_t = std::mem::zeroed();
        libc::sigemptyset(&mut set);
        for signal in [libc::SIGINT, libc::SIGTERM, libc::SIGHUP] {
            libc::sigaddset(&mut set, signal);
        }
        libc::pthread_sigmask(libc::SIG_BLOCK, &set, std::ptr::null_mut());
        set
    };
    std::thread::spawn(move || {
        let mut signal = 0;
        // SAFETY: sigwait reads the initialized set and writes the signal taken.
        if unsafe { libc::sigwait(&set, &mut signal) } != 0 {
            return;
        }
        let removed = tson_engine::files::remove_partials();
        let what = if removed.is_empty() {
            String::new()
        } else {
            format!("; removed {} unfinished output(s)", removed.len())
        };
        eprintln!("tson: interrupted{what}");
        std::process::exit(128 + signal);
    });
}

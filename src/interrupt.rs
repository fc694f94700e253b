//! Ctrl-C and SIGTERM (and SIGHUP), for every command: never a silent death by signal.
//!
//! Until a stage says it can end cleanly ([`cooperate`]), a signal ends the process at once
//! with a message naming the stage and exit status 1: nothing partial is lost, since every
//! cache entry is written to a temporary file and renamed into place (a leftover temporary is
//! removed on the next run) and the child tools die with their process group. In the
//! co-simulation and the export, a signal sets [`INTERRUPTED`]: the run ends after its
//! current epoch with every output written (exit 1); a second signal quits at once (130).

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

/// Set by a signal once a stage [`cooperate`]s.
pub static INTERRUPTED: AtomicBool = AtomicBool::new(false);

static COOPERATIVE: AtomicBool = AtomicBool::new(false);

static STAGE: Mutex<&'static str> = Mutex::new("starting");

/// What the first signal prints once a stage cooperates.
static ON_SIGNAL: Mutex<&'static str> = Mutex::new("interrupted");

/// Installs the handler (once, at start).
pub fn install() {
    let installed = ctrlc::set_handler(|| {
        if COOPERATIVE.load(Ordering::SeqCst) {
            if INTERRUPTED.swap(true, Ordering::SeqCst) {
                std::process::exit(130);
            }
            eprintln!("{}", ON_SIGNAL.lock().map_or("interrupted", |s| *s));
            return;
        }
        let stage = STAGE.lock().map_or("working", |s| *s);
        eprintln!(
            "\nerror: interrupted (Ctrl-C or SIGTERM) while {stage}\nfix: none needed: nothing partial was kept (the cache holds only whole entries); run the command again"
        );
        std::process::exit(1);
    });
    if let Err(e) = installed {
        tracing::warn!("Ctrl-C and SIGTERM will end dreamr without a message: {e}");
    }
}

/// Names what the process is doing, for the message of a signal.
pub fn stage(what: &'static str) {
    if let Ok(mut s) = STAGE.lock() {
        *s = what;
    }
}

/// From now on a signal sets [`INTERRUPTED`] and prints `message` instead of ending the
/// process (a second signal ends it with 130).
pub fn cooperate(message: &'static str) {
    if let Ok(mut s) = ON_SIGNAL.lock() {
        *s = message;
    }
    COOPERATIVE.store(true, Ordering::SeqCst);
}

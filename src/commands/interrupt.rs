//! Ctrl-C for the long commands (`run`, `paper`, `study`, `sweep`): the first press asks the run
//! to stop (between curves, or at the sweep's next step) and keep what it has, a second one
//! leaves at once.

use std::sync::atomic::{AtomicBool, Ordering};

/// Set by Ctrl-C: the run stops between curves, keeps what it has and flushes the recording.
static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Whether Ctrl-C was pressed.
pub(super) fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

/// Makes Ctrl-C set [`interrupted`] (a second press exits with 130).
pub(super) fn install_interrupt_handler() {
    let _ = ctrlc::set_handler(|| {
        if INTERRUPTED.swap(true, Ordering::SeqCst) {
            // A second Ctrl-C: leave at once.
            std::process::exit(130);
        }
        eprintln!("\ninterrupted: stopping, saving what is computed (Ctrl-C again to quit at once)");
    });
}

/// A case's progress on stderr that stops the case on Ctrl-C (after
/// [`install_interrupt_handler`]).
pub(super) fn case_progress(what: &'static str, quiet: bool) -> mountfrf::sinks::progress::CaseProgress {
    install_interrupt_handler();
    mountfrf::sinks::progress::CaseProgress::new(what, quiet, interrupted)
}

/// An interrupted case, once its outputs are written: says so and gives the exit code 130.
pub(super) fn interrupted_exit(report: &mountfrf::analysis::report::CaseReport) -> Option<u8> {
    report.interrupted.then(|| {
        eprintln!("interrupted: the outputs hold what was computed before (marked `interrupted: true` in the JSON)");
        130
    })
}

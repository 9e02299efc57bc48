//! Ctrl-C for the long commands (`run`, `paper`, `study`): the first press asks the run to stop
//! between curves and keep what it has, a second one leaves at once.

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
        eprintln!("\ninterrupted: finishing the current curve, saving what is computed (Ctrl-C again to quit at once)");
    });
}

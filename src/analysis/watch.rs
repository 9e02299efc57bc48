//! What watches one analysed case as it goes ([`report::analyse_watched`]): the phase it is in
//! (continuation, level set, isolated branches, stability, stepped sine), every continuation
//! step, and whether to stop (Ctrl-C). A progress bar and the interrupt flag live in the
//! commands and sinks; nothing here prints.
//!
//! [`report::analyse_watched`]: crate::analysis::report::analyse_watched

use crate::solve::continuation::{Observer, StepRecord};

/// A phase of an analysed case, in the order they run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// The connected branch (the inverse problem's sweeps with `--x-max`).
    Continuation,
    /// The level set at the case's force and its agreement with the connected branch.
    LevelSet,
    /// Isolated branches: the level set's loops, each traced by continuation.
    IsolatedBranches,
    /// The slow-flow stability of every point of the connected branch.
    Stability,
    /// The upward and downward stepped-sine sweeps.
    Stepped,
}

impl Phase {
    /// In words, for a progress line and for the note of a phase the interrupt left out.
    pub fn describe(self) -> &'static str {
        match self {
            Phase::Continuation => "continuation",
            Phase::LevelSet => "level set check",
            Phase::IsolatedBranches => "isolated-branch search",
            Phase::Stability => "stability",
            Phase::Stepped => "stepped sine",
        }
    }
}

/// Watches a case: told each phase as it starts and each continuation step, asked whether to
/// stop before each phase and at every step.
pub trait Watch: Sync {
    fn phase(&self, _phase: Phase) {}
    fn step(&self, _record: &StepRecord) {}
    fn cancelled(&self) -> bool {
        false
    }
}

/// Watches nothing and never stops.
pub struct Unwatched;
impl Watch for Unwatched {}

/// A continuation [`Observer`] that passes every step to a [`Watch`] and stops when it is
/// cancelled.
pub struct Steps<'a>(pub &'a dyn Watch);

impl Observer for Steps<'_> {
    fn on_step(&mut self, record: &StepRecord) {
        self.0.step(record)
    }
    fn interrupted(&self) -> bool {
        self.0.cancelled()
    }
}

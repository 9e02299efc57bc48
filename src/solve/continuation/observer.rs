//! What a sweep reports as it goes: a [`StepRecord`] per step, accepted or rejected (with why),
//! to an [`Observer`] that may also ask the loop to stop.

use serde::Serialize;

/// What one step did, for observers.
#[derive(Clone, Debug, Serialize)]
pub struct StepRecord {
    pub step_index: usize,
    pub freq_hz: f64,
    pub x_pp_mm: f64,
    pub step_length: f64,
    pub newton_iters: usize,
    pub accepted: bool,
    /// Why a rejected step was rejected (`None` when accepted).
    pub rejected: Option<Rejection>,
}

/// Why the corrector's result of a step was not accepted (the step is retried shorter).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Rejection {
    /// The predictor or the corrected point lies where a mount parameter is not positive.
    NonPhysical,
    /// Newton's iteration diverged, stalled or hit its iteration limit.
    CorrectorFailed,
    /// The tangent turned by more than `max_turn_deg`.
    TurnTooLarge,
    /// The corrected point fell back along the arc.
    FellBack,
}

impl Rejection {
    pub fn describe(self) -> &'static str {
        match self {
            Rejection::NonPhysical => "non-physical amplitude",
            Rejection::CorrectorFailed => "corrector did not converge",
            Rejection::TurnTooLarge => "tangent turned too far",
            Rejection::FellBack => "point fell back along the arc",
        }
    }
}

/// Watches a sweep step by step, as argmin's observers watch its executor: after every step,
/// accepted or rejected, the loop calls [`Observer::on_step`], then asks
/// [`Observer::interrupted`] whether to stop (Ctrl-C). Nothing in the solver depends on what an
/// observer does with the steps.
pub trait Observer {
    fn on_step(&mut self, _record: &StepRecord) {}
    /// Checked after every step: `true` ends the sweep with [`StopReason::Interrupted`].
    fn interrupted(&self) -> bool {
        false
    }
}

/// An observer that watches nothing.
pub struct NoObserver;
impl Observer for NoObserver {}

impl<F: FnMut(&StepRecord)> Observer for F {
    fn on_step(&mut self, record: &StepRecord) {
        self(record)
    }
}

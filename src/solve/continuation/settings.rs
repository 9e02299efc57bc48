//! The settings of a sweep: its band, step lengths, corrector tolerance and turning limit.
//! The fields are public for struct-update syntax; the `with_*` setters (argmin's pattern)
//! validate and return `Result`, and [`ContinuationSettings::validate`] runs at every sweep's
//! start, so unchecked settings never reach the loop.

use super::ContinuationError;
use serde::Serialize;

#[derive(Clone, Debug, Serialize)]
pub struct ContinuationSettings {
    pub freq_from_hz: f64,
    pub freq_to_hz: f64,
    /// First, smallest and largest step, in scaled arc length.
    pub initial_step: f64,
    pub min_step: f64,
    pub max_step: f64,
    pub max_points: usize,
    /// Corrector tolerance on the scaled Newton step (infinity norm).
    pub newton_tol: f64,
    pub max_newton_iters: usize,
    /// A step whose tangent turns by more than this is retried shorter (keeps peaks resolved).
    pub max_turn_deg: f64,
}

impl Default for ContinuationSettings {
    fn default() -> Self {
        ContinuationSettings {
            freq_from_hz: 0.5,
            freq_to_hz: 50.0,
            initial_step: 0.01,
            min_step: 1e-7,
            max_step: 0.05,
            max_points: 20_000,
            newton_tol: 1e-11,
            max_newton_iters: 12,
            max_turn_deg: 12.0,
        }
    }
}

fn invalid(message: String) -> ContinuationError {
    ContinuationError::Settings(message)
}

impl ContinuationSettings {
    /// The band: two different positive frequencies (Hz); `from > to` sweeps downward.
    pub fn with_band(mut self, from_hz: f64, to_hz: f64) -> Result<Self, ContinuationError> {
        if !(from_hz.is_finite() && to_hz.is_finite() && from_hz > 0.0 && to_hz > 0.0 && from_hz != to_hz) {
            return Err(invalid(format!(
                "the band {from_hz} .. {to_hz} Hz must be two different positive frequencies"
            )));
        }
        self.freq_from_hz = from_hz;
        self.freq_to_hz = to_hz;
        Ok(self)
    }

    /// First, smallest and largest step in scaled arc length: `0 < min <= initial <= max`.
    pub fn with_steps(mut self, initial: f64, min: f64, max: f64) -> Result<Self, ContinuationError> {
        if !(min > 0.0 && min <= initial && initial <= max && max.is_finite()) {
            return Err(invalid(format!(
                "the steps must satisfy 0 < min <= initial <= max, got min {min}, initial {initial}, max {max}"
            )));
        }
        (self.initial_step, self.min_step, self.max_step) = (initial, min, max);
        Ok(self)
    }

    /// Corrector tolerance (scaled, in (0, 1e-3]) and its iteration limit (at least 2).
    pub fn with_newton(mut self, tol: f64, max_iters: usize) -> Result<Self, ContinuationError> {
        if !(tol > 0.0 && tol <= 1e-3) {
            return Err(invalid(format!("the Newton tolerance must lie in (0, 1e-3], got {tol}")));
        }
        if max_iters < 2 {
            return Err(invalid(format!("the corrector needs at least 2 iterations, got {max_iters}")));
        }
        (self.newton_tol, self.max_newton_iters) = (tol, max_iters);
        Ok(self)
    }

    /// The largest turn of the tangent per step, in (0, 90) degrees.
    pub fn with_max_turn_deg(mut self, deg: f64) -> Result<Self, ContinuationError> {
        if !(deg > 0.0 && deg < 90.0) {
            return Err(invalid(format!("the largest turn per step must lie in (0, 90) degrees, got {deg}")));
        }
        self.max_turn_deg = deg;
        Ok(self)
    }

    /// The most points a branch may have (at least 2).
    pub fn with_max_points(mut self, points: usize) -> Result<Self, ContinuationError> {
        if points < 2 {
            return Err(invalid(format!("a branch needs at least 2 points, got max_points = {points}")));
        }
        self.max_points = points;
        Ok(self)
    }

    /// Checks settings made with struct literals the way the setters do.
    pub fn validate(&self) -> Result<(), ContinuationError> {
        self.clone()
            .with_band(self.freq_from_hz, self.freq_to_hz)?
            .with_steps(self.initial_step, self.min_step, self.max_step)?
            .with_newton(self.newton_tol, self.max_newton_iters)?
            .with_max_turn_deg(self.max_turn_deg)?
            .with_max_points(self.max_points)
            .map(|_| ())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn message(r: Result<ContinuationSettings, ContinuationError>) -> String {
        r.unwrap_err().to_string()
    }

    #[test]
    fn setters_check_their_values_and_say_what_is_wrong() {
        let d = ContinuationSettings::default();
        assert_eq!(
            message(d.clone().with_band(0.5, 0.5)),
            "invalid sweep settings: the band 0.5 .. 0.5 Hz must be two different positive frequencies"
        );
        assert_eq!(
            message(d.clone().with_band(-1.0, 50.0)),
            "invalid sweep settings: the band -1 .. 50 Hz must be two different positive frequencies"
        );
        assert_eq!(
            message(d.clone().with_steps(0.1, 0.2, 0.3)),
            "invalid sweep settings: the steps must satisfy 0 < min <= initial <= max, got min 0.2, initial 0.1, max 0.3"
        );
        assert_eq!(
            message(d.clone().with_newton(0.0, 12)),
            "invalid sweep settings: the Newton tolerance must lie in (0, 1e-3], got 0"
        );
        assert_eq!(
            message(d.clone().with_newton(1e-10, 1)),
            "invalid sweep settings: the corrector needs at least 2 iterations, got 1"
        );
        assert_eq!(
            message(d.clone().with_max_turn_deg(90.0)),
            "invalid sweep settings: the largest turn per step must lie in (0, 90) degrees, got 90"
        );
        assert_eq!(
            message(d.clone().with_max_points(1)),
            "invalid sweep settings: a branch needs at least 2 points, got max_points = 1"
        );
        let ok = d.with_band(50.0, 0.5).unwrap().with_steps(0.01, 1e-6, 0.1).unwrap();
        assert_eq!((ok.freq_from_hz, ok.freq_to_hz, ok.min_step), (50.0, 0.5, 1e-6));
        assert!(ok.validate().is_ok());
        assert!(ContinuationSettings { max_step: -1.0, ..ok }.validate().is_err());
    }
}

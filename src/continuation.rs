//! Newton-Raphson start (Eq. 22) and pseudo-arclength continuation (Eqs. 23-25) of
//! `rho(xi, w) = 0`: tangent from the QR factorisation of `J^T`, Moore-Penrose corrector,
//! step-length control, turning points and local maxima located exactly along the arc, and a
//! diagnosis where a sweep ends early. Watchers (progress bars, recordings) are
//! [`Observer`]s; the solver prints nothing.
//!
//! The arc length is measured in scaled variables (`xi_j / s_j`, `w / |w_end - w_start|`, with
//! `s_j` variable `j`'s largest linear amplitude over the band), so a sweep takes the same steps in any
//! units: Section 3.7's unit change leaves the result unchanged to rounding.

use crate::hbm::HbmProblem;
use crate::linear::unit_response;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;

pub const TWO_PI: f64 = 2.0 * std::f64::consts::PI;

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

/// One converged point of a branch.
#[derive(Clone, Debug)]
pub struct BranchPoint {
    /// rad/s
    pub w: f64,
    pub xi: DVector<f64>,
    /// Mount amplitude, m p-p.
    pub x_pp_m: f64,
    /// Unit tangent in scaled variables `[xi / s; w / s_w]`, oriented along the sweep.
    pub tangent: DVector<f64>,
    /// Arc length of the step that reached this point (0 for the start).
    pub step: f64,
    pub newton_iters: usize,
}

impl BranchPoint {
    pub fn freq_hz(&self) -> f64 {
        self.w / TWO_PI
    }
}

/// What one step did, for observers.
#[derive(Clone, Debug, Serialize)]
pub struct StepRecord {
    pub step_index: usize,
    pub freq_hz: f64,
    pub x_pp_mm: f64,
    pub step_length: f64,
    pub newton_iters: usize,
    pub accepted: bool,
}

/// Watches a sweep step by step; nothing in the solver depends on it.
pub trait Observer {
    fn on_step(&mut self, _record: &StepRecord) {}
}

/// An observer that watches nothing.
pub struct NoObserver;
impl Observer for NoObserver {}

impl<F: FnMut(&StepRecord)> Observer for F {
    fn on_step(&mut self, record: &StepRecord) {
        self(record)
    }
}

/// Why a sweep stopped.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum StopReason {
    /// Reached the end of the band.
    Completed,
    /// An isolated branch traced all the way round.
    Closed,
    /// An isolated branch that leaves the band.
    LeftBand {
        freq_hz: f64,
        x_pp_mm: f64,
    },
    /// The branch runs into amplitudes where a mount parameter is not positive.
    NonPhysical {
        parameter: String,
        freq_hz: f64,
        x_pp_mm: f64,
        limit_x_pp_mm: f64,
        step_length: f64,
    },
    /// The corrector kept failing down to the smallest step.
    StepTooSmall {
        freq_hz: f64,
        x_pp_mm: f64,
        step_length: f64,
    },
    /// The branch folded back past the start of the band.
    ReturnedToStart {
        freq_hz: f64,
        x_pp_mm: f64,
    },
    MaxPoints {
        points: usize,
        freq_hz: f64,
        x_pp_mm: f64,
    },
}

impl StopReason {
    pub fn is_completed(&self) -> bool {
        matches!(self, StopReason::Completed)
    }

    pub fn describe(&self) -> String {
        match self {
            StopReason::Completed => "reached the end of the band".into(),
            StopReason::NonPhysical { parameter, freq_hz, x_pp_mm, limit_x_pp_mm, step_length } => format!(
                "stopped at {freq_hz:.3} Hz, X = {x_pp_mm:.4} mm p-p: the branch runs into X = {limit_x_pp_mm:.4} mm p-p where {parameter} <= 0 (non-physical fit); last step length {step_length:.2e}"
            ),
            StopReason::StepTooSmall { freq_hz, x_pp_mm, step_length } => format!(
                "corrector failed at {freq_hz:.3} Hz, X = {x_pp_mm:.4} mm p-p with the step length down to {step_length:.2e}"
            ),
            StopReason::ReturnedToStart { freq_hz, x_pp_mm } => {
                format!("the branch folded back past the start of the band at {freq_hz:.3} Hz, X = {x_pp_mm:.4} mm p-p")
            }
            StopReason::MaxPoints { points, freq_hz, x_pp_mm } => {
                format!("stopped after {points} points at {freq_hz:.3} Hz, X = {x_pp_mm:.4} mm p-p")
            }
            StopReason::Closed => "the isolated branch closed on itself".into(),
            StopReason::LeftBand { freq_hz, x_pp_mm } => {
                format!("the branch leaves the band at {freq_hz:.3} Hz, X = {x_pp_mm:.4} mm p-p")
            }
        }
    }
}

#[derive(Debug, thiserror::Error, Clone, PartialEq)]
pub enum ContinuationError {
    #[error("Newton-Raphson found no start point at {freq_hz:.3} Hz for F = {force_n} N ({why})")]
    NoStart { freq_hz: f64, force_n: f64, why: String },
    #[error("the start point at {freq_hz:.3} Hz has X = {x_pp_mm:.4} mm p-p where {parameter} <= 0: lower the force")]
    StartNonPhysical { freq_hz: f64, x_pp_mm: f64, parameter: String },
    #[error("invalid sweep settings: {0}")]
    Settings(String),
}

/// A point where `dw/ds = 0`.
#[derive(Clone, Debug, Serialize)]
pub struct TurningPoint {
    pub freq_hz: f64,
    pub x_pp_mm: f64,
    /// Index of the branch point just before it.
    pub after_index: usize,
}

#[derive(Clone, Debug, Default, Serialize)]
pub struct SweepStats {
    pub points: usize,
    pub rejected_steps: usize,
    pub newton_iterations: usize,
    pub jacobian_evaluations: usize,
}

/// A traced branch: its points, turning points and how it ended.
#[derive(Clone, Debug)]
pub struct Sweep {
    pub force: f64,
    pub points: Vec<BranchPoint>,
    pub turning_points: Vec<TurningPoint>,
    pub stop: StopReason,
    pub stats: SweepStats,
    pub scales: Scales,
}

/// Variable and row scales of a sweep.
#[derive(Clone, Debug)]
pub struct Scales {
    pub xi: DVector<f64>,
    pub w: f64,
    pub rows: DVector<f64>,
}

/// Solves, predicts and corrects for one problem; holds the scales.
pub struct Tracer<'p, 'a> {
    pub problem: &'p HbmProblem<'a>,
    pub scales: Scales,
    pub settings: ContinuationSettings,
    jacobians: std::cell::Cell<usize>,
}

fn nonfinite(v: &DVector<f64>) -> bool {
    v.iter().any(|x| !x.is_finite())
}

impl<'p, 'a> Tracer<'p, 'a> {
    pub fn new(problem: &'p HbmProblem<'a>, scales: Scales, settings: ContinuationSettings) -> Self {
        Tracer { problem, scales, settings, jacobians: std::cell::Cell::new(0) }
    }

    /// Scales for a sweep: each variable's largest amplitude over the band in the linear
    /// response frozen at the start amplitude (so that no variable's resonance dominates the
    /// arc length), and each row's largest scaled Jacobian entry at the start point.
    pub fn scales_for(problem: &HbmProblem, xi: &DVector<f64>, w: f64, band: (f64, f64)) -> Scales {
        let n = problem.system.dim();
        let x0 = problem.mount_amplitude_pp(xi);
        let mut amp = vec![0.0f64; n];
        for j in 0..n {
            amp[j] = xi[3 * j + 1].hypot(xi[3 * j + 2]);
        }
        let (w_lo, w_hi) = (band.0.min(band.1), band.0.max(band.1));
        for k in 0..=200 {
            let wk = w_lo * (w_hi / w_lo).powf(k as f64 / 200.0);
            if let Some(z) = unit_response(problem.system, wk, x0) {
                for j in 0..n {
                    amp[j] = amp[j].max(z[j].norm() * problem.force);
                }
            }
        }
        let largest = amp.iter().cloned().fold(0.0, f64::max).max(1e-300);
        let mut s = DVector::zeros(3 * n);
        for j in 0..n {
            let a = if amp[j] > 1e-12 * largest { amp[j] } else { largest };
            for c in 0..3 {
                s[3 * j + c] = a;
            }
        }
        let lin = problem.linearise(xi, w);
        let mut rows = DVector::zeros(3 * n);
        for i in 0..3 * n {
            let mut r: f64 = 0.0;
            for j in 0..3 * n {
                r = r.max((lin.d_xi[(i, j)] * s[j]).abs());
            }
            rows[i] = if r > 0.0 { 1.0 / r } else { 1.0 };
        }
        Scales { xi: s, w: (w_hi - w_lo), rows }
    }

    fn to_scaled(&self, xi: &DVector<f64>, w: f64) -> DVector<f64> {
        let m = xi.len();
        DVector::from_fn(m + 1, |i, _| if i < m { xi[i] / self.scales.xi[i] } else { w / self.scales.w })
    }

    fn from_scaled(&self, u: &DVector<f64>) -> (DVector<f64>, f64) {
        let m = u.len() - 1;
        (DVector::from_fn(m, |i, _| u[i] * self.scales.xi[i]), u[m] * self.scales.w)
    }

    /// Scaled residual and augmented Jacobian `J = [rho_xi S, rho_w s_w]` (rows scaled).
    fn scaled_system(&self, u: &DVector<f64>) -> (DVector<f64>, DMatrix<f64>) {
        self.jacobians.set(self.jacobians.get() + 1);
        let (xi, w) = self.from_scaled(u);
        let lin = self.problem.linearise(&xi, w);
        let m = xi.len();
        let mut j = DMatrix::zeros(m, m + 1);
        for r in 0..m {
            let rs = self.scales.rows[r];
            for c in 0..m {
                j[(r, c)] = lin.d_xi[(r, c)] * self.scales.xi[c] * rs;
            }
            j[(r, m)] = lin.d_w[r] * self.scales.w * rs;
        }
        let res = lin.residual.component_mul(&self.scales.rows);
        (res, j)
    }

    /// The tangent: last column of `Q` in the QR factorisation of `J^T` (padded to square),
    /// oriented so that `t . orient > 0`.
    fn tangent(j: &DMatrix<f64>, orient: &DVector<f64>) -> DVector<f64> {
        let m = j.nrows();
        let mut jt = DMatrix::zeros(m + 1, m + 1);
        jt.view_mut((0, 0), (m + 1, m)).copy_from(&j.transpose());
        let q = jt.qr().q();
        let mut t: DVector<f64> = q.column(m).into_owned();
        t /= t.norm();
        if t.dot(orient) < 0.0 {
            t = -t;
        }
        t
    }

    pub fn tangent_at(&self, u: &DVector<f64>, orient: &DVector<f64>) -> DVector<f64> {
        let (_, j) = self.scaled_system(u);
        Self::tangent(&j, orient)
    }

    /// Moore-Penrose corrector (Eq. 25): `u <- u - J^+ rho` with `J^+ = J^T (J J^T)^-1`.
    fn correct(&self, mut u: DVector<f64>) -> Option<(DVector<f64>, usize, DMatrix<f64>)> {
        let mut last = f64::INFINITY;
        for it in 1..=self.settings.max_newton_iters {
            let (res, j) = self.scaled_system(&u);
            if nonfinite(&res) {
                return None;
            }
            let jjt = &j * j.transpose();
            let z = jjt.lu().solve(&res)?;
            let du = j.transpose() * z;
            let size = du.amax();
            if !size.is_finite() || (it > 3 && size > 0.5 * last) {
                return None;
            }
            u -= du;
            last = size;
            if size < self.settings.newton_tol {
                // The Jacobian of this iterate serves for the tangent: the last update is below
                // the tolerance, so re-evaluating it would change the tangent by as little.
                return Some((u, it, j));
            }
        }
        None
    }

    /// Bordered corrector at arc length `h` from `u0` along `t0`: solves `rho = 0`,
    /// `t0 . (u - u0) = h` (used to place events exactly).
    pub fn correct_on_arc(&self, u0: &DVector<f64>, t0: &DVector<f64>, h: f64) -> Option<DVector<f64>> {
        let m = u0.len() - 1;
        let mut u = u0 + t0 * h;
        for _ in 0..30 {
            let (res, j) = self.scaled_system(&u);
            let mut a = DMatrix::zeros(m + 1, m + 1);
            a.view_mut((0, 0), (m, m + 1)).copy_from(&j);
            for c in 0..=m {
                a[(m, c)] = t0[c];
            }
            let mut b = DVector::zeros(m + 1);
            b.rows_mut(0, m).copy_from(&res);
            b[m] = t0.dot(&(&u - u0)) - h;
            let du = a.lu().solve(&b)?;
            u -= &du;
            if du.amax() < 1e-13 {
                return Some(u);
            }
        }
        None
    }

    /// Newton at a fixed frequency (Eq. 22) from a guess.
    pub fn newton_at_fixed_w(&self, xi0: &DVector<f64>, w: f64) -> Option<(DVector<f64>, usize)> {
        let mut xi = xi0.clone();
        for it in 1..=50 {
            let lin = self.problem.linearise(&xi, w);
            self.jacobians.set(self.jacobians.get() + 1);
            let dx = lin.d_xi.lu().solve(&lin.residual)?;
            if nonfinite(&dx) {
                return None;
            }
            xi -= &dx;
            let rel = dx.iter().zip(self.scales.xi.iter()).map(|(d, s)| (d / s).abs()).fold(0.0, f64::max);
            if rel < 1e-12 {
                return Some((xi, it));
            }
        }
        None
    }

    pub fn point(&self, u: &DVector<f64>, tangent: DVector<f64>, step: f64, newton_iters: usize) -> BranchPoint {
        let (xi, w) = self.from_scaled(u);
        let x_pp_m = self.problem.mount_amplitude_pp(&xi);
        BranchPoint { w, xi, x_pp_m, tangent, step, newton_iters }
    }

    pub fn scaled_of(&self, p: &BranchPoint) -> DVector<f64> {
        self.to_scaled(&p.xi, p.w)
    }

    /// Locates a root of `event(point)` between branch points `a` and `b` (signs differ) along
    /// the arc, by the Illinois method on the arc length from `a`.
    pub fn locate_event(
        &self,
        a: &BranchPoint,
        b: &BranchPoint,
        event: &dyn Fn(&Tracer, &BranchPoint) -> f64,
    ) -> Option<BranchPoint> {
        let ua = self.scaled_of(a);
        let ub = self.scaled_of(b);
        let t0 = a.tangent.clone();
        let h1 = t0.dot(&(&ub - &ua));
        if h1 <= 0.0 {
            return None;
        }
        let eval = |h: f64| -> Option<(f64, BranchPoint)> {
            let u = self.correct_on_arc(&ua, &t0, h)?;
            let t = self.tangent_at(&u, &t0);
            let p = self.point(&u, t, h, 0);
            Some((event(self, &p), p))
        };
        let (mut lo, mut glo) = (0.0, event(self, a));
        let (mut hi, mut ghi) = (h1, event(self, b));
        if glo == 0.0 {
            return Some(a.clone());
        }
        if glo.signum() == ghi.signum() {
            return None;
        }
        let mut best = b.clone();
        let mut side = 0;
        for _ in 0..80 {
            let h = (lo * ghi - hi * glo) / (ghi - glo);
            let (g, p) = eval(h)?;
            best = p;
            if g == 0.0 {
                break;
            }
            if g.signum() == glo.signum() {
                lo = h;
                glo = g;
                if side == -1 {
                    ghi *= 0.5;
                }
                side = -1;
            } else {
                hi = h;
                ghi = g;
                if side == 1 {
                    glo *= 0.5;
                }
                side = 1;
            }
            if (hi - lo).abs() < 1e-14 * h1 {
                break;
            }
        }
        Some(best)
    }

    pub fn jacobian_evaluations(&self) -> usize {
        self.jacobians.get()
    }
}

/// The event "tangent's frequency component": zero at turning points.
pub fn turning_event(_tracer: &Tracer, p: &BranchPoint) -> f64 {
    p.tangent[p.tangent.len() - 1]
}

/// Derivative along the arc of the amplitude of `selector . q` (up to a positive factor):
/// zero at its local maxima and minima.
pub fn amplitude_slope_event(selector: &[f64]) -> impl Fn(&Tracer, &BranchPoint) -> f64 + '_ {
    move |tracer: &Tracer, p: &BranchPoint| {
        let (s, c) = tracer.problem.harmonic(&p.xi, selector);
        let (mut ds, mut dc) = (0.0, 0.0);
        for (i, &b) in selector.iter().enumerate() {
            ds += b * p.tangent[3 * i + 1] * tracer.scales.xi[3 * i + 1];
            dc += b * p.tangent[3 * i + 2] * tracer.scales.xi[3 * i + 2];
        }
        s * ds + c * dc
    }
}

/// Start guess at `w`: the linear response at a frozen amplitude, iterated on the amplitude.
pub fn linear_start_guess(problem: &HbmProblem, w: f64, x_guess_pp_m: f64) -> Option<DVector<f64>> {
    let mut x = x_guess_pp_m;
    let mut xi = None;
    for _ in 0..100 {
        let z = unit_response(problem.system, w, x)?;
        let zf: Vec<_> = z.iter().map(|v| v * problem.force).collect();
        let state = problem.state_from_complex(&zf);
        let x_new = problem.mount_amplitude_pp(&state);
        xi = Some(state);
        if !x_new.is_finite() || problem.system.violated_constraint(x_new).is_some() {
            break;
        }
        let done = (x_new - x).abs() < 1e-13 * x_new.abs();
        x = 0.5 * (x + x_new);
        if done {
            break;
        }
    }
    xi
}

/// Traces the branch that starts at `settings.freq_from_hz` (Newton-Raphson start), up or down
/// to `settings.freq_to_hz`.
pub fn sweep(
    problem: &HbmProblem,
    settings: &ContinuationSettings,
    observer: &mut dyn Observer,
) -> Result<Sweep, ContinuationError> {
    let (f0, f1) = (settings.freq_from_hz, settings.freq_to_hz);
    if !(f0.is_finite() && f1.is_finite() && f0 > 0.0 && f1 > 0.0 && f0 != f1) {
        return Err(ContinuationError::Settings(format!(
            "the band {f0} .. {f1} Hz must be two different positive frequencies"
        )));
    }
    if !(problem.force.is_finite() && problem.force > 0.0) {
        return Err(ContinuationError::Settings(format!("the force must be positive, got {} N", problem.force)));
    }
    let w0 = TWO_PI * f0;
    let w1 = TWO_PI * f1;
    let x_guess = 1e-4;
    let guess = linear_start_guess(problem, w0, x_guess).ok_or_else(|| ContinuationError::NoStart {
        freq_hz: f0,
        force_n: problem.force,
        why: "the linear system is singular".into(),
    })?;
    let provisional = Tracer::new(problem, Tracer::scales_for(problem, &guess, w0, (w0, w1)), settings.clone());
    let (xi_start, start_iters) =
        provisional.newton_at_fixed_w(&guess, w0).ok_or_else(|| ContinuationError::NoStart {
            freq_hz: f0,
            force_n: problem.force,
            why: "Newton-Raphson did not converge".into(),
        })?;
    let x_start = problem.mount_amplitude_pp(&xi_start);
    if let Some((name, _)) = problem.system.violated_constraint(x_start) {
        return Err(ContinuationError::StartNonPhysical {
            freq_hz: f0,
            x_pp_mm: x_start * 1e3,
            parameter: name.to_string(),
        });
    }
    let tracer = Tracer::new(problem, Tracer::scales_for(problem, &xi_start, w0, (w0, w1)), settings.clone());
    let mut s = follow(&tracer, settings, observer, &xi_start, w0, start_iters, (w0, w1), false);
    s.stats.jacobian_evaluations += provisional.jacobian_evaluations();
    Ok(s)
}

/// Follows a branch from a converged state: a sweep from one end of the band `(w0, w1)` to the
/// other (`closed_loop = false`), or around an isolated branch until it closes or leaves the
/// band (`closed_loop = true`, started in the direction of increasing frequency).
#[allow(clippy::too_many_arguments)]
fn follow(
    tracer: &Tracer,
    settings: &ContinuationSettings,
    observer: &mut dyn Observer,
    xi_start: &DVector<f64>,
    w_start: f64,
    start_iters: usize,
    (w0, w1): (f64, f64),
    closed_loop: bool,
) -> Sweep {
    let problem = tracer.problem;
    let dir = (w1 - w0).signum();
    let (w_lo, w_hi) = (w0.min(w1), w0.max(w1));
    let m = xi_start.len();
    let mut orient = DVector::zeros(m + 1);
    orient[m] = dir;
    let u_start = tracer.to_scaled(xi_start, w_start);
    let t_start = tracer.tangent_at(&u_start, &orient);
    let mut points = vec![tracer.point(&u_start, t_start, 0.0, start_iters)];
    let mut stats = SweepStats { newton_iterations: start_iters, ..Default::default() };
    let mut turning_points = Vec::new();
    let mut h = settings.initial_step;
    let cos_max = settings.max_turn_deg.to_radians().cos();
    let x_limit = problem.system.amplitude_limit(0.1);
    let mut step_index = 0;
    let mut travelled = 0.0;
    let limit_of = |name: &str| x_limit.as_ref().filter(|(_, n)| n == name).map(|(x, _)| *x);

    let stop = loop {
        let last = points.last().unwrap();
        if points.len() >= settings.max_points {
            break StopReason::MaxPoints { points: points.len(), freq_hz: last.freq_hz(), x_pp_mm: last.x_pp_m * 1e3 };
        }
        let u_last = tracer.scaled_of(last);
        let t_last = last.tangent.clone();
        let pred = &u_last + &t_last * h;
        let (xi_pred, _) = tracer.from_scaled(&pred);
        let x_pred = problem.mount_amplitude_pp(&xi_pred);
        let mut outcome = None;
        let mut nonphysical = None;
        if let Some((name, _)) = problem.system.violated_constraint(x_pred) {
            nonphysical = Some(name.to_string());
        } else if let Some((u, iters, j)) = tracer.correct(pred) {
            let (xi, _) = tracer.from_scaled(&u);
            let x = problem.mount_amplitude_pp(&xi);
            if let Some((name, _)) = problem.system.violated_constraint(x) {
                nonphysical = Some(name.to_string());
            } else {
                let t = Tracer::tangent(&j, &t_last);
                // Below a small step the curve is resolved anyway (near-cusps where branches meet).
                let turn_ok = t.dot(&t_last) >= cos_max || h <= 1e-4;
                // A corrected point must lie ahead along the arc, not fall back.
                let ahead = t_last.dot(&(&u - &u_last)) > 0.25 * h;
                if turn_ok && ahead {
                    outcome = Some((u, iters, t));
                }
                stats.newton_iterations += iters;
            }
        }
        step_index += 1;
        match outcome {
            Some((u, iters, t)) => {
                let p = tracer.point(&u, t, h, iters);
                observer.on_step(&StepRecord {
                    step_index,
                    freq_hz: p.freq_hz(),
                    x_pp_mm: p.x_pp_m * 1e3,
                    step_length: h,
                    newton_iters: iters,
                    accepted: true,
                });
                let last = points.last().unwrap();
                travelled += h;
                if closed_loop {
                    if p.w > w_hi || p.w < w_lo {
                        let (fp, xp) = (p.freq_hz(), p.x_pp_m * 1e3);
                        points.push(p);
                        break StopReason::LeftBand { freq_hz: fp, x_pp_mm: xp };
                    }
                    // Closed when the branch comes back to its start, heading the same way.
                    let back = (&u - &u_start).norm();
                    if travelled > 4.0 * settings.max_step && back < 1.5 * h && p.tangent.dot(&points[0].tangent) > 0.0
                    {
                        points.push(p);
                        let first = points[0].clone();
                        points.push(first);
                        break StopReason::Closed;
                    }
                }
                if !closed_loop && (p.w - w1) * dir >= 0.0 {
                    // Past the end: land exactly on w1.
                    let frac = (w1 - last.w) / (p.w - last.w);
                    let guess = &last.xi + (&p.xi - &last.xi) * frac;
                    if let Some((xi, it)) = tracer.newton_at_fixed_w(&guess, w1) {
                        let u = tracer.to_scaled(&xi, w1);
                        let t = tracer.tangent_at(&u, &last.tangent);
                        points.push(tracer.point(&u, t, h * frac, it));
                    } else {
                        points.push(p);
                    }
                    break StopReason::Completed;
                }
                if !closed_loop && (p.w - w0) * dir < 0.0 {
                    let fp = p.freq_hz();
                    let xp = p.x_pp_m * 1e3;
                    points.push(p);
                    break StopReason::ReturnedToStart { freq_hz: fp, x_pp_mm: xp };
                }
                if last.tangent[m] * p.tangent[m] < 0.0 {
                    let i = points.len() - 1;
                    if let Some(tp) = tracer.locate_event(&points[i], &p, &turning_event) {
                        turning_points.push(TurningPoint {
                            freq_hz: tp.freq_hz(),
                            x_pp_mm: tp.x_pp_m * 1e3,
                            after_index: i,
                        });
                    }
                }
                points.push(p);
                if iters <= 3 {
                    h = (h * 1.6).min(settings.max_step);
                } else if iters > 6 {
                    h *= 0.6;
                }
            }
            None => {
                stats.rejected_steps += 1;
                observer.on_step(&StepRecord {
                    step_index,
                    freq_hz: last.freq_hz(),
                    x_pp_mm: last.x_pp_m * 1e3,
                    step_length: h,
                    newton_iters: 0,
                    accepted: false,
                });
                h *= 0.5;
                if h < settings.min_step {
                    let last = points.last().unwrap();
                    break match nonphysical {
                        Some(parameter) => StopReason::NonPhysical {
                            limit_x_pp_mm: limit_of(&parameter).unwrap_or(last.x_pp_m) * 1e3,
                            parameter,
                            freq_hz: last.freq_hz(),
                            x_pp_mm: last.x_pp_m * 1e3,
                            step_length: h,
                        },
                        None => StopReason::StepTooSmall {
                            freq_hz: last.freq_hz(),
                            x_pp_mm: last.x_pp_m * 1e3,
                            step_length: h,
                        },
                    };
                }
            }
        }
    };
    stats.points = points.len();
    stats.jacobian_evaluations = tracer.jacobian_evaluations();
    Sweep { force: problem.force, points, turning_points, stop, stats, scales: tracer.scales.clone() }
}

/// Traces an isolated branch by continuation from one of its points `(freq_hz, x_pp_m)` (for
/// example a level-set vertex): the start state is the linear response frozen at that
/// amplitude, polished by Newton-Raphson at fixed frequency.
pub fn trace_isolated(
    problem: &HbmProblem,
    settings: &ContinuationSettings,
    freq_hz: f64,
    x_pp_m: f64,
) -> Result<Sweep, ContinuationError> {
    let w = TWO_PI * freq_hz;
    let band = (TWO_PI * settings.freq_from_hz, TWO_PI * settings.freq_to_hz);
    let no_start = |why: &str| ContinuationError::NoStart { freq_hz, force_n: problem.force, why: why.into() };
    let z = unit_response(problem.system, w, x_pp_m).ok_or_else(|| no_start("the linear system is singular"))?;
    let zf: Vec<_> = z.iter().map(|v| v * problem.force).collect();
    let guess = problem.state_from_complex(&zf);
    let tracer = Tracer::new(problem, Tracer::scales_for(problem, &guess, w, band), settings.clone());
    let (xi, iters) = tracer.newton_at_fixed_w(&guess, w).ok_or_else(|| no_start("Newton-Raphson did not converge"))?;
    let (lo, hi) = (band.0.min(band.1), band.0.max(band.1));
    Ok(follow(&tracer, settings, &mut NoObserver, &xi, w, iters, (lo, hi), true))
}

/// A refined local maximum of one response along a branch.
#[derive(Clone, Debug, Serialize)]
pub struct Maximum {
    pub freq_hz: f64,
    /// Response amplitude, m p-p.
    pub amplitude_pp_m: f64,
    /// Mount amplitude there, m p-p.
    pub x_pp_m: f64,
    pub index: usize,
}

/// All local maxima of the amplitude of `selector . q` along a sweep, placed exactly.
pub fn local_maxima(
    problem: &HbmProblem,
    sweep: &Sweep,
    selector: &[f64],
    settings: &ContinuationSettings,
) -> Vec<Maximum> {
    let tracer = Tracer::new(problem, sweep.scales.clone(), settings.clone());
    let event = amplitude_slope_event(selector);
    let mut out = Vec::new();
    for i in 0..sweep.points.len().saturating_sub(1) {
        let (a, b) = (&sweep.points[i], &sweep.points[i + 1]);
        let (ga, gb) = (event(&tracer, a), event(&tracer, b));
        if ga > 0.0 && gb <= 0.0 {
            let p = if gb == 0.0 { Some(b.clone()) } else { tracer.locate_event(a, b, &event) };
            if let Some(p) = p {
                out.push(Maximum {
                    freq_hz: p.freq_hz(),
                    amplitude_pp_m: problem.amplitude_pp(&p.xi, selector),
                    x_pp_m: p.x_pp_m,
                    index: i,
                });
            }
        }
    }
    out
}

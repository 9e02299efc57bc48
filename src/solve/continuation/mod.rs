//! Newton-Raphson start (Eq. 22) and pseudo-arclength continuation (Eqs. 23-25) of
//! `rho(xi, w) = 0`: tangent from the QR factorisation of `J^T`, Moore-Penrose corrector,
//! step-length control, turning points and local maxima located exactly along the arc, and a
//! diagnosis where a sweep ends early. Watchers (progress bars, recordings) are
//! [`Observer`]s; the solver prints nothing.
//!
//! The arc length is measured in scaled variables (`xi_j / s_j`, `w / |w_end - w_start|`, with
//! `s_j` variable `j`'s largest linear amplitude over the band), so a sweep takes the same steps in any
//! units: Section 3.7's unit change leaves the result unchanged to rounding.

mod events;
mod observer;
mod scales;
mod settings;
mod tracer;

pub use events::{
    amplitude_slope_event, local_maxima, local_maxima_weighted, turning_event, weighted_amplitude_slope_event, Maximum,
};
pub use observer::{NoObserver, Observer, Rejection, StepRecord};
pub use scales::Scales;
pub use settings::ContinuationSettings;
pub use tracer::Tracer;

use crate::solve::hbm::HbmProblem;
use crate::solve::linear::unit_response;
use nalgebra::DVector;
use serde::Serialize;

pub const TWO_PI: f64 = 2.0 * std::f64::consts::PI;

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
    /// The observer asked to stop (Ctrl-C); the points up to here are kept.
    Interrupted {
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
            StopReason::Interrupted { freq_hz, x_pp_mm } => {
                format!("interrupted at {freq_hz:.3} Hz, X = {x_pp_mm:.4} mm p-p")
            }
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
    /// Placed exactly on the arc; `false` where it could not be located and the bracketing
    /// point with the smaller frequency slope stands in.
    pub refined: bool,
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

/// Start guess at `w`: the linear response at a frozen amplitude, iterated on the amplitude.
pub fn linear_start_guess(problem: &HbmProblem, w: f64, x_guess_pp_m: f64) -> Option<DVector<f64>> {
    if problem.system.is_multi_mount() {
        return linear_start_guess_per_mount(problem, w, x_guess_pp_m);
    }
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

/// The start guess with every mount frozen at its own amplitude, all iterated together.
fn linear_start_guess_per_mount(problem: &HbmProblem, w: f64, x_guess_pp_m: f64) -> Option<DVector<f64>> {
    let mut xs = vec![x_guess_pp_m; problem.system.mounts.len()];
    let mut xi = None;
    for _ in 0..100 {
        let z = crate::solve::linear::Frozen::at_amplitudes(problem.system, &xs).unit_response(w)?;
        let zf: Vec<_> = z.iter().map(|v| v * problem.force).collect();
        let state = problem.state_from_complex(&zf);
        let xs_new = problem.mount_amplitudes_pp(&state);
        let nonphysical = problem.violated_constraint(&state).is_some();
        xi = Some(state);
        if xs_new.iter().any(|x| !x.is_finite()) || nonphysical {
            break;
        }
        let done = xs.iter().zip(&xs_new).all(|(x, x_new)| (x_new - x).abs() < 1e-13 * x_new.abs());
        for (x, x_new) in xs.iter_mut().zip(&xs_new) {
            *x = 0.5 * (*x + x_new);
        }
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
    settings.validate()?;
    let (f0, f1) = (settings.freq_from_hz, settings.freq_to_hz);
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
    // Newton measured in the provisional scales of the guess (made only where needed).
    let provisional_jacobians = std::cell::Cell::new(0);
    let provisional_scales = || Tracer::scales_for(problem, &guess, w0, (w0, w1)).xi;
    let (xi_start, start_iters) =
        Tracer::newton_at_fixed_w_lazily(problem, (&guess, w0), &provisional_jacobians, provisional_scales)
            .ok_or_else(|| ContinuationError::NoStart {
                freq_hz: f0,
                force_n: problem.force,
                why: "Newton-Raphson did not converge".into(),
            })?;
    let x_start = problem.mount_amplitude_pp(&xi_start);
    if let Some(name) = problem.violated_constraint(&xi_start) {
        return Err(ContinuationError::StartNonPhysical {
            freq_hz: f0,
            x_pp_mm: x_start * 1e3,
            parameter: name.to_string(),
        });
    }
    let mut s = follow_sub_bands(problem, settings, observer, (&xi_start, start_iters), (w0, w1));
    s.stats.jacobian_evaluations += provisional_jacobians.get();
    Ok(s)
}

/// The widest frequency ratio one tracer's scales serve: the arc length measures frequency in
/// units of its band, so over a wider band (0.5 Hz .. 100 kHz) one step would jump over every
/// resonance. Wider bands are followed in sub-bands of at most this ratio, each with its own
/// scales, each continuing from the last point of the one before.
pub const MAX_SUB_BAND_RATIO: f64 = 100.0 * (1.0 + 1e-9);

/// The sub-band edges of `(w0, w1)`: geometric, each of ratio at most [`MAX_SUB_BAND_RATIO`].
fn sub_bands(w0: f64, w1: f64) -> Vec<(f64, f64)> {
    let ratio = (w1 / w0).abs().max((w0 / w1).abs());
    let n = (ratio.ln() / MAX_SUB_BAND_RATIO.ln()).ceil().max(1.0) as usize;
    let edge = |k: usize| if k == n { w1 } else { w0 * (w1 / w0).powf(k as f64 / n as f64) };
    (0..n).map(|k| (edge(k), edge(k + 1))).collect()
}

/// Follows the branch from the converged start over the band, sub-band by sub-band.
fn follow_sub_bands(
    problem: &HbmProblem,
    settings: &ContinuationSettings,
    observer: &mut dyn Observer,
    (xi_start, start_iters): (&DVector<f64>, usize),
    (w0, w1): (f64, f64),
) -> Sweep {
    let mut whole: Option<Sweep> = None;
    let mut start = (xi_start.clone(), start_iters);
    for (a, b) in sub_bands(w0, w1) {
        let tracer = Tracer::new(problem, Tracer::scales_for(problem, &start.0, a, (a, b)), settings.clone());
        let course = Course { w0: a, w1: b, w_start: w0, closed_loop: false };
        let part = follow(&tracer, observer, (&start.0, a, start.1), course);
        let done = !part.stop.is_completed();
        start = (part.points.last().expect("a branch has its start").xi.clone(), 0);
        whole = Some(match whole {
            None => part,
            Some(w) => join(w, part),
        });
        if done {
            break;
        }
    }
    whole.expect("at least one sub-band")
}

/// `b` continued from the last point of `a` (which is `b`'s first). The joined sweep keeps the
/// scales of the part that reaches the larger amplitude (the resonance's sub-band: a band from
/// 1e-300 Hz must not locate a 13 Hz peak in the scales of its first decades, where one step
/// of frequency is 1e-298 Hz); the other part's tangents are carried over into them, so that
/// events anywhere on the branch are located with one tracer.
fn join(mut a: Sweep, mut b: Sweep) -> Sweep {
    let offset = a.points.len() - 1;
    let peak = |s: &Sweep| s.points.iter().map(|p| p.x_pp_m).fold(0.0, f64::max);
    if peak(&b) > peak(&a) {
        for p in &mut a.points {
            p.tangent = carried_tangent(&p.tangent, &a.scales, &b.scales);
        }
        a.scales = b.scales.clone();
    } else {
        for p in &mut b.points {
            p.tangent = carried_tangent(&p.tangent, &b.scales, &a.scales);
        }
    }
    a.points.extend(b.points.into_iter().skip(1));
    a.turning_points
        .extend(b.turning_points.into_iter().map(|t| TurningPoint { after_index: t.after_index + offset, ..t }));
    a.stop = b.stop;
    a.stats.points = a.points.len();
    a.stats.rejected_steps += b.stats.rejected_steps;
    a.stats.newton_iterations += b.stats.newton_iterations;
    a.stats.jacobian_evaluations += b.stats.jacobian_evaluations;
    a
}

/// A unit tangent in the scales `from`, in the scales `to`. Scales decades apart overflow a
/// plain product: the largest component is brought to 1 before the norm is taken, and an
/// infinite one stands for the whole direction.
fn carried_tangent(t: &DVector<f64>, from: &Scales, to: &Scales) -> DVector<f64> {
    let m = from.xi.len();
    let mut r =
        DVector::from_fn(m + 1, |i, _| if i < m { t[i] * (from.xi[i] / to.xi[i]) } else { t[m] * (from.w / to.w) });
    let big = r.amax();
    if !big.is_finite() {
        r.apply(|v| *v = if v.is_infinite() { v.signum() } else { 0.0 });
    } else if big > 0.0 {
        r /= big;
    }
    let norm = r.norm();
    if norm > 0.0 {
        r /= norm;
    }
    r
}

/// Where a branch is followed: from one end of the band `(w0, w1)` to the other
/// (`closed_loop = false`), or around an isolated branch until it closes or leaves the band
/// (`closed_loop = true`, started in the direction of increasing frequency).
#[derive(Clone, Copy)]
struct Course {
    w0: f64,
    w1: f64,
    /// The start of the whole band (a sub-band's branch may fold back below its own start).
    w_start: f64,
    closed_loop: bool,
}

/// The state of a branch being followed: argmin's executor loop, with one step
/// (predict, correct, accept or reject) per iteration, every observer told, and the interrupt
/// checked before the next.
struct Follow<'t, 'p, 'a> {
    tracer: &'t Tracer<'p, 'a>,
    settings: &'t ContinuationSettings,
    course: Course,
    dir: f64,
    u_start: DVector<f64>,
    points: Vec<BranchPoint>,
    stats: SweepStats,
    turning_points: Vec<TurningPoint>,
    /// The next step's length (scaled arc length).
    h: f64,
    cos_max: f64,
    step_index: usize,
    travelled: f64,
    /// Buffers of the scaled state's size: the last point scaled, and the next prediction
    /// (the last corrected state, handed back once its point is made).
    u_last: DVector<f64>,
    spare: Option<DVector<f64>>,
}

/// What the corrector made of one step.
enum Attempt {
    Converged { u: DVector<f64>, iters: usize, tangent: DVector<f64> },
    Rejected { why: Rejection, nonphysical: Option<String> },
}

/// Follows a branch from a converged state `(xi_start, w_start)`.
fn follow(
    tracer: &Tracer,
    observer: &mut dyn Observer,
    (xi_start, w_start, start_iters): (&DVector<f64>, f64, usize),
    course: Course,
) -> Sweep {
    let settings = &tracer.settings;
    let m = xi_start.len();
    let dir = (course.w1 - course.w0).signum();
    let mut orient = DVector::zeros(m + 1);
    orient[m] = dir;
    let u_start = tracer.to_scaled(xi_start, w_start);
    let t_start = tracer.tangent_at(&u_start, &orient);
    let mut f = Follow {
        tracer,
        settings,
        course,
        dir,
        points: vec![tracer.point(&u_start, t_start, 0.0, start_iters)],
        u_start,
        stats: SweepStats { newton_iterations: start_iters, ..Default::default() },
        turning_points: Vec::new(),
        h: settings.initial_step,
        cos_max: settings.max_turn_deg.to_radians().cos(),
        step_index: 0,
        travelled: 0.0,
        u_last: DVector::zeros(m + 1),
        spare: None,
    };
    let stop = loop {
        let last = f.points.last().unwrap();
        if observer.interrupted() {
            break StopReason::Interrupted { freq_hz: last.freq_hz(), x_pp_mm: last.x_pp_m * 1e3 };
        }
        if f.points.len() >= settings.max_points {
            break StopReason::MaxPoints {
                points: f.points.len(),
                freq_hz: last.freq_hz(),
                x_pp_mm: last.x_pp_m * 1e3,
            };
        }
        let attempt = f.attempt();
        f.step_index += 1;
        let stop = match attempt {
            Attempt::Converged { u, iters, tangent } => f.accept(observer, u, iters, tangent),
            Attempt::Rejected { why, nonphysical } => f.reject(observer, why, nonphysical),
        };
        if let Some(stop) = stop {
            break stop;
        }
    };
    f.stats.points = f.points.len();
    f.stats.jacobian_evaluations = tracer.jacobian_evaluations();
    let problem = tracer.problem;
    Sweep {
        force: problem.force,
        points: f.points,
        turning_points: f.turning_points,
        stop,
        stats: f.stats,
        scales: tracer.scales.clone(),
    }
}

impl Follow<'_, '_, '_> {
    /// Predicts along the last tangent by `h` and corrects.
    fn attempt(&mut self) -> Attempt {
        let tracer = self.tracer;
        let last = self.points.last().unwrap();
        let u_last = &mut self.u_last;
        tracer.scaled_into(last, u_last);
        let t_last = &last.tangent;
        let h = self.h;
        // u_last + h t_last, in place (the same sums as `&u_last + t_last * h`), in the spare
        // buffer where there is one.
        let mut pred = match self.spare.take() {
            Some(mut spare) => {
                spare.copy_from(u_last);
                spare
            }
            None => u_last.clone(),
        };
        pred.axpy(h, t_last, 1.0);
        if let Some(name) = tracer.violated_constraint(&pred) {
            self.spare = Some(pred);
            return Attempt::Rejected { why: Rejection::NonPhysical, nonphysical: Some(name) };
        }
        let Some((u, iters, t)) = tracer.correct(pred, t_last) else {
            return Attempt::Rejected { why: Rejection::CorrectorFailed, nonphysical: None };
        };
        if let Some(name) = tracer.violated_constraint(&u) {
            self.spare = Some(u);
            return Attempt::Rejected { why: Rejection::NonPhysical, nonphysical: Some(name) };
        }
        self.stats.newton_iterations += iters;
        // Below a small step the curve is resolved anyway (near-cusps where branches meet).
        let turn_ok = t.dot(t_last) >= self.cos_max || h <= 1e-4;
        // A corrected point must lie ahead along the arc, not fall back.
        // (`u - u_last` in u_last's buffer: the same differences, no allocation.)
        let moved = &mut self.u_last;
        moved.zip_apply(&u, |a, b| *a = b - *a);
        let ahead = t_last.dot(moved) > 0.25 * h;
        let why = match (turn_ok, ahead) {
            (true, true) => return Attempt::Converged { u, iters, tangent: t },
            (false, _) => Rejection::TurnTooLarge,
            (true, false) => Rejection::FellBack,
        };
        self.spare = Some(u);
        Attempt::Rejected { why, nonphysical: None }
    }

    /// Takes a converged point: the observer hears of it, and the branch ends if it closes,
    /// leaves the band, reaches the band's end or folds back past its start; otherwise turning
    /// points are located and the step grows or shrinks with the corrector's work.
    fn accept(
        &mut self,
        observer: &mut dyn Observer,
        u: DVector<f64>,
        iters: usize,
        t: DVector<f64>,
    ) -> Option<StopReason> {
        let (tracer, h, m) = (self.tracer, self.h, u.len() - 1);
        let p = tracer.point(&u, t, h, iters);
        observer.on_step(&StepRecord {
            step_index: self.step_index,
            freq_hz: p.freq_hz(),
            x_pp_mm: p.x_pp_m * 1e3,
            step_length: h,
            newton_iters: iters,
            accepted: true,
            rejected: None,
        });
        self.travelled += h;
        if let Some(stop) = self.ends_here(&u, &p) {
            return Some(stop);
        }
        let last = self.points.last().unwrap();
        if last.tangent[m] * p.tangent[m] < 0.0 {
            let i = self.points.len() - 1;
            let located = tracer.locate_event(&self.points[i], &p, &turning_event);
            let refined = located.is_some();
            let slope = |q: &BranchPoint| q.tangent[m].abs();
            let before = &self.points[i];
            let tp = located.unwrap_or_else(|| if slope(before) <= slope(&p) { before.clone() } else { p.clone() });
            self.turning_points.push(TurningPoint {
                freq_hz: tp.freq_hz(),
                x_pp_mm: tp.x_pp_m * 1e3,
                after_index: i,
                refined,
            });
        }
        self.points.push(p);
        if iters <= 3 {
            self.h = (h * 1.6).min(self.settings.max_step);
        } else if iters > 6 {
            self.h *= 0.6;
        }
        self.spare = Some(u);
        None
    }

    /// Whether the branch ends at the accepted point `p` (pushing the last points if so).
    fn ends_here(&mut self, u: &DVector<f64>, p: &BranchPoint) -> Option<StopReason> {
        let Course { w0, w1, w_start, closed_loop } = self.course;
        let (dir, h) = (self.dir, self.h);
        let (fp, xp) = (p.freq_hz(), p.x_pp_m * 1e3);
        if closed_loop {
            let (w_lo, w_hi) = (w0.min(w1), w0.max(w1));
            if p.w > w_hi || p.w < w_lo {
                self.points.push(p.clone());
                return Some(StopReason::LeftBand { freq_hz: fp, x_pp_mm: xp });
            }
            // Closed when the branch comes back to its start, heading the same way.
            let back = (u - &self.u_start).norm();
            if self.travelled > 4.0 * self.settings.max_step
                && back < 1.5 * h
                && p.tangent.dot(&self.points[0].tangent) > 0.0
            {
                self.points.push(p.clone());
                let first = self.points[0].clone();
                self.points.push(first);
                return Some(StopReason::Closed);
            }
            return None;
        }
        if (p.w - w1) * dir >= 0.0 {
            // Past the end: land exactly on w1 (a point past it at w <= 0 is never kept).
            let end = self.land_at(p, w1, h).or_else(|| (p.w > 0.0).then(|| p.clone()));
            self.points.extend(end);
            return Some(StopReason::Completed);
        }
        if (p.w - w_start) * dir < 0.0 {
            // Back past the start: the last point is the branch's crossing of it, never a point
            // at a non-physical frequency.
            let end = self.land_at(p, w_start, h).or_else(|| (p.w > 0.0).then(|| p.clone()));
            let (fp, xp) = end.as_ref().map_or((fp, xp), |q| (q.freq_hz(), q.x_pp_m * 1e3));
            self.points.extend(end);
            return Some(StopReason::ReturnedToStart { freq_hz: fp, x_pp_mm: xp });
        }
        None
    }

    /// The branch's point at frequency `w` between the last point and `p`: Newton at fixed
    /// frequency from the linear interpolation.
    fn land_at(&self, p: &BranchPoint, w: f64, h: f64) -> Option<BranchPoint> {
        let tracer = self.tracer;
        let last = self.points.last().unwrap();
        let frac = (w - last.w) / (p.w - last.w);
        let guess = &last.xi + (&p.xi - &last.xi) * frac;
        tracer.newton_at_fixed_w(&guess, w).map(|(xi, it)| {
            let u = tracer.to_scaled(&xi, w);
            let t = tracer.tangent_at(&u, &last.tangent);
            tracer.point(&u, t, h * frac, it)
        })
    }

    /// A rejected step: the observer hears why, the step halves, and below the smallest step
    /// the branch ends with the diagnosis.
    fn reject(
        &mut self,
        observer: &mut dyn Observer,
        why: Rejection,
        nonphysical: Option<String>,
    ) -> Option<StopReason> {
        self.stats.rejected_steps += 1;
        let last = self.points.last().unwrap();
        let (freq_hz, x_pp_mm) = (last.freq_hz(), last.x_pp_m * 1e3);
        observer.on_step(&StepRecord {
            step_index: self.step_index,
            freq_hz,
            x_pp_mm,
            step_length: self.h,
            newton_iters: 0,
            accepted: false,
            rejected: Some(why),
        });
        self.h *= 0.5;
        if self.h >= self.settings.min_step {
            return None;
        }
        let step_length = self.h;
        Some(match nonphysical {
            Some(parameter) => {
                let limit = self.tracer.problem.system.amplitude_limit(0.1);
                let limit_x = limit.as_ref().filter(|(_, n)| *n == parameter).map(|(x, _)| *x);
                StopReason::NonPhysical {
                    limit_x_pp_mm: limit_x.unwrap_or(last.x_pp_m) * 1e3,
                    parameter,
                    freq_hz,
                    x_pp_mm,
                    step_length,
                }
            }
            None => StopReason::StepTooSmall { freq_hz, x_pp_mm, step_length },
        })
    }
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
    trace_isolated_from(problem, settings, freq_hz, &vec![x_pp_m; problem.system.mounts.len().max(1)])
}

/// [`trace_isolated`] from the linear response with each mount frozen at its own amplitude
/// (`x_pp_m[i]` for mount `i`: a point of a two-mount level set).
pub fn trace_isolated_from(
    problem: &HbmProblem,
    settings: &ContinuationSettings,
    freq_hz: f64,
    x_pp_m: &[f64],
) -> Result<Sweep, ContinuationError> {
    let w = TWO_PI * freq_hz;
    let band = (TWO_PI * settings.freq_from_hz, TWO_PI * settings.freq_to_hz);
    let no_start = |why: &str| ContinuationError::NoStart { freq_hz, force_n: problem.force, why: why.into() };
    let z = crate::solve::linear::Frozen::at_amplitudes(problem.system, x_pp_m)
        .unit_response(w)
        .ok_or_else(|| no_start("the linear system is singular"))?;
    let zf: Vec<_> = z.iter().map(|v| v * problem.force).collect();
    let guess = problem.state_from_complex(&zf);
    let tracer = Tracer::new(problem, Tracer::scales_for(problem, &guess, w, band), settings.clone());
    let (xi, iters) = tracer.newton_at_fixed_w(&guess, w).ok_or_else(|| no_start("Newton-Raphson did not converge"))?;
    let (lo, hi) = (band.0.min(band.1), band.0.max(band.1));
    Ok(follow(&tracer, &mut NoObserver, (&xi, w, iters), Course { w0: lo, w1: hi, w_start: lo, closed_loop: true }))
}

//! Levenberg-Marquardt for nonlinear least squares, the one implementation behind the mount
//! parameter estimate (`estimate`) and the calibration of a model on a rig record
//! (`analysis::rig::calibrate`). A problem says how to evaluate its residuals and Jacobian and
//! how a step moves its parameters (additive, or multiplicative for parameters fitted in their
//! logarithm); an observer sees every iteration and may stop the run.
//!
//! Reference: Madsen, Nielsen and Tingleff, *Methods for non-linear least squares problems*
//! (IMM, 2004), Sec. 3.2, with Marquardt's diagonal scaling of the damping.

use nalgebra::{DMatrix, DVector};

/// A least-squares problem `min |r(p)|^2`.
pub trait LeastSquares {
    /// The residuals at `p`, or `None` where the model cannot be evaluated there.
    fn residuals(&mut self, p: &[f64]) -> Option<DVector<f64>>;
    /// The Jacobian of the residuals with respect to the step coordinates at `p`, whose
    /// residuals `r` were the last evaluated.
    fn jacobian(&mut self, p: &[f64], r: &DVector<f64>) -> Option<DMatrix<f64>>;
    /// `p` moved by `delta` in the step coordinates (default: `p + delta`).
    fn step(&self, p: &[f64], delta: &DVector<f64>) -> Vec<f64> {
        p.iter().zip(delta.iter()).map(|(a, d)| a + d).collect()
    }
    /// Whether the user asked the run to stop (Ctrl-C): checked before every trial step, so a
    /// run stops within one evaluation, keeping the best point (default: never).
    fn interrupted(&self) -> bool {
        false
    }
}

/// When an LM run stops.
#[derive(Clone, Debug)]
pub struct LmSettings {
    pub max_iterations: usize,
    /// Steps longer than this in any step coordinate are cut back to it (trust the model locally).
    pub max_step: f64,
    /// Converged when an accepted step lowers the cost by less than this fraction ...
    pub relative_decrease: f64,
    /// ... or moves no step coordinate by more than this ...
    pub step_tolerance: f64,
    /// ... or the cost falls below this.
    pub cost_floor: f64,
}

impl Default for LmSettings {
    fn default() -> Self {
        LmSettings {
            max_iterations: 400,
            max_step: 2.0,
            relative_decrease: 1e-12,
            step_tolerance: 1e-10,
            cost_floor: 1e-28,
        }
    }
}

/// What an observer sees after each iteration.
#[derive(Clone, Debug)]
pub struct LmIteration<'a> {
    pub iteration: usize,
    /// Sum of squared residuals after the iteration.
    pub cost: f64,
    /// The largest move of a step coordinate in this iteration (0 when no step was accepted).
    pub step: f64,
    pub lambda: f64,
    pub p: &'a [f64],
}

/// The end of a run: the best point, its cost and how it was reached.
#[derive(Clone, Debug)]
pub struct LmRun {
    pub p: Vec<f64>,
    /// Sum of squared residuals at `p`.
    pub cost: f64,
    pub iterations: usize,
    pub converged: bool,
    /// Stopped by the observer, or interrupted (an iteration cut short is not counted).
    pub stopped: bool,
    /// Residuals and Jacobian at `p` (when they could be evaluated).
    pub residuals: Option<DVector<f64>>,
    pub jacobian: Option<DMatrix<f64>>,
}

/// Minimises `|r(p)|^2` from `start`. `observe` is called after every iteration; returning
/// `false` stops the run with the best point so far.
pub fn levenberg_marquardt(
    problem: &mut dyn LeastSquares,
    start: &[f64],
    settings: &LmSettings,
    observe: &mut dyn FnMut(&LmIteration) -> bool,
) -> LmRun {
    let np = start.len();
    let mut p = start.to_vec();
    let fail = |p: Vec<f64>| LmRun {
        p,
        cost: f64::INFINITY,
        iterations: 0,
        converged: false,
        stopped: false,
        residuals: None,
        jacobian: None,
    };
    let Some(mut r) = problem.residuals(&p) else { return fail(p) };
    let mut cost = r.norm_squared();
    let Some(mut j) = problem.jacobian(&p, &r).filter(|_| cost.is_finite()) else { return fail(p) };
    let mut lambda = 1e-3;
    let mut iterations = 0;
    let mut converged = false;
    let mut stopped = false;
    while iterations < settings.max_iterations && !converged && !stopped {
        if problem.interrupted() {
            stopped = true;
            break;
        }
        iterations += 1;
        let a = j.transpose() * &j;
        let g = j.transpose() * &r;
        let max_diag = (0..np).map(|i| a[(i, i)]).fold(0.0, f64::max).max(f64::MIN_POSITIVE);
        let mut accepted = false;
        let mut moved = 0.0;
        while lambda < 1e16 && !problem.interrupted() {
            let mut aug = a.clone();
            for i in 0..np {
                aug[(i, i)] += lambda * a[(i, i)].max(1e-12 * max_diag);
            }
            let Some(chol) = aug.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let mut delta = chol.solve(&(-&g));
            let biggest = delta.amax();
            if biggest > settings.max_step {
                delta *= settings.max_step / biggest;
            }
            let p_new = problem.step(&p, &delta);
            let trial = problem.residuals(&p_new);
            let cost_new = trial.as_ref().map_or(f64::INFINITY, |r| r.norm_squared());
            if cost_new.is_finite() && cost_new < cost {
                let r_new = trial.expect("finite cost");
                let Some(j_new) = problem.jacobian(&p_new, &r_new) else {
                    lambda *= 4.0;
                    continue;
                };
                let decrease = (cost - cost_new) / cost;
                (p, r, j, cost) = (p_new, r_new, j_new, cost_new);
                lambda = (lambda / 3.0).max(1e-12);
                accepted = true;
                moved = delta.amax();
                converged = decrease < settings.relative_decrease
                    || delta.amax() < settings.step_tolerance
                    || cost < settings.cost_floor;
                break;
            }
            lambda *= 4.0;
        }
        if !accepted && problem.interrupted() {
            // Cut short within the iteration: it did not happen.
            iterations -= 1;
            stopped = true;
            break;
        }
        if !accepted {
            // No descent at any damping: a minimum to working precision.
            converged = true;
        }
        stopped = !observe(&LmIteration { iteration: iterations, cost, step: moved, lambda, p: &p });
    }
    LmRun { p, cost, iterations, converged, stopped, residuals: Some(r), jacobian: Some(j) }
}

/// Two-sided 95 % quantile of Student's t with `dof` degrees of freedom (Cornish-Fisher
/// expansion about the normal quantile; within 0.1 % for dof >= 5).
pub fn t95(dof: usize) -> f64 {
    let z: f64 = 1.959_963_984_540_054;
    let v = dof.max(1) as f64;
    z + (z.powi(3) + z) / (4.0 * v)
        + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * v * v)
        + (3.0 * z.powi(7) + 19.0 * z.powi(5) + 17.0 * z.powi(3) - 15.0 * z) / (384.0 * v.powi(3))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rosenbrock as residuals `(10 (y - x^2), 1 - x)`.
    struct Rosenbrock;

    impl LeastSquares for Rosenbrock {
        fn residuals(&mut self, p: &[f64]) -> Option<DVector<f64>> {
            Some(DVector::from_vec(vec![10.0 * (p[1] - p[0] * p[0]), 1.0 - p[0]]))
        }
        fn jacobian(&mut self, p: &[f64], _: &DVector<f64>) -> Option<DMatrix<f64>> {
            Some(DMatrix::from_row_slice(2, 2, &[-20.0 * p[0], 10.0, -1.0, 0.0]))
        }
    }

    #[test]
    fn finds_the_rosenbrock_minimum_and_reports_each_iteration() {
        let mut seen = 0;
        let run = levenberg_marquardt(&mut Rosenbrock, &[-1.2, 1.0], &LmSettings::default(), &mut |it| {
            seen = it.iteration;
            true
        });
        assert!(run.converged && (run.p[0] - 1.0).abs() < 1e-8 && (run.p[1] - 1.0).abs() < 1e-8, "{run:?}");
        assert_eq!(seen, run.iterations);
        let stopped = levenberg_marquardt(&mut Rosenbrock, &[-1.2, 1.0], &LmSettings::default(), &mut |_| false);
        assert!(stopped.stopped && stopped.iterations == 1);
    }

    /// Rosenbrock interrupted once it has been evaluated `limit` times.
    struct Interrupted {
        evaluations: usize,
        limit: usize,
    }

    impl LeastSquares for Interrupted {
        fn residuals(&mut self, p: &[f64]) -> Option<DVector<f64>> {
            self.evaluations += 1;
            Rosenbrock.residuals(p)
        }
        fn jacobian(&mut self, p: &[f64], r: &DVector<f64>) -> Option<DMatrix<f64>> {
            Rosenbrock.jacobian(p, r)
        }
        fn interrupted(&self) -> bool {
            self.evaluations >= self.limit
        }
    }

    #[test]
    fn an_interrupt_stops_within_an_iteration_and_keeps_the_best_point() {
        let full = levenberg_marquardt(&mut Rosenbrock, &[-1.2, 1.0], &LmSettings::default(), &mut |_| true);
        let mut problem = Interrupted { evaluations: 0, limit: 6 };
        let mut observed = Vec::new();
        let run = levenberg_marquardt(&mut problem, &[-1.2, 1.0], &LmSettings::default(), &mut |it| {
            observed.push((it.iteration, it.cost));
            true
        });
        assert!(run.stopped && !run.converged, "{run:?}");
        assert_eq!(problem.evaluations, 6, "no evaluation after the interrupt");
        assert!(run.iterations < full.iterations);
        // Every counted iteration was observed, and the point kept is the last observed one.
        assert_eq!(observed.len(), run.iterations);
        let start_cost = Rosenbrock.residuals(&[-1.2, 1.0]).unwrap().norm_squared();
        let last = observed.last().map_or(start_cost, |o| o.1);
        assert_eq!(run.cost, last);
        assert_eq!(Rosenbrock.residuals(&run.p).unwrap().norm_squared(), run.cost);
    }
}

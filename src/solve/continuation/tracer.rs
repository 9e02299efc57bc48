//! The tracer of one problem: the scaled residual and augmented Jacobian, the QR
//! tangent (Eqs. 23-24), the Moore-Penrose corrector (Eq. 25), the bordered corrector and
//! Newton at a fixed frequency (Eq. 22), and the exact location of events along the arc.

use super::BranchPoint;
use super::ContinuationSettings;
use super::Scales;
use crate::solve::dense::{banded_order, lu_solve_in_place, TallQr};
use crate::solve::hbm::{HarmonicKernel, HbmProblem, HbmScratch, Linearisation};
use nalgebra::DVector;
use std::cell::RefCell;

/// Solves, predicts and corrects for one problem; holds the scales.
pub struct Tracer<'p, 'a> {
    pub problem: &'p HbmProblem<'a>,
    pub scales: Scales,
    pub settings: ContinuationSettings,
    jacobians: std::cell::Cell<usize>,
    /// The corrector's buffers, reused from iteration to iteration.
    work: RefCell<Workspace>,
}

/// What one corrector iteration writes: the linearisation, the scaled residual, `J^T`'s QR and
/// the step, over the unknowns `keep`.
///
/// While every variable's mean `q0` is exactly zero (no static force acts, and the one-term
/// HBM never makes one: the starts are linear responses, and every step then leaves them
/// zero), the means' equations `A_0(X) q0 = 0` are exactly decoupled from the rest: their
/// rows and columns of `J` hold exact zeros outside their own block, and so do the residual's
/// and the tangent's entries. Householder reflections then never mix the two blocks (each
/// reflection adds exact zeros to the other's sums), so the QR of the harmonic unknowns alone
/// gives the very same numbers as the whole one, at a third less size. `keep` is those
/// unknowns while the decoupling holds exactly (checked at every evaluation), every unknown
/// otherwise.
///
/// A system of [`BANDED_FROM_VARIABLES`] variables or more keeps its unknowns (and equations)
/// in the [`banded_order`] of its variables: a chain's Jacobian is then banded, and the QR
/// costs `O(m^2 b)`, not `O(m^3)`. Smaller systems keep the natural order (their numbers are
/// the paper's, to the bit).
struct Workspace {
    xi: DVector<f64>,
    lin: Linearisation,
    scratch: HbmScratch,
    keep: Vec<usize>,
    res: DVector<f64>,
    qr: TallQr,
    du: DVector<f64>,
    /// The variables in banded order (large systems only).
    order: Option<Vec<usize>>,
    /// Each unknown's place in `keep` (`usize::MAX`: dropped).
    place: Vec<usize>,
    /// Large systems: the rows of each column of `d rho / d xi` that can be nonzero
    /// ([`HbmProblem::jacobian_structure`]); the rest are exact zeros, not read.
    structure: Vec<Vec<usize>>,
    /// Small systems: the harmonic unknowns' scaled system straight from the coefficients,
    /// while the means are zero (the same numbers as through `lin`, without the whole
    /// Jacobian).
    harmonic: Option<HarmonicKernel>,
    /// The bordered corrector's matrix (column-major) and step, and `u - u0`.
    bordered: Vec<f64>,
    step: DVector<f64>,
    diff: DVector<f64>,
}

/// From this many variables on, the unknowns are put in banded order.
pub const BANDED_FROM_VARIABLES: usize = 12;

/// The unknowns `3 j + c` of the variables in `order` (natural where `None`), the means
/// (`c = 0`) left out where `without_means`.
fn unknowns(n: usize, order: Option<&[usize]>, without_means: bool) -> Vec<usize> {
    let natural: Vec<usize>;
    let vars = match order {
        Some(o) => o,
        None => {
            natural = (0..n).collect();
            &natural
        }
    };
    vars.iter().flat_map(|&j| (0..3).filter(move |&c| !without_means || c != 0).map(move |c| 3 * j + c)).collect()
}

impl Workspace {
    /// The unknowns to factorise at the linearisation just made at `u`: without the means
    /// where they and their couplings are exactly zero.
    /// `also`: a vector whose means must be zero as well (a bordering row).
    fn choose_unknowns(&mut self, u: &DVector<f64>, also: Option<&DVector<f64>>) {
        let m = u.len() - 1;
        let n = m / 3;
        let (lin, d) = (&self.lin, self.lin.d_xi.as_slice());
        let means_zero = (0..n).all(|j| {
            let r = 3 * j;
            u[r] == 0.0 && also.is_none_or(|t| t[r] == 0.0) && lin.residual[r] == 0.0 && lin.d_w[r] == 0.0
        });
        // Column-major d: each mean's column, then the means' rows column by column (a large
        // system's at its structural nonzeros only: every other entry is an exact zero).
        let decoupled = means_zero
            && if self.structure.is_empty() {
                let harmonic = || (0..m).filter(|c| c % 3 != 0);
                (0..n).all(|j| harmonic().all(|c| d[3 * j * m + c] == 0.0))
                    && harmonic().all(|c| (0..n).all(|j| d[c * m + 3 * j] == 0.0))
            } else {
                // Entry (r, c) with exactly one of r, c a mean.
                self.structure
                    .iter()
                    .enumerate()
                    .all(|(c, rows)| rows.iter().all(|&r| (r % 3 == 0) == (c % 3 == 0) || d[c * m + r] == 0.0))
            };
        self.keep_unknowns(n, decoupled);
    }

    /// Keeps the unknowns of `n` variables, without the means where `decoupled`, and sizes
    /// the buffers to them (where they change).
    fn keep_unknowns(&mut self, n: usize, decoupled: bool) {
        let (m, kept) = (3 * n, if decoupled { 2 * n } else { 3 * n });
        if self.keep.len() != kept {
            self.keep = unknowns(n, self.order.as_deref(), decoupled);
            self.place = vec![usize::MAX; m];
            for (p, &i) in self.keep.iter().enumerate() {
                self.place[i] = p;
            }
            self.res = DVector::zeros(kept);
            self.qr = self.new_qr();
            self.du = DVector::zeros(kept + 1);
        }
    }

    /// A QR buffer for the unknowns `keep`, told a large system's structure: column `p` of
    /// `J^T` (equation `keep[p]`) is zero below the last kept unknown that equation involves.
    fn new_qr(&self) -> TallQr {
        let mut qr = TallQr::new(self.keep.len());
        if !self.structure.is_empty() {
            let mut lowest = vec![0; self.keep.len()];
            for (q, &c) in self.keep.iter().enumerate() {
                for &r in &self.structure[c] {
                    if let Some(low) = lowest.get_mut(self.place[r]) {
                        *low = q.max(*low);
                    }
                }
            }
            qr.set_lowest_rows(lowest);
        }
        qr
    }

    /// The unit tangent of the last factorisation, over every unknown (the dropped ones zero).
    fn tangent(&mut self, m: usize) -> DVector<f64> {
        let keep = std::mem::take(&mut self.keep);
        let y = self.qr.null_direction();
        let mut t = DVector::zeros(m + 1);
        for (p, &i) in keep.iter().enumerate() {
            t[i] = y[p];
        }
        t[m] = y[keep.len()];
        self.keep = keep;
        let norm = t.norm();
        t /= norm;
        t
    }
}

/// The step of the bordered system `[J; t0^T] du = [rho; gap]` over the kept unknowns, by LU
/// of the whole bordered matrix (small systems: the numbers as they always were), into
/// `work.step`; `None` where the matrix is singular. The matrix is built in `work.bordered`
/// and factorised there: no allocation per corrector iteration.
fn bordered_by_lu(work: &mut Workspace, t0: &DVector<f64>, gap: f64) -> Option<()> {
    let (k, m) = (work.keep.len(), t0.len() - 1);
    let n = k + 1;
    let jt = &work.qr.a;
    let a = &mut work.bordered;
    a.resize(n * n, 0.0);
    // Column-major: column `c` is row `c` of `J^T` over the equations, then `t0`'s entry.
    for (c, col) in a.chunks_exact_mut(n).enumerate() {
        for (r, v) in col[..k].iter_mut().enumerate() {
            *v = jt[(c, r)];
        }
        col[k] = if c < k { t0[work.keep[c]] } else { t0[m] };
    }
    if work.step.len() != n {
        work.step = DVector::zeros(n);
    }
    work.step.rows_mut(0, k).copy_from(&work.res);
    work.step[k] = gap;
    lu_solve_in_place(a, n, work.step.as_mut_slice()).then_some(())
}

/// The same step from the QR of `J^T` (large systems, whose banded QR is cheap where a dense
/// LU is not), into `work.step` as [`bordered_by_lu`]'s: every solution of `J du = rho` is the
/// minimum-norm one plus a multiple of the null vector `n`, and `t0 . du = gap` fixes the
/// multiple.
fn bordered_by_qr(work: &mut Workspace, t0: &DVector<f64>, gap: f64) -> Option<()> {
    let (k, m) = (work.keep.len(), t0.len() - 1);
    work.qr.factorise();
    if work.step.len() != k + 1 {
        work.step = DVector::zeros(k + 1);
    }
    let du = &mut work.step;
    work.qr.min_norm_solve(&work.res, du)?;
    let null = work.qr.null_direction();
    let along = |v: &[f64]| work.keep.iter().enumerate().map(|(p, &i)| t0[i] * v[p]).sum::<f64>() + t0[m] * v[k];
    let alpha = (gap - along(du.as_slice())) / along(null);
    if !alpha.is_finite() {
        return None;
    }
    // `du + alpha n` (as nalgebra's axpy with factor 1 forms it: alpha n_i + 1 du_i).
    du.as_mut_slice().iter_mut().zip(null).for_each(|(d, &n)| *d = alpha * n + *d);
    Some(())
}

/// The largest `|d_i / s_i|` (a quotient that is not a number left out, as `f64::max` leaves it).
fn largest_relative(d: &DVector<f64>, s: &DVector<f64>) -> f64 {
    d.iter().zip(s.iter()).map(|(d, s)| (d / s).abs()).fold(0.0, f64::max)
}

/// Newton at a fixed frequency (Eq. 22) from a guess until `converged(dx)`: at most 50
/// iterations, each counted in `jacobians`.
fn newton_at_fixed_w(
    problem: &HbmProblem,
    xi0: &DVector<f64>,
    w: f64,
    jacobians: &std::cell::Cell<usize>,
    mut converged: impl FnMut(&DVector<f64>) -> bool,
) -> Option<(DVector<f64>, usize)> {
    let mut xi = xi0.clone();
    for it in 1..=50 {
        let lin = problem.linearise(&xi, w);
        jacobians.set(jacobians.get() + 1);
        let dx = lin.d_xi.lu().solve(&lin.residual)?;
        if nonfinite(&dx) {
            return None;
        }
        xi -= &dx;
        if converged(&dx) {
            return Some((xi, it));
        }
    }
    None
}

/// `t` flipped, if need be, so that `t . orient > 0`.
fn oriented(t: DVector<f64>, orient: &DVector<f64>) -> DVector<f64> {
    if t.dot(orient) < 0.0 {
        -t
    } else {
        t
    }
}

fn nonfinite(v: &DVector<f64>) -> bool {
    v.as_slice().iter().any(|x| !x.is_finite())
}

impl<'p, 'a> Tracer<'p, 'a> {
    pub fn new(problem: &'p HbmProblem<'a>, scales: Scales, settings: ContinuationSettings) -> Self {
        let m = problem.dim();
        let n = problem.system.dim();
        let order = (n >= BANDED_FROM_VARIABLES).then(|| banded_order(&problem.variable_coupling()));
        let mut work = Workspace {
            xi: DVector::zeros(m),
            lin: Linearisation::zeros(m),
            scratch: if order.is_some() { HbmScratch::structured(problem) } else { HbmScratch::default() },
            keep: unknowns(n, order.as_deref(), false),
            res: DVector::zeros(m),
            qr: TallQr::new(m),
            du: DVector::zeros(m + 1),
            place: Vec::new(),
            structure: if order.is_some() { problem.jacobian_structure() } else { Vec::new() },
            harmonic: order.is_none().then(|| HarmonicKernel::new(problem)),
            order,
            bordered: Vec::new(),
            step: DVector::zeros(0),
            diff: DVector::zeros(m + 1),
        };
        work.place = (0..m).map(|i| work.keep.iter().position(|&k| k == i).unwrap_or(usize::MAX)).collect();
        work.qr = work.new_qr();
        Tracer { problem, scales, settings, jacobians: std::cell::Cell::new(0), work: RefCell::new(work) }
    }

    pub fn to_scaled(&self, xi: &DVector<f64>, w: f64) -> DVector<f64> {
        let m = xi.len();
        DVector::from_fn(m + 1, |i, _| if i < m { xi[i] / self.scales.xi[i] } else { w / self.scales.w })
    }

    /// [`scaled_of`](Self::scaled_of) into a buffer of the state's size plus one (the same
    /// quotients).
    pub(super) fn scaled_into(&self, p: &BranchPoint, u: &mut DVector<f64>) {
        let m = p.xi.len();
        let u = u.as_mut_slice();
        for ((u, x), s) in u[..m].iter_mut().zip(p.xi.as_slice()).zip(self.scales.xi.as_slice()) {
            *u = x / s;
        }
        u[m] = p.w / self.scales.w;
    }

    /// [`from_scaled`](Self::from_scaled) into a buffer: the state into `xi`, the frequency
    /// returned.
    fn unscale_into(&self, u: &DVector<f64>, xi: &mut DVector<f64>) -> f64 {
        let m = u.len() - 1;
        for ((x, u), s) in xi.as_mut_slice().iter_mut().zip(&u.as_slice()[..m]).zip(self.scales.xi.as_slice()) {
            *x = u * s;
        }
        u[m] * self.scales.w
    }

    pub(super) fn from_scaled(&self, u: &DVector<f64>) -> (DVector<f64>, f64) {
        let m = u.len() - 1;
        (DVector::from_fn(m, |i, _| u[i] * self.scales.xi[i]), u[m] * self.scales.w)
    }

    /// The tangent at `u`: the last column of `Q` in the QR factorisation of `J^T`, oriented so
    /// that `t . orient > 0`.
    pub fn tangent_at(&self, u: &DVector<f64>, orient: &DVector<f64>) -> DVector<f64> {
        let mut work = self.work.borrow_mut();
        self.scaled_system_into(u, &mut work, None);
        work.qr.factorise();
        oriented(work.tangent(u.len() - 1), orient)
    }

    /// Moore-Penrose corrector (Eq. 25): `u <- u - J^+ rho`, `J^+ rho = Q_1 R^-T rho` from the
    /// QR of `J^T`. On convergence it also returns the tangent (oriented along `orient`) from
    /// the QR of the last iterate's Jacobian: the last update is below the tolerance, so
    /// re-evaluating the Jacobian would change the tangent by as little.
    pub(super) fn correct(
        &self,
        mut u: DVector<f64>,
        orient: &DVector<f64>,
    ) -> Option<(DVector<f64>, usize, DVector<f64>)> {
        let mut last = f64::INFINITY;
        let mut guard = self.work.borrow_mut();
        let work = &mut *guard;
        for it in 1..=self.settings.max_newton_iters {
            self.scaled_system_into(&u, work, None);
            if nonfinite(&work.res) {
                return None;
            }
            work.qr.factorise();
            // A step below the tolerance is the last: the tangent is made with it.
            work.qr.min_norm_solve_with_null(&work.res, &mut work.du, self.settings.newton_tol)?;
            // The largest |du_i| (min_norm_solve has made every du_i finite): over the slice,
            // the same value as amax.
            let size = work.du.as_slice().iter().fold(0.0f64, |a, x| a.max(x.abs()));
            if !size.is_finite() || (it > 3 && size > 0.5 * last) {
                return None;
            }
            let m = u.len() - 1;
            let (us, du) = (u.as_mut_slice(), work.du.as_slice());
            for (&i, d) in work.keep.iter().zip(du) {
                us[i] -= d;
            }
            us[m] -= du[work.keep.len()];
            last = size;
            if size < self.settings.newton_tol {
                return Some((u, it, oriented(work.tangent(m), orient)));
            }
        }
        None
    }

    /// The first positivity constraint violated at the scaled point `u` (its state unscaled
    /// into the workspace, not a new vector).
    pub(super) fn violated_constraint(&self, u: &DVector<f64>) -> Option<String> {
        let mut work = self.work.borrow_mut();
        self.unscale_into(u, &mut work.xi);
        self.problem.violated_constraint(&work.xi)
    }

    /// The scaled residual into `work.res` and `J^T` (rows scaled) into `work.qr.a`, over the
    /// unknowns [`Workspace::choose_unknowns`] keeps.
    fn scaled_system_into(&self, u: &DVector<f64>, work: &mut Workspace, also: Option<&DVector<f64>>) {
        self.jacobians.set(self.jacobians.get() + 1);
        let m = u.len() - 1;
        let w = self.unscale_into(u, &mut work.xi);
        if self.harmonic_system_into(u, w, work, also) {
            return;
        }
        self.problem.linearise_into(&work.xi, w, &mut work.lin, &mut work.scratch);
        work.choose_unknowns(u, also);
        let (sx, sw) = (self.scales.xi.as_slice(), self.scales.w);
        let d_xi = work.lin.d_xi.as_slice();
        let kept = work.keep.len();
        if work.order.is_some() {
            // A large system's Jacobian is sparse: zeros, then its nonzeros scattered, each
            // scaled as below (d_xi read by columns, as it is stored).
            let (a, rows) = (work.qr.a.as_mut_slice(), self.scales.rows.as_slice());
            a.fill(0.0);
            for (q, &c) in work.keep.iter().enumerate() {
                for &r in &work.structure[c] {
                    let (d, p) = (d_xi[c * m + r], work.place[r]);
                    if d != 0.0 && p != usize::MAX {
                        a[p * (kept + 1) + q] = d * sx[c] * rows[r];
                    }
                }
            }
            for (a_r, &r) in a.chunks_exact_mut(kept + 1).zip(&work.keep) {
                a_r[kept] = work.lin.d_w[r] * sw * rows[r];
            }
        } else {
            // Column p of J^T is row keep[p] of J: d_xi's row (stride m) scaled, at the kept columns.
            for (a_r, &r) in work.qr.a.as_mut_slice().chunks_exact_mut(kept + 1).zip(&work.keep) {
                let rs = self.scales.rows[r];
                for (a, &c) in a_r[..kept].iter_mut().zip(&work.keep) {
                    *a = d_xi[c * m + r] * sx[c] * rs;
                }
                a_r[kept] = work.lin.d_w[r] * sw * rs;
            }
        }
        for (p, &r) in work.keep.iter().enumerate() {
            work.res[p] = work.lin.residual[r] * self.scales.rows[r];
        }
    }

    /// A small system's [`scaled_system_into`](Self::scaled_system_into) by its
    /// [`HarmonicKernel`], where every mean (of `u` and of `also`) is zero: `false` where it
    /// does not serve (a large system, a mean not zero, a number not finite).
    fn harmonic_system_into(
        &self,
        u: &DVector<f64>,
        w: f64,
        work: &mut Workspace,
        also: Option<&DVector<f64>>,
    ) -> bool {
        let n = (u.len() - 1) / 3;
        let means_zero = (0..n).all(|j| u[3 * j] == 0.0 && also.is_none_or(|t| t[3 * j] == 0.0));
        if work.harmonic.is_none() || !means_zero {
            return false;
        }
        // The unknowns choose_unknowns keeps where the means decouple.
        work.keep_unknowns(n, true);
        let scales = (self.scales.xi.as_slice(), self.scales.w, self.scales.rows.as_slice());
        let kernel = work.harmonic.as_mut().expect("a small system's kernel");
        kernel.scaled_system_into((work.xi.as_slice(), w), scales, (work.qr.a.as_mut_slice(), work.res.as_mut_slice()))
    }

    /// Bordered corrector at arc length `h` from `u0` along `t0`: solves `rho = 0`,
    /// `t0 . (u - u0) = h` (used to place events exactly).
    pub fn correct_on_arc(&self, u0: &DVector<f64>, t0: &DVector<f64>, h: f64) -> Option<DVector<f64>> {
        self.correct_on_arc_guess(u0, t0, h, u0 + t0 * h)
    }

    /// [`correct_on_arc`](Self::correct_on_arc) from `guess` instead of the tangent's point
    /// (one nearer the branch, say from its neighbouring points): the same Newton iteration on
    /// the same hyperplane to the same tolerance, in fewer steps.
    pub fn correct_on_arc_guess(
        &self,
        u0: &DVector<f64>,
        t0: &DVector<f64>,
        h: f64,
        u: DVector<f64>,
    ) -> Option<DVector<f64>> {
        self.newton_on_arc(u0, t0, h, u, false)
    }

    /// [`correct_on_arc_guess`](Self::correct_on_arc_guess) that also stops where Newton's
    /// own convergence says the next update is below `1e-16`: in its quadratic regime an update
    /// `d_k` after `d_(k-1)` is followed by about `d_k^3 / d_(k-1)^2` (`d_k ~ c d_(k-1)^2`), so
    /// the step that the `1e-13` rule would still take changes the result in its last bits
    /// only. It saves that step (one of about three) where the result is wanted to its
    /// accuracy and not to its bits: a level-set vertex projected on the branch.
    pub fn correct_on_arc_converged(
        &self,
        u0: &DVector<f64>,
        t0: &DVector<f64>,
        h: f64,
        u: DVector<f64>,
    ) -> Option<DVector<f64>> {
        self.newton_on_arc(u0, t0, h, u, true)
    }

    fn newton_on_arc(
        &self,
        u0: &DVector<f64>,
        t0: &DVector<f64>,
        h: f64,
        mut u: DVector<f64>,
        predicted_stop: bool,
    ) -> Option<DVector<f64>> {
        let m = u0.len() - 1;
        let mut last = f64::INFINITY;
        for _ in 0..30 {
            // Over the unknowns the corrector keeps (the bordering row's dropped entries,
            // the direction's means, must be zero too): the same numbers as the whole system.
            let mut guard = self.work.borrow_mut();
            let work = &mut *guard;
            self.scaled_system_into(&u, work, Some(t0));
            let k = work.keep.len();
            work.diff.copy_from(&u);
            work.diff -= u0;
            let gap = t0.dot(&work.diff) - h;
            if work.order.is_some() {
                bordered_by_qr(work, t0, gap)?;
            } else {
                bordered_by_lu(work, t0, gap)?;
            }
            let du = &work.step;
            for (p, &i) in work.keep.iter().enumerate() {
                u[i] -= du[p];
            }
            u[m] -= du[k];
            let d = du.amax();
            if d < 1e-13 {
                return Some(u);
            }
            // From the second update on: quadratic convergence under way (the update fell by
            // far more than its own size) and the next update predicted below 1e-16.
            if predicted_stop && last.is_finite() && d < 1e-6 && d < 1e-3 * last && d * d * d < 1e-16 * last * last {
                return Some(u);
            }
            last = d;
        }
        None
    }

    /// [`correct_on_arc`](Self::correct_on_arc) of a large system from `guess`, with the
    /// tangent (along `t0`) from the QR of its last iterate (the last update is below
    /// `1e-13`, so the tangent at the result differs by as little): the same Newton iteration
    /// as [`newton_on_arc`](Self::newton_on_arc), whose last bordered step (a large system's
    /// is by QR) leaves that factorisation in the workspace.
    fn correct_on_arc_from(
        &self,
        u0: &DVector<f64>,
        t0: &DVector<f64>,
        h: f64,
        u: DVector<f64>,
    ) -> Option<(DVector<f64>, DVector<f64>)> {
        let u = self.newton_on_arc(u0, t0, h, u, false)?;
        let mut work = self.work.borrow_mut();
        debug_assert!(work.order.is_some(), "only a large system's step factorises J^T by QR");
        let t = oriented(work.tangent(u0.len() - 1), t0);
        Some((u, t))
    }

    /// Newton at a fixed frequency (Eq. 22) from a guess.
    pub fn newton_at_fixed_w(&self, xi0: &DVector<f64>, w: f64) -> Option<(DVector<f64>, usize)> {
        newton_at_fixed_w(self.problem, xi0, w, &self.jacobians, |dx| largest_relative(dx, &self.scales.xi) < 1e-12)
    }

    /// Newton at a fixed frequency from `xi0` whose convergence is measured in the scales
    /// `scales_for(problem, xi0, ..)` would give (`scales` makes them): the same iterations
    /// and numbers as [`newton_at_fixed_w`](Self::newton_at_fixed_w) of a tracer with those
    /// scales, the scales made only where [`scales_below`](Self::scales_below)'s bound cannot
    /// tell (`|d / s| <= |d / b|` for every scale `s` at least its bound `b`, divisions being
    /// monotone: below `1e-12` in the bound, below it in the scales). A sweep's start, from
    /// its linear guess, converges at the first iteration, where the bound almost always
    /// tells: the 201 frozen solves of the provisional scales are then not made. The number
    /// of iterations goes to `jacobians`.
    pub fn newton_at_fixed_w_lazily(
        problem: &HbmProblem,
        (xi0, w): (&DVector<f64>, f64),
        jacobians: &std::cell::Cell<usize>,
        scales: impl FnOnce() -> DVector<f64>,
    ) -> Option<(DVector<f64>, usize)> {
        let below = Self::scales_below(problem, xi0);
        let mut scales = Some(scales);
        let mut made: Option<DVector<f64>> = None;
        newton_at_fixed_w(problem, xi0, w, jacobians, |dx| {
            largest_relative(dx, &below) < 1e-12 || {
                let s = made.get_or_insert_with(|| (scales.take().expect("made once"))());
                largest_relative(dx, s) < 1e-12
            }
        })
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
        // A large system starts each correction from the chord between the bracket's points
        // (on the arc's hyperplane, off the branch by the curvature of an ever shorter arc)
        // and takes the tangent from its last QR: a few factorisations instead of many.
        let large = self.work.borrow().order.is_some();
        let (mut u_lo, mut u_hi) = (ua.clone(), ub.clone());
        let eval = |h: f64, (lo, hi): (f64, f64), (u_lo, u_hi): (&DVector<f64>, &DVector<f64>)| {
            let (u, t) = if large {
                let guess = u_lo + (u_hi - u_lo) * ((h - lo) / (hi - lo));
                self.correct_on_arc_from(&ua, &t0, h, guess)?
            } else {
                let u = self.correct_on_arc(&ua, &t0, h)?;
                let t = self.tangent_at(&u, &t0);
                (u, t)
            };
            let p = self.point(&u, t, h, 0);
            Some((event(self, &p), p, u))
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
            let (g, p, u) = eval(h, (lo, hi), (&u_lo, &u_hi))?;
            best = p;
            if g == 0.0 {
                break;
            }
            if g.signum() == glo.signum() {
                lo = h;
                glo = g;
                u_lo = u;
                if side == -1 {
                    ghi *= 0.5;
                }
                side = -1;
            } else {
                hi = h;
                ghi = g;
                u_hi = u;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::reference::system_b;
    use crate::model::system::ForceOn;
    use crate::solve::continuation::sweep;
    use crate::solve::continuation::NoObserver;
    use crate::solve::continuation::TWO_PI;

    impl Tracer<'_, '_> {
        /// The tracer with its unknowns in the order of the variables `order` (as a large
        /// system's are put), so that a small system can be solved both ways.
        fn with_order(self, order: Vec<usize>) -> Self {
            {
                let mut work = self.work.borrow_mut();
                let m = self.problem.dim();
                work.order = Some(order);
                work.harmonic = None;
                work.structure = self.problem.jacobian_structure();
                work.keep = unknowns(m / 3, work.order.as_deref(), false);
                work.place = (0..m).map(|i| work.keep.iter().position(|&k| k == i).unwrap_or(usize::MAX)).collect();
                work.qr = work.new_qr();
            }
            self
        }
    }

    #[test]
    fn newton_with_the_scales_made_lazily_is_newton_with_the_scales() {
        use crate::model::reference::paper_system;
        use crate::model::system::SystemKind;
        use crate::model::table::MountKind;
        let bits = |v: &DVector<f64>| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        let (mut made, mut spared) = (0, 0);
        for kind in [MountKind::InertiaTrack, MountKind::FreeDecoupler] {
            for (system_kind, on) in
                [(SystemKind::A, ForceOn::Engine), (SystemKind::B, ForceOn::Engine), (SystemKind::B, ForceOn::Chassis)]
            {
                let system = paper_system(system_kind, kind, 3, on);
                for (force, hz) in [(50.0, 0.5), (282.79, 0.5), (282.79, 21.0), (400.0, 9.0)] {
                    let problem = HbmProblem::new(&system, force);
                    let (w, band) = (TWO_PI * hz, (TWO_PI * 0.5, TWO_PI * 50.0));
                    let guess = crate::solve::continuation::linear_start_guess(&problem, w, 1e-4).unwrap();
                    // The linear guess, and guesses Newton needs several iterations from.
                    for factor in [1.0, 1.3, 0.6] {
                        let xi0 = &guess * factor;
                        let full =
                            Tracer::new(&problem, Tracer::scales_for(&problem, &xi0, w, band), Default::default());
                        let expected = full.newton_at_fixed_w(&xi0, w);
                        let (jacobians, calls) = (std::cell::Cell::new(0), std::cell::Cell::new(0));
                        let lazy = Tracer::newton_at_fixed_w_lazily(&problem, (&xi0, w), &jacobians, || {
                            calls.set(calls.get() + 1);
                            Tracer::scales_for(&problem, &xi0, w, band).xi
                        });
                        let name = format!("{} at {force} N, {hz} Hz, guess x {factor}", system.name);
                        match (&expected, &lazy) {
                            (Some((a, ia)), Some((b, ib))) => {
                                assert_eq!((bits(a), ia), (bits(b), ib), "{name}");
                                assert_eq!(jacobians.get(), *ib, "{name}: iterations counted");
                            }
                            (None, None) => {}
                            _ => panic!("{name}: {expected:?} vs {lazy:?}"),
                        }
                        assert!(calls.get() <= 1, "{name}: the scales made at most once");
                        if calls.get() == 1 {
                            made += 1
                        } else {
                            spared += 1
                        }
                    }
                }
            }
        }
        assert!(made > 0 && spared > 0, "both ways tried: scales made {made} times, spared {spared}");
    }

    #[test]
    fn reordered_unknowns_and_the_qr_bordered_step_agree_with_the_natural_lu_ones() {
        let system = system_b(3, ForceOn::Engine);
        let problem = HbmProblem::new(&system, 250.0);
        let settings = ContinuationSettings::default();
        let s = sweep(&problem, &settings, &mut NoObserver).unwrap();
        let natural = Tracer::new(&problem, s.scales.clone(), settings.clone());
        let n = system.dim();
        let reordered = Tracer::new(&problem, s.scales.clone(), settings.clone()).with_order((0..n).rev().collect());
        for i in (0..s.points.len() - 1).step_by(17) {
            let (a, b) = (&s.points[i], &s.points[i + 1]);
            let ua = natural.scaled_of(a);
            let h = 0.5 * a.tangent.dot(&(natural.scaled_of(b) - &ua));
            let lu = natural.correct_on_arc(&ua, &a.tangent, h).unwrap();
            let qr = reordered.correct_on_arc(&ua, &a.tangent, h).unwrap();
            assert!((&lu - &qr).amax() < 1e-12 * lu.amax(), "point {i}: {lu} vs {qr}");
            assert!((a.tangent.dot(&(&qr - &ua)) - h).abs() < 1e-12, "on the arc");
            let (t_lu, t_qr) = (natural.tangent_at(&lu, &a.tangent), reordered.tangent_at(&lu, &a.tangent));
            assert!((&t_lu - &t_qr).amax() < 1e-12, "point {i}: tangents {t_lu} vs {t_qr}");
            let pred = &ua + &a.tangent * (2.0 * h);
            let (c_lu, _, _) = natural.correct(pred.clone(), &a.tangent).unwrap();
            let (c_qr, _, _) = reordered.correct(pred, &a.tangent).unwrap();
            assert!((&c_lu - &c_qr).amax() < 1e-12 * c_lu.amax(), "point {i}: corrected {c_lu} vs {c_qr}");
        }
    }
}

//! Stability of one-term HBM branch points from the slow flow (averaged equations).
//!
//! Let the harmonic coefficients `xi = [q_0, q_s, q_c, ..]` vary slowly in time. With
//! `q = q_0 + Re(Z e^{iwt})`, `Z = q_c - i q_s`, the product rule gives
//! `d^k/dt^k (Z e^{iwt}) = ((iw)^k Z + k (iw)^(k-1) Z' + O(Z'')) e^{iwt}`, so the first-order
//! term of the `k`th derivative is `k w^(k-1) D_(k-1) xi'` (for `k = 1` it is `xi'` itself, the
//! mean `q_0'` included; for `k >= 2` the mean's term is of second order and `D_(k-1)` has no
//! mean entry). Balancing harmonics then gives the slow flow
//! `B(xi, w) xi' = -rho(xi, w)`, `B = sum_k k w^(k-1) (A_k(X) (x) I3)(I_n (x) D_(k-1))`,
//! the same structure as the engine's `d rho / d w` with `D_k` lowered by one. Linearised about a
//! branch point (`rho = 0`): `B dxi' = -J dxi`, `J = d rho / d xi`, with eigenvalues `lambda` of
//! the pencil `J v = -lambda B v`; the point is stable when every finite `lambda` has a negative
//! real part.
//!
//! This is a *describing-function* criterion. The paper's `K(w, X)` is a family of linear mounts
//! indexed by the amplitude; it defines no time-domain law beyond harmonic forcing, so the
//! result is the stability of the averaged one-term HBM equations, not of any particular
//! time-domain mount. Assumptions:
//! - a perturbation is a modulation of the mean and the one harmonic (its sidebands are not
//!   balanced on their own); the strict slow flow also drops the second and higher derivatives
//!   of `xi` (`|lambda| << w`), the eigenvalues below keep them;
//! - the parameters follow the amplitude instantaneously and sit in front of the derivatives
//!   (`A_k(X) q^(k)`): no `dA_k/dX * X'` terms, so the amplitude dependence enters only
//!   through `J` (its `v (dX/d xi)^T` term);
//! - higher harmonics are neglected, as in the one-term HBM itself.
//!
//! Only the first-order term is a slow flow in the strict sense, and it is accurate only for
//! `|lambda| << w`: on the free-decoupler cases it maps a mode far from the forcing frequency to a
//! spurious complex pair with `|lambda| ~ 0.4 w` and a positive real part above 30 Hz, where the
//! frozen linear system is stable. The eigenvalues are therefore taken with every power of
//! `lambda` kept — perturbations `e^(lambda t) (dq_0 + dq_s sin wt + dq_c cos wt)`, i.e. Hill's
//! method with one harmonic: `(J + sum_(j>=1) lambda^j P_j) v = 0` with
//! `P_j = sum_(k>=j) C(k, j) w^(k-j) (A_k (x) I3)(I_n (x) D_(k-j))`, `P_1 = B`. Near `lambda = 0`
//! both agree (the folds, where `det J = 0`, are the same), and for a frozen, linear system the
//! eigenvalues are exactly its poles and its poles shifted by `-+ i w`.
//!
//! Only the slow eigenvalues, `|Im lambda| < w / 2`, decide: the mount's parameters depend on
//! the amplitude of a cycle, which a modulation faster than half the forcing frequency does not
//! have (and a Floquet exponent is defined modulo `i w`: its representative in that strip is the
//! one to read). Faster ones are counted (`fast_unstable_pairs`) but not used; on system A at
//! `X_max = 2 mm` the amplitude coupling gives the engine mode's mirror `p + i w` a small
//! positive real part near 20 Hz, at `|Im lambda| ~ 1.4 w`.
//!
//! The leading coefficient is singular for these systems (the engine row has no third
//! derivative, the mean component no first derivative in some rows), so the companion pencil
//! has infinite eigenvalues. They are removed by a shift: with a real `sigma > 0`,
//! `mu = 1 / (sigma - lambda)` are the eigenvalues of `(C_0 + sigma C_1)^{-1} C_1` (nalgebra's
//! Schur form); `mu = 0` are the infinite `lambda` and are ignored, the others give
//! `lambda = sigma - 1 / mu`.

mod pencil;

pub use pencil::{
    diagonal_blocks, polynomial_eigenvalues, polynomial_eigenvalues_into, polynomial_eigenvalues_whole, PencilWorkspace,
};

use crate::solve::continuation::Sweep;
use crate::solve::hbm::{d_matrix, HbmProblem, HbmScratch, Linearisation};
use nalgebra::{Complex, DMatrix, DVector};
use serde::Serialize;
use std::cell::RefCell;

/// The slow-flow stability of one branch point.
#[derive(Clone, Debug)]
pub struct PointStability {
    /// Finite eigenvalues `lambda` of the linearised perturbation equation, 1/s.
    pub eigenvalues: Vec<Complex<f64>>,
    /// Largest real part among the slow ones (`|Im lambda| < w / 2`), 1/s; minus infinity if
    /// there is no slow one, NaN if no eigenvalue could be computed.
    pub max_real_part: f64,
    /// Slow real eigenvalues with a positive real part.
    pub unstable_real: usize,
    /// Slow complex pairs with a positive real part.
    pub unstable_complex_pairs: usize,
    /// Pairs with `|Im lambda| >= w / 2` and a positive real part: modulations faster than the
    /// amplitude the describing function depends on is defined; reported, not used. `None` at
    /// a point whose eigenvalues were not computed and whose count of them the computed points
    /// on either side do not certify ([`same_fast_count_throughout`]): they never decide the
    /// counts above, so the samples do not chase them.
    pub fast_unstable_pairs: Option<usize>,
    /// Whether the eigenvalues of this point were computed; `false` where the counts are those
    /// of the computed points on either side ([`branch_stability`]): no eigenvalues then, and
    /// `max_real_part` that of the computed point before.
    pub computed: bool,
}

impl PointStability {
    pub fn stable(&self) -> bool {
        self.max_real_part < 0.0
    }
}

/// The coefficient of `lambda^j` in the perturbation equation, `j >= 1`:
/// `sum_(k >= j) C(k, j) w^(k-j) (A_k(X) (x) I3)(I_n (x) D_(k-j))`, `X` the point's amplitude.
/// `j = 1` is the slow-flow matrix `B`.
pub fn perturbation_matrix(problem: &HbmProblem, xi: &DVector<f64>, w: f64, j: usize) -> DMatrix<f64> {
    let (a, _) = problem.coefficient_matrices_at(&problem.mount_amplitudes_pp(xi));
    let mut b = DMatrix::zeros(problem.dim(), problem.dim());
    perturbation_matrix_into(dense_entries(&a), (w, a.len() - 1), j, &mut Vec::new(), &mut b);
    b
}

/// Every entry `(k, i, j, A_k[i, j])` of `a = [A_0(X), A_1(X), ..]`.
fn dense_entries(a: &[DMatrix<f64>]) -> impl Iterator<Item = (usize, usize, usize, f64)> + '_ {
    a.iter()
        .enumerate()
        .flat_map(|(k, ak)| (0..ak.ncols()).flat_map(move |c| (0..ak.nrows()).map(move |r| (k, r, c, ak[(r, c)]))))
}

/// [`perturbation_matrix`] into `b` (`3 n x 3 n`) from the entries `(k, r, c, A_k[r, c])` of the
/// coefficients up to `A_order`, each `k` after the one before for any one `(r, c)` (so that
/// every entry of `b` sums its terms in the order of `k`); `weights` a buffer.
fn perturbation_matrix_into(
    entries: impl Iterator<Item = (usize, usize, usize, f64)>,
    (w, order): (f64, usize),
    j: usize,
    weights: &mut Vec<(f64, [[f64; 3]; 3])>,
    b: &mut DMatrix<f64>,
) {
    let binomial = |k: usize, j: usize| (0..j).fold(1.0, |acc, i| acc * (k - i) as f64 / (i + 1) as f64);
    // C(k, j) w^(k-j) and D_(k-j) by k - j.
    weights.clear();
    weights.extend((j..=order).map(|k| (binomial(k, j) * w.powi((k - j) as i32), d_matrix(k - j))));
    b.fill(0.0);
    for (k, r, c, ark) in entries.filter(|e| e.0 >= j) {
        let (wk, dk) = weights[k - j];
        let arc = ark * wk;
        if arc == 0.0 {
            continue;
        }
        for p in 0..3 {
            for q in 0..3 {
                b[(3 * r + p, 3 * c + q)] += arc * dk[p][q];
            }
        }
    }
}

/// `B(xi, w) = sum_k k w^(k-1) (A_k(X) (x) I3)(I_n (x) D_(k-1))`: the slow flow is
/// `B xi' = -rho(xi, w)`.
pub fn slow_flow_matrix(problem: &HbmProblem, xi: &DVector<f64>, w: f64) -> DMatrix<f64> {
    perturbation_matrix(problem, xi, w, 1)
}

/// The stability of the converged point `(xi, w)`: the eigenvalues of
/// `(J + sum_(j>=1) lambda^j P_j) v = 0`.
pub fn point_stability(problem: &HbmProblem, xi: &DVector<f64>, w: f64) -> PointStability {
    point_stability_with(problem, xi, w, &mut PointWorkspace::new(problem))
}

/// The buffers a thread keeps for the points whose stability it computes
/// ([`point_stability_with`]): the linearisation, the perturbation coefficients and the
/// pencil's ([`PencilWorkspace`]), sized by the first point and reused after, so that a point
/// allocates only its eigenvalues' list.
pub struct PointWorkspace {
    linearisation: Linearisation,
    scratch: HbmScratch,
    /// `[J, P_1, .., P_K]`.
    coeffs: Vec<DMatrix<f64>>,
    weights: Vec<(f64, [[f64; 3]; 3])>,
    pencil: PencilWorkspace,
    eigenvalues: Vec<Complex<f64>>,
}

impl PointWorkspace {
    pub fn new(problem: &HbmProblem) -> Self {
        let m = problem.dim();
        PointWorkspace {
            linearisation: Linearisation::zeros(m),
            scratch: HbmScratch::default(),
            coeffs: (0..=problem.system.order()).map(|_| DMatrix::zeros(m, m)).collect(),
            weights: Vec::new(),
            pencil: PencilWorkspace::default(),
            eigenvalues: Vec::new(),
        }
    }

    /// Whether the buffers are of `problem`'s sizes (the others adapt to any).
    fn fits(&self, problem: &HbmProblem) -> bool {
        let m = problem.dim();
        self.coeffs.len() == problem.system.order() + 1
            && self.coeffs.iter().chain([&self.linearisation.d_xi]).all(|c| c.shape() == (m, m))
            && (self.linearisation.residual.len(), self.linearisation.d_w.len()) == (m, m)
    }

    /// [`perturbation_coefficients`] at `(xi, w)` into `self.coeffs`: `J` from the
    /// linearisation, the `P_j` from the coefficients it evaluated at the mounts' amplitudes
    /// (the entries of the `A_k` outside their pattern are identically zero: zero at a finite
    /// amplitude, so those are evaluated as [`perturbation_matrix`] does only at another one).
    fn perturbation_coefficients(&mut self, problem: &HbmProblem, xi: &DVector<f64>, w: f64) {
        problem.linearise_into(xi, w, &mut self.linearisation, &mut self.scratch);
        std::mem::swap(&mut self.coeffs[0], &mut self.linearisation.d_xi);
        let (amplitudes, _) = self.scratch.coefficients();
        let order = problem.system.order();
        let dense = match amplitudes.iter().all(|x| x.is_finite()) {
            true => None,
            false => Some(problem.coefficient_matrices_at(amplitudes).0),
        };
        for (j, b) in self.coeffs.iter_mut().enumerate().skip(1) {
            match &dense {
                None => perturbation_matrix_into(self.scratch.coefficients().1, (w, order), j, &mut self.weights, b),
                Some(a) => perturbation_matrix_into(dense_entries(a), (w, order), j, &mut self.weights, b),
            }
        }
    }
}

thread_local! {
    /// Each thread's buffers for the points whose stability it computes, kept from point to
    /// point and sweep to sweep (rayon's `map_init` would build a set for every piece a round is
    /// split into: 30 on sweep b, each grown anew).
    static WORKSPACE: RefCell<Option<PointWorkspace>> = const { RefCell::new(None) };
}

/// `f` of this thread's [`PointWorkspace`], made anew where it does not fit `problem`.
fn with_workspace<R>(problem: &HbmProblem, f: impl FnOnce(&mut PointWorkspace) -> R) -> R {
    WORKSPACE.with_borrow_mut(|ws| match ws {
        Some(ws) if ws.fits(problem) => f(ws),
        _ => f(ws.insert(PointWorkspace::new(problem))),
    })
}

/// [`point_stability`] over the buffers `ws`: the same result.
pub fn point_stability_with(
    problem: &HbmProblem,
    xi: &DVector<f64>,
    w: f64,
    ws: &mut PointWorkspace,
) -> PointStability {
    ws.perturbation_coefficients(problem, xi, w);
    let eigenvalues = match polynomial_eigenvalues_into(&ws.coeffs, w, &mut ws.pencil, &mut ws.eigenvalues) {
        true => ws.eigenvalues.clone(),
        false => Vec::new(),
    };
    stability_of(eigenvalues, w)
}

/// [`point_stability`] from the whole pencil by nalgebra's Schur form
/// ([`polynomial_eigenvalues_whole`]): the reference the block-by-block one is checked against.
pub fn point_stability_whole(problem: &HbmProblem, xi: &DVector<f64>, w: f64) -> PointStability {
    let eigenvalues = polynomial_eigenvalues_whole(&perturbation_coefficients(problem, xi, w), w).unwrap_or_default();
    stability_of(eigenvalues, w)
}

/// `[J, P_1, .., P_K]` of the perturbation equation at `(xi, w)`.
pub fn perturbation_coefficients(problem: &HbmProblem, xi: &DVector<f64>, w: f64) -> Vec<DMatrix<f64>> {
    let mut ws = PointWorkspace::new(problem);
    ws.perturbation_coefficients(problem, xi, w);
    ws.coeffs
}

/// The counts of a point whose finite eigenvalues at `w` are `eigenvalues`.
fn stability_of(eigenvalues: Vec<Complex<f64>>, w: f64) -> PointStability {
    let slow = |l: &&Complex<f64>| l.im.abs() < 0.5 * w;
    // No eigenvalue at all (no invertible shift) leaves the point undecided: NaN, not stable;
    // no slow one means nothing slow can grow.
    let max_real_part = match eigenvalues.is_empty() {
        true => f64::NAN,
        false => eigenvalues.iter().filter(slow).map(|l| l.re).fold(f64::NEG_INFINITY, f64::max),
    };
    // Complex eigenvalues come in conjugate pairs: count those with Im > 0.
    let scale = eigenvalues.iter().map(|l| l.norm()).fold(w, f64::max);
    let is_real = |l: &Complex<f64>| l.im.abs() <= 1e-9 * scale;
    let unstable = |l: &&Complex<f64>| l.re > 0.0;
    let unstable_real = eigenvalues.iter().filter(slow).filter(unstable).filter(|l| is_real(l)).count();
    let unstable_complex_pairs =
        eigenvalues.iter().filter(slow).filter(unstable).filter(|l| !is_real(l) && l.im > 0.0).count();
    let fast_unstable_pairs = eigenvalues.iter().filter(|l| !slow(l) && l.re > 0.0 && l.im > 0.0).count();
    PointStability {
        eigenvalues,
        max_real_part,
        unstable_real,
        unstable_complex_pairs,
        fast_unstable_pairs: Some(fast_unstable_pairs),
        computed: true,
    }
}

/// Where the stability of a branch changes, and how.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ChangeKind {
    /// A real eigenvalue crosses zero at a turning point of the branch (saddle-node).
    Fold,
    /// A complex pair crosses the imaginary axis away from a fold: Hopf-like, the steady
    /// response gives way to a modulated one.
    HopfLike,
    /// A real eigenvalue crosses zero away from a turning point (a branch point of the curve).
    RealNotAtFold,
}

/// A change of stability between points `after_index` and `after_index + 1`.
#[derive(Clone, Debug, Serialize)]
pub struct StabilityChange {
    pub after_index: usize,
    pub freq_hz: f64,
    pub x_pp_mm: f64,
    pub kind: ChangeKind,
    /// Unstable before, stable after.
    pub becomes_stable: bool,
}

/// The stability of every point of a swept branch and where it changes.
#[derive(Clone, Debug)]
pub struct BranchStability {
    pub points: Vec<PointStability>,
    pub changes: Vec<StabilityChange>,
}

impl BranchStability {
    pub fn stable(&self, i: usize) -> bool {
        self.points[i].stable()
    }

    pub fn unstable_count(&self) -> usize {
        self.points.iter().filter(|p| !p.stable()).count()
    }
}

/// Stability along a sweep; every change of the count of unstable eigenvalues is classified as
/// a fold (a turning point lies between the two points) or not. The eigenvalues are computed
/// where the counts can change ([`stability_samples`]); the other points take the counts of
/// the computed points around them.
pub fn branch_stability(problem: &HbmProblem, sweep: &Sweep) -> BranchStability {
    branch_stability_until(problem, sweep, &|| false).expect("never cancelled")
}

/// [`branch_stability`] that gives up (`None`) as soon as `cancelled` says so: asked before
/// each point's eigenvalues, so a Ctrl-C on a large model waits for one pencil, not for the
/// whole branch's (seconds on a chain of 32 masses).
pub fn branch_stability_until(
    problem: &HbmProblem,
    sweep: &Sweep,
    cancelled: &(dyn Fn() -> bool + Sync),
) -> Option<BranchStability> {
    let stride = if problem.system.dim() >= SAMPLED_FROM_DIM { SAMPLE_STRIDE } else { 1 };
    Some(classified(sweep, stability_samples(problem, sweep, stride, cancelled)?))
}

/// [`branch_stability`] with the eigenvalues of every point: the reference the sampled one is
/// checked against.
pub fn branch_stability_every_point(problem: &HbmProblem, sweep: &Sweep) -> BranchStability {
    classified(sweep, stability_samples(problem, sweep, 1, &|| false).expect("never cancelled"))
}

/// [`branch_stability`] sampled from every `stride`-th point whatever the system's size: the
/// samples' test on the small systems too.
pub fn branch_stability_sampled(problem: &HbmProblem, sweep: &Sweep, stride: usize) -> BranchStability {
    classified(sweep, stability_samples(problem, sweep, stride, &|| false).expect("never cancelled"))
}

/// Points apart of the first eigenvalue computations along a branch (then halved where the
/// counts may change between two computed points).
pub const SAMPLE_STRIDE: usize = 16;

/// Systems of fewer unknowns per harmonic have the eigenvalues of every point computed: their
/// pencils are small, and the samples' test ([`same_counts_throughout`]) judges from the two
/// ends of a stretch, so an eigenvalue that crosses an axis and returns between them unseen
/// is missed (on system B with the inertia track, force on the chassis, at 2 mm p-p a fast pair
/// grows at one point alone, 21.3 Hz: the slow counts do not see it, but every point's count of
/// fast pairs is exact on these systems). From this size on, the eigenvalues of every point
/// cost more than the sweep.
pub const SAMPLED_FROM_DIM: usize = 12;

/// The stability of every point of `sweep`, the eigenvalues computed at every `stride`-th point,
/// at both ends of every turning point's step and, by halving, inside every stretch between two
/// computed points whose counts differ or whose eigenvalues come close to a boundary of the
/// counts ([`same_counts_throughout`]). A point inside a stretch that passes is
/// `computed: false`, with the counts and `max_real_part` of the computed point before it and
/// no eigenvalues; its count of fast pairs too where the stretch passes
/// [`same_fast_count_throughout`], else none. Computed in parallel rounds, collected in order:
/// the result does not depend on the threads. `None` where `cancelled` says so before a point.
fn stability_samples(
    problem: &HbmProblem,
    sweep: &Sweep,
    stride: usize,
    cancelled: &(dyn Fn() -> bool + Sync),
) -> Option<Vec<PointStability>> {
    use rayon::prelude::*;
    let n = sweep.points.len();
    let mut known: Vec<Option<PointStability>> = vec![None; n];
    if n == 0 {
        return Some(Vec::new());
    }
    let mut todo: Vec<usize> = (0..n).step_by(stride.max(1)).collect();
    todo.push(n - 1);
    for t in &sweep.turning_points {
        todo.extend([t.after_index, t.after_index + 1].into_iter().filter(|&i| i < n));
    }
    while !todo.is_empty() {
        todo.sort_unstable();
        todo.dedup();
        todo.retain(|&i| known[i].is_none());
        let new: Vec<PointStability> = todo
            .par_iter()
            .map(|&i| {
                let p = &sweep.points[i];
                (!cancelled()).then(|| with_workspace(problem, |ws| point_stability_with(problem, &p.xi, p.w, ws)))
            })
            .collect::<Option<_>>()?;
        for (&i, st) in todo.iter().zip(new) {
            known[i] = Some(st);
        }
        // Midpoints of the stretches between computed points that do not pass.
        let computed: Vec<usize> = (0..n).filter(|&i| known[i].is_some()).collect();
        todo = computed
            .windows(2)
            .filter(|g| g[1] > g[0] + 1)
            .filter(|g| {
                let (a, b) = (known[g[0]].as_ref().expect("computed"), known[g[1]].as_ref().expect("computed"));
                !same_counts_throughout((a, sweep.points[g[0]].w), (b, sweep.points[g[1]].w))
            })
            .map(|g| (g[0] + g[1]) / 2)
            .collect();
    }
    // Every point between two computed ones takes the counts of the one before; its count of
    // fast pairs only where the two ends certify it.
    let mut out = Vec::with_capacity(n);
    let mut last: Option<(usize, bool)> = None;
    for i in 0..n {
        if let Some(st) = &known[i] {
            let next = (i + 1..n).find(|&j| known[j].is_some());
            last = Some((
                i,
                next.is_some_and(|j| {
                    let b = known[j].as_ref().expect("computed");
                    same_fast_count_throughout((st, sweep.points[i].w), (b, sweep.points[j].w))
                }),
            ));
            // Moved, not copied: the points after it read it in `out`.
            out.push(known[i].take().expect("computed"));
            continue;
        }
        let (from, fast_certified) = last.expect("the first point is computed");
        let from = &out[from];
        out.push(PointStability {
            eigenvalues: Vec::new(),
            computed: false,
            fast_unstable_pairs: from.fast_unstable_pairs.filter(|_| fast_certified),
            ..*from
        });
    }
    Some(out)
}

/// Whether the slow-flow counts of two computed points (stable or not, unstable real
/// eigenvalues, unstable slow pairs) hold at every point between them: the counts are equal,
/// and every boundary they depend on is, at both ends, farther from the eigenvalues than the
/// eigenvalues move between them. The boundaries: that of the slow growing region
/// `U = {Re lambda > 0, |Im lambda| < w / 2}` for every eigenvalue (its signed distance to `U`:
/// `Re lambda` for a slow one outside, the distance to the corner `(0, w / 2)` for a fast
/// decaying one, `w / 2 - |Im lambda|` for a fast growing one), and for those in `U` also
/// `Im lambda = 0` for a complex one (a pair that turns into two real ones) and the next
/// positive real eigenvalue for a real one (two real ones that turn into a pair). Each is
/// compared as the sorted list of the eigenvalues' distances to it at the two ends: sorting
/// moves no entry by more than the eigenvalues move, whatever the matching of the eigenvalues
/// between the ends, and the distance to `U` moves by no more than the eigenvalue and `w / 2`.
/// A fast pair crossing `Re lambda = 0` far from the strip (the count of fast pairs, which
/// decides nothing) does not fail the test: [`same_fast_count_throughout`] tells whether that
/// count holds too.
pub fn same_counts_throughout(a: (&PointStability, f64), b: (&PointStability, f64)) -> bool {
    let ((pa, wa), (pb, wb)) = (a, b);
    let signature = |p: &PointStability| (p.eigenvalues.len(), p.stable(), p.unstable_real, p.unstable_complex_pairs);
    if !pa.computed || !pb.computed || pa.eigenvalues.is_empty() || signature(pa) != signature(pb) {
        return false;
    }
    if !apart(distances(pa, wa, false), distances(pb, wb, false)) {
        return false;
    }
    let growing = |p: &PointStability, w: f64| {
        p.eigenvalues.iter().filter(|l| distance_into(l, w, false) > 0.0).copied().collect::<Vec<_>>()
    };
    let (ga, gb) = (growing(pa, wa), growing(pb, wb));
    if ga.is_empty() && gb.is_empty() {
        return true;
    }
    let scale = |p: &PointStability, w: f64| p.eigenvalues.iter().map(|l| l.norm()).fold(w, f64::max);
    let (sa, sb) = (scale(pa, wa), scale(pb, wb));
    let is_real = |l: &Complex<f64>, s: f64| l.im.abs() <= 1e-9 * s;
    let off_axis =
        |g: &[Complex<f64>], s: f64| g.iter().filter(|l| !is_real(l, s)).map(|l| l.im.abs()).collect::<Vec<f64>>();
    let real_gaps = |g: &[Complex<f64>], s: f64| {
        let mut r: Vec<f64> = g.iter().filter(|l| is_real(l, s)).map(|l| l.re).collect();
        r.sort_by(f64::total_cmp);
        r.windows(2).map(|w| w[1] - w[0]).collect::<Vec<f64>>()
    };
    apart(off_axis(&ga, sa).into_iter(), off_axis(&gb, sb).into_iter())
        && apart(real_gaps(&ga, sa).into_iter(), real_gaps(&gb, sb).into_iter())
}

/// Whether the count of fast growing pairs of two computed points holds at every point
/// between them, by the test of [`same_counts_throughout`] on the fast growing region
/// `F = {Re lambda > 0, |Im lambda| >= w / 2}`: the same count, and every eigenvalue's signed
/// distance to `F` keeps its sign and moves by less than a quarter of itself.
pub fn same_fast_count_throughout(a: (&PointStability, f64), b: (&PointStability, f64)) -> bool {
    let ((pa, wa), (pb, wb)) = (a, b);
    if !pa.computed || !pb.computed || pa.eigenvalues.len() != pb.eigenvalues.len() {
        return false;
    }
    if pa.fast_unstable_pairs.is_none() || pa.fast_unstable_pairs != pb.fast_unstable_pairs {
        return false;
    }
    apart(distances(pa, wa, true), distances(pb, wb, true))
}

/// Every eigenvalue's [`distance_into`] the region of `fast`.
fn distances(p: &PointStability, w: f64, fast: bool) -> impl Iterator<Item = f64> + '_ {
    p.eigenvalues.iter().map(move |l| distance_into(l, w, fast))
}

/// The signed distance of `l` to the growing region of the slow strip (`fast: false`,
/// `{Re > 0, |Im| < w / 2}`) or outside it (`fast: true`, `{Re > 0, |Im| >= w / 2}`): positive
/// inside (the distance to its boundary), negative outside (the distance to the region). Both
/// regions are a quadrant or a strip of the right half-plane, so either distance is that to the
/// nearer edge inside, and to the nearer edge or the corner `(0, w / 2)` outside.
fn distance_into(l: &Complex<f64>, w: f64, fast: bool) -> f64 {
    let (re, edge) = (l.re, l.im.abs() - 0.5 * w); // edge > 0: outside the slow strip
    let edge = if fast { edge } else { -edge }; // edge > 0: on the region's side of |Im| = w / 2
    match (re > 0.0, edge > 0.0) {
        (true, true) => re.min(edge),
        (true, false) => edge,
        (false, true) => re,
        (false, false) => -re.hypot(edge),
    }
}

/// Two lists of signed distances to a boundary, sorted, entry by entry: the same sign, and the
/// change between them less than a quarter of the smaller distance (so that a path between
/// them that strays from the straight one by three times as much as it moves still keeps its
/// side).
fn apart(a: impl Iterator<Item = f64>, b: impl Iterator<Item = f64>) -> bool {
    sorted(a, |a| {
        sorted(b, |b| {
            a.len() == b.len()
                && a.iter().zip(b).all(|(x, y)| x * y > 0.0 && 4.0 * (x - y).abs() < x.abs().min(y.abs()))
        })
    })
}

/// `f` of the values of `values` sorted by `f64::total_cmp` (equal only where the bits are), on
/// the stack where there are at most 64 of them (a pencil's eigenvalues, usually): the samples'
/// tests run between rounds, beside the other checks' threads, and allocate nothing then.
fn sorted<R>(values: impl Iterator<Item = f64>, f: impl FnOnce(&[f64]) -> R) -> R {
    let (mut stack, mut len, mut heap) = ([0.0; 64], 0, Vec::new());
    for v in values {
        match len < stack.len() {
            true => stack[len] = v,
            false if heap.is_empty() => heap.extend(stack.iter().copied().chain([v])),
            false => heap.push(v),
        }
        len += 1;
    }
    let values = if heap.is_empty() { &mut stack[..len] } else { &mut heap[..] };
    values.sort_unstable_by(f64::total_cmp);
    f(values)
}

/// Classifies every change of the counts between neighbouring points.
fn classified(sweep: &Sweep, points: Vec<PointStability>) -> BranchStability {
    let mut changes = Vec::new();
    for i in 0..points.len().saturating_sub(1) {
        let (a, b) = (&points[i], &points[i + 1]);
        let real_changed = a.unstable_real != b.unstable_real;
        let pairs_changed = a.unstable_complex_pairs != b.unstable_complex_pairs;
        if !(real_changed || pairs_changed || a.stable() != b.stable()) {
            continue;
        }
        let fold = sweep.turning_points.iter().any(|t| t.after_index == i);
        let kind = match (fold, pairs_changed) {
            (true, _) if real_changed => ChangeKind::Fold,
            (_, true) => ChangeKind::HopfLike,
            _ => ChangeKind::RealNotAtFold,
        };
        let (p, q) = (&sweep.points[i], &sweep.points[i + 1]);
        changes.push(StabilityChange {
            after_index: i,
            freq_hz: 0.5 * (p.freq_hz() + q.freq_hz()),
            x_pp_mm: 0.5 * (p.x_pp_m + q.x_pp_m) * 1e3,
            kind,
            becomes_stable: !a.stable() && b.stable(),
        });
    }
    BranchStability { points, changes }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::reference::duffing_like;
    use crate::solve::continuation::{sweep, ContinuationSettings, NoObserver, TWO_PI};

    const M: f64 = 1.0;
    const K: f64 = 3947.841760435743; // (2 pi 10 Hz)^2
    const C: f64 = 2.5132741228718345; // 2 % damping
    const B: f64 = 1e5;
    const F: f64 = 0.3;

    /// `P(u, s) = u [(k (1 + 4 b u) - m s)^2 + c^2 s]` with `u = a^2`, `s = w^2`, and `dP/du`.
    fn p(u: f64, s: f64) -> (f64, f64) {
        let e = K * (1.0 + 4.0 * B * u) - M * s;
        (u * (e * e + C * C * s), e * e + C * C * s + 8.0 * K * B * u * e)
    }

    /// The two fold frequencies (Hz) in closed form: at a fold `dP/du = 0`, a quadratic in `s`
    /// for each `u`; `P = F^2` then fixes `u` (bisection in `u`).
    fn fold_frequencies_hz() -> Vec<f64> {
        let roots = |u: f64| {
            // (k4 - m s)^2 + c^2 s + 8kbu (k4 - m s) = 0, k4 = k (1 + 4bu).
            let k4 = K * (1.0 + 4.0 * B * u);
            let g = 8.0 * K * B * u;
            let (qa, qb, qc) = (M * M, -2.0 * k4 * M + C * C - g * M, k4 * k4 + g * k4);
            let disc = qb * qb - 4.0 * qa * qc;
            (disc >= 0.0).then(|| [(-qb - disc.sqrt()) / (2.0 * qa), (-qb + disc.sqrt()) / (2.0 * qa)])
        };
        let mut out = Vec::new();
        for which in 0..2 {
            let level = |u: f64| roots(u).map(|r| p(u, r[which]).0 - F * F);
            // Scan u upward from where the folds exist, then bisect the sign change.
            let us: Vec<f64> = (1..4000).map(|i| 1e-9 * 1.004f64.powi(i)).collect();
            let mut prev: Option<(f64, f64)> = None;
            for &u in &us {
                let Some(v) = level(u) else { continue };
                if let Some((u0, v0)) = prev {
                    if v0.signum() != v.signum() {
                        let (mut lo, mut hi) = (u0, u);
                        for _ in 0..200 {
                            let mid = 0.5 * (lo + hi);
                            if level(mid).unwrap().signum() == v0.signum() {
                                lo = mid;
                            } else {
                                hi = mid;
                            }
                        }
                        out.push(roots(lo).unwrap()[which].sqrt() / TWO_PI);
                        break;
                    }
                }
                prev = Some((u, v));
            }
        }
        out.sort_by(f64::total_cmp);
        out
    }

    #[test]
    fn slow_flow_matrix_matches_the_product_rule() {
        // For a single mass B = c I3 + 2 w m D_1.
        let sys = duffing_like(M, C, K, B);
        let problem = HbmProblem::new(&sys, F);
        let xi = DVector::from_vec(vec![0.0, 1e-3, -2e-3]);
        let w = 70.0;
        let b = slow_flow_matrix(&problem, &xi, w);
        let d1 = d_matrix(1);
        for r in 0..3 {
            for c in 0..3 {
                let expected = if r == c { C } else { 0.0 } + 2.0 * w * M * d1[r][c];
                assert!((b[(r, c)] - expected).abs() < 1e-12, "B[{r},{c}] = {} vs {expected}", b[(r, c)]);
            }
        }
    }

    #[test]
    fn a_linear_oscillator_has_its_poles_shifted_by_the_forcing_frequency() {
        let sys = duffing_like(M, C, K, 0.0);
        let problem = HbmProblem::new(&sys, F);
        let w = 123.0;
        let xi = DVector::from_vec(vec![0.0, 1e-3, -2e-3]);
        let st = point_stability(&problem, &xi, w);
        let (re, im) = (-C / (2.0 * M), (K / M - (C / (2.0 * M)).powi(2)).sqrt());
        let mut expected = vec![Complex::new(re, im), Complex::new(re, -im)];
        for pole in expected.clone() {
            expected.push(pole - Complex::new(0.0, w));
            expected.push(pole + Complex::new(0.0, w));
        }
        assert_eq!(st.eigenvalues.len(), 6, "{:?}", st.eigenvalues);
        for e in &expected {
            let near = st.eigenvalues.iter().map(|l| (l - e).norm()).fold(f64::INFINITY, f64::min);
            assert!(near < 1e-8 * w, "{e} not among {:?}", st.eigenvalues);
        }
        assert!(st.stable());
    }

    #[test]
    fn duffing_like_folds_and_unstable_middle_branch_match_the_closed_form() {
        let sys = duffing_like(M, C, K, B);
        let problem = HbmProblem::new(&sys, F);
        let settings = ContinuationSettings { freq_from_hz: 5.0, freq_to_hz: 25.0, ..Default::default() };
        let s = sweep(&problem, &settings, &mut NoObserver).unwrap();
        assert!(s.stop.is_completed(), "{:?}", s.stop);
        let folds = fold_frequencies_hz();
        assert_eq!(folds.len(), 2, "closed form: {folds:?}");
        assert_eq!(s.turning_points.len(), 2);
        let mut found: Vec<f64> = s.turning_points.iter().map(|t| t.freq_hz).collect();
        found.sort_by(f64::total_cmp);
        for (a, b) in found.iter().zip(&folds) {
            assert!((a - b).abs() < 1e-6 * b, "fold at {a} Hz, closed form {b} Hz");
        }
        let st = branch_stability(&problem, &s);
        // Stable exactly where dP/du > 0 (the classical criterion), except at the folds.
        for (i, pt) in s.points.iter().enumerate() {
            let a = 0.5 * pt.x_pp_m;
            let (_, dp) = p(a * a, pt.w * pt.w);
            let scale = p(a * a, pt.w * pt.w).0 / (a * a);
            if dp.abs() > 1e-6 * scale {
                assert_eq!(st.stable(i), dp > 0.0, "point {i} at {} Hz: dP/du = {dp}", pt.freq_hz());
            }
        }
        let (i1, i2) = (s.turning_points[0].after_index, s.turning_points[1].after_index);
        for i in 0..s.points.len() {
            assert_eq!(st.stable(i), i <= i1 || i > i2, "point {i} ({} Hz)", s.points[i].freq_hz());
        }
        assert_eq!(st.changes.len(), 2);
        assert!(st.changes.iter().all(|c| c.kind == ChangeKind::Fold));
        // The peak lies on the damped one-term backbone: dP/ds = 0, i.e.
        // m w^2 = k (1 + 4 b a^2) - c^2 / (2 m).
        let peaks = crate::solve::continuation::local_maxima(&problem, &s, &[1.0], &settings);
        assert_eq!(peaks.len(), 1);
        let a = 0.5 * peaks[0].amplitude_pp_m;
        let w = TWO_PI * peaks[0].freq_hz;
        let backbone = (K * (1.0 + 4.0 * B * a * a) - C * C / (2.0 * M)) / M;
        assert!((w * w / backbone - 1.0).abs() < 1e-8, "peak at {} Hz off the backbone", peaks[0].freq_hz);
        assert!(!st.changes[0].becomes_stable && st.changes[1].becomes_stable);
    }
}

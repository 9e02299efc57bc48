//! Which linear mode a maximum of a nonlinear response grows from.
//!
//! A maximum at `w` with the mounts at amplitudes `X_i` lies on the response of the system
//! frozen there, which is linear: `h(s) = b . P(s)^-1 f` with `P(s) = sum_k s^k A_k(X)`. Its
//! modal terms `c_r / (i w - s_r)` (the residue `c_r` of `h` at each root `s_r`, and the same
//! for the conjugate root) say which mode of the frozen system turns the response there: the
//! one whose term changes fastest with `w`.
//! That mode is then followed down in amplitude, root by root, from the peak's amplitudes to
//! the amplitude the linear modes are listed at (`linear_modes_hz`), and the label is its
//! place in that list. So a first resonance that has hardened past the second linear frequency
//! is still mode 1, and the label does not depend on the force nor on which linear frequency
//! is nearest. Maxima of one response never share a mode: the peaks whose mode has the larger
//! share of that change choose first, the others take their next mode if it has a fair share
//! (else no label).
//!
//! This follows the mode in amplitude on the frozen (linear) system rather than the peak in
//! force on the nonlinear one: one eigenvalue problem per step instead of one sweep, and it
//! needs no coordinates' units (a MAC of mixed displacements and mount forces would).
//!
//! The responses of one sweep peak together: the maxima of a chain's 2N responses lie on its
//! N resonances, each within a per cent of the same amplitudes. A
//! [`ModeLabeller`] therefore does the work of one peak once: maxima whose amplitudes lie
//! within [`SAME_PEAK`] of a peak already seen use its roots, the responses of every variable
//! near them (a response's modal term is a dot product with those) and the roots followed from
//! there. The work per sweep is then per resonance, not per resonance and response.

use crate::model::system::System;
use crate::solve::continuation::Maximum;
use crate::solve::linear::Frozen;
use crate::solve::modes::{damped_modes, ConstantColumns};
use nalgebra::{Complex, DMatrix, DVector};
use std::cell::{Cell, RefCell};

/// The amplitude (m p-p) every mount is frozen at for the linear modes that label maxima: the
/// smallest amplitude of the mount data, or 1 mm p-p where the system has none.
pub fn labelling_amplitude_pp_m(system: &System) -> f64 {
    system.data_range_pp_m.map_or(1e-3, |r| r.0)
}

/// Steps of the amplitude path from a peak's amplitudes to the labelling amplitude; each is
/// halved (up to [`MAX_HALVINGS`] times) where a root's match to the next roots is ambiguous.
const PATH_STEPS: usize = 16;
const MAX_HALVINGS: usize = 6;
/// A root's match is unambiguous when the nearest next root is this much nearer than the
/// second nearest.
const MATCH_RATIO: f64 = 0.5;
/// Candidate modes kept per peak (by their share of the change of the response), and the
/// least share of the first's a later one must have: a mode that hardly turns the response is
/// no label (the peak gets none).
const CANDIDATES: usize = 3;
const NEXT_MODE_SHARE: f64 = 0.25;
/// Maxima whose mount amplitudes differ by less than this fraction of the largest are on the
/// same peak (the path's steps are a sixteenth of the way to the labelling amplitude). A
/// hundredth: the responses of a hardening chain turn each at its own point near the fold, more
/// than a thousandth apart (with `1e-3` a chain of 16 masses spends about twice as long on its
/// labels), and the labels are those of `1e-3` on the paper cases and on chains of 8 and 16
/// masses.
const SAME_PEAK: f64 = 1e-2;

/// The mode (1, 2, ... in the order of `linear_modes_hz` at [`labelling_amplitude_pp_m`]) of
/// each maximum of the response `selector` of one sweep; `None` where no mode is left or the
/// system has no oscillatory modes.
pub fn mode_labels(system: &System, maxima: &[Maximum], selector: &[f64]) -> Vec<Option<usize>> {
    ModeLabeller::new(system).labels(maxima, selector)
}

/// Mode labels of the maxima of several responses of one system, each peak's eigenvalue
/// problems and solves done once ([`SAME_PEAK`]).
pub struct ModeLabeller<'a> {
    system: &'a System,
    reference: Vec<f64>,
    ref_roots: Vec<Complex<f64>>,
    peaks: RefCell<Vec<Peak>>,
    long_way: bool,
    /// Asked before each maximum: once it says so, the maxima left get no label
    /// ([`ModeLabeller::until`]), and [`ModeLabeller::stopped`] tells so.
    cancelled: &'a (dyn Fn() -> bool + Sync),
    cut: Cell<bool>,
}

fn never() -> bool {
    false
}

/// A labeller's `cancelled` that never is.
const NEVER: &(dyn Fn() -> bool + Sync) = &never;

/// What one peak's maxima share: the mount amplitudes, the oscillatory roots there, the
/// response of every variable just off each root and its conjugate, where each root followed
/// to the labelling amplitude ends (`None`: not followed yet), and the roots at every place of
/// the path to it solved so far ([`Path`]).
struct Peak {
    at: Vec<f64>,
    roots: Vec<Complex<f64>>,
    near: Vec<Near>,
    ends: Vec<Option<Complex<f64>>>,
    path: Path,
}

/// The roots at the places `t` of a peak's path to the labelling amplitude that were solved,
/// by the bits of `t`. The places are dyadic fractions (a step is `1 / PATH_STEPS` halved), so
/// a later following of other roots of the same peak meets the same `t` exactly and takes the
/// same roots without solving again: the roots followed, and hence the labels, are those of a
/// path solved anew.
type Path = std::collections::HashMap<u64, Vec<Complex<f64>>>;

impl<'a> ModeLabeller<'a> {
    pub fn new(system: &'a System) -> Self {
        let reference = vec![labelling_amplitude_pp_m(system); system.mounts.len().max(1)];
        let ref_roots = roots_at(system, &reference);
        ModeLabeller {
            system,
            reference,
            ref_roots,
            peaks: RefCell::new(Vec::new()),
            long_way: false,
            cancelled: NEVER,
            cut: Cell::new(false),
        }
    }

    /// A labeller that labels no further maximum once `cancelled` says so (a Ctrl-C on a
    /// large model, whose peaks take seconds to follow): the maxima left keep no label.
    pub fn until(system: &'a System, cancelled: &'a (dyn Fn() -> bool + Sync)) -> Self {
        ModeLabeller { cancelled, ..ModeLabeller::new(system) }
    }

    /// What the labeller asks before each maximum whether to stop (for work done beside it).
    pub fn cancelled(&self) -> &'a (dyn Fn() -> bool + Sync) {
        self.cancelled
    }

    /// Whether `cancelled` said so: some maxima then have no label, and a caller that labels
    /// response after response stops there too.
    pub fn stopped(&self) -> bool {
        if !self.cut.get() && (self.cancelled)() {
            self.cut.set(true);
        }
        self.cut.get()
    }

    /// The same labels the long way, for tests of the shortcuts of [`ModeLabeller::new`]: every
    /// response near a root from the whole system ([`responses_near`] without
    /// [`ConstantColumns`]), and the last place of every path solved anew rather than taken
    /// from the labelling amplitude's roots.
    pub fn long_way(system: &'a System) -> Self {
        ModeLabeller { long_way: true, ..ModeLabeller::new(system) }
    }

    /// The labels of `maxima` of the response `selector` (see [`mode_labels`]).
    pub fn labels(&self, maxima: &[Maximum], selector: &[f64]) -> Vec<Option<usize>> {
        let mounts = self.reference.len();
        // (share of the change of the response, peak, mode index in the reference list)
        let mut choices: Vec<(f64, usize, usize)> = Vec::new();
        for (p, m) in maxima.iter().enumerate() {
            if self.stopped() {
                break;
            }
            let at: Vec<f64> =
                if m.mount_x_pp_m.len() == mounts { m.mount_x_pp_m.clone() } else { vec![m.x_pp_m; mounts] };
            let k = self.peak_of(&at);
            let mut peaks = self.peaks.borrow_mut();
            let peak = &mut peaks[k];
            let w = std::f64::consts::TAU * m.freq_hz;
            let terms: Vec<f64> =
                (0..peak.roots.len()).map(|r| modal_term(&peak.near[r], selector, peak.roots[r], w)).collect();
            let total: f64 = terms.iter().filter(|t| t.is_finite()).sum();
            if !(total > 0.0) {
                continue;
            }
            let mut order: Vec<usize> = (0..peak.roots.len()).filter(|&r| terms[r].is_finite()).collect();
            order.sort_by(|&a, &b| terms[b].total_cmp(&terms[a]));
            order.truncate(CANDIDATES);
            let first = order.first().map_or(0.0, |&r| terms[r]);
            order.retain(|&r| terms[r] >= NEXT_MODE_SHARE * first);
            let missing: Vec<usize> = order.iter().copied().filter(|&r| peak.ends[r].is_none()).collect();
            let known_end = (!self.long_way).then_some(self.ref_roots.as_slice());
            let followed = follow_roots(
                self.system,
                (&peak.at, &self.reference, known_end),
                missing.iter().map(|&r| peak.roots[r]).collect(),
                &mut peak.path,
            );
            for (&r, end) in missing.iter().zip(followed) {
                peak.ends[r] = Some(end);
            }
            for &r in &order {
                if let Some(k) = peak.ends[r].and_then(|end| nearest_root(&self.ref_roots, end)) {
                    choices.push((terms[r] / total, p, k));
                }
            }
        }
        choices.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.cmp(&b.1)));
        let mut labels = vec![None; maxima.len()];
        let mut taken = vec![false; self.ref_roots.len()];
        for (_, p, k) in choices {
            if labels[p].is_none() && !taken[k] {
                labels[p] = Some(k + 1);
                taken[k] = true;
            }
        }
        labels
    }

    /// The peak the amplitudes `at` lie on (a new one where none is within [`SAME_PEAK`]).
    fn peak_of(&self, at: &[f64]) -> usize {
        let mut peaks = self.peaks.borrow_mut();
        let largest = at.iter().fold(0.0_f64, |a, v| a.max(v.abs()));
        let close = |p: &Peak| p.at.iter().zip(at).all(|(a, b)| (a - b).abs() <= SAME_PEAK * largest);
        if let Some(k) = peaks.iter().position(close) {
            return k;
        }
        let frozen = Frozen::at_amplitudes(self.system, at);
        let roots = roots_of(&frozen);
        let solver = NearSolver::new(&frozen, !self.long_way);
        let near = roots.iter().map(|&s| solver.responses_near(s)).collect();
        peaks.push(Peak { at: at.to_vec(), ends: vec![None; roots.len()], roots, near, path: Path::new() });
        peaks.len() - 1
    }
}

/// The oscillatory roots `s` (rad/s, `Im s > 0`) of the system frozen at `x_pp_m` (per mount),
/// by frequency: the order of `linear_modes_hz`.
fn roots_at(system: &System, x_pp_m: &[f64]) -> Vec<Complex<f64>> {
    roots_of(&Frozen::at_amplitudes(system, x_pp_m))
}

fn roots_of(frozen: &Frozen) -> Vec<Complex<f64>> {
    damped_modes(&frozen.a, frozen.system.dim())
        .iter()
        .map(|m| {
            let wn = std::f64::consts::TAU * m.natural_freq_hz;
            Complex::new(-m.damping_ratio * wn, std::f64::consts::TAU * m.freq_hz)
        })
        .collect()
}

/// The responses of one frozen system near its roots ([`NearSolver::responses_near`]): on the
/// smaller system without its constant columns where it has them (a chain of Kelvin-Voigt
/// mounts: half the size, an eighth of the work per root), else on the whole.
struct NearSolver<'f, 'a> {
    frozen: &'f Frozen<'a>,
    reduced: Option<Reduced>,
}

/// [`ConstantColumns`] of a frozen system with what a solve needs: the smaller system's
/// coefficients `Q_k`, the rows `P_k[R, K]`, the factorised `P_0[R, Z]` and `X` as complex.
struct Reduced {
    cols: ConstantColumns,
    x_c: DMatrix<Complex<f64>>,
    q: Vec<DMatrix<f64>>,
    p_rk: Vec<DMatrix<f64>>,
    lu_rz: nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>,
}

type Near = Option<(DVector<Complex<f64>>, DVector<Complex<f64>>)>;

impl<'f, 'a> NearSolver<'f, 'a> {
    fn new(frozen: &'f Frozen<'a>, reduce: bool) -> Self {
        let n = frozen.system.dim();
        let reduced = reduce.then(|| frozen.a.iter().map(|ak| DMatrix::from_row_slice(n, n, ak)).collect::<Vec<_>>());
        let reduced = reduced.and_then(|coeffs| {
            let cols = ConstantColumns::of(&coeffs)?;
            let lu_rz = coeffs[0].select_rows(&cols.r).select_columns(&cols.z).lu();
            let p_rk = coeffs.iter().map(|p| p.select_rows(&cols.r).select_columns(&cols.k)).collect();
            let x_c = cols.x.map(|v| Complex::new(v, 0.0));
            Some(Reduced { q: cols.reduce(&coeffs), p_rk, lu_rz, x_c, cols })
        });
        NearSolver { frozen, reduced }
    }

    /// The response `P(s)^-1 f` of every variable of the frozen system just off the root `s`
    /// (at `s + eps`, `eps = 1e-7 s`) and just off its conjugate (at the conjugate point), from
    /// one factorisation: `P` has real coefficients, so `P(conj x)^-1 f = conj(P(x)^-1 conj f)`.
    fn responses_near(&self, s: Complex<f64>) -> Near {
        let system = self.frozen.system;
        let n = system.dim();
        let x = s + s * 1e-7;
        let rhs = DVector::from_iterator(
            n,
            (0..n).map(|i| Complex::new(system.forcing[i], -system.forcing_sin.get(i).copied().unwrap_or(0.0))),
        );
        let rhs_conj = rhs.map(|v| v.conj());
        let Some(red) = &self.reduced else {
            let lu = at_point(self.frozen.a.iter().map(|ak| DMatrix::from_row_slice(n, n, ak)), x).lu();
            return Some((lu.solve(&rhs)?, lu.solve(&rhs_conj)?.map(|v| v.conj())));
        };
        let cols = &red.cols;
        let lu = at_point(red.q.iter().cloned(), x).lu();
        let p_rk = at_point(red.p_rk.iter().cloned(), x);
        // y_K from Q(x) y_K = f_S - X f_R, then y_Z = P_0[R, Z]^-1 (f_R - P(x)[R, K] y_K).
        let solve = |f: &DVector<Complex<f64>>| -> Option<DVector<Complex<f64>>> {
            let (f_r, f_s) = (f.select_rows(&cols.r), f.select_rows(&cols.s));
            let y_k = lu.solve(&(f_s - &red.x_c * &f_r))?;
            let g = f_r - &p_rk * &y_k;
            let parts = DMatrix::from_fn(g.len(), 2, |i, c| if c == 0 { g[i].re } else { g[i].im });
            let y_zp = red.lu_rz.solve(&parts)?;
            let mut y = DVector::<Complex<f64>>::zeros(n);
            for (j, &c) in cols.k.iter().enumerate() {
                y[c] = y_k[j];
            }
            for (j, &c) in cols.z.iter().enumerate() {
                y[c] = Complex::new(y_zp[(j, 0)], y_zp[(j, 1)]);
            }
            Some(y)
        };
        Some((solve(&rhs)?, solve(&rhs_conj)?.map(|v| v.conj())))
    }
}

/// `sum_k x^k C_k` of real coefficients `C_k`.
fn at_point(coeffs: impl Iterator<Item = DMatrix<f64>>, x: Complex<f64>) -> DMatrix<Complex<f64>> {
    let mut out: Option<DMatrix<Complex<f64>>> = None;
    let mut xk = Complex::new(1.0, 0.0);
    for c in coeffs {
        let term = c.map(|v| xk * v);
        out = Some(match out {
            Some(o) => o + term,
            None => term,
        });
        xk *= x;
    }
    out.unwrap_or_else(|| DMatrix::zeros(0, 0))
}

/// `|c / (i w - s)^2 + c' / (i w - conj s)^2|`: how fast the part of the response that the
/// mode of root `s` carries changes at `w` (the residues `c`, `c'` taken just off the roots,
/// from the responses there, [`responses_near`]). A maximum is where the response turns: the
/// mode that turns it is the one whose term changes fastest there, not the largest term (a low
/// mode's tail can outweigh a high mode's peak).
fn modal_term(near: &Near, selector: &[f64], s: Complex<f64>, w: f64) -> f64 {
    let Some((z, z_conj)) = near else { return f64::NAN };
    let iw = Complex::new(0.0, w);
    let h = |z: &DVector<Complex<f64>>| -> Complex<f64> { selector.iter().zip(z.iter()).map(|(&b, zi)| zi * b).sum() };
    let term = |root: Complex<f64>, h: Complex<f64>| h * (root * 1e-7) / ((iw - root) * (iw - root));
    (term(s, h(z)) + term(s.conj(), h(z_conj))).norm()
}
/// Each root of the system at `from` followed along the straight path of amplitudes to `to`
/// (nearest root at each step; a step halves where that is ambiguous). Where a root cannot be
/// followed (it turns real, say), its last place stands in. The roots at each place come from
/// `path` where solved before, and are kept there; those of the last place from `to_roots`
/// (the roots at `to`) where that place is `to` to the bit, as it is unless rounding moved it.
fn follow_roots(
    system: &System,
    (from, to, to_roots): (&[f64], &[f64], Option<&[Complex<f64>]>),
    mut roots: Vec<Complex<f64>>,
    path: &mut Path,
) -> Vec<Complex<f64>> {
    let at = |t: f64| -> Vec<f64> { from.iter().zip(to).map(|(a, b)| a + t * (b - a)).collect() };
    let mut done = vec![false; roots.len()];
    let (mut t, mut dt) = (0.0_f64, 1.0 / PATH_STEPS as f64);
    let mut halvings = 0;
    while t < 1.0 && done.iter().any(|d| !d) {
        let next_t = (t + dt).min(1.0);
        let next = path.entry(next_t.to_bits()).or_insert_with(|| {
            let place = at(next_t);
            match to_roots {
                Some(known) if place == to => known.to_vec(),
                _ => roots_at(system, &place),
            }
        });
        let matched: Vec<Option<Complex<f64>>> = roots.iter().map(|&r| unambiguous_match(next, r)).collect();
        if matched.iter().zip(&done).any(|(m, d)| m.is_none() && !d) && halvings < MAX_HALVINGS {
            dt *= 0.5;
            halvings += 1;
            continue;
        }
        for ((r, m), d) in roots.iter_mut().zip(matched).zip(done.iter_mut()) {
            match m {
                Some(m) if !*d => *r = m,
                _ => *d = true,
            }
        }
        t = next_t;
        (dt, halvings) = (1.0 / PATH_STEPS as f64, 0);
    }
    roots
}

/// The root of `roots` nearest `r` if it is clearly the nearest.
fn unambiguous_match(roots: &[Complex<f64>], r: Complex<f64>) -> Option<Complex<f64>> {
    let mut d: Vec<(f64, Complex<f64>)> = roots.iter().map(|&q| ((q - r).norm(), q)).collect();
    d.sort_by(|a, b| a.0.total_cmp(&b.0));
    match d.as_slice() {
        [] => None,
        [only] => (only.0 < 0.5 * r.norm()).then_some(only.1),
        [first, second, ..] => (first.0 < MATCH_RATIO * second.0).then_some(first.1),
    }
}

/// Index of the root of `roots` nearest `r`.
fn nearest_root(roots: &[Complex<f64>], r: Complex<f64>) -> Option<usize> {
    (0..roots.len()).min_by(|&a, &b| (roots[a] - r).norm().total_cmp(&(roots[b] - r).norm()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::file::ModelFile;

    /// The responses near every root of a chain of Kelvin-Voigt mounts (frozen at unequal
    /// amplitudes) from the smaller system without its constant columns are those from the
    /// whole system, to the accuracy a solve this close to a root has (`1e-7` off it: the
    /// condition is about `1e7`), and the smaller system is the one used.
    #[test]
    fn responses_near_roots_without_the_constant_columns_are_those_of_the_whole_system() {
        let text = crate::analysis::chain::chain_model_text(6);
        let no_tables = |p: &str| Err(format!("no table {p}"));
        let model =
            ModelFile::from_toml_str(&text, "chain.toml").unwrap().build("chain.toml", None, &no_tables).unwrap();
        let system = &model.system;
        let at: Vec<f64> = (0..system.mounts.len()).map(|i| 1e-3 * (1.0 + 0.7 * i as f64)).collect();
        let frozen = Frozen::at_amplitudes(system, &at);
        let roots = roots_of(&frozen);
        assert_eq!(roots.len(), 6, "{roots:?}");
        let (short, long) = (NearSolver::new(&frozen, true), NearSolver::new(&frozen, false));
        assert!(short.reduced.as_ref().is_some_and(|r| r.q[0].nrows() == 6) && long.reduced.is_none());
        for s in roots {
            let (a, a_conj) = short.responses_near(s).unwrap();
            let (b, b_conj) = long.responses_near(s).unwrap();
            for (x, y) in [(a, b), (a_conj, b_conj)] {
                let err = (&x - &y).norm() / y.norm();
                assert!(err < 1e-8, "root {s}: relative difference {err:e}");
            }
        }
    }
}

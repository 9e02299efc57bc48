//! The system at a frozen amplitude is linear: complex receptances `H(w, X)` (m/N, with phase)
//! and the level-set function `G(w, X) = (X_pp / 2) / |H_x(w, X)|`, the force (0-p) that makes
//! the mount amplitude equal `X` at `w`.

use crate::model::system::System;
use crate::solve::modulus::magnitude;
use nalgebra::{Complex, DMatrix, DVector};

mod reduced;
mod small;
pub use reduced::Eliminated;
use reduced::RowSplit;
use small::{Dense, STACK_DIM, STACK_ORDERS, STACK_VALUES};

/// The system with its coefficients evaluated at one amplitude: `A_k(X)` as plain numbers,
/// so that many frequencies can be solved without evaluating polynomials again.
pub struct Frozen<'a> {
    pub system: &'a System,
    /// `a[k][i * n + j]`
    pub a: Vec<Vec<f64>>,
    /// `a` as a small system's solve reads it (`None` for a large system).
    dense: Option<Dense>,
    /// The row the amplitude enters, for the level-set grid's nodes (`None`: they are solved
    /// whole), and whether every amplitude `a` was evaluated at is positive and finite (its
    /// constant coefficients then the same bits at every such amplitude).
    split: Option<RowSplit>,
    positive: bool,
}

impl<'a> Frozen<'a> {
    pub fn new(system: &'a System, x_pp_m: f64) -> Self {
        let a = system.coeffs.iter().map(|ak| ak.iter().map(|p| p.eval(x_pp_m)).collect()).collect();
        Self::of_values(system, a, positive_finite(x_pp_m))
    }

    /// The frozen system of the coefficient values `a` (also kept on the stack where small).
    fn of_values(system: &'a System, a: Vec<Vec<f64>>, positive: bool) -> Self {
        let rhs = rhs_vector(system);
        let dense = Dense::of(system.dim(), &a, &rhs);
        let split = dense.as_ref().and_then(|_| RowSplit::of(system, &rhs));
        Frozen { system, a, dense, split, positive }
    }

    /// Every mount frozen at its own amplitude: row `i` at `x_pp_m[row_mount[i]]`.
    pub fn at_amplitudes(system: &'a System, x_pp_m: &[f64]) -> Self {
        let n = system.dim();
        let a = system
            .coeffs
            .iter()
            .map(|ak| (0..n * n).map(|ij| ak[ij].eval(x_pp_m[system.row_mount[ij / n]])).collect())
            .collect();
        Self::of_values(system, a, x_pp_m.iter().all(|&x| positive_finite(x)))
    }

    /// Complex response of every variable to the unit force at `w` (written into `z`, of the
    /// system's size); `false` where the matrix is singular.
    pub fn solve_into(&self, w: f64, z: &mut [Complex<f64>]) -> bool {
        let dense = self.dense.as_ref().and_then(|d| d.solve(w, z));
        dense.unwrap_or_else(|| solve_values(self.system, &self.a, w, z))
    }

    /// `selector . Z` at `w`, m/N.
    pub fn receptance(&self, selector: &[f64], w: f64) -> Option<Complex<f64>> {
        let n = self.system.dim();
        if n > 16 {
            let z = self.unit_response(w)?;
            return Some(select(selector, z.as_slice()));
        }
        let mut z = [Complex::new(0.0, 0.0); 16];
        self.solve_into(w, &mut z[..n]).then(|| select(selector, &z[..n]))
    }

    pub fn unit_response(&self, w: f64) -> Option<DVector<Complex<f64>>> {
        let n = self.system.dim();
        let mut z = vec![Complex::new(0.0, 0.0); n];
        self.solve_into(w, &mut z).then(|| DVector::from_vec(z))
    }

    /// `G(w, X)`: the force (N 0-p) for mount amplitude `X` at `w`.
    pub fn level(&self, w: f64, x_pp_m: f64) -> f64 {
        level_of(self.receptance(&self.system.amplitude, w), x_pp_m)
    }

    /// The rows the amplitude does not enter, eliminated at `w` once for a row of level-set
    /// grid nodes ([`level_shared`](Self::level_shared) of any frozen system of the same
    /// system at positive finite amplitudes: their constant coefficients are the same bits);
    /// `None` where this one's amplitudes are not such, the amplitude enters several rows, or
    /// the elimination declines.
    pub fn eliminated(&self, w: f64) -> Option<Eliminated> {
        let (split, dense) = (self.split.as_ref()?, self.dense.as_ref()?);
        self.positive.then(|| split.eliminate(&dense.values, w)).flatten()
    }

    /// `G(w, X)` at a level-set grid node: from `shared`, the [`eliminated`](Self::eliminated)
    /// rows at `w` of a frozen system of the same system, only this one's row solved (where
    /// this one's amplitudes are positive and finite); else [`level`](Self::level).
    pub fn level_shared(&self, shared: Option<&Eliminated>, w: f64, x_pp_m: f64) -> f64 {
        let dense = self.dense.as_ref().filter(|_| self.positive);
        match shared.zip(dense).and_then(|(e, d)| e.receptance(&d.values)) {
            Some(h) => level_of(h, x_pp_m),
            None => self.level(w, x_pp_m),
        }
    }
}

/// Whether an amplitude is positive and finite: there Horner's rule gives a constant
/// coefficient `c` as `+0 + c`, the same bits at every such amplitude.
fn positive_finite(x: f64) -> bool {
    x > 0.0 && x.is_finite()
}

/// `G(w, X)` as the level-set grid computes its nodes ([`Frozen::level_shared`] with the
/// frozen system's own elimination): the same bits as the grid's node at `(w, X)`.
pub fn grid_level(system: &System, w: f64, x_pp_m: f64) -> f64 {
    let frozen = Frozen::new(system, x_pp_m);
    frozen.level_shared(frozen.eliminated(w).as_ref(), w, x_pp_m)
}

/// Complex force weights `forcing - i forcing_sin` (`Re(R e^{iwt})` is the force).
fn rhs(system: &System, i: usize) -> Complex<f64> {
    let s = system.forcing_sin.get(i).copied().unwrap_or(0.0);
    Complex::new(system.forcing[i], if s == 0.0 { 0.0 } else { -s })
}

/// [`rhs`] of every row of a system of up to [`STACK_DIM`] unknowns (zero beyond).
fn rhs_vector(system: &System) -> [Complex<f64>; STACK_DIM] {
    let mut out = [Complex::new(0.0, 0.0); STACK_DIM];
    for (i, v) in out.iter_mut().enumerate().take(system.dim()) {
        *v = rhs(system, i);
    }
    out
}

/// Complex response of every variable to the unit force at `w` (written into `z`), with the
/// coefficients' values `a[k][i * n + j]` given (a caller that varies only some rows between
/// solves fills them itself); `false` where the matrix is singular.
pub fn solve_values<A: AsRef<[f64]>>(system: &System, a: &[A], w: f64, z: &mut [Complex<f64>]) -> bool {
    let n = system.dim();
    let s = Complex::new(0.0, w);
    if n > STACK_DIM {
        let mut m = DMatrix::<Complex<f64>>::zeros(n, n);
        let mut sk = Complex::new(1.0, 0.0);
        for ak in a {
            let ak = ak.as_ref();
            // Column by column (m is column-major): no division per entry to find its place.
            for (j, mut col) in m.column_iter_mut().enumerate() {
                for (i, x) in col.iter_mut().enumerate() {
                    *x += sk * ak[i * n + j];
                }
            }
            sk *= s;
        }
        let b = DVector::from_iterator(n, (0..n).map(|i| rhs(system, i)));
        return match m.lu().solve(&b) {
            Some(v) => {
                z.copy_from_slice(v.as_slice());
                true
            }
            None => false,
        };
    }
    // Small systems: Gaussian elimination with partial pivoting on the stack, sized to the
    // system (the same operations in the same order for every size).
    small::solve_stack(n, a, |i| rhs(system, i), s, z)
}

// The one-shot functions below evaluate the coefficients on the stack where all the
// matrices' entries fit [`STACK_VALUES`], up to [`STACK_ORDERS`] matrices, for systems up to
// [`STACK_DIM`] unknowns.

/// `f` of the coefficients' values at `x_pp_m` (as [`Frozen::new`] evaluates them), on the
/// stack where the system is small enough, else in a [`Frozen`]'s vectors.
fn with_values<R>(system: &System, x_pp_m: f64, f: impl FnOnce(&[&[f64]]) -> R, big: impl FnOnce(&Frozen) -> R) -> R {
    if !fits_stack(system) {
        return big(&Frozen::new(system, x_pp_m));
    }
    let mut values = [0.0; STACK_VALUES];
    fill_values(system, x_pp_m, &mut values);
    f(&value_slices(system, &values)[..system.coeffs.len()])
}

/// Whether the system's coefficient values fit [`STACK_VALUES`] (and its solve the stack).
fn fits_stack(system: &System) -> bool {
    let (n, orders) = (system.dim(), system.coeffs.len());
    n > 0 && n <= STACK_DIM && orders <= STACK_ORDERS && orders * n * n <= STACK_VALUES
}

/// The coefficients' values at `x_pp_m`, `A_k`'s entry `i * n + j` at `k * n * n + i * n + j`.
fn fill_values(system: &System, x_pp_m: f64, values: &mut [f64; STACK_VALUES]) {
    let n = system.dim();
    for (ak, pk) in values.chunks_exact_mut(n * n).zip(&system.coeffs) {
        for (v, p) in ak.iter_mut().zip(pk) {
            *v = p.eval(x_pp_m);
        }
    }
}

/// [`fill_values`]'s values as one slice per `A_k` (the first `coeffs.len()` are the system's).
fn value_slices<'v>(system: &System, values: &'v [f64; STACK_VALUES]) -> [&'v [f64]; STACK_ORDERS] {
    let n = system.dim();
    let mut a: [&[f64]; STACK_ORDERS] = [&[]; STACK_ORDERS];
    for (ak, chunk) in a.iter_mut().zip(values.chunks_exact(n * n)).take(system.coeffs.len()) {
        *ak = chunk;
    }
    a
}

/// `selector . Z` at `w` from coefficient values (as [`Frozen::receptance`]).
fn receptance_of<A: AsRef<[f64]>>(system: &System, a: &[A], selector: &[f64], w: f64) -> Option<Complex<f64>> {
    let n = system.dim();
    let mut z = [Complex::new(0.0, 0.0); STACK_DIM];
    if !solve_values(system, a, w, &mut z[..n]) {
        return None;
    }
    Some(select(selector, &z[..n]))
}

/// `selector . z`.
fn select(selector: &[f64], z: &[Complex<f64>]) -> Complex<f64> {
    selector.iter().zip(z).map(|(&b, zi)| zi * b).sum()
}

/// Complex response `Z` of every variable to a unit force `1 cos wt`, with the parameters frozen
/// at `x_pp_m`: `sum_k (i w)^k A_k(X) Z = forcing`. `None` where the matrix is singular.
pub fn unit_response(system: &System, w: f64, x_pp_m: f64) -> Option<DVector<Complex<f64>>> {
    let solve = |a: &[&[f64]]| {
        let mut z = vec![Complex::new(0.0, 0.0); system.dim()];
        solve_values(system, a, w, &mut z).then(|| DVector::from_vec(z))
    };
    with_values(system, x_pp_m, solve, |f| f.unit_response(w))
}

/// `selector . Z`: receptance of one response (m/N), complex.
pub fn receptance(system: &System, selector: &[f64], w: f64, x_pp_m: f64) -> Option<Complex<f64>> {
    with_values(system, x_pp_m, |a| receptance_of(system, a, selector, w), |f| f.receptance(selector, w))
}

/// Force amplitude (N, 0-p) at which the mount amplitude is `x_pp_m` at `w`.
pub fn level_function(system: &System, w: f64, x_pp_m: f64) -> f64 {
    let h = receptance(system, &system.amplitude, w, x_pp_m);
    level_of(h, x_pp_m)
}

/// [`level_function`] of one system for a search that comes back to the same amplitudes (a
/// root along a grid edge of constant `X`, central differences in frequency): the
/// coefficients' values at the last two amplitudes are kept, so that each is evaluated once.
/// The same numbers, bit for bit, as [`level_function`] (the same values, the same solve).
pub struct LevelAt<'a> {
    system: &'a System,
    /// The amplitudes' bits and their coefficients' values (as [`with_values`] lays them
    /// out); `None` for a system too large for the stack.
    slots: Option<std::cell::RefCell<Slots>>,
}

/// Two amplitudes' coefficient values, and which slot holds the newer.
struct Slots {
    keys: [Option<u64>; 2],
    /// The values, as [`fill_values`] lays them out.
    values: [Dense; 2],
    newest: usize,
    /// The values of the constant coefficients, the same at every positive finite amplitude,
    /// laid out as [`fill_values`] lays them out (zero where the coefficient is not constant).
    constant: [f64; STACK_VALUES],
    /// Where the other coefficients go: (value index, order, entry).
    varying: Vec<(usize, usize, usize)>,
    /// Whether every constant value is finite.
    constant_finite: bool,
    /// Whether each slot's constant values are `constant`'s (they stay while the slot is
    /// refilled at positive finite amplitudes).
    holds_constants: [bool; 2],
}

impl Slots {
    /// [`fill_values`] into slot `slot`: the constants copied where `x_pp_m` is positive and
    /// finite (Horner on a constant `c` gives `0 x + c`, which is `+0 + c` there: `c`, or +0
    /// for a signed zero, as the copy holds it) unless the slot holds them already, the other
    /// polynomials evaluated.
    fn fill(&mut self, system: &System, slot: usize, x_pp_m: f64) {
        let dense = &mut self.values[slot];
        let values = &mut dense.values;
        if !(x_pp_m > 0.0 && x_pp_m.is_finite()) {
            fill_values(system, x_pp_m, values);
            self.holds_constants[slot] = false;
            dense.checked();
            return;
        }
        if !self.holds_constants[slot] {
            let len = system.coeffs.len() * system.dim() * system.dim();
            values[..len].copy_from_slice(&self.constant[..len]);
            self.holds_constants[slot] = true;
        }
        let mut finite = self.constant_finite;
        for &(v, k, ij) in &self.varying {
            values[v] = system.coeffs[k][ij].eval(x_pp_m);
            finite &= values[v].is_finite();
        }
        dense.set_finite(finite);
    }
}

impl<'a> LevelAt<'a> {
    pub fn new(system: &'a System) -> Self {
        LevelAt { system, slots: Self::slots(system).map(std::cell::RefCell::new) }
    }

    /// Empty slots, with the system's constant coefficients' values and where the others go
    /// (`None` for a system too large for the stack).
    fn slots(system: &System) -> Option<Slots> {
        if !fits_stack(system) {
            return None;
        }
        let empty = Dense::new(system.dim(), system.coeffs.len(), &rhs_vector(system))?;
        let nn = system.dim() * system.dim();
        let mut constant = [0.0; STACK_VALUES];
        let mut varying = Vec::new();
        for (k, ak) in system.coeffs.iter().enumerate() {
            for (ij, p) in ak.iter().enumerate() {
                match p.coeffs.as_slice() {
                    [] => constant[k * nn + ij] = 0.0,
                    [c] => constant[k * nn + ij] = 0.0 + c,
                    _ => varying.push((k * nn + ij, k, ij)),
                }
            }
        }
        let constant_finite = constant.iter().all(|v| v.is_finite());
        Some(Slots {
            keys: [None; 2],
            values: [empty.clone(), empty],
            newest: 0,
            constant,
            varying,
            constant_finite,
            holds_constants: [false; 2],
        })
    }

    /// `G(w, X)`, N 0-p.
    pub fn level(&self, w: f64, x_pp_m: f64) -> f64 {
        let n = self.system.dim();
        let mut z = [Complex::new(0.0, 0.0); STACK_DIM];
        match self.solve_kept(w, x_pp_m, &mut z[..n.min(STACK_DIM)]) {
            Some(solved) => level_of(solved.then(|| select(&self.system.amplitude, &z[..n])), x_pp_m),
            None => level_function(self.system, w, x_pp_m),
        }
    }

    /// The complex response of every variable to the unit force at `w` and `X` (the same
    /// numbers as [`unit_response`]), `None` where the matrix is singular.
    pub fn unit_response(&self, w: f64, x_pp_m: f64) -> Option<DVector<Complex<f64>>> {
        if self.slots.is_none() {
            return unit_response(self.system, w, x_pp_m);
        }
        let mut z = vec![Complex::new(0.0, 0.0); self.system.dim()];
        self.solve_kept(w, x_pp_m, &mut z)?.then(|| DVector::from_vec(z))
    }

    /// The response at `w` and `X` into `z` from the kept amplitudes' values (the amplitude's
    /// slot refilled where it is not kept): whether the matrix is regular, `None` for a system
    /// too large for the slots.
    fn solve_kept(&self, w: f64, x_pp_m: f64, z: &mut [Complex<f64>]) -> Option<bool> {
        let system = self.system;
        let key = Some(x_pp_m.to_bits());
        let mut slots = self.slots.as_ref()?.borrow_mut();
        let slots = &mut *slots;
        if slots.keys[slots.newest] != key {
            // The other slot: it holds the amplitude, or it is the older one, refilled.
            slots.newest = 1 - slots.newest;
            if slots.keys[slots.newest] != key {
                slots.keys[slots.newest] = key;
                let newest = slots.newest;
                slots.fill(system, newest, x_pp_m);
            }
        }
        let dense = &slots.values[slots.newest];
        Some(dense.solve(w, z).unwrap_or_else(|| {
            let a = value_slices(system, &dense.values);
            solve_values(system, &a[..system.coeffs.len()], w, z)
        }))
    }
}

/// `G` from the mount's receptance `h` at amplitude `x_pp_m` (infinite where there is none).
fn level_of(h: Option<Complex<f64>>, x_pp_m: f64) -> f64 {
    // One modulus (the same number both times it is read).
    match h.map(|h| magnitude(h.re, h.im)) {
        Some(norm) if norm > 0.0 => 0.5 * x_pp_m / norm,
        _ => f64::INFINITY,
    }
}

/// One point of a linear FRF.
#[derive(Clone, Copy, Debug, serde::Serialize)]
pub struct FrfPoint {
    pub freq_hz: f64,
    /// |X_0p / F|, m/N.
    pub magnitude_m_per_n: f64,
    /// Phase of the response behind the force, degrees (negative: lagging).
    pub phase_deg: f64,
}

/// Linear FRF of a response over frequencies (Hz) with the parameters frozen at `x_pp_m`.
/// The phase is unwrapped along the frequency axis.
pub fn linear_frf(system: &System, selector: &[f64], freqs_hz: &[f64], x_pp_m: f64) -> Vec<FrfPoint> {
    frozen_frf(&Frozen::new(system, x_pp_m), selector, freqs_hz)
}

/// Linear FRF of a response over frequencies (Hz) of a system frozen as `frozen` is (every
/// mount at its own amplitude, say: [`Frozen::at_amplitudes`]). The phase is unwrapped.
pub fn frozen_frf(frozen: &Frozen, selector: &[f64], freqs_hz: &[f64]) -> Vec<FrfPoint> {
    let mut out: Vec<FrfPoint> = Vec::with_capacity(freqs_hz.len());
    let mut prev: Option<f64> = None;
    for &f in freqs_hz {
        let w = 2.0 * std::f64::consts::PI * f;
        let Some(h) = frozen.receptance(selector, w) else { continue };
        let mut phase = h.arg().to_degrees();
        if let Some(p) = prev {
            while phase - p > 180.0 {
                phase -= 360.0;
            }
            while phase - p < -180.0 {
                phase += 360.0;
            }
        }
        prev = Some(phase);
        out.push(FrfPoint { freq_hz: f, magnitude_m_per_n: h.norm(), phase_deg: phase });
    }
    out
}

/// Evenly spaced frequencies, both ends included.
pub fn linspace(from: f64, to: f64, count: usize) -> Vec<f64> {
    if count < 2 {
        return vec![from];
    }
    (0..count).map(|i| from + (to - from) * i as f64 / (count - 1) as f64).collect()
}

pub use crate::solve::modes::Mode;

/// The characteristic polynomial `det(sum_k s^k A_k(X))` in `s`, by cofactor expansion: a
/// reference for tests on small systems only (its cost is factorial in the size; the modes
/// come from [`crate::solve::modes::damped_modes`]).
pub fn characteristic_polynomial(system: &System, x_pp_m: f64) -> crate::model::poly::Poly {
    use crate::model::poly::Poly;
    let n = system.dim();
    let entries: Vec<Poly> =
        (0..n * n).map(|ij| Poly::new(system.coeffs.iter().map(|ak| ak[ij].eval(x_pp_m)).collect())).collect();
    fn det(m: &[Poly], n: usize) -> Poly {
        if n == 1 {
            return m[0].clone();
        }
        let mut total = Poly::zero();
        for c in 0..n {
            if m[c].is_zero() {
                continue;
            }
            let minor: Vec<Poly> = (1..n)
                .flat_map(|r| (0..n).filter(move |&k| k != c).map(move |k| (r, k)))
                .map(|(r, k)| m[r * n + k].clone())
                .collect();
            let term = m[c].mul(&det(&minor, n - 1));
            total = total.add(&if c % 2 == 0 { term } else { term.scale(-1.0) });
        }
        total
    }
    det(&entries, n)
}

/// Oscillatory modes (complex root pairs) of the system frozen at `x_pp_m`, by frequency
/// ([`crate::solve::modes::damped_modes`]).
pub fn modes(system: &System, x_pp_m: f64) -> Vec<Mode> {
    crate::solve::modes::damped_modes(&Frozen::new(system, x_pp_m).a, system.dim())
}

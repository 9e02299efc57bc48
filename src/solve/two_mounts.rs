//! The fixed-amplitude level set of a model with two mounts. With both mounts frozen at
//! `(X_t, X_o)` the system is linear, and its response gives the two amplitudes in the ratio of
//! their receptances whatever the force: `X_o |H_t| = X_t |H_o|`. At each frequency and target
//! amplitude `X_t` that fixes the other mount's `X_o` (found on a scan of its amplitudes and
//! refined), and the force is again a function of one amplitude, `G(w, X_t) = X_t / (2 |H_t|)`,
//! which the level-set grid contours as for one mount. The search is sound (to the grid's
//! resolution) where `X_o` is unique; where a node has several consistent `X_o` (several
//! sheets), the caller is told and should not claim a search. Where the row update applies
//! (below), uniqueness is not left to the scan: the consistency condition is a real polynomial
//! in `X_o`, whose roots on the scanned range are counted ([`root_count`]), so a pair of roots
//! between two scanned amplitudes, or a double root, makes the node one with several. Systems
//! solved whole at each `X_o` have the scan alone.
//!
//! Only the other mount's row of the frozen system depends on `X_o`, so each node is factorised
//! once and every scanned (and refined) `X_o` is a closed-form update of that row
//! ([`row_update`]); systems where it does not apply are solved whole at each `X_o`.

use crate::model::system::System;
use crate::solve::levelset::root_with_ends;
use crate::solve::linear::solve_values;
use nalgebra::Complex;
use root_count::RootCount;
use row_update::{RowUpdate, RowValues};
use std::cell::RefCell;
use std::sync::Mutex;

mod root_count;
mod row_update;
#[cfg(test)]
mod update_tests;

/// The other mount's amplitudes scanned per node, log-spaced.
const SCAN_POINTS: usize = 28;

/// The level function of a two-mount model, target mount `target` (its `X` is the level set's).
pub struct TwoMountLevel {
    system: System,
    target: usize,
    other: usize,
    scan_pp_m: Vec<f64>,
    /// The coefficients' values with the other mount's rows at each scanned amplitude (the
    /// target's rows are filled per node): they do not depend on the frequency or on `X_t`.
    scan_values: Vec<Vec<Vec<f64>>>,
    /// The entries `i * n + j` of the other mount's rows.
    other_entries: Vec<usize>,
    /// The other mount's one amplitude-dependent row, updated in closed form at each scanned
    /// amplitude (`None`: the whole system is solved there), with that row's values at each.
    update: Option<(RowUpdate, Vec<RowValues>)>,
    /// The lowest node (frequency, then X) with several consistent amplitudes of the other mount.
    several: Mutex<Option<(f64, f64)>>,
}

impl TwoMountLevel {
    /// `None` unless the system has exactly two mounts. The other mount's amplitude is looked
    /// for in `[1e-7, x_hi_pp_m]` m p-p, lowered to where its own fit turns non-physical.
    pub fn new(system: &System, x_hi_pp_m: f64) -> Option<Self> {
        if system.mounts.len() != 2 {
            return None;
        }
        let target = system.target_mount();
        let other = 1 - target;
        let limit = system
            .constraints
            .iter()
            .filter(|c| c.mount == other)
            .filter_map(|c| c.poly.first_nonpositive(0.0, x_hi_pp_m))
            .fold(x_hi_pp_m, f64::min);
        // A little beyond the other mount's limit: where both mounts reach theirs together
        // (identical mounts), the consistent amplitude sits at the scan's end.
        let (lo, hi) = (1e-7_f64, limit * 1.001);
        let scan_pp_m: Vec<f64> =
            (0..SCAN_POINTS).map(|k| lo * (hi / lo).powf(k as f64 / (SCAN_POINTS - 1) as f64)).collect();
        let n = system.dim();
        let mut level = TwoMountLevel {
            system: system.clone(),
            target,
            other,
            scan_pp_m: scan_pp_m.clone(),
            scan_values: Vec::new(),
            other_entries: (0..n * n).filter(|&ij| system.row_mount[ij / n] != target).collect(),
            update: RowUpdate::new(system, target, other).map(|u| {
                let rows = scan_pp_m.iter().map(|&x_o| u.row_values(x_o)).collect();
                (u, rows)
            }),
            several: Mutex::new(None),
        };
        level.scan_values = scan_pp_m
            .iter()
            .map(|&x_o| {
                let mut a = level.zero_values();
                level.fill_rows(&mut a, other, x_o);
                a
            })
            .collect();
        Some(level)
    }

    fn zero_values(&self) -> Vec<Vec<f64>> {
        let n = self.system.dim();
        vec![vec![0.0; n * n]; self.system.coeffs.len()]
    }

    /// The entries of `mount`'s rows in `a` evaluated at its amplitude `x_pp_m` (as
    /// [`crate::solve::linear::Frozen::at_amplitudes`] does).
    fn fill_rows(&self, a: &mut [Vec<f64>], mount: usize, x_pp_m: f64) {
        let n = self.system.dim();
        let is_target = mount == self.target;
        for (ak, pk) in a.iter_mut().zip(&self.system.coeffs) {
            for ij in 0..n * n {
                if (self.system.row_mount[ij / n] == self.target) == is_target {
                    ak[ij] = pk[ij].eval(x_pp_m);
                }
            }
        }
    }

    /// Values with the target's rows at `x_t` and the other's at scanned amplitude `k`.
    fn fill_scan(&self, a: &mut [Vec<f64>], k: usize) {
        for (ak, sk) in a.iter_mut().zip(&self.scan_values[k]) {
            for &ij in &self.other_entries {
                ak[ij] = sk[ij];
            }
        }
    }

    fn amplitudes(&self, x_t: f64, x_o: f64) -> Vec<f64> {
        let mut xs = vec![0.0; 2];
        xs[self.target] = x_t;
        xs[self.other] = x_o;
        xs
    }

    /// `ln(X_o |H_t| / (X_t |H_o|))` at `(w, X_t, X_o)` (zero where consistent), and `|H_t|`.
    fn ratio(&self, w: f64, x_t: f64, x_o: f64) -> Option<(f64, f64)> {
        let mut a = self.zero_values();
        self.fill_rows(&mut a, self.target, x_t);
        self.fill_rows(&mut a, self.other, x_o);
        self.ratio_of(&a, w, x_t, x_o)
    }

    /// [`Self::ratio`] with the coefficients' values `a` at `(X_t, X_o)` given; one solve
    /// serves both receptances.
    fn ratio_of(&self, a: &[Vec<f64>], w: f64, x_t: f64, x_o: f64) -> Option<(f64, f64)> {
        let n = self.system.dim();
        let (mut stack, mut heap) = ([Complex::new(0.0, 0.0); 16], Vec::new());
        let z: &mut [Complex<f64>] = if n <= 16 {
            &mut stack[..n]
        } else {
            heap.resize(n, Complex::new(0.0, 0.0));
            &mut heap
        };
        if !solve_values(&self.system, a, w, z) {
            return None;
        }
        let dot = |sel: &[f64]| -> Complex<f64> { sel.iter().zip(z.iter()).map(|(&b, zi)| zi * b).sum() };
        let h_t = dot(&self.system.mounts[self.target].selector).norm();
        let h_o = dot(&self.system.mounts[self.other].selector).norm();
        let r = (x_o * h_t / (x_t * h_o)).ln();
        r.is_finite().then_some((r, h_t))
    }

    /// The other mount's amplitude consistent with `X_t` at `w`, where there is exactly one in
    /// the scanned range (several: noted, and the nearest to `X_t` in `ln X` returned).
    pub fn other_amplitude(&self, w: f64, x_t: f64) -> Option<f64> {
        self.solve_node(w, x_t).map(|(x_o, _)| x_o)
    }

    /// `G(w, X_t)`, N 0-p: the force at which the target mount has `X_t` at `w`; infinite where
    /// no amplitude of the other mount is consistent.
    pub fn level(&self, w: f64, x_t: f64) -> f64 {
        self.solve_node(w, x_t)
            .map_or(f64::INFINITY, |(_, h_t)| if h_t > 0.0 { 0.5 * x_t / h_t } else { f64::INFINITY })
    }

    /// The other mount's consistent amplitude at `(w, X_t)` ([`Self::other_amplitude`]) and
    /// the target's `|H_t|` there: by the row update where it applies, else by solves.
    fn solve_node(&self, w: f64, x_t: f64) -> Option<(f64, f64)> {
        if let Some(node) = self.update_node(w, x_t) {
            let (update, _) = self.update.as_ref().expect("a node has its update");
            // Two roots between neighbouring scanned amplitudes, or a double root, are found by
            // the count alone.
            let counted = self.count_by_update(&node, x_t);
            if matches!(counted, Some(RootCount::Cluster)) || matches!(counted, Some(RootCount::Exactly(c)) if c > 1) {
                self.note_several(w, x_t);
            }
            let roots = self.roots_counted(&node, x_t, counted);
            let x_o = self.pick(w, x_t, roots)?;
            let ratio = node.ratio(&update.row_values(x_o), x_t, x_o)?;
            return Some((x_o, ratio.h_t().norm()));
        }
        let x_o = self.pick(w, x_t, self.roots_by_solves(w, x_t))?;
        self.ratio(w, x_t, x_o).map(|(_, h_t)| (x_o, h_t))
    }

    /// The row update's node at `(w, X_t)`, its reference the scanned amplitude nearest `X_t`
    /// (`None`: no update, or that system singular).
    fn update_node(&self, w: f64, x_t: f64) -> Option<row_update::Node> {
        let (update, rows) = self.update.as_ref()?;
        // Any scanned amplitude would do (the update is exact); the nearest keeps `t` small.
        let (lo, hi) = (self.scan_pp_m[0], self.scan_pp_m[SCAN_POINTS - 1]);
        let at = ((x_t / lo).ln() / (hi / lo).ln() * (SCAN_POINTS - 1) as f64).round();
        let k = if at >= 0.0 { (at as usize).min(SCAN_POINTS - 1) } else { 0 };
        update.node(&self.system, (w, x_t), &rows[k])
    }

    /// The consistent amplitudes on the scan at `(w, X_t)`, each scanned amplitude solved as a
    /// whole system.
    fn roots_by_solves(&self, w: f64, x_t: f64) -> Vec<f64> {
        let cell = RefCell::new(self.zero_values());
        self.fill_rows(&mut cell.borrow_mut(), self.target, x_t);
        let value = |k: usize| {
            let mut a = cell.borrow_mut();
            self.fill_scan(&mut a, k);
            self.ratio_of(&a, w, x_t, self.scan_pp_m[k]).map(|r| r.0)
        };
        let g = |l: f64| {
            let (mut a, x_o) = (cell.borrow_mut(), l.exp());
            self.fill_rows(&mut a, self.other, x_o);
            self.ratio_of(&a, w, x_t, x_o).map_or(f64::NAN, |r| r.0)
        };
        self.scan_roots(&value, &|r| *r, &|r| *r, &g)
    }

    /// [`Self::roots_by_solves`] from the row update's `node`: the same scan and refinement
    /// (the sign of `ln r` read without a logarithm, its value taken at the brackets' ends only).
    fn roots_by_update(&self, node: &row_update::Node, x_t: f64) -> Vec<f64> {
        let (_, rows) = self.update.as_ref().expect("a node has its update");
        let value = |k: usize| node.ratio(&rows[k], x_t, self.scan_pp_m[k]);
        let g = |l: f64| self.ln_ratio_by_update(node, x_t, l);
        self.scan_roots(&value, &row_update::Ratio::sign, &row_update::Ratio::ln, &g)
    }

    /// The consistent amplitudes at the row update's `node`, counted on the scan's range from
    /// the polynomial whose sign the scan reads ([`row_update::Node::consistency_poly`]), so
    /// that a pair of roots between two scanned amplitudes is not missed; `None` where the
    /// count does not apply (then the scan's roots stand alone).
    fn count_by_update(&self, node: &row_update::Node, x_t: f64) -> Option<RootCount> {
        let (update, _) = self.update.as_ref().expect("a node has its update");
        let (lo, hi) = (self.scan_pp_m[0], self.scan_pp_m[SCAN_POINTS - 1]);
        let mut coeffs = [0.0; root_count::MAX_DEGREE + 1];
        let degree = node.consistency_poly(update, x_t, hi, &mut coeffs)?;
        root_count::roots_between(&coeffs[..=degree], lo / hi, 1.0)
    }

    /// The log ratio at the row update's `node` at `ln X_o = l` (NaN where singular): the
    /// function the scan's brackets are refined on.
    fn ln_ratio_by_update(&self, node: &row_update::Node, x_t: f64, l: f64) -> f64 {
        let (update, _) = self.update.as_ref().expect("a node has its update");
        let x_o = l.exp();
        node.ratio(&update.row_values(x_o), x_t, x_o).map_or(f64::NAN, |r| r.ln())
    }

    /// [`Self::roots_by_update`]'s roots, found with fewer of the scan's values where the count
    /// says there is at most one root: none (the scan's ends of one sign), or one (its ends of
    /// opposite signs: the scanned interval with the sign change is found by bisection on the
    /// scan, and refined from the same ends' values, so the root is the scan's to the bit). A
    /// root exactly on a scanned amplitude, a singular system on the way, or ends at odds with
    /// the count: the whole scan.
    fn roots_counted(&self, node: &row_update::Node, x_t: f64, counted: Option<RootCount>) -> Vec<f64> {
        let Some(RootCount::Exactly(count @ (0 | 1))) = counted else { return self.roots_by_update(node, x_t) };
        let (_, rows) = self.update.as_ref().expect("a node has its update");
        let value = |k: usize| node.ratio(&rows[k], x_t, self.scan_pp_m[k]).filter(|r| r.sign() != 0.0);
        let last = SCAN_POINTS - 1;
        let (Some(first), Some(end)) = (value(0), value(last)) else { return self.roots_by_update(node, x_t) };
        let side = first.sign().signum();
        match (count, side == end.sign().signum()) {
            (0, true) => return Vec::new(),
            (1, false) => {}
            _ => return self.roots_by_update(node, x_t),
        }
        let ((mut i, mut at_i), (mut j, mut at_j)) = ((0, first), (last, end));
        while j - i > 1 {
            let k = (i + j) / 2;
            let Some(v) = value(k) else { return self.roots_by_update(node, x_t) };
            if v.sign().signum() == side {
                (i, at_i) = (k, v);
            } else {
                (j, at_j) = (k, v);
            }
        }
        let g = |l: f64| self.ln_ratio_by_update(node, x_t, l);
        let (la, lb) = (self.scan_pp_m[i].ln(), self.scan_pp_m[j].ln());
        vec![root_with_ends(&g, la, lb, at_i.ln(), at_j.ln()).exp()]
    }

    /// The roots of `g` (the log ratio `ln r` in `ln X_o`) bracketed by sign changes on the
    /// scan (`value(k)` at scanned amplitude `k`, of the sign of `sign(value)`), refined from
    /// the brackets' ends' `ln(value)`; the values computed once each, in order.
    fn scan_roots<R>(
        &self,
        value: &dyn Fn(usize) -> Option<R>,
        sign: &dyn Fn(&R) -> f64,
        ln: &dyn Fn(&R) -> f64,
        g: &dyn Fn(f64) -> f64,
    ) -> Vec<f64> {
        let mut roots = Vec::new();
        let mut before = value(0);
        for k in 1..self.scan_pp_m.len() {
            let here = value(k);
            if let (Some(a), Some(b)) = (&before, &here) {
                let (sa, sb) = (sign(a), sign(b));
                if sa == 0.0 {
                    roots.push(self.scan_pp_m[k - 1]);
                } else if sa.signum() != sb.signum() && sb != 0.0 {
                    let (la, lb) = (self.scan_pp_m[k - 1].ln(), self.scan_pp_m[k].ln());
                    roots.push(root_with_ends(g, la, lb, ln(a), ln(b)).exp());
                }
            }
            before = here;
        }
        roots
    }

    /// The root nearest `X_t` in `ln X`; several: the lowest such node noted.
    fn pick(&self, w: f64, x_t: f64, roots: Vec<f64>) -> Option<f64> {
        if roots.len() > 1 {
            self.note_several(w, x_t);
        }
        roots.into_iter().min_by(|a, b| (a / x_t).ln().abs().total_cmp(&(b / x_t).ln().abs()))
    }

    /// Notes a node with several consistent amplitudes: the lowest such node (by frequency,
    /// then X) is kept, whatever order the nodes run in.
    fn note_several(&self, w: f64, x_t: f64) {
        let here = (w / std::f64::consts::TAU, x_t);
        let mut several = self.several.lock().expect("not poisoned");
        if several.is_none_or(|s| (here.0, here.1) < (s.0, s.1)) {
            *several = Some(here);
        }
    }

    /// Both mounts' amplitudes at a point of the level set (for a continuation start there).
    pub fn mount_amplitudes(&self, freq_hz: f64, x_t: f64) -> Option<Vec<f64>> {
        let x_o = self.other_amplitude(std::f64::consts::TAU * freq_hz, x_t)?;
        Some(self.amplitudes(x_t, x_o))
    }

    /// Where (Hz, target X m p-p) a node had several consistent amplitudes of the other mount:
    /// the search is not sound there.
    pub fn several_roots(&self) -> Option<(f64, f64)> {
        *self.several.lock().expect("not poisoned")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::file::ModelFile;
    use crate::solve::linear::level_function;

    /// Two identical mounts in parallel: the other mount's X is the target's, and the level is
    /// the one of every mount frozen at X.
    #[test]
    fn identical_parallel_mounts_share_their_amplitude() {
        let table = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/data/inertia_track.toml")).unwrap();
        let text = "name = \"two\"\n[[body]]\nname = \"engine\"\nmass_kg = 240.0\n[[mount]]\nname = \"l\"\nbetween = [\"engine\", \"ground\"]\ntable = \"t\"\norder = 3\n[[mount]]\nname = \"r\"\nbetween = [\"engine\", \"ground\"]\ntable = \"t\"\norder = 3\n[[force]]\non = \"engine\"\namplitude_n = 1.0\n";
        let model = ModelFile::from_toml_str(text, "two")
            .unwrap()
            .build("two", None, &|_| Ok((table.clone(), "t".into())))
            .unwrap();
        let level = TwoMountLevel::new(&model.system, 8e-3).unwrap();
        for (f, x) in [(5.0, 1e-3), (8.2, 2e-3), (24.0, 3e-4), (40.0, 1e-5)] {
            let w = std::f64::consts::TAU * f;
            let x_o = level.other_amplitude(w, x).unwrap();
            assert!((x_o / x - 1.0).abs() < 1e-10, "{f} Hz: {x_o} vs {x}");
            let (g, g_all) = (level.level(w, x), level_function(&model.system, w, x));
            assert!((g / g_all - 1.0).abs() < 1e-9, "{f} Hz: {g} vs {g_all}");
        }
        assert!(level.several_roots().is_none());
    }
}

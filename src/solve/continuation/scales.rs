//! A sweep's scales: each variable's largest linear amplitude over the band, frozen at the
//! start amplitude (so that no variable's resonance dominates the arc length), the frequency's
//! band, and each row's largest scaled Jacobian entry at the start; and a bound on them that
//! needs no frozen solve.

use super::Tracer;
use crate::solve::hbm::HbmProblem;
use crate::solve::linear::Frozen;
use nalgebra::{Complex, DVector};

/// Variable and row scales of a sweep.
#[derive(Clone, Debug)]
pub struct Scales {
    pub xi: DVector<f64>,
    pub w: f64,
    pub rows: DVector<f64>,
}

/// A bound on `|z|^2` (as `re^2 + im^2` computes it) below which `|z| F` (`hypot(re, im) * F`,
/// the amplitude [`Tracer::scales_for`] takes the largest of) cannot exceed `largest`: `0`
/// (every value counts) unless the bound is far from underflow. Why it holds: below it the
/// true `|z|` is under `(1 - 1e-6) largest / F` (the computed sum of squares is within 3
/// rounding errors of `|z|^2` when normal, and when it underflows `|z|^2` is smaller than any
/// such bound); `hypot` is within an ulp of `|z|` and the product within half an ulp, so
/// `hypot(re, im) * F < largest`, and the largest is unchanged. Saves a `hypot` per variable
/// at nearly every one of the 201 frequencies; the result is the full loop's to the bit.
fn below_largest(largest: f64, force: f64) -> f64 {
    let bound = (largest / force * (1.0 - 1e-6)).powi(2);
    if force > 0.0 && bound.is_finite() && bound > 1e-280 {
        bound
    } else {
        0.0
    }
}

impl Tracer<'_, '_> {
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
        let frozen = Frozen::new(problem.system, x0);
        // One buffer for the 201 responses (a sweep's start, a level-set vertex's projection).
        let mut z = vec![Complex::new(0.0, 0.0); n];
        let mut below: Vec<f64> = amp.iter().map(|&a| below_largest(a, problem.force)).collect();
        for k in 0..=200 {
            let wk = w_lo * (w_hi / w_lo).powf(k as f64 / 200.0);
            if frozen.solve_into(wk, &mut z) {
                for j in 0..n {
                    // |z_j| F only where it can raise the largest (below_largest).
                    if z[j].norm_sqr() >= below[j] {
                        amp[j] = amp[j].max(z[j].norm() * problem.force);
                        below[j] = below_largest(amp[j], problem.force);
                    }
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

    /// The scales' variable part that [`scales_for`](Self::scales_for) gives at `xi`, bounded
    /// below without its frozen solves: each variable's amplitude in `xi` itself, which the
    /// scales' loop starts from and only raises (a variable whose largest is negligible takes
    /// the largest of all, larger still).
    pub fn scales_below(problem: &HbmProblem, xi: &DVector<f64>) -> DVector<f64> {
        DVector::from_fn(problem.dim(), |r, _| xi[r / 3 * 3 + 1].hypot(xi[r / 3 * 3 + 2]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::system::ForceOn;
    use crate::solve::continuation::TWO_PI;

    /// [`Tracer::scales_for`]'s amplitudes with `hypot` taken at every frequency (the loop
    /// before [`below_largest`] skipped any).
    fn every_amplitude(problem: &HbmProblem, xi: &DVector<f64>, band: (f64, f64)) -> Vec<f64> {
        let n = problem.system.dim();
        let mut amp: Vec<f64> = (0..n).map(|j| xi[3 * j + 1].hypot(xi[3 * j + 2])).collect();
        let (w_lo, w_hi) = (band.0.min(band.1), band.0.max(band.1));
        let frozen = Frozen::new(problem.system, problem.mount_amplitude_pp(xi));
        let mut z = vec![Complex::new(0.0, 0.0); n];
        for k in 0..=200 {
            if frozen.solve_into(w_lo * (w_hi / w_lo).powf(k as f64 / 200.0), &mut z) {
                for j in 0..n {
                    amp[j] = amp[j].max(z[j].norm() * problem.force);
                }
            }
        }
        amp
    }

    #[test]
    fn the_scales_are_those_of_every_amplitude_to_the_bit() {
        use crate::model::reference::paper_system;
        use crate::model::system::SystemKind;
        use crate::model::table::MountKind;
        let bits = |v: &DVector<f64>| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for kind in [MountKind::InertiaTrack, MountKind::FreeDecoupler] {
            for (system_kind, on) in
                [(SystemKind::A, ForceOn::Engine), (SystemKind::B, ForceOn::Engine), (SystemKind::B, ForceOn::Chassis)]
            {
                let system = paper_system(system_kind, kind, 3, on);
                for (force, band_hz) in
                    [(1e-3, (0.5, 50.0)), (150.0, (0.5, 50.0)), (282.79, (50.0, 0.5)), (400.0, (3.0, 3000.0))]
                {
                    let problem = HbmProblem::new(&system, force);
                    let band = (TWO_PI * band_hz.0, TWO_PI * band_hz.1);
                    let xi = crate::solve::continuation::linear_start_guess(&problem, band.0, 1e-4).unwrap();
                    let scales = Tracer::scales_for(&problem, &xi, band.0, band);
                    let amp = every_amplitude(&problem, &xi, band);
                    let largest = amp.iter().cloned().fold(0.0, f64::max).max(1e-300);
                    let expected = DVector::from_fn(3 * system.dim(), |r, _| {
                        if amp[r / 3] > 1e-12 * largest {
                            amp[r / 3]
                        } else {
                            largest
                        }
                    });
                    assert_eq!(bits(&scales.xi), bits(&expected), "{} at {force} N", system.name);
                }
            }
        }
    }

    #[test]
    fn below_the_bound_no_amplitude_exceeds_the_largest() {
        // Amplitudes within a few parts in 1e7 of the largest, on both sides of the bound,
        // over magnitudes from near underflow to near overflow: a value whose squared modulus
        // is below the bound never exceeds the largest (it would, with no margin).
        let mut rng = crate::solve::test_random::Lcg::new(7);
        let (mut below, mut above) = (0, 0);
        for _ in 0..200_000 {
            let exponent = -140.0 + 280.0 * rng.unit();
            let force = 10f64.powf(-3.0 + 6.0 * rng.unit());
            let largest = 10f64.powf(exponent) * force;
            let size = largest / force * (1.0 + 4e-6 * rng.signed());
            let angle = 6.283 * rng.unit();
            let z = Complex::new(size * angle.cos(), size * angle.sin());
            if z.norm_sqr() < below_largest(largest, force) {
                below += 1;
                assert!(z.norm() * force <= largest, "{z} at {force} N below the bound but above {largest:e}");
            } else {
                above += 1;
            }
        }
        assert!(below > 10_000 && above > 10_000, "both sides tried: {below} below, {above} above");
        assert_eq!(below_largest(0.0, 1.0), 0.0);
        assert_eq!(below_largest(1e-200, 1.0), 0.0, "near underflow every value counts");
        assert_eq!(below_largest(f64::INFINITY, 1.0), 0.0);
        assert_eq!(below_largest(1.0, -1.0), 0.0);
    }
}

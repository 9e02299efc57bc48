//! The rig behind `data/rig/record.csv`: a stepped-sine test simulated by a time integration of
//! the equivalent ODE, not by mountfrf's harmonic balance. An engine of mass `m` on a
//! Kelvin-Voigt mount whose stiffness is `k0 + a2 X^2` (X the mount's amplitude in mm p-p) is,
//! to one harmonic, a Duffing oscillator
//!
//! `m d'' + c d' + k0 d + k3 d^3 = F cos(phi(t))`, `k3 = (4/3) a2 (2000)^2` (d in m),
//!
//! integrated by RK4 with 128 fixed steps per period. The rig steps the frequency up, then down,
//! without restarting (the state and the forcing's phase carry over, as on a shaker); at each
//! step it waits `SETTLE_S` for the transient to die, then takes the fundamental of the mount's
//! displacement and of the force it passes (`k0 d + k3 d^3 + c d'`) by a Fourier sum over whole
//! periods. A 2 % multiplicative measurement noise (seeded) is added.
//!
//! `cargo run --release --example rig_record -- data/rig/record.csv` (no argument: to stdout).

use std::f64::consts::PI;
use std::fmt::Write;

/// The rig's true parameters.
const MASS_KG: f64 = 120.0;
const C_N_S_PER_M: f64 = 300.0;
const K0_N_PER_M: f64 = 2.0e5;
const A2_N_PER_M_PER_MM2: f64 = 2.0e4;
const FORCE_N: f64 = 25.0;
/// The steps: `STEPS` frequencies from `F_LO` to `F_HI`, up then down.
const F_LO: f64 = 4.0;
const F_HI: f64 = 12.0;
const STEPS: usize = 200;
const SETTLE_S: f64 = 8.0;
const MEASURE_PERIODS: usize = 20;
const STEPS_PER_PERIOD: usize = 128;
const NOISE: f64 = 0.02;

/// `[d, v]`' at phase `phi` of the forcing.
fn rate(s: [f64; 2], phi: f64) -> [f64; 2] {
    let k3 = 4.0 / 3.0 * A2_N_PER_M_PER_MM2 * 2000.0f64.powi(2);
    let spring = K0_N_PER_M * s[0] + k3 * s[0].powi(3);
    [s[1], (FORCE_N * phi.cos() - C_N_S_PER_M * s[1] - spring) / MASS_KG]
}

fn transmitted(s: [f64; 2]) -> f64 {
    let k3 = 4.0 / 3.0 * A2_N_PER_M_PER_MM2 * 2000.0f64.powi(2);
    K0_N_PER_M * s[0] + k3 * s[0].powi(3) + C_N_S_PER_M * s[1]
}

/// One RK4 step of `dt` at angular frequency `w` from phase `phi`.
fn rk4(s: [f64; 2], phi: f64, w: f64, dt: f64) -> [f64; 2] {
    let add = |a: [f64; 2], b: [f64; 2], h: f64| [a[0] + h * b[0], a[1] + h * b[1]];
    let k1 = rate(s, phi);
    let k2 = rate(add(s, k1, dt / 2.0), phi + w * dt / 2.0);
    let k3 = rate(add(s, k2, dt / 2.0), phi + w * dt / 2.0);
    let k4 = rate(add(s, k3, dt), phi + w * dt);
    [
        s[0] + dt / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        s[1] + dt / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
    ]
}

/// A seeded normal deviate (xorshift64 and Box-Muller).
struct Noise(u64);

impl Noise {
    fn uniform(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        ((self.0 >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        (-2.0 * self.uniform().ln()).sqrt() * (2.0 * PI * self.uniform()).cos()
    }
}

/// The rig at frequency `f` from state `s` and phase `phi`: the steady fundamentals (X mm p-p,
/// force N 0-p) and where it ends.
fn step(f: f64, mut s: [f64; 2], mut phi: f64) -> ((f64, f64), [f64; 2], f64) {
    let w = 2.0 * PI * f;
    let dt = 1.0 / (f * STEPS_PER_PERIOD as f64);
    let settle = (SETTLE_S * f).ceil() as usize * STEPS_PER_PERIOD;
    for _ in 0..settle {
        s = rk4(s, phi, w, dt);
        phi += w * dt;
    }
    // Fourier sums over whole periods (rectangle rule: exact for a periodic integrand).
    let (mut dc, mut ds, mut fc, mut fs) = (0.0, 0.0, 0.0, 0.0);
    let n = MEASURE_PERIODS * STEPS_PER_PERIOD;
    for _ in 0..n {
        let ft = transmitted(s);
        dc += s[0] * phi.cos();
        ds += s[0] * phi.sin();
        fc += ft * phi.cos();
        fs += ft * phi.sin();
        s = rk4(s, phi, w, dt);
        phi += w * dt;
    }
    let scale = 2.0 / n as f64;
    let x_pp_mm = 2.0 * scale * dc.hypot(ds) * 1e3;
    let force_n = scale * fc.hypot(fs);
    ((x_pp_mm, force_n), s, phi % (2.0 * PI))
}

fn main() {
    let mut text = String::new();
    let k3 = 4.0 / 3.0 * A2_N_PER_M_PER_MM2 * 2000.0f64.powi(2);
    let _ =
        writeln!(text, "# A stepped-sine rig record, simulated by examples/rig_record.rs: a time integration (RK4,");
    let _ = writeln!(
        text,
        "# {STEPS_PER_PERIOD} fixed steps per period) of m d'' + c d' + k0 d + k3 d^3 = F cos(wt), the one-harmonic"
    );
    let _ = writeln!(
        text,
        "# equivalent of a Kelvin-Voigt mount k = k0 + a2 X^2 (X mm p-p): k3 = (4/3) a2 2000^2 = {k3:.6e} N/m^3."
    );
    let _ = writeln!(text, "# True values: mass_kg = {MASS_KG}, c_n_s_per_m = {C_N_S_PER_M}, k0 = {K0_N_PER_M} N/m, a2 = {A2_N_PER_M_PER_MM2} N/m per mm^2, F = {FORCE_N} N 0-p.");
    let _ = writeln!(text, "# {STEPS} steps from {F_LO} to {F_HI} Hz up, then down, without restarting; {SETTLE_S} s to settle at each step,");
    let _ = writeln!(
        text,
        "# then the fundamental over {MEASURE_PERIODS} whole periods; {:.1} % multiplicative noise (seeded).",
        NOISE * 100.0
    );
    let _ = writeln!(text, "# lower_pp_mm: the mount's amplitude (mm p-p); lower_n: the force it passes (N 0-p).");
    let _ = writeln!(text, "freq_hz,direction,lower_pp_mm,lower_n");
    let freqs: Vec<f64> = (0..STEPS).map(|i| F_LO + (F_HI - F_LO) * i as f64 / (STEPS - 1) as f64).collect();
    let (mut s, mut phi) = ([0.0, 0.0], 0.0);
    let mut noise = Noise(0x5eed_1234_abcd_0001);
    for (direction, order) in [("up", freqs.clone()), ("down", freqs.iter().rev().copied().collect())] {
        for f in order {
            let ((x, ft), s1, p1) = step(f, s, phi);
            (s, phi) = (s1, p1);
            let (x, ft) = (x * (1.0 + NOISE * noise.normal()), ft * (1.0 + NOISE * noise.normal()));
            let _ = writeln!(text, "{f:.4},{direction},{x:.6e},{ft:.6e}");
        }
    }
    match std::env::args().nth(1) {
        Some(path) => std::fs::write(&path, text).unwrap_or_else(|e| panic!("cannot write {path}: {e}")),
        None => print!("{text}"),
    }
}

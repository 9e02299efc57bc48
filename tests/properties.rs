//! Property tests with a seeded generator: scenario parsing never panics on mangled files, and
//! on random physical parameter sets every converged continuation point satisfies the HBM
//! residual to 1e-9 (relative to the size of its terms) and lies on the level set `G = F`.

use mountfrf::app::scenario::Scenario;
use mountfrf::model::mount::QuasiLinearMount;
use mountfrf::model::system::{quarter_vehicle, Bodies, ForceOn, SystemKind};
use mountfrf::model::table::{MountKind, MountTable};
use mountfrf::solve::continuation::{sweep, ContinuationSettings, NoObserver};
use mountfrf::solve::hbm::HbmProblem;
use mountfrf::solve::linear::level_function;
use std::path::Path;

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
    fn around(&mut self, v: f64, spread: f64) -> f64 {
        v * spread.powf(2.0 * self.uniform() - 1.0)
    }
}

fn mangle(text: &str, rng: &mut Rng) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    for _ in 0..1 + rng.below(3) {
        let i = rng.below(lines.len());
        match rng.below(7) {
            0 => {
                lines.remove(i);
            }
            1 => {
                let l = lines[i].clone();
                lines.insert(i, l);
            }
            2 => {
                let l = &mut lines[i];
                if !l.is_empty() {
                    let cut = rng.below(l.len());
                    if l.is_char_boundary(cut) {
                        l.truncate(cut);
                    }
                }
            }
            3 => {
                let v = ["-1", "0", "nan", "inf", "1e308", "\"x\"", "[]", "[1e-300]", "true", "99"][rng.below(10)];
                if let Some(eq) = lines[i].find('=') {
                    lines[i] = format!("{} = {v}", &lines[i][..eq].trim_end());
                }
            }
            4 => lines[i] = lines[i].replace('[', ""),
            5 => lines.insert(i, "[[panel]]".into()),
            _ => lines[i] = lines[i].chars().rev().collect(),
        }
        if lines.is_empty() {
            break;
        }
    }
    lines.join("\n")
}

#[test]
fn mangled_scenarios_never_panic() {
    let mut rng = Rng(7);
    let (mut ok, mut err) = (0, 0);
    for (path, text) in mountfrf::app::paper::SCENARIOS {
        for _ in 0..150 {
            match Scenario::from_toml_str(&mangle(text, &mut rng), Path::new(path)) {
                Ok(_) => ok += 1,
                Err(e) => {
                    let msg = e.to_string();
                    assert!(msg.contains(path), "the error names the file: {msg}");
                    err += 1;
                }
            }
        }
    }
    eprintln!("mangled scenarios: {} parsed, {} rejected with an error", ok, err);
    assert!(err > 1000);
}

fn random_table(rng: &mut Rng, kind: MountKind) -> MountTable {
    let xs = vec![0.3, 0.7, 1.2, 1.8, 2.4, 3.0];
    let mut col = |base: f64, trend: f64| -> Vec<f64> {
        let b = rng.around(base, 2.0);
        let t = trend * rng.uniform();
        xs.iter().map(|x| b * (1.0 - t * x / 3.0) * rng.around(1.0, 1.05)).collect()
    };
    MountTable {
        mount: kind,
        source: None,
        x_pp_mm: xs.clone(),
        k_r_n_per_mm: col(500.0, 0.2),
        c_r_n_s_per_m: col(250.0, 0.5),
        k_u_n_per_mm: col(500.0, 0.6),
        c_ie_n_s_per_m: col(1900.0, 0.1),
        m_ie_kg: col(46.0, 0.05),
        c_de_n_s_per_m: (kind == MountKind::FreeDecoupler).then(|| col(11000.0, 0.4)),
        ln_covariance: None,
    }
}

#[test]
fn converged_points_satisfy_the_residual_on_random_systems() {
    let mut rng = Rng(11);
    let mut points = 0;
    let mut sweeps = 0;
    let mut stopped = 0;
    for case in 0..60 {
        let kind = if rng.below(3) == 0 { MountKind::FreeDecoupler } else { MountKind::InertiaTrack };
        let table = random_table(&mut rng, kind);
        let order = 1 + rng.below(3);
        let Ok(mount) = QuasiLinearMount::from_table(&table, order, "random") else { continue };
        let bodies = Bodies {
            m_e_kg: rng.around(120.0, 2.0),
            m_c_kg: rng.around(270.0, 2.0),
            k_c_n_per_m: rng.around(20e3, 3.0),
            c_c_n_s_per_m: rng.around(1400.0, 3.0),
        };
        let kind_sys = if rng.below(2) == 0 { SystemKind::A } else { SystemKind::B };
        let force_on = if rng.below(2) == 0 { ForceOn::Engine } else { ForceOn::Chassis };
        let system = quarter_vehicle(kind_sys, &mount, &bodies, force_on);
        let force = rng.around(100.0, 8.0);
        let problem = HbmProblem::new(&system, force);
        let settings = ContinuationSettings::default();
        let s = match sweep(&problem, &settings, &mut NoObserver) {
            Ok(s) => s,
            Err(e) => {
                // A start that is already non-physical is a legitimate refusal, with a message.
                assert!(!e.to_string().is_empty());
                continue;
            }
        };
        sweeps += 1;
        stopped += !s.stop.is_completed() as usize;
        for p in &s.points {
            let lin = problem.linearise(&p.xi, p.w);
            // Size of the terms of each equation: |J| |xi| + |phi|.
            let abs_j = lin.d_xi.map(f64::abs);
            let sizes = &abs_j * p.xi.map(f64::abs);
            for (i, r) in lin.residual.iter().enumerate() {
                let size = sizes[i] + if i % 3 == 2 { force } else { 0.0 };
                assert!(
                    r.abs() <= 1e-9 * size.max(1e-300),
                    "case {case}: row {i} residual {r} vs size {size} at {} Hz",
                    p.freq_hz()
                );
            }
            let g = level_function(&system, p.w, p.x_pp_m);
            assert!((g / force - 1.0).abs() < 1e-8, "case {case}: G/F = {} at {} Hz", g / force, p.freq_hz());
            points += 1;
        }
    }
    eprintln!("random systems: {sweeps} sweeps ({stopped} stopped early with a reason), {points} points checked");
    assert!(sweeps >= 40 && points > 5000);
}

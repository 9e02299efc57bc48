//! Stability and the stepped sine on a model file with several mounts: a 240 kg engine on two
//! identical mounts at twice system A's force is system A, so its rig must jump where system
//! A's does, with the same amplitudes (each mount sees system A's X).

fn sweep_json(args: &[&str], name: &str) -> serde_json::Value {
    let json = std::env::temp_dir().join(format!("mountfrf-stepped-{name}-{}.json", std::process::id()));
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_mountfrf"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .arg("sweep")
        .args(args)
        .arg("--json")
        .arg(&json)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let v = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let _ = std::fs::remove_file(json);
    v
}

#[test]
fn two_mounts_jump_where_system_a_jumps() {
    let a = sweep_json(&["--system", "a", "--x-max", "2.5"], "a");
    let two = sweep_json(&["--model", "data/models/engine_two_mounts.toml", "--x-max", "2.5"], "two");
    let (ja, jt) = (a["jumps"].as_array().unwrap(), two["jumps"].as_array().unwrap());
    assert_eq!(ja.len(), 2, "one jump up, one down: {ja:?}");
    assert_eq!(ja.len(), jt.len());
    for (p, q) in ja.iter().zip(jt) {
        assert_eq!(p["sweep"], q["sweep"]);
        for key in ["freq_hz", "from_x_pp_mm", "to_x_pp_mm"] {
            let (x, y) = (p[key].as_f64().unwrap(), q[key].as_f64().unwrap());
            assert!((x / y - 1.0).abs() < 1e-6, "{key}: system A {x}, two mounts {y}");
        }
    }
    let unstable = |v: &serde_json::Value| {
        v["branches"][0]["points"].as_array().unwrap().iter().filter(|p| p["stable"] == false).count()
    };
    assert!(unstable(&two) > 0, "the middle branch between the folds is unstable");
    let force = |v: &serde_json::Value| v["force_n"].as_f64().unwrap();
    assert!((force(&two) / force(&a) - 2.0).abs() < 1e-9);
}

/// Every mount's amplitude `X_i` (m p-p) at `w` with every mount frozen at its own `X_i`: the
/// linear solve must reproduce them, `X_i = 2 F |b_i . H(w, X)|`. Newton on that fixed point
/// (finite differences), from `xs` — a second solver, apart from the HBM's.
fn frozen_amplitudes(system: &mountfrf::model::system::System, force: f64, w: f64, mut xs: Vec<f64>) -> Vec<f64> {
    use mountfrf::solve::linear::Frozen;
    let n = xs.len();
    let g = |xs: &[f64]| -> Vec<f64> {
        let z = Frozen::at_amplitudes(system, xs).unit_response(w).expect("not singular");
        system
            .mounts
            .iter()
            .zip(xs)
            .map(|(m, &x)| {
                let h: nalgebra::Complex<f64> = m.selector.iter().zip(z.iter()).map(|(&b, zi)| zi * b).sum();
                2.0 * force * h.norm() / x - 1.0
            })
            .collect()
    };
    for _ in 0..50 {
        let r = g(&xs);
        if r.iter().all(|v| v.abs() < 1e-13) {
            return xs;
        }
        let mut jac = nalgebra::DMatrix::zeros(n, n);
        for c in 0..n {
            let mut xp = xs.clone();
            xp[c] *= 1.0 + 1e-7;
            for (row, v) in g(&xp).iter().enumerate() {
                jac[(row, c)] = (v - r[row]) / (xs[c] * 1e-7);
            }
        }
        let dx = jac.lu().solve(&nalgebra::DVector::from_vec(r)).expect("regular");
        for (x, d) in xs.iter_mut().zip(dx.iter()) {
            *x = (*x - d).max(0.5 * *x);
        }
    }
    panic!("the frozen-mount fixed point did not converge at {w} rad/s from {xs:?}");
}

/// Two masses in series to ground on two hardening mounts, the force on the outer one: the
/// rig's landing after each jump lies on the branch — the frozen-mount fixed point at the
/// landing frequency (started from the branch points either side) gives the same X, and it lies
/// between those two points. The landing used to be refined on the level set of one amplitude,
/// which freezes both mounts at the lower one's X: 0.7 % to 65 % low.
#[test]
fn several_mount_landings_lie_on_the_branch() {
    use mountfrf::analysis::stepped::stepped_sine;
    use mountfrf::solve::continuation::{sweep, BranchPoint, ContinuationSettings, NoObserver, TWO_PI};
    use mountfrf::solve::hbm::HbmProblem;
    use mountfrf::solve::stability::branch_stability;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("data/models/two_mass_chain_hardening.toml");
    let model = mountfrf::app::model_file::load_model(&path, None).unwrap();
    let system = &model.system;
    assert_eq!(system.mounts.len(), 2);
    let problem = HbmProblem::new(system, model.first_force_n);
    let settings = ContinuationSettings { freq_from_hz: 1.0, freq_to_hz: 100.0, ..Default::default() };
    let s = sweep(&problem, &settings, &mut NoObserver).unwrap();
    let st = branch_stability(&problem, &s);
    let rig = stepped_sine(&problem, &s, &st, &settings);
    assert!(rig.notes.is_empty(), "{:?}", rig.notes);
    assert_eq!(rig.jumps.len(), 4, "a hardening fold at each of the two resonances: {:?}", rig.jumps);
    let target = system.target_mount();
    for j in &rig.jumps {
        // The stable segment crossing the jump's frequency whose X is nearest the landing.
        let (a, b) = s
            .points
            .windows(2)
            .enumerate()
            .filter(|(i, w)| {
                st.stable(*i) && st.stable(i + 1) && (w[0].freq_hz() - j.freq_hz) * (w[1].freq_hz() - j.freq_hz) < 0.0
            })
            .map(|(_, w)| (&w[0], &w[1]))
            .min_by(|p, q| {
                let d = |w: &(&BranchPoint, &BranchPoint)| (0.5 * (w.0.x_pp_m + w.1.x_pp_m) * 1e3 - j.to_x_pp_mm).abs();
                d(p).total_cmp(&d(q))
            })
            .expect("a stable crossing");
        let t = (j.freq_hz - a.freq_hz()) / (b.freq_hz() - a.freq_hz());
        let (xa, xb) = (problem.mount_amplitudes_pp(&a.xi), problem.mount_amplitudes_pp(&b.xi));
        let guess: Vec<f64> = xa.iter().zip(&xb).map(|(p, q)| p + t * (q - p)).collect();
        let xs = frozen_amplitudes(system, problem.force, TWO_PI * j.freq_hz, guess);
        let on_branch = xs[target] * 1e3;
        assert!(
            (j.to_x_pp_mm / on_branch - 1.0).abs() < 1e-7,
            "{:?} jump at {} Hz lands at {} mm p-p, the branch is at {on_branch}",
            j.sweep,
            j.freq_hz,
            j.to_x_pp_mm
        );
        let (lo, hi) = (a.x_pp_m.min(b.x_pp_m) * 1e3, a.x_pp_m.max(b.x_pp_m) * 1e3);
        assert!(lo <= j.to_x_pp_mm && j.to_x_pp_mm <= hi, "{j:?} outside its neighbours [{lo}, {hi}]");
    }
}

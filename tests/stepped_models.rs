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

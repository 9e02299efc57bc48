//! A sweep whose start point is non-physical says which mount and which way to move the force,
//! computed from the mount's fits: the free-decoupler table at order 3 is positive only between
//! two amplitudes, so a small force must be raised and a large one lowered, and the force the
//! message gives starts the sweep.

use std::process::Command;

fn sweep(force: f64) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_mountfrf"))
        .args(["sweep", "--system", "a", "--mount", "free-decoupler", "--order", "3", "--quiet", "--force"])
        .arg(force.to_string())
        .output()
        .unwrap();
    (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// The force after `about` in the message.
fn suggested(err: &str, about: &str) -> f64 {
    let rest = &err[err.find(about).unwrap_or_else(|| panic!("{about}: {err}")) + about.len()..];
    rest.split_whitespace().next().unwrap().parse().unwrap()
}

#[test]
fn a_non_physical_start_says_which_way_to_move_the_force_and_for_which_mount() {
    let (code, err) = sweep(1.0);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("mount `mount`'s k_u(X) <= 0"), "names the mount and the parameter: {err}");
    assert!(err.contains("raise the force") && !err.contains("lower the force"), "{err}");
    let up = suggested(&err, "at least about ");
    assert!(up > 1.0, "{up}");
    let (_, ok) = sweep(1.05 * up);
    assert!(!ok.contains("non-physical:"), "{:.3} N starts: {ok}", 1.05 * up);
    let (_, short) = sweep(0.9 * up);
    assert!(short.contains("raise the force"), "{:.3} N is still too small: {short}", 0.9 * up);

    let (code, err) = sweep(1000.0);
    assert_eq!(code, Some(1), "{err}");
    assert!(err.contains("mount `mount`'s c_r(X) <= 0"), "{err}");
    assert!(err.contains("lower the force") && !err.contains("raise the force"), "{err}");
    let down = suggested(&err, "at most about ");
    assert!(down < 1000.0 && down > up, "{down}");
    let (_, ok) = sweep(0.95 * down);
    assert!(!ok.contains("non-physical:"), "{:.3} N starts: {ok}", 0.95 * down);
}

//! The row update against the whole-system solves it replaces, at every node of the grids the
//! isolated-branch search computes: the same consistent amplitudes (so the same verdict on
//! whether the other mount's amplitude is unique), and the same `G`.

use super::{RootCount, TwoMountLevel};
use crate::model::file::ModelFile;
use crate::model::system::System;
use crate::solve::levelset::{GridSettings, LevelGrid};
use std::sync::Mutex;

/// A model file of `data/models/` given as `text`, its tables read beside it.
fn model_of(text: &str) -> System {
    let folder = concat!(env!("CARGO_MANIFEST_DIR"), "/data/models/");
    let resolve = |t: &str| {
        std::fs::read_to_string(format!("{folder}{t}")).map(|x| (x, t.to_string())).map_err(|e| e.to_string())
    };
    ModelFile::from_toml_str(text, "model").unwrap().build("model", None, &resolve).unwrap().system
}

fn shipped(name: &str) -> System {
    model_of(&std::fs::read_to_string(format!("{}/data/models/{name}", env!("CARGO_MANIFEST_DIR"))).unwrap())
}

/// An engine in pitch on an inertia-track and a free-decoupler mount on a 40 kg subframe,
/// bushed to a 300 kg body on its suspension: at some nodes the free decoupler has several
/// amplitudes consistent with the inertia track's.
const CRADLE: &str = r#"name = "engine on a bushed cradle"
body = [
    { name = "engine", mass_kg = 150.0, inertia_kg_m2 = 7.0 },
    { name = "cradle", mass_kg = 40.0 },
    { name = "body", mass_kg = 300.0 },
]
spring = [
    { between = ["cradle", "body"], k_n_per_m = 2.0e6, c_n_s_per_m = 800.0 },
    { between = ["body", "ground"], k_n_per_m = 3.0e4, c_n_s_per_m = 1500.0 },
]
mount = [
    { name = "front", between = [{ body = "engine", x_m = 0.3 }, "cradle"], table = "../inertia_track.toml", order = 3 },
    { name = "rear", between = [{ body = "engine", x_m = -0.4 }, "cradle"], table = "../free_decoupler.toml", order = 2 },
]
force = [{ on = { body = "engine", x_m = 0.1 }, amplitude_n = 100.0 }]
"#;

/// What the comparison over a grid found.
#[derive(Default, Debug)]
struct Tally {
    nodes: usize,
    /// Nodes with several consistent amplitudes (the search is not sound there).
    several: usize,
    /// Nodes with none.
    none: usize,
    /// Nodes where the roots' counts differ (must stay 0).
    verdicts_differ: usize,
    /// Largest relative difference of a root and of `G`.
    root: f64,
    level: f64,
    /// Largest relative difference of `|H_t|` (and absolute of the log ratio) at the same `X_o`.
    same_x: f64,
}

fn relative(a: f64, b: f64) -> f64 {
    if a == b {
        0.0
    } else {
        ((a - b) / b).abs()
    }
}

/// Every node of the grid `two_mount_level_set` fills for `system` (and of its coarse first
/// grid), by both ways.
fn compare(system: &System) -> Tally {
    let top = system.amplitude_limit(8e-3).map_or(8e-3, |(limit, _)| limit * (1.0 - 1e-9));
    let level = TwoMountLevel::new(system, 2.0 * top).unwrap();
    assert!(level.update.is_some(), "the update applies to {}", system.name);
    let tally = Mutex::new(Tally::default());
    let node = |w: f64, x: f64| {
        let update = level.update_node(w, x).expect("a regular node");
        let (old, new) = (level.roots_by_solves(w, x), level.roots_by_update(&update, x));
        let nearest = |r: &[f64]| r.iter().copied().min_by(|a, b| (a / x).ln().abs().total_cmp(&(b / x).ln().abs()));
        let mut t = tally.lock().unwrap();
        t.nodes += 1;
        t.several += (old.len() > 1) as usize;
        t.none += old.is_empty() as usize;
        if old.len() != new.len() {
            t.verdicts_differ += 1;
            return 0.0;
        }
        for (a, b) in new.iter().zip(&old) {
            t.root = t.root.max(relative(*a, *b));
        }
        if let Some(b) = nearest(&old) {
            let row = level.update.as_ref().unwrap().0.row_values(b);
            if let (Some(p), Some(q)) = (update.ratio(&row, x, b), level.ratio(w, x, b)) {
                t.same_x = t.same_x.max(relative(p.h_t().norm(), q.1)).max((p.ln() - q.0).abs());
            }
        }
        if let (Some(a), Some(b)) = (nearest(&new), nearest(&old)) {
            let row = level.update.as_ref().unwrap().0.row_values(a);
            let h_new = update.ratio(&row, x, a).map(|r| r.h_t().norm());
            let h_old = level.ratio(w, x, b).map(|r| r.1);
            match (h_new, h_old) {
                (Some(p), Some(q)) => t.level = t.level.max(relative(p, q)),
                (p, q) => assert_eq!(p.is_some(), q.is_some(), "{w} rad/s, X = {x}"),
            }
        }
        0.0
    };
    let gs = GridSettings::default();
    let coarse = GridSettings { freq_count: gs.freq_count / 8, x_count: gs.x_count / 8, ..gs };
    LevelGrid::from_level(&coarse, top, &node);
    LevelGrid::from_level(&gs, top, &node);
    tally.into_inner().unwrap()
}

fn assert_same(name: &str, system: &System) -> Tally {
    let t = compare(system);
    eprintln!("{name}: {t:?}");
    assert_eq!(t.nodes, 50 * 22 + 400 * 180, "{name}");
    assert_eq!(t.verdicts_differ, 0, "{name}: {t:?}");
    // At the same X_o the update is the solve to rounding; the refined roots agree to the
    // refinement's tolerance (1e-13 of a scan interval in ln X), and G to that times its
    // slope in X_o (up to 20 near the chain's hardening fold).
    assert!(t.same_x <= 1e-13 && t.root <= 1e-13 && t.level <= 2e-12, "{name}: {t:?}");
    t
}

#[test]
fn update_matches_solves_on_the_shipped_two_mount_models() {
    let engine = assert_same("engine_two_mounts", &shipped("engine_two_mounts.toml"));
    assert_eq!(engine.several, 0, "the identical mounts' amplitude is unique at every node");
    assert!(engine.none < engine.nodes);
    let chain = assert_same("two_mass_chain_hardening", &shipped("two_mass_chain_hardening.toml"));
    assert!(chain.none < chain.nodes);
    let bounce = assert_same("powertrain_bounce_pitch", &shipped("powertrain_bounce_pitch.toml"));
    assert!(bounce.several > 0, "the free decoupler has several consistent amplitudes somewhere");
}

/// A model where the other mount's amplitude is not unique at some nodes: the update finds
/// exactly the nodes the solves find, and the level set says it is not sound, at the same node.
#[test]
fn update_finds_the_nodes_with_several_amplitudes() {
    let system = model_of(CRADLE);
    let t = assert_same("cradle", &system);
    assert!(t.several > 0, "{t:?}");
    let top = system.amplitude_limit(8e-3).map_or(8e-3, |(limit, _)| limit * (1.0 - 1e-9));
    let gs = GridSettings { freq_count: 50, x_count: 22, ..Default::default() };
    let by_update = TwoMountLevel::new(&system, 2.0 * top).unwrap();
    LevelGrid::from_level(&gs, top, &|w, x| by_update.level(w, x));
    let mut by_solves = TwoMountLevel::new(&system, 2.0 * top).unwrap();
    by_solves.update = None;
    LevelGrid::from_level(&gs, top, &|w, x| by_solves.level(w, x));
    let (a, b) = (by_update.several_roots(), by_solves.several_roots());
    assert!(a.is_some(), "not sound");
    assert_eq!(a, b);
}

/// What the 28-point scan misses: a scan ten times finer finds more consistent amplitudes at
/// some nodes of the bounce-pitch powertrain and the cradle (pairs of roots between two scanned
/// amplitudes), never fewer anywhere; both models are already found not sound by the 28
/// points, and on the two models found sound the finer scan finds no more anywhere, so it
/// would change no verdict on these models.
#[test]
fn a_finer_scan_changes_no_verdict() {
    for (name, system, sound) in [
        ("engine_two_mounts", shipped("engine_two_mounts.toml"), true),
        ("two_mass_chain_hardening", shipped("two_mass_chain_hardening.toml"), true),
        ("powertrain_bounce_pitch", shipped("powertrain_bounce_pitch.toml"), false),
        ("cradle", model_of(CRADLE), false),
    ] {
        let top = system.amplitude_limit(8e-3).map_or(8e-3, |(limit, _)| limit * (1.0 - 1e-9));
        let level = TwoMountLevel::new(&system, 2.0 * top).unwrap();
        let (update, _) = level.update.as_ref().unwrap();
        let (lo, hi) = (level.scan_pp_m[0], level.scan_pp_m[super::SCAN_POINTS - 1]);
        let fine = 10 * (super::SCAN_POINTS - 1) + 1;
        // (nodes, nodes with several by the 28 points, finer finds more, finer finds fewer,
        // the count below the finer scan's, the count says several where the 28 points do not,
        // the roots found with the count not the scan's)
        let tally = Mutex::new([0usize; 7]);
        let node = |w: f64, x: f64| {
            let n = level.update_node(w, x).unwrap();
            let coarse = level.roots_by_update(&n, x).len();
            let (mut changes, mut before) = (0, None::<f64>);
            for k in 0..fine {
                let x_o = lo * (hi / lo).powf(k as f64 / (fine - 1) as f64);
                let here = n.ratio(&update.row_values(x_o), x, x_o).map(|r| r.sign());
                if let (Some(a), Some(b)) = (before, here) {
                    changes += (a == 0.0 || (a.signum() != b.signum() && b != 0.0)) as usize;
                }
                before = here;
            }
            let counted = level.count_by_update(&n, x).expect("the count applies");
            let mut t = tally.lock().unwrap();
            t[0] += 1;
            t[1] += (coarse > 1) as usize;
            t[2] += (changes > coarse) as usize;
            t[3] += (changes < coarse) as usize;
            if let RootCount::Exactly(c) = counted {
                // Sign changes are roots: a count below them would be wrong.
                t[4] += (c < changes) as usize;
            }
            t[5] += (coarse <= 1 && counted != RootCount::Exactly(coarse)) as usize;
            // The roots found with the count's help are the whole scan's, to the bit.
            let (all, fewer) = (level.roots_by_update(&n, x), level.roots_counted(&n, x, Some(counted)));
            t[6] += (all.iter().map(|r| r.to_bits()).ne(fewer.iter().map(|r| r.to_bits()))) as usize;
            0.0
        };
        LevelGrid::from_level(&GridSettings::default(), top, &node);
        let t = tally.into_inner().unwrap();
        eprintln!("{name}: {t:?} (nodes, several, finer finds more, finer finds fewer, count below finer, count finds more, roots differ)");
        assert_eq!(t[3], 0, "{name}");
        assert_eq!(t[4], 0, "{name}: the count is below the roots a scan sees");
        assert_eq!(t[6], 0, "{name}: the roots found with the count differ from the scan's");
        assert_eq!(t[1] == 0, sound, "{name}");
        if sound {
            assert_eq!(t[2], 0, "{name}");
            assert_eq!(t[5], 0, "{name}: the count finds roots the scans do not");
        } else {
            // The count finds at least every node the finer scan adds.
            assert!(t[5] >= t[2], "{name}: {t:?}");
        }
    }
}

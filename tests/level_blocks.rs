//! The level-set grid computes its fine nodes only in the blocks a contour can cross: its
//! branches must be the whole grid's, point for point, on every shipped system and at forces
//! from far below to far above the paper's, including lightly damped ones where the resonance
//! dips are narrower than a block.

use mountfrf::app::model_file::load_model;
use mountfrf::model::reference;
use mountfrf::model::system::System;
use mountfrf::solve::levelset::{GridSettings, LevelBranch, LevelGrid};
use mountfrf::solve::linear::{grid_level, level_function};
use std::path::Path;

/// The grid of `system` by blocks, and the same grid with every node computed (as the grid
/// computes its nodes: [`grid_level`]).
fn both(system: &System, settings: &GridSettings) -> (LevelGrid, LevelGrid) {
    let blocks = LevelGrid::new(system, settings);
    let top = *blocks.xs_pp_m.last().unwrap();
    let full = LevelGrid::from_level(settings, top, &|w, x| grid_level(system, w, x));
    assert_eq!(blocks.freqs_hz, full.freqs_hz);
    assert_eq!(blocks.xs_pp_m, full.xs_pp_m);
    (blocks, full)
}

fn same(a: &[LevelBranch], b: &[LevelBranch], what: &str) {
    assert_eq!(a.len(), b.len(), "{what}: {} branches by blocks, {} on the whole grid", a.len(), b.len());
    for (k, (p, q)) in a.iter().zip(b).enumerate() {
        assert_eq!(p.kind, q.kind, "{what}: branch {k}");
        assert_eq!(p.reaches_amplitude_limit, q.reaches_amplitude_limit, "{what}: branch {k}");
        assert_eq!(p.points.len(), q.points.len(), "{what}: branch {k}");
        for (u, v) in p.points.iter().zip(&q.points) {
            assert!(u.freq_hz == v.freq_hz && u.x_pp_m == v.x_pp_m, "{what}: branch {k}: {u:?} vs {v:?}");
        }
    }
}

/// Forces from one so small the contour hugs the grid's floor to one beyond the amplitude limit.
fn forces(system: &System) -> Vec<f64> {
    // The force for 1 mm p-p at the band's start, as a scale.
    let scale = level_function(system, 2.0 * std::f64::consts::PI * 0.5, 1e-3);
    (0..14).map(|k| scale * 10f64.powf(-3.0 + 0.45 * k as f64)).collect()
}

fn check(system: &System, settings: &GridSettings, what: &str) -> usize {
    let (blocks, full) = both(system, settings);
    let mut vertices = 0;
    for f in forces(system) {
        let a = blocks.branches(system, f);
        let b = full.branches(system, f);
        same(&a, &b, &format!("{what} at {f:.4e} N"));
        vertices += b.iter().map(|br| br.points.len()).sum::<usize>();
    }
    let one = LevelGrid::new(system, settings);
    let mid = forces(system)[8];
    one.branches(system, mid);
    let (done, total) = one.nodes_computed();
    eprintln!("{what}: {done} of {total} nodes for one force ({:.1} %)", 100.0 * done as f64 / total as f64);
    // What the blocks are for: a contour needs a fraction of the grid (about a quarter here).
    assert!(done * 10 < 4 * total, "{what}: {done} of {total} nodes computed for one force");
    vertices
}

#[test]
fn the_paper_systems_contour_as_on_the_whole_grid() {
    let mut vertices = 0;
    for case in reference::paper_cases() {
        vertices += check(&case.system, &GridSettings::default(), case.name);
    }
    assert!(vertices > 5000, "{vertices} vertices compared");
}

#[test]
fn shipped_one_mount_models_contour_as_on_the_whole_grid() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("data/models");
    let mut checked = 0;
    for name in [
        "system_a",
        "system_b",
        "rubber_mount_hardening",
        "quarter_car_tyre",
        "powertrain_3d",
        "powertrain_bounce_pitch",
    ] {
        let model = load_model(&dir.join(format!("{name}.toml")), None).unwrap();
        if model.system.is_multi_mount() {
            continue;
        }
        for (from, to) in [(0.5, 50.0), (1.0, 100.0), (0.5, 500.0)] {
            let settings = GridSettings { freq_from_hz: from, freq_to_hz: to, ..Default::default() };
            check(&model.system, &settings, &format!("{name} {from}-{to} Hz"));
        }
        checked += 1;
    }
    assert!(checked >= 4, "{checked} models");
}

#[test]
fn lightly_damped_hardening_springs_contour_as_on_the_whole_grid() {
    // 2 kg on 20 kN/m (15.9 Hz), damping ratios from 0.3 down to 0.002 (a resonance 0.06 Hz
    // wide, half a fine cell), softening and hardening.
    for zeta in [0.3, 0.05, 0.01, 0.002] {
        for b in [-2e3, 0.0, 1e4, 1e6] {
            let (m, k) = (2.0, 2e4);
            let c = 2.0 * zeta * (k * m as f64).sqrt();
            let system = reference::duffing_like(m, c, k, b);
            check(&system, &GridSettings::default(), &format!("zeta {zeta}, b {b}"));
        }
    }
}

#[test]
fn a_grid_shared_by_forces_gives_each_the_contour_it_gives_alone() {
    let system = reference::system_b(3, mountfrf::model::system::ForceOn::Engine);
    let shared = LevelGrid::new(&system, &GridSettings::default());
    for f in [50.0, 150.0, 282.79, 400.0] {
        let alone = LevelGrid::new(&system, &GridSettings::default()).branches(&system, f);
        same(&shared.branches(&system, f), &alone, &format!("{f} N"));
    }
}

#[test]
fn a_contour_stopped_while_its_nodes_compute_leaves_a_grid_that_still_contours_right() {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let system = reference::system_b(3, mountfrf::model::system::ForceOn::Engine);
    let force = 282.79;
    let alone = LevelGrid::new(&system, &GridSettings::default()).branches(&system, force);
    let full = LevelGrid::new(&system, &GridSettings::default());
    full.branches(&system, force);
    let (needed, _) = full.nodes_computed();

    // Stopped after 300 nodes (the question is asked once a node).
    let grid = LevelGrid::new(&system, &GridSettings::default());
    let (coarse, _) = grid.nodes_computed();
    let asked = AtomicUsize::new(0);
    let stop = || asked.fetch_add(1, Ordering::SeqCst) >= 300;
    assert!(grid.branches_until(&system, force, &stop).is_none(), "a stopped contour gives no branches");
    let (done, _) = grid.nodes_computed();
    assert!(done >= coarse && done <= coarse + 300, "{done} nodes after the stop ({coarse} coarse)");
    assert!(done < needed, "the stop spared work: {done} of the {needed} nodes the contour needs");
    // The nodes computed before the stop are kept and its blocks are not taken as complete: the
    // next contour computes the rest and is the one a fresh grid gives.
    same(&grid.branches(&system, force), &alone, "after a stop");
    assert_eq!(grid.nodes_computed().0, needed);

    // Never stopped: the branches of `branches`.
    let never = LevelGrid::new(&system, &GridSettings::default());
    same(&never.branches_until(&system, force, &|| false).expect("not stopped"), &alone, "not stopped");
}

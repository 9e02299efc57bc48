//! The level set's contour places its vertices, and refines its branches' peaks, on several
//! cores: the branches must not depend on how the work is shared. One thread and four give the
//! same branches bit for bit, with the system's level function (a kept-amplitude evaluator per
//! thread) and with one given from outside and shared by the threads; and the same refined
//! peaks.

use mountfrf::model::reference;
use mountfrf::solve::levelset::{branch_mount_maxima, GridSettings, LevelBranch, LevelGrid};
use mountfrf::solve::linear::level_function;

fn on_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> R {
    rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(f)
}

/// Each branch's kind, amplitude-limit flag and every vertex's bits.
type Bits = Vec<(String, bool, Vec<(u64, u64)>)>;

fn bits(branches: &[LevelBranch]) -> Bits {
    branches
        .iter()
        .map(|b| {
            let points = b.points.iter().map(|p| (p.freq_hz.to_bits(), p.x_pp_m.to_bits())).collect();
            (format!("{:?}", b.kind), b.reaches_amplitude_limit, points)
        })
        .collect()
}

#[test]
fn vertices_and_peaks_do_not_depend_on_the_threads() {
    let mut vertices = 0;
    let mut peaks = 0;
    for case in reference::paper_cases() {
        let system = &case.system;
        let grid = LevelGrid::new(system, &GridSettings::default());
        // Forces from a small response to one near the amplitude limit.
        let scale = level_function(system, 2.0 * std::f64::consts::PI * 0.5, 1e-3);
        for force in [0.05, 0.3, 1.0, 2.5].map(|k| k * scale) {
            let what = format!("{} at {force:.4e} N", case.name);
            let one = on_threads(1, || grid.branches(system, force));
            let four = on_threads(4, || grid.branches(system, force));
            assert_eq!(bits(&one), bits(&four), "{what}: one thread and four");
            let given = on_threads(4, || grid.branches_with(&|w, x| level_function(system, w, x), force));
            assert_eq!(bits(&one), bits(&given), "{what}: the system's level function and a given one");
            vertices += one.iter().map(|b| b.points.len()).sum::<usize>();
            for b in &one {
                let a = on_threads(1, || branch_mount_maxima(system, force, b));
                let c = on_threads(4, || branch_mount_maxima(system, force, b));
                let key = |m: &[mountfrf::solve::levelset::LevelPoint]| {
                    m.iter().map(|p| (p.freq_hz.to_bits(), p.x_pp_m.to_bits())).collect::<Vec<_>>()
                };
                assert_eq!(key(&a), key(&c), "{what}: refined peaks");
                peaks += a.len();
            }
        }
    }
    // Enough vertices that four threads share them, and peaks on several branches.
    assert!(vertices > 10_000 && peaks > 20, "{vertices} vertices, {peaks} peaks compared");
}

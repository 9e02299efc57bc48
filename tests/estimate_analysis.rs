//! From measured spectra to the paper's results: spectra generated from Table 1 (inertia track)
//! with 1 % and 5 % noise are estimated (order 3), the estimated table drives systems A and B,
//! and the inverse problem (the force for X_max = 0.5 ... 2.5 mm p-p) and the response peaks are
//! compared with those of Table 1 itself. Also the `estimate` command's fit figure and recording.

use mountfrf::analysis::{force_for_x_max, ForceForXMax};
use mountfrf::estimate::{estimate, paper_synthetic_frequencies_hz, synthetic_spectra, NoiseModel};
use mountfrf::model::mount::QuasiLinearMount;
use mountfrf::model::system::{quarter_vehicle, Bodies, ForceOn, System, SystemKind};
use mountfrf::model::table::{paper_table, MountKind, MountTable};
use mountfrf::solve::continuation::{local_maxima, ContinuationSettings};
use mountfrf::solve::hbm::HbmProblem;

const X_MAX_PP_MM: [f64; 5] = [0.5, 1.0, 1.5, 2.0, 2.5];
const ORDER: usize = 3;

/// The table estimated from Table 1's spectra with `relative` noise.
fn estimated_table(relative: f64, seed: u64) -> MountTable {
    let table = paper_table(MountKind::InertiaTrack);
    let noise = NoiseModel { relative, seed };
    let name = format!("Table 1 spectra, {} % noise, seed {seed}", 100.0 * relative);
    let spectra = synthetic_spectra(&table, &paper_synthetic_frequencies_hz(), noise, &name);
    estimate(&spectra, MountKind::InertiaTrack, ORDER).unwrap().to_table()
}

fn system_of(table: &MountTable, kind: SystemKind, force_on: ForceOn, name: &str) -> System {
    let mount = QuasiLinearMount::from_table(table, ORDER, name).unwrap();
    quarter_vehicle(kind, &mount, &Bodies::default(), force_on)
}

/// Force, frequency of X_max and the local maxima of X (frequency Hz, X mm p-p) at one X_max.
#[derive(Clone, Debug)]
struct Row {
    force_n: f64,
    x_max_freq_hz: f64,
    peaks: Vec<(f64, f64)>,
}

impl Row {
    /// Index of the peak where X_max is reached.
    fn x_max_mode(&self) -> Option<usize> {
        (0..self.peaks.len()).min_by(|&a, &b| {
            (self.peaks[a].0 - self.x_max_freq_hz).abs().total_cmp(&(self.peaks[b].0 - self.x_max_freq_hz).abs())
        })
    }
}

fn rows(system: &System, settings: &ContinuationSettings) -> Vec<Row> {
    X_MAX_PP_MM
        .iter()
        .map(|&x| {
            let r: ForceForXMax = force_for_x_max(system, x * 1e-3, settings)
                .unwrap_or_else(|e| panic!("{}: X_max = {x} mm p-p: {e}", system.name));
            let problem = HbmProblem::new(system, r.force);
            let peaks = local_maxima(&problem, &r.sweep, &system.amplitude, settings)
                .iter()
                .map(|m| (m.freq_hz, m.x_pp_m * 1e3))
                .collect::<Vec<_>>();
            Row { force_n: r.force, x_max_freq_hz: r.x_max_freq_hz, peaks }
        })
        .collect()
}

/// `|d| <= cap`, false for NaN.
fn within(d: f64, cap: f64) -> bool {
    d.abs() <= cap
}

fn pct(a: f64, reference: f64) -> f64 {
    100.0 * (a / reference - 1.0)
}

/// Largest |changes| accepted, %.
#[derive(Clone, Copy, Debug)]
struct Tolerances {
    force_pct: f64,
    first_peak_pct: f64,
    other_peaks_pct: f64,
}

/// The largest |changes| found, %.
#[derive(Clone, Copy, Debug, Default)]
struct Changes {
    force_pct: f64,
    first_peak_pct: f64,
    other_peaks_pct: f64,
    mode_switches: usize,
}

/// Compares the forces and peaks of an estimated model with Table 1's; returns the largest
/// changes, the printed rows, and what is out of `tol` (or structurally different).
fn compare_one(
    label: &str,
    reference: &[Row],
    est: &[Row],
    relative: f64,
    tol: Option<Tolerances>,
) -> (Changes, String, Vec<String>) {
    let mut changes = Changes::default();
    let mut report = String::new();
    let mut failures = Vec::new();
    let noise = format!("{} %", 100.0 * relative);
    for (i, (r, e)) in reference.iter().zip(est).enumerate() {
        let x = X_MAX_PP_MM[i];
        let d_force = pct(e.force_n, r.force_n);
        changes.force_pct = changes.force_pct.max(d_force.abs());
        let fmt_peaks = |p: &[(f64, f64)]| p.iter().map(|(f, _)| format!("{f:.3}")).collect::<Vec<_>>().join(", ");
        let d_peaks: Vec<f64> = r.peaks.iter().zip(&e.peaks).map(|(a, b)| pct(b.0, a.0)).collect();
        if r.peaks.len() != e.peaks.len() {
            failures.push(format!(
                "{label}, {noise} noise, X_max = {x}: {} local maxima with Table 1, {} with the estimate",
                r.peaks.len(),
                e.peaks.len()
            ));
        }
        for (j, d) in d_peaks.iter().enumerate() {
            let (worst, cap) = if j == 0 {
                (&mut changes.first_peak_pct, tol.map(|t| t.first_peak_pct))
            } else {
                (&mut changes.other_peaks_pct, tol.map(|t| t.other_peaks_pct))
            };
            *worst = worst.max(d.abs());
            if let Some(cap) = cap {
                if !within(*d, cap) {
                    failures.push(format!("{label}, {noise} noise, X_max = {x}: peak {} moved by {d:+.3} %", j + 1));
                }
            }
        }
        // Where X_max sits: the same mode, or a near tie between two peaks of Table 1's response.
        let (rm, em) = (r.x_max_mode(), e.x_max_mode());
        let mut mode_note = String::new();
        if rm != em {
            changes.mode_switches += 1;
            let tie = match (rm, em) {
                (Some(a), Some(b)) if b < r.peaks.len() => r.peaks[b].1 / r.peaks[a].1,
                _ => f64::NAN,
            };
            mode_note = format!(
                "  X_max moves from peak {} to {} (with Table 1 that peak has {:.2} % of X_max)",
                rm.map_or(0, |m| m + 1),
                em.map_or(0, |m| m + 1),
                100.0 * tie
            );
            if tie.is_nan() || tie <= 0.97 {
                failures.push(format!("{label}, {noise} noise, X_max = {x}:{mode_note}, not a near tie"));
            }
        }
        if let Some(t) = tol {
            if !within(d_force, t.force_pct) {
                failures.push(format!("{label}, {noise} noise, X_max = {x}: force changed by {d_force:+.3} %"));
            }
        }
        let d_peaks_text = d_peaks.iter().map(|d| format!("{d:+.3}")).collect::<Vec<_>>().join(", ");
        report += &format!(
            "{x:>6} {:>10.3} {:>24} | {:>5} {:>10.3} {:>+7.3} {:>24} {:>24}{mode_note}\n",
            r.force_n,
            fmt_peaks(&r.peaks),
            noise,
            e.force_n,
            d_force,
            fmt_peaks(&e.peaks),
            d_peaks_text,
        );
    }
    (changes, report, failures)
}

fn header(label: &str) -> String {
    format!(
        "\n{label}: Table 1 against tables estimated from its noisy spectra (order {ORDER})\n\
         {:>6} {:>10} {:>24} | {:>5} {:>10} {:>7} {:>24} {:>24}\n",
        "X_max", "F Table1", "peaks Table 1 (Hz)", "noise", "F est", "dF %", "peaks est (Hz)", "peak changes (%)"
    )
}

fn label_of(kind: SystemKind, force_on: ForceOn) -> String {
    format!("system {kind:?}, force on the {force_on:?}")
}

/// Forces and peaks with Table 1 and with tables estimated at each `(noise, seed, tolerances)`.
fn compare(kind: SystemKind, force_on: ForceOn, cases: &[(f64, u64, Tolerances)]) {
    let settings = ContinuationSettings::default();
    let label = label_of(kind, force_on);
    let reference = rows(&system_of(&paper_table(MountKind::InertiaTrack), kind, force_on, "Table 1"), &settings);
    let mut report = header(&label);
    let mut failures = Vec::new();
    for &(relative, seed, tol) in cases {
        let est = rows(&system_of(&estimated_table(relative, seed), kind, force_on, "estimated"), &settings);
        let (_, text, f) = compare_one(&label, &reference, &est, relative, Some(tol));
        report += &text;
        failures.extend(f);
    }
    eprintln!("{report}");
    assert!(failures.is_empty(), "{}\n{report}", failures.join("\n"));
}

// Tolerances rest on `spread_over_seeds`: the largest changes over
// seeds 1..=10, with a margin of about 1.5-2, so that they hold for any seed, not only the one
// chosen. Largest |changes| over the 10 seeds (force, first peak, other peaks):
//   system A, 1 % noise: 0.57 %, 0.16 %, 0.44 %;  5 % noise: 3.1 %, 0.73 %, 2.4 %;
//   system B (engine), 1 % noise: 1.8 %, 0.001 %, 0.27 %;  5 % noise: 9.3 %, 0.002 %, 1.4 %,
//   and X_max moves between peaks 1 and 3 in 5 of 50 cases, always a near tie (> 97 %).
// The changes grow with the noise as the estimate's 95 % intervals do (k_u: +-0.5 % at 1 %
// noise; c_r: +-8 %). System B's force for X_max at its third mode (a mount resonance) rests on
// the damping c_r, c_ie, the worst-determined parameters, hence its larger force changes.

#[test]
fn system_a_forces_and_peaks_survive_the_estimate() {
    compare(
        SystemKind::A,
        ForceOn::Engine,
        &[
            (0.01, 11, Tolerances { force_pct: 1.0, first_peak_pct: 0.3, other_peaks_pct: 1.0 }),
            (0.05, 55, Tolerances { force_pct: 5.0, first_peak_pct: 1.0, other_peaks_pct: 4.0 }),
        ],
    );
}

#[test]
fn system_b_engine_forces_and_peaks_survive_the_estimate() {
    compare(
        SystemKind::B,
        ForceOn::Engine,
        &[
            (0.01, 11, Tolerances { force_pct: 3.0, first_peak_pct: 0.05, other_peaks_pct: 0.5 }),
            (0.05, 55, Tolerances { force_pct: 15.0, first_peak_pct: 0.05, other_peaks_pct: 2.5 }),
        ],
    );
}

/// The largest changes over seeds 1..=10 at 1 % and 5 % noise stay inside the tolerances the
/// single-seed tests assert (so those hold for any seed, not only the one chosen).
#[test]
fn spread_over_seeds() {
    let settings = ContinuationSettings::default();
    for (kind, force_on) in [(SystemKind::A, ForceOn::Engine), (SystemKind::B, ForceOn::Engine)] {
        let label = label_of(kind, force_on);
        let reference = rows(&system_of(&paper_table(MountKind::InertiaTrack), kind, force_on, "Table 1"), &settings);
        for relative in [0.01, 0.05] {
            let mut worst = Changes::default();
            let mut failures = 0;
            for seed in 1..=10u64 {
                let est = rows(&system_of(&estimated_table(relative, seed), kind, force_on, "estimated"), &settings);
                let (c, _, f) = compare_one(&label, &reference, &est, relative, None);
                worst.force_pct = worst.force_pct.max(c.force_pct);
                worst.first_peak_pct = worst.first_peak_pct.max(c.first_peak_pct);
                worst.other_peaks_pct = worst.other_peaks_pct.max(c.other_peaks_pct);
                worst.mode_switches += c.mode_switches;
                failures += f.len();
            }
            eprintln!(
                "{label}, {} % noise, 10 seeds: largest |dF| {:.3} %, first peak {:.3} %, other peaks {:.3} %, \
                 X_max mode switches {} of 50, structural differences {failures}",
                100.0 * relative,
                worst.force_pct,
                worst.first_peak_pct,
                worst.other_peaks_pct,
                worst.mode_switches
            );
            let tol = match (kind, relative < 0.02) {
                (SystemKind::A, true) => (1.0, 0.3, 1.0),
                (SystemKind::A, false) => (5.0, 1.0, 4.0),
                (_, true) => (3.0, 0.05, 0.5),
                (_, false) => (15.0, 0.05, 2.5),
            };
            assert!(
                worst.force_pct < tol.0 && worst.first_peak_pct < tol.1 && worst.other_peaks_pct < tol.2,
                "{label}, {} % noise: worst changes {:.3} / {:.3} / {:.3} % exceed {tol:?}",
                100.0 * relative,
                worst.force_pct,
                worst.first_peak_pct,
                worst.other_peaks_pct
            );
            assert_eq!(failures, 0, "{label}: structural differences between estimated and tabulated responses");
        }
    }
}

fn temp_dir(name: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("mountfrf-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn estimate_command_writes_the_fit_figure_and_its_recording() {
    let bin = env!("CARGO_BIN_EXE_mountfrf");
    let dir = temp_dir("estimate-figure");
    let input = dir.join("spectra.csv");
    std::fs::write(&input, mountfrf::estimate::paper_synthetic_spectra_csv()).unwrap();
    let run = |extra: &[&std::ffi::OsStr]| {
        std::process::Command::new(bin)
            .arg("estimate")
            .arg(&input)
            .args(["--mount", "inertia-track"])
            .args(extra)
            .output()
            .unwrap()
    };

    // Default: next to the table, `spectra_fit/`; with a recording.
    let rrd = dir.join("rec").join("fit.rrd");
    let out = run(&["--save".as_ref(), rrd.as_os_str()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("model rms"), "{stdout}");
    let figures = dir.join("spectra_fit");
    for ext in ["svg", "png", "json", "md"] {
        let f = figures.join(format!("stiffness_fit.{ext}"));
        assert!(f.is_file(), "{} missing; stdout:\n{stdout}", f.display());
    }
    let csv = std::fs::read_to_string(figures.join("stiffness_fit_a.csv")).unwrap();
    assert!(csv.lines().next().unwrap().contains("stiffness_n_per_mm"), "{}", csv.lines().next().unwrap());
    let svg = std::fs::read_to_string(figures.join("stiffness_fit.svg")).unwrap();
    for id in ["series-a-measured_x_0.3", "series-a-model_x_3", "series-b-measured_x_1.5", "series-b-model_x_2.5"] {
        assert!(svg.contains(id), "{id} not in the SVG");
    }
    let md = std::fs::read_to_string(figures.join("stiffness_fit.md")).unwrap();
    assert!(md.contains("| 0.3 | 51 |"), "{md}");
    assert!(std::fs::metadata(&rrd).unwrap().len() > 10_000);

    // An explicit folder.
    let elsewhere = dir.join("figs");
    let out = run(&["--figures".as_ref(), elsewhere.as_os_str()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(elsewhere.join("stiffness_fit.png").is_file());

    // Errors name the path; no panics.
    let not_a_dir = dir.join("plain_file");
    std::fs::write(&not_a_dir, "x").unwrap();
    let out = run(&["--figures".as_ref(), not_a_dir.as_os_str()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("plain_file") && !err.contains("panicked"), "{err}");
    let bad_rrd = not_a_dir.join("fit.rrd");
    let out = run(&["--save".as_ref(), bad_rrd.as_os_str()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("plain_file/fit.rrd") && !err.contains("panicked"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

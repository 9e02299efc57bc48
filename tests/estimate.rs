//! Estimating the quasi-linear mount from spectra: Tables 1 and 3 -> synthetic spectra (with
//! and without noise) -> CSV -> estimate -> the tables again; the CSV reader's tolerance and
//! strictness; the shipped synthetic file; the `estimate` command's files.

use mountfrf::estimate::*;
use mountfrf::model::table::{paper_table, MountKind, MountTable};

const KINDS: [MountKind; 2] = [MountKind::InertiaTrack, MountKind::FreeDecoupler];

/// The table's values at one column, in [`ESTIMATED_PARAMETERS`] order.
fn table_column(table: &MountTable, c: usize) -> Vec<f64> {
    let mut v = vec![
        table.k_r_n_per_mm[c],
        table.c_r_n_s_per_m[c],
        table.k_u_n_per_mm[c],
        table.m_ie_kg[c],
        table.c_ie_n_s_per_m[c],
    ];
    if let Some(c_de) = &table.c_de_n_s_per_m {
        v.push(c_de[c]);
    }
    v
}

fn order_for(kind: MountKind) -> usize {
    match kind {
        MountKind::InertiaTrack => 3,
        MountKind::FreeDecoupler => 2,
    }
}

/// Table -> spectra -> CSV text (every digit) -> parsed -> estimated.
fn estimate_from_table(kind: MountKind, noise: NoiseModel, form: CsvForm) -> (MountTable, Estimate) {
    let table = paper_table(kind);
    let spectra = synthetic_spectra(&table, &paper_synthetic_frequencies_hz(), noise, "synthetic");
    let csv = spectra_to_csv(&spectra.points, form, None, &["generated".to_string()]);
    let parsed = Spectra::from_csv_str(&csv, "synthetic.csv").unwrap();
    assert_eq!(parsed.points.len(), spectra.points.len());
    let est = estimate(&parsed, kind, order_for(kind)).unwrap();
    (table, est)
}

/// Relative error and its z-score (error over standard error) per amplitude and parameter.
fn errors(table: &MountTable, est: &Estimate) -> Vec<Vec<(f64, f64)>> {
    assert_eq!(est.amplitudes.len(), table.x_pp_mm.len());
    est.amplitudes
        .iter()
        .enumerate()
        .map(|(c, a)| {
            assert_eq!(a.x_pp_mm, table.x_pp_mm[c]);
            let truth = table_column(table, c);
            let se = a.std_error.to_vec();
            a.values
                .to_vec()
                .iter()
                .zip(&truth)
                .zip(&se)
                .map(|((v, t), s)| ((v - t) / t, (v - t) / s.expect("a standard error")))
                .collect()
        })
        .collect()
}

#[test]
fn noise_free_spectra_give_the_tables_back_and_the_papers_r() {
    for kind in KINDS {
        for form in [CsvForm::MagnitudeLossAngle, CsvForm::RealImaginary] {
            let (table, est) = estimate_from_table(kind, NoiseModel::none(), form);
            for (c, row) in errors(&table, &est).iter().enumerate() {
                for (i, (e, _)) in row.iter().enumerate() {
                    assert!(
                        e.abs() < 1e-7,
                        "{kind:?} X={} {}: relative error {e:e}",
                        table.x_pp_mm[c],
                        ESTIMATED_PARAMETERS[i]
                    );
                }
            }
            for a in &est.amplitudes {
                assert!(
                    a.converged && a.rms_relative_residual < 1e-9,
                    "{kind:?} X={}: {}",
                    a.x_pp_mm,
                    a.rms_relative_residual
                );
            }
        }
    }
    // Table 2 (n = 3): k_u = 888.6 - 648.4 X + 256.9 X^2 - 37.5 X^3, r = 0.9989.
    let (_, est) = estimate_from_table(MountKind::InertiaTrack, NoiseModel::none(), CsvForm::MagnitudeLossAngle);
    let k_u = &est.polynomial_fits.k_u;
    for (a, b) in k_u.coefficients.iter().zip([888.6, -648.4, 256.9, -37.5]) {
        assert!((a - b).abs() < 0.06, "{:?}", k_u.coefficients);
    }
    assert!((k_u.r - 0.9989).abs() < 5e-5, "r = {}", k_u.r);
    assert_eq!(k_u.unit, "N/mm");
    // Table 4 (n = 2): r for k_r, c_r, k_u, m_ie, c_ie, c_de.
    let (_, est) = estimate_from_table(MountKind::FreeDecoupler, NoiseModel::none(), CsvForm::RealImaginary);
    let r: Vec<f64> = est.polynomial_fits.to_vec().iter().map(|f| f.r).collect();
    for (name, (got, paper)) in
        ESTIMATED_PARAMETERS.iter().zip(r.iter().zip([0.9407, 0.9963, 0.7780, 0.9442, 0.9835, 0.9558]))
    {
        assert!((got - paper).abs() < 6e-4, "{name}: r = {got}, Table 4 gives {paper}");
    }
}

/// Per-parameter largest relative error over the amplitudes, and largest |z|.
fn summarise(table: &MountTable, est: &Estimate) -> Vec<(f64, f64)> {
    let e = errors(table, est);
    (0..e[0].len())
        .map(|i| e.iter().fold((0.0f64, 0.0f64), |(m, z), row| (m.max(row[i].0.abs()), z.max(row[i].1.abs()))))
        .collect()
}

/// Relative-error caps at 1 % noise, in ESTIMATED_PARAMETERS order, scaled linearly with the
/// noise (the errors are: see `errors_over_seeds`): the worst case over seeds 1..=10 and all
/// amplitudes, times 1.5. `c_r` is the least determined parameter of the inertia track
/// (`c_r w` is under a tenth of |K| below 50 Hz); `c_ie` and `c_de` of the free decoupler share
/// the fluid path's damping and trade off against each other.
fn caps(kind: MountKind, sigma: f64) -> Vec<f64> {
    let at_1 = match kind {
        MountKind::InertiaTrack => vec![0.011, 0.125, 0.021, 0.024, 0.039],
        MountKind::FreeDecoupler => vec![0.015, 0.075, 0.021, 0.051, 0.146, 0.087],
    };
    at_1.iter().map(|c| c * sigma / 0.01).collect()
}

/// With relative complex noise sigma on 51 points, the fit's own standard errors bound the
/// errors (|z| < 4.5 over all amplitudes and parameters: the chance of a larger one among ~40
/// normal draws is below 1e-4), and the errors stay under [`caps`].
#[test]
fn noisy_spectra_give_the_tables_back_within_their_confidence() {
    for kind in KINDS {
        for sigma in [0.01, 0.05] {
            let (table, est) =
                estimate_from_table(kind, NoiseModel { relative: sigma, seed: 42 }, CsvForm::MagnitudeLossAngle);
            let s = summarise(&table, &est);
            let cap = caps(kind, sigma);
            for (i, (max_rel, max_z)) in s.iter().enumerate() {
                let name = ESTIMATED_PARAMETERS[i];
                println!("{kind:?} noise {sigma}: {name:5} max error {:6.2} %, max |z| {max_z:.2}", 100.0 * max_rel);
                assert!(*max_z < 4.5, "{kind:?} noise {sigma} {name}: |z| = {max_z}");
                assert!(*max_rel < cap[i], "{kind:?} noise {sigma} {name}: {max_rel} > {}", cap[i]);
            }
            for a in &est.amplitudes {
                // |1 + sigma (n1 + i n2)| - 1 has rms close to sigma sqrt(2) for complex noise.
                let expected = sigma * 2f64.sqrt();
                assert!(
                    (a.rms_relative_residual / expected - 1.0).abs() < 0.35,
                    "{kind:?} X={}: rms residual {} for noise {sigma}",
                    a.x_pp_mm,
                    a.rms_relative_residual
                );
                for (v, ci) in a.values.to_vec().iter().zip(a.ci95.to_vec()) {
                    let [lo, hi] = ci.unwrap();
                    assert!(lo < *v && *v < hi && lo > 0.0);
                }
            }
        }
    }
}

/// Errors over ten seeds, as reported in the hand-over; asserts the spread of z-scores is that
/// of standard normals (the standard errors are honest): rms z between 0.6 and 1.5.
#[test]
fn errors_over_seeds() {
    for kind in KINDS {
        for sigma in [0.01, 0.05] {
            let np = parameter_count(kind);
            let mut worst = vec![0.0f64; np];
            let mut rms = vec![0.0f64; np];
            let mut z2 = vec![0.0f64; np];
            let mut n = 0usize;
            for seed in 1..=10 {
                let (table, est) =
                    estimate_from_table(kind, NoiseModel { relative: sigma, seed }, CsvForm::RealImaginary);
                for row in errors(&table, &est) {
                    n += 1;
                    for (i, (e, z)) in row.iter().enumerate() {
                        worst[i] = worst[i].max(e.abs());
                        rms[i] += e * e;
                        z2[i] += z * z;
                    }
                }
            }
            for i in 0..np {
                let rms_z = (z2[i] / n as f64).sqrt();
                println!(
                    "{kind:?} noise {sigma}: {:5} rms error {:6.2} %, worst {:6.2} %, rms z {rms_z:.2}",
                    ESTIMATED_PARAMETERS[i],
                    100.0 * (rms[i] / n as f64).sqrt(),
                    100.0 * worst[i]
                );
                assert!((0.6..1.5).contains(&rms_z), "{kind:?} {sigma} {}: rms z {rms_z}", ESTIMATED_PARAMETERS[i]);
            }
        }
    }
}

fn base_csv() -> String {
    let table = paper_table(MountKind::InertiaTrack);
    let spectra = synthetic_spectra(&table, &paper_synthetic_frequencies_hz(), NoiseModel::none(), "t");
    spectra_to_csv(&spectra.points, CsvForm::MagnitudeLossAngle, None, &[])
}

#[test]
fn reader_tolerates_layout() {
    let reference = Spectra::from_csv_str(&base_csv(), "ref.csv").unwrap();
    let reference_est = estimate(&reference, MountKind::InertiaTrack, 3).unwrap();
    let body: Vec<String> = base_csv().lines().skip(1).map(str::to_string).collect();

    // Other header spellings, a semicolon separator with decimal commas, comments, blank
    // lines, rows in a scrambled order and a trailing separator.
    let mut rows: Vec<String> = body.iter().map(|r| r.replace(',', ";").replace('.', ",") + ";").collect();
    let n = rows.len();
    let mut order: Vec<usize> = (0..n).map(|i| (i * 37 + 11) % n).collect();
    order.dedup();
    assert_eq!(order.iter().collect::<std::collections::BTreeSet<_>>().len(), n, "37 is coprime to {n}");
    rows = order.iter().map(|&i| rows[i].clone()).collect();
    let mut text =
        String::from("# supplier export\n\n  X (mm p-p) ; Frequency (Hz) ; |K| (N/mm) ; Loss Angle (deg) ;\n");
    for (i, r) in rows.iter().enumerate() {
        text.push_str(r);
        text.push_str(if i % 10 == 0 { "   # a remark\n" } else { "\n" });
        if i % 17 == 0 {
            text.push_str("\n# ---\n");
        }
    }
    let parsed = Spectra::from_csv_str(&text, "semicolon.csv").unwrap();
    assert_eq!(parsed.points.len(), reference.points.len());
    let est = estimate(&parsed, MountKind::InertiaTrack, 3).unwrap();
    for (a, b) in est.amplitudes.iter().zip(&reference_est.amplitudes) {
        assert_eq!(a.x_pp_mm, b.x_pp_mm);
        for (u, v) in a.values.to_vec().iter().zip(b.values.to_vec()) {
            assert!((u / v - 1.0).abs() < 1e-9);
        }
    }

    // Tab separators, the Re/Im form, other names, and amplitude 1.0 missing at 10-19 Hz.
    let table = paper_table(MountKind::InertiaTrack);
    let spectra = synthetic_spectra(&table, &paper_synthetic_frequencies_hz(), NoiseModel::none(), "t");
    let mut text = String::from("amplitude_mm\tfreq\tRe K\tim_k_n_per_mm\n");
    let mut dropped = 0;
    for p in &spectra.points {
        if p.x_pp_mm == 1.0 && (10.0..20.0).contains(&p.freq_hz) {
            dropped += 1;
            continue;
        }
        text.push_str(&format!("{}\t{}\t{}\t{}\n", p.x_pp_mm, p.freq_hz, p.re_k_n_per_mm, p.im_k_n_per_mm));
    }
    assert_eq!(dropped, 10);
    let parsed = Spectra::from_csv_str(&text, "tabs.tsv").unwrap();
    let groups = parsed.by_amplitude();
    assert_eq!(groups.len(), 7);
    assert_eq!(groups[2].points.len(), 41);
    let est = estimate(&parsed, MountKind::InertiaTrack, 3).unwrap();
    assert_eq!(est.amplitudes[2].points, 41);
    let k_u = est.amplitudes[2].values.k_u;
    assert!((k_u / 459.0 - 1.0).abs() < 1e-7, "{k_u}");
}

/// Replaces one row's field and parses; the error must name `line` and the column.
fn parse_err(text: &str) -> String {
    Spectra::from_csv_str(text, "bad.csv").unwrap_err().to_string()
}

fn with_field(line_no: usize, column: usize, value: &str) -> String {
    base_csv()
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i + 1 == line_no {
                let mut f: Vec<&str> = l.split(',').collect();
                f[column - 1] = value;
                f.join(",")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn reader_is_strict_and_names_line_and_column() {
    let cases = [
        (with_field(5, 3, "12x"), "line 5, column 3 (`abs_k_n_per_mm`)", "not a number"),
        (with_field(9, 3, "-3.0"), "line 9, column 3 (`abs_k_n_per_mm`)", "positive"),
        (with_field(9, 3, "0"), "line 9, column 3", "positive"),
        (with_field(12, 4, "185"), "line 12, column 4 (`loss_angle_deg`)", "(-90, 180)"),
        (with_field(12, 4, "-90"), "line 12, column 4", "(-90, 180)"),
        (with_field(7, 1, "0"), "line 7, column 1 (`x_pp_mm`)", "positive"),
        (with_field(7, 2, "NaN"), "line 7, column 2 (`freq_hz`)", "not finite"),
        (with_field(8, 2, "-1"), "line 8, column 2", "positive"),
        (with_field(1, 4, "temperature"), "line 1, column 4 (`temperature`)", "unknown column"),
        (with_field(1, 3, "|K| (N/m)"), "line 1, column 3", "unit `N/m`"),
        (with_field(1, 4, "phase (rad)"), "line 1, column 4", "unit `rad`"),
        (with_field(1, 4, "freq_hz"), "line 1, columns 2 and 4", "frequency"),
        (with_field(1, 4, "re_k_n_per_mm"), "line 1 (header)", "not both"),
    ];
    for (text, location, what) in &cases {
        let err = parse_err(text);
        assert!(
            err.contains("bad.csv") && err.contains(location) && err.contains(what),
            "expected `{location}` and `{what}` in: {err}"
        );
    }

    // A missing required column, a short row, a duplicate point, a header that is data.
    let no_angle: String = base_csv().lines().map(|l| l.rsplit_once(',').unwrap().0.to_string() + "\n").collect();
    let err = parse_err(&no_angle);
    assert!(err.contains("line 1 (header)") && err.contains("loss angle"), "{err}");
    let short = base_csv().replacen("0.3,2,", "0.3,", 1);
    let err = parse_err(&short);
    assert!(err.contains("line 4: 3 fields") && err.contains("4 columns"), "{err}");
    let line3 = base_csv().lines().nth(2).unwrap().to_string();
    let dup = format!("{}{line3}\n", base_csv());
    let err = parse_err(&dup);
    assert!(err.contains("lines 3 and 359") && err.contains("twice"), "{err}");
    let err = parse_err(&base_csv().lines().skip(1).collect::<Vec<_>>().join("\n"));
    assert!(err.contains("line 1, column 1") && err.contains("header"), "{err}");

    // Re/Im form: a loss angle outside (-90, 180) from the signs, and K = 0.
    let re_im = "x_pp_mm,freq_hz,re_k_n_per_mm,im_k_n_per_mm\n1,1,500,10\n1,2,-500,-10\n2,1,500,10\n";
    let err = parse_err(re_im);
    assert!(err.contains("line 3, column 3 (`re_k_n_per_mm`)") && err.contains("(-90, 180)"), "{err}");
    let err = parse_err(&re_im.replace("-500,-10", "0,0"));
    assert!(err.contains("line 3, column 3") && err.contains("|K| = 0"), "{err}");

    // Only one amplitude.
    let one: String = base_csv().lines().take(40).map(|l| l.to_string() + "\n").collect();
    let err = parse_err(&one);
    assert!(
        err.contains("column 1 (`x_pp_mm`)") && err.contains("lines 2-40") && err.contains("only one amplitude"),
        "{err}"
    );

    // Fewer points at an amplitude than parameters: parsed, refused by the estimate.
    let mut text = String::from("# few\nX (mm p-p),f,|K| (N/mm),phase (deg)\n");
    for (x, n) in [(1.0, 20), (2.0, 5), (3.0, 20)] {
        for i in 0..n {
            text.push_str(&format!("{x},{},{},{}\n", 1 + 2 * i, 500 + 10 * i, 5 + i));
        }
    }
    let spectra = Spectra::from_csv_str(&text, "few.csv").unwrap();
    let err = estimate(&spectra, MountKind::FreeDecoupler, 2).unwrap_err().to_string();
    assert!(
        err.contains("few.csv: line 23, column 1 (`X (mm p-p)`)")
            && err.contains("5 points")
            && err.contains("6 parameters"),
        "{err}"
    );
    assert!(estimate(&spectra, MountKind::InertiaTrack, 2).is_ok());
    let err = estimate(&spectra, MountKind::InertiaTrack, 3).unwrap_err().to_string();
    assert!(err.contains("order 3") && err.contains("at most 2"), "{err}");
}

/// Names of the parameters a warning says turn non-positive; checks each warning is true.
fn non_positive_warnings(est: &Estimate) -> Vec<String> {
    let mut names = Vec::new();
    for w in est.warnings.iter().filter(|w| w.contains("non-positive")) {
        let name = w.split('`').nth(1).unwrap().trim_end_matches("(X)");
        let at: f64 = w.split("X = ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
        let i = ESTIMATED_PARAMETERS.iter().position(|n| *n == name).unwrap();
        let fit = &est.polynomial_fits.to_vec()[i];
        // The message rounds X to 0.001 mm: p changes sign within half of that.
        let p = |x: f64| fit.coefficients.iter().rev().fold(0.0, |acc, c| acc * x + c);
        let value = p(at - 6e-4).min(p(at + 6e-4));
        assert!(value <= 0.0, "{w}: p near {at} = {value}");
        assert!((0.0..=3.6).contains(&at), "{w}");
        names.push(name.to_string());
    }
    names
}

#[test]
fn polynomials_that_turn_non_positive_are_warned_about() {
    // The paper (Sec. 4.1): with third- or fourth-order fits to Table 3, some parameters turn
    // negative below X = 1 mm p-p; its second-order fits stay positive.
    let table = paper_table(MountKind::FreeDecoupler);
    let spectra = synthetic_spectra(&table, &paper_synthetic_frequencies_hz(), NoiseModel::none(), "t3");
    let est2 = estimate(&spectra, MountKind::FreeDecoupler, 2).unwrap();
    assert!(non_positive_warnings(&est2).is_empty(), "{:?}", est2.warnings);
    let est3 = estimate(&spectra, MountKind::FreeDecoupler, 3).unwrap();
    assert_eq!(non_positive_warnings(&est3), ["k_u", "m_ie"], "{:?}", est3.warnings);
    assert!(est3.warnings.iter().filter(|w| w.contains("non-positive")).all(|w| w.contains("below the data range")));
    let est4 = estimate(&spectra, MountKind::FreeDecoupler, 4).unwrap();
    let names = non_positive_warnings(&est4);
    assert!(names.len() >= 3 && names.contains(&"k_u".to_string()), "{:?}", est4.warnings);
    // Table 1's k_u fits of orders 1-4 (Table 2) stay positive from 0 to 3.6 mm p-p.
    let table = paper_table(MountKind::InertiaTrack);
    let spectra = synthetic_spectra(&table, &paper_synthetic_frequencies_hz(), NoiseModel::none(), "t1");
    for order in 1..=4 {
        let est = estimate(&spectra, MountKind::InertiaTrack, order).unwrap();
        assert!(non_positive_warnings(&est).is_empty(), "order {order}: {:?}", est.warnings);
    }
}

#[test]
fn the_wrong_model_is_flagged_and_noise_is_not() {
    // Free-decoupler spectra fitted with the inertia-track model: the residuals follow the
    // missing decoupler path; noisy spectra fitted with their own model raise no such warning.
    let table = paper_table(MountKind::FreeDecoupler);
    let spectra = synthetic_spectra(&table, &paper_synthetic_frequencies_hz(), NoiseModel::none(), "fd");
    let wrong = estimate(&spectra, MountKind::InertiaTrack, 2).unwrap();
    let flagged = wrong.warnings.iter().filter(|w| w.contains("does not describe")).count();
    assert_eq!(flagged, 5, "{:?}", wrong.warnings);
    assert!(wrong.amplitudes.iter().all(|a| a.residual_correlation > 0.5));
    for kind in KINDS {
        for seed in 1..=5 {
            let (_, est) = estimate_from_table(kind, NoiseModel { relative: 0.05, seed }, CsvForm::RealImaginary);
            assert!(
                est.warnings.iter().all(|w| !w.contains("does not describe")),
                "{kind:?} seed {seed}: {:?}",
                est.warnings
            );
            assert!(est.amplitudes.iter().all(|a| a.residual_correlation.abs() < 0.5));
        }
    }
}

#[test]
fn summary_json_has_the_papers_names_in_table_units() {
    let (_, est) =
        estimate_from_table(MountKind::FreeDecoupler, NoiseModel { relative: 0.01, seed: 3 }, CsvForm::RealImaginary);
    let json: serde_json::Value = serde_json::to_value(&est).unwrap();
    let a = &json["amplitudes"][1];
    assert_eq!(a["x_pp_mm"], 1.5);
    for (name, truth) in
        ["k_r", "c_r", "k_u", "m_ie", "c_ie", "c_de"].iter().zip([413.0, 520.0, 365.0, 71.4, 1582.0, 11.0e3])
    {
        let v = a[name].as_f64().unwrap();
        assert!((v / truth - 1.0).abs() < 0.1, "{name} = {v}");
        assert!(a["std_error"][name].as_f64().unwrap() > 0.0);
        assert!(a["ci95"][name][0].as_f64().unwrap() < v);
        let fit = &json["polynomial_fits"][name];
        assert_eq!(fit["coefficients"].as_array().unwrap().len(), 3);
        assert!(fit["r"].as_f64().unwrap() > 0.0);
    }
    assert!(a["rms_relative_residual"].as_f64().unwrap() > 0.0);
    assert!(json["warnings"].is_array());
    let (_, est) = estimate_from_table(MountKind::InertiaTrack, NoiseModel::none(), CsvForm::RealImaginary);
    let json: serde_json::Value = serde_json::to_value(&est).unwrap();
    assert!(json["amplitudes"][0].get("c_de").is_none() && json["polynomial_fits"].get("c_de").is_none());
    assert_eq!(json["mount"], "inertia-track");
}

#[test]
fn estimated_table_reads_back_as_a_mount_table() {
    for kind in KINDS {
        let (table, est) = estimate_from_table(kind, NoiseModel::none(), CsvForm::MagnitudeLossAngle);
        let text = est.to_table().to_toml_string();
        let back = MountTable::from_toml_str(&text, "estimated.toml").unwrap();
        assert_eq!(back.mount, kind);
        assert_eq!(back.x_pp_mm, table.x_pp_mm);
        for (a, b) in back.columns().iter().zip(table.columns()) {
            assert_eq!(a.0, b.0);
            for (u, v) in a.1.iter().zip(b.1) {
                assert!((u / v - 1.0).abs() < 1e-7, "{}: {u} vs {v}", a.0);
            }
        }
        mountfrf::model::mount::QuasiLinearMount::from_table(&back, order_for(kind), "estimated.toml").unwrap();
    }
}

const SHIPPED: &str = include_str!("../data/synthetic_spectra_inertia_track.csv");

#[test]
fn shipped_synthetic_spectra_are_what_the_generator_makes() {
    let text = paper_synthetic_spectra_csv();
    if std::env::var_os("MOUNTFRF_REGENERATE").is_some() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/data/synthetic_spectra_inertia_track.csv");
        std::fs::write(path, &text).unwrap();
    }
    assert_eq!(SHIPPED, text, "regenerate with MOUNTFRF_REGENERATE=1");
    assert!(SHIPPED.contains("seed 20240611") && SHIPPED.contains("Table 1"));
    let spectra = Spectra::from_csv_str(SHIPPED, "data/synthetic_spectra_inertia_track.csv").unwrap();
    assert_eq!(spectra.points.len(), 7 * 51);
    let est = estimate(&spectra, MountKind::InertiaTrack, 3).unwrap();
    let table = paper_table(MountKind::InertiaTrack);
    for (i, (max_rel, max_z)) in summarise(&table, &est).iter().enumerate() {
        assert!(
            *max_rel < caps(MountKind::InertiaTrack, 0.01)[i] && *max_z < 4.5,
            "{}: {max_rel} (z {max_z})",
            ESTIMATED_PARAMETERS[i]
        );
    }
    // The k_u(X) fit is close to Table 2's.
    let k_u = &est.polynomial_fits.k_u;
    assert!((k_u.r - 0.9989).abs() < 2e-3, "{}", k_u.r);
}

#[test]
fn estimate_command_writes_the_table_and_the_summary() {
    let bin = env!("CARGO_BIN_EXE_mountfrf");
    let dir = std::env::temp_dir().join(format!("mountfrf-estimate-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let input = dir.join("spectra.csv");
    std::fs::write(&input, SHIPPED).unwrap();
    let json = dir.join("summary.json");
    let run = |args: &[&std::ffi::OsStr]| std::process::Command::new(bin).arg("estimate").args(args).output().unwrap();
    let out =
        run(&[input.as_os_str(), "--mount".as_ref(), "inertia-track".as_ref(), "--json".as_ref(), json.as_os_str()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let report = String::from_utf8_lossy(&out.stdout);
    assert!(report.contains("k_u"), "{report}");
    let written = dir.join("spectra.params.toml");
    let table = MountTable::from_toml_str(&std::fs::read_to_string(&written).unwrap(), "out").unwrap();
    assert_eq!(table.x_pp_mm.len(), 7);
    assert!((table.k_u_n_per_mm[0] / 726.0 - 1.0).abs() < 0.03);
    let summary: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    assert_eq!(summary["order"], 3);
    assert_eq!(summary["amplitudes"].as_array().unwrap().len(), 7);

    // Errors name the file and the row, with a non-zero exit code.
    let missing = dir.join("nope.csv");
    let out = run(&[missing.as_os_str(), "--mount".as_ref(), "inertia-track".as_ref()]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("nope.csv"), "{err}");
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, "x_pp_mm,freq_hz,abs_k_n_per_mm,loss_angle_deg\n1,1,oops,3\n").unwrap();
    let out = run(&[bad.as_os_str(), "--mount".as_ref(), "inertia-track".as_ref()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.csv: line 2, column 3"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

//! Tables 2 and 4 and the Table 1 averages, to the digits the paper prints.

use mountfrf::model::mount::QuasiLinearMount;
use mountfrf::model::table::{paper_table, MountKind};
use std::collections::BTreeMap;

#[derive(serde::Deserialize)]
struct Reference {
    table2: BTreeMap<String, Table2>,
    table1_averages: BTreeMap<String, f64>,
    table4: BTreeMap<String, BTreeMap<String, f64>>,
}
#[derive(serde::Deserialize)]
struct Table2 {
    coeffs: Vec<f64>,
    r: f64,
}

fn reference() -> Reference {
    toml::from_str(&std::fs::read_to_string("data/paper_reference.toml").unwrap()).unwrap()
}

fn round_to(v: f64, digits: i32) -> f64 {
    let s = 10f64.powi(digits);
    (v * s).round() / s
}

#[test]
fn table2_coefficients_and_r_to_the_printed_digits() {
    let r = reference();
    let table = paper_table(MountKind::InertiaTrack);
    for order in 1..=4 {
        let m = QuasiLinearMount::from_table(&table, order, "t").unwrap();
        let fit = m.fits.iter().find(|f| f.name == "k_u").unwrap().fit.clone().unwrap();
        let paper = &r.table2[&format!("n{order}")];
        assert_eq!(fit.poly.coeffs.len(), paper.coeffs.len());
        for (ours, theirs) in fit.poly.coeffs.iter().zip(&paper.coeffs) {
            assert_eq!(round_to(*ours, 1), *theirs, "order {order}: {ours} vs {theirs}");
        }
        assert_eq!(round_to(fit.r, 4), paper.r, "order {order}: r {}", fit.r);
    }
}

#[test]
fn table1_averages_match_the_average_column() {
    let r = reference();
    let m = QuasiLinearMount::from_table(&paper_table(MountKind::InertiaTrack), 3, "t").unwrap();
    for f in m.fits.iter().filter(|f| f.fit.is_none()) {
        let key = match f.name {
            "k_r" => "k_r_n_per_mm",
            "c_r" => "c_r_n_s_per_m",
            "c_ie" => "c_ie_n_s_per_m",
            "m_ie" => "m_ie_kg",
            other => panic!("unexpected averaged parameter {other}"),
        };
        let digits = if f.name == "m_ie" { 1 } else { 0 };
        assert_eq!(round_to(f.average, digits), r.table1_averages[key], "{}", f.name);
    }
}

#[test]
fn table4_r_values_to_the_printed_digits() {
    let r = reference();
    let table = paper_table(MountKind::FreeDecoupler);
    for order in 1..=2 {
        let m = QuasiLinearMount::from_table(&table, order, "t").unwrap();
        for (name, paper_r) in &r.table4[&format!("n{order}")] {
            let fit = m.fits.iter().find(|f| f.name == name).unwrap().fit.clone().unwrap();
            assert_eq!(round_to(fit.r, 4), *paper_r, "order {order} {name}: {}", fit.r);
        }
    }
}

//! Supplier data in: the quasi-linear mount estimated from measured transfer-stiffness spectra
//! `K(w, X)` (SPEC section 5; the paper's Fig. 3a -> Table 1 and Fig. 11a -> Table 3).
//!
//! Three steps, each a pure function of text or values:
//! 1. [`Spectra::from_csv_str`] reads measured spectra (amplitude in mm p-p, frequency in Hz, and
//!    either `|K|` in N/mm with the loss angle in degrees, or `Re K` and `Im K` in N/mm). It is
//!    tolerant of layout (header spellings, comments, separators, row order, gaps in the grid)
//!    and strict about content: every error names the line and the column.
//! 2. [`estimate`] fits Eq. (9) or Eq. (27) at each amplitude by Levenberg-Marquardt in
//!    log-parameters (so every parameter stays positive) on relative residuals
//!    `(K_model - K_measured) / |K_measured|`, with start values read off the data and a few
//!    multi-starts; standard errors and 95 % intervals come from the Jacobian at the optimum.
//! 3. Each parameter is then fitted as a polynomial in `X` (Tables 2 and 4, with `r`), with
//!    warnings where a polynomial turns non-positive inside the data's amplitude range, below it
//!    (down to `X = 0`: a sweep at a small force runs at small amplitudes) or up to 20 % above.
//!
//! [`synthetic_spectra`] goes the other way (table -> spectra, with seeded noise) for tests and
//! for the shipped `data/synthetic_spectra_inertia_track.csv` ([`paper_synthetic_spectra_csv`]).
//!
//! Internally SI (N/m, N s/m, kg, rad/s); spectra and reports in table units (N/mm, N s/m, kg,
//! mm p-p).

use crate::model::poly::{polyfit, FitError};
use crate::model::table::{MountKind, MountTable};
use nalgebra::{Complex, DMatrix, DVector};
use serde::Serialize;
use std::f64::consts::PI;

// ---------------------------------------------------------------------------------------------
// Parameters
// ---------------------------------------------------------------------------------------------

/// Parameter names in the paper's notation, in the order of the estimate's vectors.
pub const ESTIMATED_PARAMETERS: [&str; 6] = ["k_r", "c_r", "k_u", "m_ie", "c_ie", "c_de"];

/// Number of parameters of the mount's model: 5 for Eq. (9), 6 for Eq. (27).
pub fn parameter_count(kind: MountKind) -> usize {
    match kind {
        MountKind::InertiaTrack => 5,
        MountKind::FreeDecoupler => 6,
    }
}

/// Table unit of a parameter and the factor from it to SI.
pub fn table_unit(name: &str) -> (&'static str, f64) {
    match name {
        "k_r" | "k_u" => ("N/mm", 1e3),
        "m_ie" => ("kg", 1.0),
        _ => ("N s/m", 1.0),
    }
}

/// One value per parameter, under the paper's names (`c_de` for the free decoupler only).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ParamSet<T> {
    pub k_r: T,
    pub c_r: T,
    pub k_u: T,
    pub m_ie: T,
    pub c_ie: T,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub c_de: Option<T>,
}

impl<T: Clone> ParamSet<T> {
    /// From values in [`ESTIMATED_PARAMETERS`] order (5 or 6 of them).
    pub fn from_vec(values: Vec<T>) -> Self {
        assert!(values.len() == 5 || values.len() == 6, "5 or 6 parameters");
        let mut it = values.into_iter();
        ParamSet {
            k_r: it.next().unwrap(),
            c_r: it.next().unwrap(),
            k_u: it.next().unwrap(),
            m_ie: it.next().unwrap(),
            c_ie: it.next().unwrap(),
            c_de: it.next(),
        }
    }

    /// `(name, value)` in [`ESTIMATED_PARAMETERS`] order.
    pub fn named(&self) -> Vec<(&'static str, &T)> {
        let mut v = vec![
            ("k_r", &self.k_r),
            ("c_r", &self.c_r),
            ("k_u", &self.k_u),
            ("m_ie", &self.m_ie),
            ("c_ie", &self.c_ie),
        ];
        if let Some(c_de) = &self.c_de {
            v.push(("c_de", c_de));
        }
        v
    }

    pub fn to_vec(&self) -> Vec<T> {
        self.named().into_iter().map(|(_, v)| v.clone()).collect()
    }
}

/// Parameters of one table column in SI, [`ESTIMATED_PARAMETERS`] order.
fn table_column_si(table: &MountTable, column: usize) -> Vec<f64> {
    let mut p = vec![
        table.k_r_n_per_mm[column] * 1e3,
        table.c_r_n_s_per_m[column],
        table.k_u_n_per_mm[column] * 1e3,
        table.m_ie_kg[column],
        table.c_ie_n_s_per_m[column],
    ];
    if let Some(c_de) = &table.c_de_n_s_per_m {
        p.push(c_de[column]);
    }
    p
}

/// `K(s)` of Eq. (9) (5 parameters) or Eq. (27) (6 parameters) in SI, with its gradient in the
/// parameters ([`ESTIMATED_PARAMETERS`] order).
pub fn model_stiffness(p: &[f64], s: Complex<f64>) -> (Complex<f64>, Vec<Complex<f64>>) {
    let (k_r, c_r, k_u, m, c) = (p[0], p[1], p[2], p[3], p[4]);
    let t = s * s * m + s * c;
    let mut g = vec![Complex::new(0.0, 0.0); p.len()];
    g[0] = Complex::new(1.0, 0.0);
    g[1] = s;
    let fluid = if p.len() == 5 {
        let d = t + k_u;
        let d2 = d * d;
        g[2] = t * t / d2;
        let df_dt = k_u * k_u / d2;
        g[3] = df_dt * s * s;
        g[4] = df_dt * s;
        t * k_u / d
    } else {
        let c_de = p[5];
        let n = t * (k_u * c_de);
        let d = s * s * (m * c_de) + s * (c * c_de + k_u * m) + k_u * (c + c_de);
        let d2 = d * d;
        let quotient = |n_p: Complex<f64>, d_p: Complex<f64>| (n_p * d - n * d_p) / d2;
        g[2] = quotient(t * c_de, s * m + c + c_de);
        g[3] = quotient(s * s * (k_u * c_de), s * s * c_de + s * k_u);
        g[4] = quotient(s * (k_u * c_de), s * c_de + k_u);
        g[5] = quotient(t * k_u, t + k_u);
        n / d
    };
    (k_r + c_r * s + fluid, g)
}

fn s_of(freq_hz: f64) -> Complex<f64> {
    Complex::new(0.0, 2.0 * PI * freq_hz)
}

// ---------------------------------------------------------------------------------------------
// Spectra and their CSV form
// ---------------------------------------------------------------------------------------------

/// One point of a transfer-stiffness spectrum, in table units.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SpectrumPoint {
    pub x_pp_mm: f64,
    pub freq_hz: f64,
    pub re_k_n_per_mm: f64,
    pub im_k_n_per_mm: f64,
    /// Line of the CSV text the point came from (0 for generated points).
    pub line: usize,
}

impl SpectrumPoint {
    pub fn k_n_per_mm(&self) -> Complex<f64> {
        Complex::new(self.re_k_n_per_mm, self.im_k_n_per_mm)
    }

    pub fn abs_k_n_per_mm(&self) -> f64 {
        self.k_n_per_mm().norm()
    }

    /// Loss angle `atan2(Im K, Re K)` in degrees.
    pub fn loss_angle_deg(&self) -> f64 {
        self.im_k_n_per_mm.atan2(self.re_k_n_per_mm).to_degrees()
    }
}

/// Measured (or generated) spectra at several amplitudes.
#[derive(Clone, Debug, PartialEq)]
pub struct Spectra {
    /// Names the source in messages (a file name).
    pub source: String,
    /// The amplitude column's 1-based index and its header as written (for messages).
    pub amplitude_column: (usize, String),
    pub points: Vec<SpectrumPoint>,
}

/// The points at one amplitude, sorted by frequency.
#[derive(Clone, Debug, PartialEq)]
pub struct AmplitudeSpectrum {
    pub x_pp_mm: f64,
    /// Smallest line number among the points (0 for generated spectra).
    pub first_line: usize,
    pub points: Vec<SpectrumPoint>,
}

fn same_value(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * a.abs().max(b.abs())
}

impl Spectra {
    /// The points grouped by amplitude, amplitudes ascending, each sorted by frequency.
    pub fn by_amplitude(&self) -> Vec<AmplitudeSpectrum> {
        let mut sorted = self.points.clone();
        sorted.sort_by(|a, b| a.x_pp_mm.total_cmp(&b.x_pp_mm).then(a.freq_hz.total_cmp(&b.freq_hz)));
        let mut groups: Vec<AmplitudeSpectrum> = Vec::new();
        for p in sorted {
            match groups.last_mut() {
                Some(g) if same_value(g.x_pp_mm, p.x_pp_mm) => {
                    g.first_line = g.first_line.min(p.line);
                    g.points.push(p);
                }
                _ => groups.push(AmplitudeSpectrum { x_pp_mm: p.x_pp_mm, first_line: p.line, points: vec![p] }),
            }
        }
        groups
    }
}

/// What a CSV column holds.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Role {
    Amplitude,
    Frequency,
    AbsK,
    LossAngle,
    ReK,
    ImK,
}

impl Role {
    fn describe(self) -> &'static str {
        match self {
            Role::Amplitude => "amplitude X (mm p-p)",
            Role::Frequency => "frequency (Hz)",
            Role::AbsK => "|K| (N/mm)",
            Role::LossAngle => "loss angle (deg)",
            Role::ReK => "Re K (N/mm)",
            Role::ImK => "Im K (N/mm)",
        }
    }

    /// Names (normalised: lower-case letters and digits, `|k|` as `absk`) and units.
    fn vocabulary(self) -> (&'static [&'static str], &'static [&'static str]) {
        match self {
            Role::Amplitude => (
                &[
                    "x",
                    "xpp",
                    "amplitude",
                    "amplitudepp",
                    "amp",
                    "ampl",
                    "xamplitude",
                    "excitationamplitude",
                    "displacementamplitude",
                    "displacement",
                ],
                &["mm", "mmpp", "ppmm", "pp", "mmpeaktopeak"],
            ),
            Role::Frequency => (&["f", "freq", "frequency"], &["hz"]),
            Role::AbsK => (
                &[
                    "absk",
                    "k",
                    "kabs",
                    "magk",
                    "kmag",
                    "magnitude",
                    "magnitudek",
                    "abs",
                    "dynamicstiffness",
                    "stiffness",
                    "transferstiffness",
                    "modulus",
                ],
                &["nmm", "npermm"],
            ),
            Role::LossAngle => (
                &["lossangle", "loss", "lossanglek", "phase", "phasek", "kphase", "angle", "argk", "delta", "phi"],
                &["deg", "degree", "degrees"],
            ),
            Role::ReK => {
                (&["rek", "re", "real", "realk", "kre", "kreal", "realpart", "storagestiffness"], &["nmm", "npermm"])
            }
            Role::ImK => (
                &[
                    "imk",
                    "im",
                    "imag",
                    "imagk",
                    "kim",
                    "kimag",
                    "imaginary",
                    "imaginaryk",
                    "imagpart",
                    "imaginarypart",
                    "lossstiffness",
                ],
                &["nmm", "npermm"],
            ),
        }
    }

    const ALL: [Role; 6] = [Role::Amplitude, Role::Frequency, Role::AbsK, Role::LossAngle, Role::ReK, Role::ImK];
}

fn normalise(text: &str) -> String {
    text.to_lowercase().replace("|k|", "absk").chars().filter(|c| c.is_ascii_alphanumeric()).collect()
}

enum HeaderMatch {
    Role(Role),
    WrongUnit { role: Role, unit: String },
    Unknown,
}

/// Recognises a header cell: a name (any case, spaces, `_`, `-`) with the unit either in
/// brackets (`frequency (Hz)`) or as a suffix (`freq_hz`, `abs_k_n_per_mm`).
fn match_header(cell: &str) -> HeaderMatch {
    let (name, bracket_unit) = match cell.find(['(', '[']) {
        Some(i) => (&cell[..i], Some(cell[i + 1..].trim_end_matches([')', ']']).trim())),
        None => (cell, None),
    };
    let name = normalise(name);
    for role in Role::ALL {
        let (names, units) = role.vocabulary();
        for base in names {
            let Some(rest) = name.strip_prefix(base) else {
                continue;
            };
            if !(rest.is_empty() || units.contains(&rest)) {
                continue;
            }
            if let Some(unit) = bracket_unit {
                let u = normalise(unit);
                // `°` normalises to nothing; any unit other than the expected ones is refused.
                if !(u.is_empty() || units.contains(&u.as_str())) || (!rest.is_empty() && !u.is_empty() && u != rest) {
                    return HeaderMatch::WrongUnit { role, unit: unit.to_string() };
                }
            }
            return HeaderMatch::Role(role);
        }
    }
    HeaderMatch::Unknown
}

/// Errors of [`Spectra::from_csv_str`]; each names the source, the line and the column.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SpectraError {
    #[error("{source_name}: no header row: the first line that is not a comment (`#`) or blank must name the columns (amplitude, frequency, |K| and loss angle, or Re K and Im K)")]
    NoHeader { source_name: String },
    #[error("{source_name}: line {line}, column {column}: `{text}` looks like data, not a header: the first row must name the columns")]
    HeaderIsData { source_name: String, line: usize, column: usize, text: String },
    #[error("{source_name}: line {line}, column {column} (`{name}`): unknown column; expected amplitude (`x_pp_mm`), frequency (`freq_hz`), and `abs_k_n_per_mm` with `loss_angle_deg` or `re_k_n_per_mm` with `im_k_n_per_mm`")]
    UnknownColumn { source_name: String, line: usize, column: usize, name: String },
    #[error("{source_name}: line {line}, column {column} (`{name}`): unit `{unit}` is not supported for {quantity}: convert the column to {quantity}")]
    WrongUnit { source_name: String, line: usize, column: usize, name: String, unit: String, quantity: &'static str },
    #[error("{source_name}: line {line}, columns {first} and {second} both give the {quantity}: keep one")]
    DuplicateColumn { source_name: String, line: usize, first: usize, second: usize, quantity: &'static str },
    #[error("{source_name}: line {line} (header): no column for the {quantity}")]
    MissingColumn { source_name: String, line: usize, quantity: String },
    #[error("{source_name}: line {line} (header): give either |K| with the loss angle or Re K with Im K, not both")]
    MixedForms { source_name: String, line: usize },
    #[error("{source_name}: line {line}: {got} fields, but the header (line {header_line}) has {expected} columns")]
    FieldCount { source_name: String, line: usize, got: usize, expected: usize, header_line: usize },
    #[error("{source_name}: line {line}, column {column} (`{name}`): `{text}` is not a number")]
    NotANumber { source_name: String, line: usize, column: usize, name: String, text: String },
    #[error("{source_name}: line {line}, column {column} (`{name}`): {value} {why}")]
    NonPhysical { source_name: String, line: usize, column: usize, name: String, value: f64, why: String },
    #[error("{source_name}: lines {first_line} and {line}: X = {x_pp_mm} mm p-p at {freq_hz} Hz is given twice")]
    DuplicatePoint { source_name: String, first_line: usize, line: usize, x_pp_mm: f64, freq_hz: f64 },
    #[error("{source_name}: no data rows after the header (line {header_line})")]
    NoData { source_name: String, header_line: usize },
    #[error("{source_name}: column {column} (`{name}`), lines {first_line}-{last_line}: only one amplitude ({x_pp_mm} mm p-p); the parameters' dependence on X needs spectra at two amplitudes or more")]
    OneAmplitude { source_name: String, column: usize, name: String, first_line: usize, last_line: usize, x_pp_mm: f64 },
}

/// Strips quotes around a field.
fn unquote(field: &str) -> &str {
    let f = field.trim();
    f.strip_prefix('"').and_then(|g| g.strip_suffix('"')).unwrap_or(f).trim()
}

fn split_fields(line: &str, sep: char) -> Vec<&str> {
    let mut fields: Vec<&str> = line.split(sep).map(unquote).collect();
    // Spreadsheets often end rows with a separator.
    while fields.len() > 1 && fields.last() == Some(&"") {
        fields.pop();
    }
    fields
}

fn parse_number(text: &str, sep: char) -> Option<f64> {
    if let Ok(v) = text.parse::<f64>() {
        return Some(v);
    }
    // A decimal comma is unambiguous when the separator is not a comma.
    if sep != ',' && text.matches(',').count() == 1 && !text.contains('.') {
        return text.replace(',', ".").parse::<f64>().ok();
    }
    None
}

impl Spectra {
    /// Reads measured spectra from CSV text; `source_name` names it in messages.
    ///
    /// Layout: `#` starts a comment (whole lines or the rest of a line); blank lines are
    /// skipped; the first other line is the header; fields are separated by the first of tab,
    /// `;`, `,` found in the header; rows may come in any order and an amplitude may miss some
    /// frequencies. Amplitudes are mm peak-to-peak.
    pub fn from_csv_str(text: &str, source_name: &str) -> Result<Spectra, SpectraError> {
        let src = || source_name.to_string();
        let mut rows = text.lines().enumerate().filter_map(|(i, raw)| {
            let raw = if i == 0 { raw.trim_start_matches('\u{feff}') } else { raw };
            let content = raw.split('#').next().unwrap_or("").trim();
            (!content.is_empty()).then_some((i + 1, content))
        });
        let (header_line, header) = rows.next().ok_or(SpectraError::NoHeader { source_name: src() })?;
        let layout = CsvLayout::from_header(source_name, header_line, header)?;
        let mut points: Vec<SpectrumPoint> = Vec::new();
        for (line, content) in rows {
            points.push(layout.point(line, content)?);
        }
        if points.is_empty() {
            return Err(SpectraError::NoData { source_name: src(), header_line });
        }
        let amplitude = layout.amplitude;
        let spectra =
            Spectra { source: src(), amplitude_column: (amplitude + 1, layout.names[amplitude].clone()), points };
        layout.check_amplitudes(&spectra)?;
        Ok(spectra)
    }
}

/// What the header of a spectra CSV file says: the separator, the column names, and which
/// column holds each quantity.
struct CsvLayout<'a> {
    source_name: &'a str,
    header_line: usize,
    sep: char,
    names: Vec<String>,
    amplitude: usize,
    frequency: usize,
    /// The two stiffness columns: Re K and Im K when `cartesian`, else |K| and the loss angle.
    k1: usize,
    k2: usize,
    cartesian: bool,
}

impl<'a> CsvLayout<'a> {
    fn from_header(source_name: &'a str, header_line: usize, header: &str) -> Result<CsvLayout<'a>, SpectraError> {
        let src = || source_name.to_string();
        let sep = ['\t', ';', ','].into_iter().find(|&c| header.contains(c)).unwrap_or(',');
        let names: Vec<String> = split_fields(header, sep).into_iter().map(str::to_string).collect();
        let slots = column_roles(source_name, header_line, sep, &names)?;
        let missing = |role: Role| SpectraError::MissingColumn {
            source_name: src(),
            line: header_line,
            quantity: role.describe().to_string(),
        };
        let amplitude = slots[Role::Amplitude as usize].ok_or_else(|| missing(Role::Amplitude))?;
        let frequency = slots[Role::Frequency as usize].ok_or_else(|| missing(Role::Frequency))?;
        let polar = slots[Role::AbsK as usize].is_some() || slots[Role::LossAngle as usize].is_some();
        let cartesian = slots[Role::ReK as usize].is_some() || slots[Role::ImK as usize].is_some();
        if polar && cartesian {
            return Err(SpectraError::MixedForms { source_name: src(), line: header_line });
        }
        let (first_k, second_k) = if cartesian { (Role::ReK, Role::ImK) } else { (Role::AbsK, Role::LossAngle) };
        if !polar && !cartesian {
            return Err(SpectraError::MissingColumn {
                source_name: src(),
                line: header_line,
                quantity: "stiffness: give |K| (N/mm) with the loss angle (deg), or Re K and Im K (N/mm)".into(),
            });
        }
        let k1 = slots[first_k as usize].ok_or_else(|| missing(first_k))?;
        let k2 = slots[second_k as usize].ok_or_else(|| missing(second_k))?;
        Ok(CsvLayout { source_name, header_line, sep, names, amplitude, frequency, k1, k2, cartesian })
    }

    /// The point of one data row (`content`, from file line `line`), checked.
    fn point(&self, line: usize, content: &str) -> Result<SpectrumPoint, SpectraError> {
        let src = || self.source_name.to_string();
        let (sep, names) = (self.sep, &self.names);
        let fields = split_fields(content, sep);
        if fields.len() != names.len() {
            return Err(SpectraError::FieldCount {
                source_name: src(),
                line,
                got: fields.len(),
                expected: names.len(),
                header_line: self.header_line,
            });
        }
        let value = |i: usize| -> Result<f64, SpectraError> {
            let text = fields[i];
            let v = parse_number(text, sep).ok_or_else(|| SpectraError::NotANumber {
                source_name: src(),
                line,
                column: i + 1,
                name: names[i].clone(),
                text: text.to_string(),
            })?;
            if !v.is_finite() {
                return Err(SpectraError::NonPhysical {
                    source_name: src(),
                    line,
                    column: i + 1,
                    name: names[i].clone(),
                    value: v,
                    why: "is not finite".into(),
                });
            }
            Ok(v)
        };
        let bad = |i: usize, v: f64, why: String| self.non_physical(line, i, v, why);
        let x_pp_mm = value(self.amplitude)?;
        if x_pp_mm <= 0.0 {
            return Err(bad(self.amplitude, x_pp_mm, "mm p-p: an amplitude must be positive".into()));
        }
        let freq_hz = value(self.frequency)?;
        if freq_hz <= 0.0 {
            return Err(bad(self.frequency, freq_hz, "Hz: frequencies must be positive".into()));
        }
        let k = self.stiffness(line, value(self.k1)?, value(self.k2)?)?;
        Ok(SpectrumPoint { x_pp_mm, freq_hz, re_k_n_per_mm: k.re, im_k_n_per_mm: k.im, line })
    }

    fn non_physical(&self, line: usize, i: usize, value: f64, why: String) -> SpectraError {
        SpectraError::NonPhysical {
            source_name: self.source_name.to_string(),
            line,
            column: i + 1,
            name: self.names[i].clone(),
            value,
            why,
        }
    }

    /// The stiffness, N/mm, of the two stiffness fields `a`, `b` of a row, checked to be a
    /// passive mount's.
    fn stiffness(&self, line: usize, a: f64, b: f64) -> Result<Complex<f64>, SpectraError> {
        let bad = |i: usize, v: f64, why: String| self.non_physical(line, i, v, why);
        let (k1, k2) = (self.k1, self.k2);
        let k = if self.cartesian {
            let k = Complex::new(a, b);
            let angle = b.atan2(a).to_degrees();
            if k.norm() == 0.0 {
                return Err(bad(k1, a, format!("N/mm with Im K = {b} N/mm: |K| = 0 is not a stiffness")));
            }
            if angle <= -90.0 || angle >= 180.0 {
                return Err(bad(
                    k1,
                    a,
                    format!("N/mm with Im K = {b} N/mm gives the loss angle {angle:.1} deg, outside (-90, 180) deg: not a passive mount (check the sign convention)"),
                ));
            }
            k
        } else {
            if a <= 0.0 {
                return Err(bad(k1, a, "N/mm: |K| must be positive".into()));
            }
            if b <= -90.0 || b >= 180.0 {
                return Err(bad(k2, b, "deg: the loss angle must lie in (-90, 180) deg (is it in radians?)".into()));
            }
            Complex::from_polar(a, b.to_radians())
        };
        Ok(k)
    }

    /// No frequency twice at one amplitude, and more than one amplitude.
    fn check_amplitudes(&self, spectra: &Spectra) -> Result<(), SpectraError> {
        let src = || self.source_name.to_string();
        let groups = spectra.by_amplitude();
        for g in &groups {
            for w in g.points.windows(2) {
                if same_value(w[0].freq_hz, w[1].freq_hz) {
                    let (first_line, line) = (w[0].line.min(w[1].line), w[0].line.max(w[1].line));
                    return Err(SpectraError::DuplicatePoint {
                        source_name: src(),
                        first_line,
                        line,
                        x_pp_mm: g.x_pp_mm,
                        freq_hz: w[0].freq_hz,
                    });
                }
            }
        }
        if groups.len() == 1 {
            let lines = spectra.points.iter().map(|p| p.line);
            return Err(SpectraError::OneAmplitude {
                source_name: src(),
                column: self.amplitude + 1,
                name: self.names[self.amplitude].clone(),
                first_line: lines.clone().min().unwrap(),
                last_line: lines.max().unwrap(),
                x_pp_mm: groups[0].x_pp_mm,
            });
        }
        Ok(())
    }
}

/// The column of each quantity ([`Role`]) named in the header, rejecting unknown names, wrong
/// units and a quantity given twice.
fn column_roles(
    source_name: &str,
    header_line: usize,
    sep: char,
    names: &[String],
) -> Result<[Option<usize>; 6], SpectraError> {
    let src = || source_name.to_string();
    let mut slots: [Option<usize>; 6] = [None; 6];
    for (i, name) in names.iter().enumerate() {
        let column = i + 1;
        let role = match match_header(name) {
            HeaderMatch::Role(role) => role,
            HeaderMatch::WrongUnit { role, unit } => {
                return Err(SpectraError::WrongUnit {
                    source_name: src(),
                    line: header_line,
                    column,
                    name: name.clone(),
                    unit,
                    quantity: role.describe(),
                })
            }
            HeaderMatch::Unknown => {
                if parse_number(name, sep).is_some() {
                    return Err(SpectraError::HeaderIsData {
                        source_name: src(),
                        line: header_line,
                        column,
                        text: name.clone(),
                    });
                }
                return Err(SpectraError::UnknownColumn {
                    source_name: src(),
                    line: header_line,
                    column,
                    name: name.clone(),
                });
            }
        };
        let slot = &mut slots[role as usize];
        if let Some(first) = *slot {
            return Err(SpectraError::DuplicateColumn {
                source_name: src(),
                line: header_line,
                first: first + 1,
                second: column,
                quantity: role.describe(),
            });
        }
        *slot = Some(i);
    }
    Ok(slots)
}

/// Which stiffness columns a CSV file gets.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CsvForm {
    /// `abs_k_n_per_mm, loss_angle_deg`
    MagnitudeLossAngle,
    /// `re_k_n_per_mm, im_k_n_per_mm`
    RealImaginary,
}

/// Writes spectra as CSV text that [`Spectra::from_csv_str`] reads: `comments` become `# `
/// lines on top; `decimals` rounds the stiffness and angle columns (`None`: every digit, so that
/// the text reads back to the same numbers).
pub fn spectra_to_csv(points: &[SpectrumPoint], form: CsvForm, decimals: Option<usize>, comments: &[String]) -> String {
    let mut out = String::new();
    for c in comments {
        out.push_str(if c.is_empty() { "#" } else { "# " });
        out.push_str(c);
        out.push('\n');
    }
    out.push_str(match form {
        CsvForm::MagnitudeLossAngle => "x_pp_mm,freq_hz,abs_k_n_per_mm,loss_angle_deg\n",
        CsvForm::RealImaginary => "x_pp_mm,freq_hz,re_k_n_per_mm,im_k_n_per_mm\n",
    });
    let fmt = |v: f64| match decimals {
        Some(d) => format!("{v:.d$}"),
        None => format!("{v}"),
    };
    for p in points {
        let (a, b) = match form {
            CsvForm::MagnitudeLossAngle => (p.abs_k_n_per_mm(), p.loss_angle_deg()),
            CsvForm::RealImaginary => (p.re_k_n_per_mm, p.im_k_n_per_mm),
        };
        out.push_str(&format!("{},{},{},{}\n", p.x_pp_mm, p.freq_hz, fmt(a), fmt(b)));
    }
    out
}

// ---------------------------------------------------------------------------------------------
// Synthetic spectra
// ---------------------------------------------------------------------------------------------

/// splitmix64 (Steele, Lea, Flood 2014): a small, seeded, portable generator, so that generated
/// data are the same on every machine and need no `rand` crate.
#[derive(Clone, Debug)]
pub struct SplitMix64 {
    state: u64,
}

impl SplitMix64 {
    pub fn new(seed: u64) -> Self {
        SplitMix64 { state: seed }
    }

    pub fn next_u64(&mut self) -> u64 {
        self.state = self.state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in (0, 1]: the top 53 bits, plus one, over 2^53.
    pub fn next_f64(&mut self) -> f64 {
        ((self.next_u64() >> 11) + 1) as f64 / (1u64 << 53) as f64
    }

    /// Two independent standard normals by Box-Muller from two uniforms `u1, u2`:
    /// `sqrt(-2 ln u1) (cos 2 pi u2, sin 2 pi u2)`.
    pub fn normal_pair(&mut self) -> (f64, f64) {
        let u1 = self.next_f64();
        let u2 = self.next_f64();
        let r = (-2.0 * u1.ln()).sqrt();
        (r * (2.0 * PI * u2).cos(), r * (2.0 * PI * u2).sin())
    }
}

/// Noise on generated spectra: `K_noisy = K (1 + relative (n1 + i n2))` with `n1, n2`
/// independent standard normals, one [`SplitMix64::normal_pair`] per point in output order.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NoiseModel {
    pub relative: f64,
    pub seed: u64,
}

impl NoiseModel {
    pub fn none() -> Self {
        NoiseModel { relative: 0.0, seed: 0 }
    }
}

/// Spectra of the model a table describes, each column with its own parameters (Eq. 9, or
/// Eq. 27 for a free-decoupler table), at `freqs_hz` for every amplitude of the table, rows
/// ordered by table column then by the given frequencies.
pub fn synthetic_spectra(table: &MountTable, freqs_hz: &[f64], noise: NoiseModel, source: &str) -> Spectra {
    let mut rng = SplitMix64::new(noise.seed);
    let mut points = Vec::with_capacity(table.x_pp_mm.len() * freqs_hz.len());
    for (column, &x_pp_mm) in table.x_pp_mm.iter().enumerate() {
        let p = table_column_si(table, column);
        for &freq_hz in freqs_hz {
            let (k_si, _) = model_stiffness(&p, s_of(freq_hz));
            let (n1, n2) = rng.normal_pair();
            let k = k_si * 1e-3 * Complex::new(1.0 + noise.relative * n1, noise.relative * n2);
            points.push(SpectrumPoint { x_pp_mm, freq_hz, re_k_n_per_mm: k.re, im_k_n_per_mm: k.im, line: 0 });
        }
    }
    Spectra { source: source.to_string(), amplitude_column: (1, "x_pp_mm".into()), points }
}

/// Frequencies of the shipped synthetic spectra: 0.5 Hz, then 1 to 50 Hz in 1 Hz steps.
pub fn paper_synthetic_frequencies_hz() -> Vec<f64> {
    std::iter::once(0.5).chain((1..=50).map(f64::from)).collect()
}

/// Seed and noise of `data/synthetic_spectra_inertia_track.csv`.
pub const PAPER_SYNTHETIC_NOISE: NoiseModel = NoiseModel { relative: 0.01, seed: 20_240_611 };

/// The exact text of `data/synthetic_spectra_inertia_track.csv`: Table 1, every amplitude,
/// [`paper_synthetic_frequencies_hz`], [`PAPER_SYNTHETIC_NOISE`], `|K|` and loss angle.
pub fn paper_synthetic_spectra_csv() -> String {
    let table = crate::model::table::paper_table(MountKind::InertiaTrack);
    let freqs = paper_synthetic_frequencies_hz();
    let noise = PAPER_SYNTHETIC_NOISE;
    let spectra = synthetic_spectra(&table, &freqs, noise, "synthetic");
    let comments = vec![
        "Synthetic transfer-stiffness spectra K(w, X) of the inertia-track mount (NOT measurements),".to_string(),
        "made by mountfrf::estimate::paper_synthetic_spectra_csv to exercise `mountfrf estimate`.".into(),
        "Source: Table 1 of Lee & Singh (data/inertia_track.toml), Eq. (9) with each column's own".into(),
        "  k_r, c_r, k_u, c_ie, m_ie (not the averages, not the polynomial fits), X = 0.3 ... 3.0 mm p-p.".into(),
        "Frequencies: 0.5 Hz, then 1 Hz to 50 Hz in 1 Hz steps (51 per amplitude).".into(),
        format!("Noise: K_noisy = K (1 + {} (n1 + i n2)) with n1 = sqrt(-2 ln u1) cos(2 pi u2),", noise.relative),
        "  n2 = sqrt(-2 ln u1) sin(2 pi u2) (Box-Muller); u1, u2 two successive splitmix64 draws, each".into(),
        format!("  ((bits >> 11) + 1) / 2^53; seed {}; one pair per row, in row order.", noise.seed),
        "Columns: X (mm p-p), frequency (Hz), |K| (N/mm, 4 decimals), loss angle atan2(Im K, Re K)".into(),
        "  (deg, 4 decimals). Regenerate: MOUNTFRF_REGENERATE=1 cargo test --release --test estimate".into(),
    ];
    spectra_to_csv(&spectra.points, CsvForm::MagnitudeLossAngle, Some(4), &comments)
}

// ---------------------------------------------------------------------------------------------
// Levenberg-Marquardt in log-parameters
// ---------------------------------------------------------------------------------------------

struct Measured {
    s: Complex<f64>,
    /// SI (N/m).
    k: Complex<f64>,
    weight: f64,
}

/// Relative residuals (real and imaginary parts interleaved) and, if asked, their Jacobian in
/// `theta = ln p`.
fn residuals(data: &[Measured], p: &[f64], jacobian: bool) -> (DVector<f64>, Option<DMatrix<f64>>) {
    let n = data.len();
    let mut r = DVector::zeros(2 * n);
    let mut j = jacobian.then(|| DMatrix::zeros(2 * n, p.len()));
    for (row, m) in data.iter().enumerate() {
        let (k, g) = model_stiffness(p, m.s);
        let e = (k - m.k) * m.weight;
        r[2 * row] = e.re;
        r[2 * row + 1] = e.im;
        if let Some(j) = j.as_mut() {
            for (i, gi) in g.iter().enumerate() {
                let d = gi * (m.weight * p[i]);
                j[(2 * row, i)] = d.re;
                j[(2 * row + 1, i)] = d.im;
            }
        }
    }
    (r, j)
}

struct LmRun {
    p: Vec<f64>,
    /// Sum of squared relative residuals.
    cost: f64,
    iterations: usize,
    converged: bool,
}

const LM_MAX_ITERATIONS: usize = 400;

fn levenberg_marquardt(data: &[Measured], start: &[f64]) -> LmRun {
    let np = start.len();
    let mut p = start.to_vec();
    let (mut r, mut j) = residuals(data, &p, true);
    let mut cost = r.norm_squared();
    if !cost.is_finite() {
        return LmRun { p, cost: f64::INFINITY, iterations: 0, converged: false };
    }
    let mut lambda = 1e-3;
    let mut iterations = 0;
    let mut converged = false;
    while iterations < LM_MAX_ITERATIONS && !converged {
        iterations += 1;
        let jm = j.as_ref().unwrap();
        let a = jm.transpose() * jm;
        let g = jm.transpose() * &r;
        let max_diag = (0..np).map(|i| a[(i, i)]).fold(0.0, f64::max).max(f64::MIN_POSITIVE);
        let mut accepted = false;
        while lambda < 1e16 {
            let mut aug = a.clone();
            for i in 0..np {
                aug[(i, i)] += lambda * a[(i, i)].max(1e-12 * max_diag);
            }
            let Some(chol) = aug.cholesky() else {
                lambda *= 10.0;
                continue;
            };
            let mut delta = chol.solve(&(-&g));
            // Steps of more than e^2 in any parameter are cut back: trust the model locally only.
            let biggest = delta.amax();
            if biggest > 2.0 {
                delta *= 2.0 / biggest;
            }
            let p_new: Vec<f64> = p.iter().zip(delta.iter()).map(|(pi, di)| pi * di.exp()).collect();
            let (r_new, _) = residuals(data, &p_new, false);
            let cost_new = r_new.norm_squared();
            if cost_new.is_finite() && cost_new < cost {
                let decrease = (cost - cost_new) / cost;
                p = p_new;
                cost = cost_new;
                (r, j) = residuals(data, &p, true);
                lambda = (lambda / 3.0).max(1e-12);
                accepted = true;
                converged = decrease < 1e-12 || delta.amax() < 1e-10 || cost < 1e-28;
                break;
            }
            lambda *= 4.0;
        }
        if !accepted {
            // No descent at any damping: a minimum to working precision.
            converged = true;
        }
    }
    LmRun { p, cost, iterations, converged }
}

/// Start values read off the data (SI): `k_r` from the lowest frequency (`K(0) = k_r`), `k_u`
/// from the rise to the highest (`K(inf) = k_r + k_u + c_r s`), `c_r` from `Im K / w` at the
/// highest, `m_ie` from the frequency of the largest fluid loss (`w_n^2 = k_u / m_ie`) and `c_ie`
/// from its height (`k_u^2 / (c_ie w_n)`).
fn data_start(data: &[Measured]) -> [f64; 5] {
    let lo = &data[0];
    let hi = &data[data.len() - 1];
    let k_r = if lo.k.re > 0.0 { lo.k.re } else { lo.k.norm() };
    let k_u = if hi.k.re - k_r > 0.05 * k_r { hi.k.re - k_r } else { k_r };
    let w_hi = hi.s.im;
    let c_r = if hi.k.im > 0.0 { (0.3 * hi.k.im / w_hi).max(1e-4 * k_r / w_hi) } else { 1e-3 * k_r / w_hi };
    let fluid_loss = |m: &Measured| m.k.im - c_r * m.s.im;
    let peak = data.iter().max_by(|a, b| fluid_loss(a).total_cmp(&fluid_loss(b))).unwrap();
    let w_n = peak.s.im;
    let m_ie = k_u / (w_n * w_n);
    let height = fluid_loss(peak);
    let c_ie = if height > 0.0 { k_u * k_u / (w_n * height) } else { k_u / w_n };
    [k_r, c_r, k_u, m_ie, c_ie]
}

struct AmplitudeFit {
    p: Vec<f64>,
    cost: f64,
    iterations: usize,
    converged: bool,
    starts: usize,
}

fn best_of(data: &[Measured], starts: &[Vec<f64>]) -> AmplitudeFit {
    let mut best: Option<LmRun> = None;
    let mut iterations = 0;
    for start in starts {
        let run = levenberg_marquardt(data, start);
        iterations += run.iterations;
        if best.as_ref().is_none_or(|b| run.cost < b.cost) {
            best = Some(run);
        }
    }
    let best = best.expect("at least one start");
    AmplitudeFit { p: best.p, cost: best.cost, iterations, converged: best.converged, starts: starts.len() }
}

fn fit_one_amplitude(kind: MountKind, data: &[Measured]) -> AmplitudeFit {
    let base = data_start(data);
    let mut starts = Vec::new();
    for fk in [0.6, 1.0, 1.6] {
        for fm in [0.4, 1.0, 2.5] {
            for fc in [0.3, 1.0, 3.0] {
                starts.push(vec![base[0], base[1], base[2] * fk, base[3] * fm * fk, base[4] * fc]);
            }
        }
    }
    let it = best_of(data, &starts);
    match kind {
        MountKind::InertiaTrack => it,
        MountKind::FreeDecoupler => {
            // Eq. (27) tends to Eq. (9) as c_de -> infinity: start from the Eq. (9) fit with a
            // range of decoupler dampings, and from the data's own start values.
            let mut fd_starts = Vec::new();
            for f_de in [1.0, 3.0, 10.0, 30.0, 100.0] {
                let mut s = it.p.clone();
                s.push(it.p[4] * f_de);
                fd_starts.push(s);
                let mut s = base.to_vec();
                s.push(base[4] * f_de);
                fd_starts.push(s);
                for fm in [0.4, 2.5] {
                    let mut s = base.to_vec();
                    s[3] *= fm;
                    s.push(base[4] * f_de);
                    fd_starts.push(s);
                }
            }
            let mut fd = best_of(data, &fd_starts);
            fd.iterations += it.iterations;
            fd.starts += it.starts;
            fd
        }
    }
}

/// Two-sided 95 % quantile of Student's t with `dof` degrees of freedom (Cornish-Fisher
/// expansion about the normal quantile; within 0.1 % for dof >= 5).
fn t95(dof: usize) -> f64 {
    let z: f64 = 1.959_963_984_540_054;
    let v = dof.max(1) as f64;
    z + (z.powi(3) + z) / (4.0 * v)
        + (5.0 * z.powi(5) + 16.0 * z.powi(3) + 3.0 * z) / (96.0 * v * v)
        + (3.0 * z.powi(7) + 19.0 * z.powi(5) + 17.0 * z.powi(3) - 15.0 * z) / (384.0 * v.powi(3))
}

// ---------------------------------------------------------------------------------------------
// The estimate
// ---------------------------------------------------------------------------------------------

/// The fit at one amplitude, in table units (N/mm, N s/m, kg).
#[derive(Clone, Debug, Serialize)]
pub struct AmplitudeEstimate {
    pub x_pp_mm: f64,
    /// Number of (complex) points fitted.
    pub points: usize,
    #[serde(flatten)]
    pub values: ParamSet<f64>,
    /// Standard errors from `s^2 (J^T J)^-1` at the optimum (`None` if `J` is singular).
    pub std_error: ParamSet<Option<f64>>,
    /// 95 % intervals `[low, high]`, symmetric in `ln p` (so both ends are positive).
    pub ci95: ParamSet<Option<[f64; 2]>>,
    /// `sqrt(mean |K_model - K_measured|^2 / |K_measured|^2)`.
    pub rms_relative_residual: f64,
    pub max_relative_residual: f64,
    /// Lag-1 correlation of the complex residuals over frequency: near 0 for noise, near 1 where
    /// the model misses the spectrum's shape.
    pub residual_correlation: f64,
    /// Levenberg-Marquardt iterations over all starts, the number of starts, and whether the
    /// best start converged.
    pub iterations: usize,
    pub starts: usize,
    pub converged: bool,
}

/// A parameter's polynomial in `X` (mm p-p), in the parameter's table unit.
#[derive(Clone, Debug, Serialize)]
pub struct PolynomialFitSummary {
    pub unit: &'static str,
    /// `a_0, a_1, ...`, lowest power first (as in Table 2).
    pub coefficients: Vec<f64>,
    /// Correlation coefficient as in Tables 2 and 4.
    pub r: f64,
    pub rms_residual: f64,
}

/// Everything [`estimate`] finds; its JSON is the summary a script reads.
#[derive(Clone, Debug, Serialize)]
pub struct Estimate {
    pub mount: MountKind,
    pub source: String,
    pub order: usize,
    pub units: ParamSet<&'static str>,
    pub amplitudes: Vec<AmplitudeEstimate>,
    pub polynomial_fits: ParamSet<PolynomialFitSummary>,
    pub warnings: Vec<String>,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum EstimateError {
    #[error("{source_name}: line {line}, column {column} (`{name}`): X = {x_pp_mm} mm p-p has {points} points, but the {mount} model has {parameters} parameters: give at least {parameters} frequencies at each amplitude")]
    TooFewPoints {
        source_name: String,
        line: usize,
        column: usize,
        name: String,
        x_pp_mm: f64,
        points: usize,
        mount: &'static str,
        parameters: usize,
    },
    #[error("polynomial order must be at least 1 (got 0)")]
    OrderZero,
    #[error("{source_name}: a polynomial of order {order} in X needs at least {} amplitudes, the spectra have {amplitudes}: lower the order to at most {}", order + 1, amplitudes.saturating_sub(1))]
    OrderTooHigh { source_name: String, order: usize, amplitudes: usize },
    #[error("{source_name}: fitting `{parameter}` as a polynomial of order {order} in X: {error}")]
    Polynomial { source_name: String, parameter: &'static str, order: usize, error: FitError },
}

/// Fits the quasi-linear model of `kind` at every amplitude of `spectra`, then each parameter
/// as a polynomial of order `order` in `X`.
pub fn estimate(spectra: &Spectra, kind: MountKind, order: usize) -> Result<Estimate, EstimateError> {
    if order == 0 {
        return Err(EstimateError::OrderZero);
    }
    let np = parameter_count(kind);
    let groups = spectra.by_amplitude();
    check_estimable(spectra, &groups, kind, order)?;
    let names = &ESTIMATED_PARAMETERS[..np];
    let mut warnings = Vec::new();
    let amplitudes: Vec<AmplitudeEstimate> =
        groups.iter().map(|g| estimate_amplitude(kind, g, names, &mut warnings)).collect();
    let fits = polynomial_fits(spectra, &amplitudes, names, order, &mut warnings)?;
    let units = ParamSet::from_vec(names.iter().map(|n| table_unit(n).0).collect());
    Ok(Estimate {
        mount: kind,
        source: spectra.source.clone(),
        order,
        units,
        amplitudes,
        polynomial_fits: ParamSet::from_vec(fits),
        warnings,
    })
}

/// Enough points at every amplitude for the parameters of `kind`, and enough amplitudes for a
/// polynomial of order `order`.
fn check_estimable(
    spectra: &Spectra,
    groups: &[AmplitudeSpectrum],
    kind: MountKind,
    order: usize,
) -> Result<(), EstimateError> {
    let np = parameter_count(kind);
    for g in groups {
        if g.points.len() < np {
            return Err(EstimateError::TooFewPoints {
                source_name: spectra.source.clone(),
                line: g.first_line,
                column: spectra.amplitude_column.0,
                name: spectra.amplitude_column.1.clone(),
                x_pp_mm: g.x_pp_mm,
                points: g.points.len(),
                mount: kind.label(),
                parameters: np,
            });
        }
    }
    if groups.len() < order + 1 {
        return Err(EstimateError::OrderTooHigh {
            source_name: spectra.source.clone(),
            order,
            amplitudes: groups.len(),
        });
    }
    Ok(())
}

/// A parameter value in table units (`i`th of `names`) from SI.
fn to_table_units(names: &[&'static str], i: usize, v: f64) -> f64 {
    v / table_unit(names[i]).1
}

/// The fit at one amplitude with its uncertainties; what looks doubtful goes to `warnings`.
fn estimate_amplitude(
    kind: MountKind,
    g: &AmplitudeSpectrum,
    names: &[&'static str],
    warnings: &mut Vec<String>,
) -> AmplitudeEstimate {
    let np = names.len();
    let data: Vec<Measured> = g
        .points
        .iter()
        .map(|p| {
            let k = p.k_n_per_mm() * 1e3;
            Measured { s: s_of(p.freq_hz), k, weight: 1.0 / k.norm() }
        })
        .collect();
    let fit = fit_one_amplitude(kind, &data);
    let (r, j) = residuals(&data, &fit.p, true);
    let j = j.unwrap();
    let rel: Vec<f64> = (0..data.len()).map(|i| r[2 * i].hypot(r[2 * i + 1])).collect();
    let rms = (rel.iter().map(|e| e * e).sum::<f64>() / rel.len() as f64).sqrt();
    let max = rel.iter().cloned().fold(0.0, f64::max);
    let dof = 2 * data.len() - np;
    let (std_error, ci95) = uncertainties(&fit, &j, dof, g.x_pp_mm, names, warnings);
    if !fit.converged {
        warnings.push(format!(
            "X = {} mm p-p: Levenberg-Marquardt stopped after {} iterations without converging",
            g.x_pp_mm, fit.iterations
        ));
    }
    let correlation = residual_correlation(&r, data.len());
    if rms > 1e-6 && correlation > 0.5 {
        warnings.push(format!(
            "X = {} mm p-p: the residuals follow a pattern over frequency (lag-1 correlation {:.2}, rms {:.2} %): the {} model does not describe these data; check the mount type",
            g.x_pp_mm,
            correlation,
            100.0 * rms,
            kind.label()
        ));
    } else if rms > 0.15 {
        warnings.push(format!("X = {} mm p-p: the fit misses the data by {:.1} % rms", g.x_pp_mm, 100.0 * rms));
    }
    AmplitudeEstimate {
        x_pp_mm: g.x_pp_mm,
        points: data.len(),
        values: ParamSet::from_vec((0..np).map(|i| to_table_units(names, i, fit.p[i])).collect()),
        std_error: ParamSet::from_vec(std_error),
        ci95: ParamSet::from_vec(ci95),
        rms_relative_residual: rms,
        max_relative_residual: max,
        residual_correlation: correlation,
        iterations: fit.iterations,
        starts: fit.starts,
        converged: fit.converged,
    }
}

/// Standard errors and 95 % intervals, table units, of the parameters (`names`) of a fit at
/// amplitude `x_pp_mm` with Jacobian `j` and `dof` degrees of freedom; the parameters the data
/// barely determine go to `warnings`.
fn uncertainties(
    fit: &AmplitudeFit,
    j: &DMatrix<f64>,
    dof: usize,
    x_pp_mm: f64,
    names: &[&'static str],
    warnings: &mut Vec<String>,
) -> (Vec<Option<f64>>, Vec<Option<[f64; 2]>>) {
    let s2 = fit.cost / dof as f64;
    let cov = (j.transpose() * j).try_inverse();
    let t = t95(dof);
    let mut std_error = Vec::new();
    let mut ci95 = Vec::new();
    for i in 0..names.len() {
        let value = to_table_units(names, i, fit.p[i]);
        let sigma_ln = cov.as_ref().map(|c| (s2 * c[(i, i)]).sqrt()).filter(|s| s.is_finite());
        std_error.push(sigma_ln.map(|s| value * s));
        ci95.push(sigma_ln.map(|s| [value * (-t * s).exp(), value * (t * s).exp()]));
        if let Some(s) = sigma_ln {
            if s > 0.25 {
                warnings.push(format!(
                    "X = {} mm p-p: `{}` is poorly determined by the data (standard error {:.0} % of the value)",
                    x_pp_mm,
                    names[i],
                    100.0 * s
                ));
            }
        } else {
            warnings.push(format!(
                "X = {} mm p-p: `{}` has no standard error (the Jacobian is singular at the optimum)",
                x_pp_mm, names[i]
            ));
        }
    }
    (std_error, ci95)
}

/// The lag-1 correlation of the complex residuals `r` (re, im interleaved) of `n` points over
/// frequency. Noise leaves neighbouring residuals uncorrelated (about +-0.14 for 51 points); a
/// model that misses the spectrum's shape leaves long runs of one sign.
fn residual_correlation(r: &DVector<f64>, n: usize) -> f64 {
    let e: Vec<Complex<f64>> = (0..n).map(|i| Complex::new(r[2 * i], r[2 * i + 1])).collect();
    let power: f64 = e.iter().map(|v| v.norm_sqr()).sum();
    let lag1: f64 = e.windows(2).map(|w| (w[0] * w[1].conj()).re).sum();
    if power > 0.0 {
        lag1 / power
    } else {
        0.0
    }
}

/// Each parameter (`names`) over the amplitudes as a polynomial of order `order` in `X`; a
/// polynomial that turns non-positive where a sweep may use it goes to `warnings`.
fn polynomial_fits(
    spectra: &Spectra,
    amplitudes: &[AmplitudeEstimate],
    names: &[&'static str],
    order: usize,
    warnings: &mut Vec<String>,
) -> Result<Vec<PolynomialFitSummary>, EstimateError> {
    let x: Vec<f64> = amplitudes.iter().map(|a| a.x_pp_mm).collect();
    let (lo, hi) = (x[0], x[x.len() - 1]);
    let hi_ext = 1.2 * hi;
    let mut fits = Vec::new();
    for (i, &name) in names.iter().enumerate() {
        let y: Vec<f64> = amplitudes.iter().map(|a| a.values.to_vec()[i]).collect();
        let fit = polyfit(&x, &y, order).map_err(|error| EstimateError::Polynomial {
            source_name: spectra.source.clone(),
            parameter: name,
            order,
            error,
        })?;
        let unit = table_unit(name).0;
        let p = &fit.poly;
        let range = format!("{lo}-{hi} mm p-p");
        if let Some(at) = p.first_nonpositive(lo, hi) {
            warnings.push(format!(
                "`{name}(X)` of order {order} is non-positive at X = {at:.3} mm p-p, inside the data range {range}: use a lower order"
            ));
        } else if let Some(at) = p.first_nonpositive(lo, 0.0) {
            warnings.push(format!(
                "`{name}(X)` of order {order} is non-positive at X = {at:.3} mm p-p (the largest such X below the data range {range}), which small responses reach: use a lower order or keep amplitudes above it"
            ));
        } else if let Some(at) = p.first_nonpositive(hi, hi_ext) {
            warnings.push(format!(
                "`{name}(X)` of order {order} is non-positive at X = {at:.3} mm p-p, within 20 % beyond the data range {range}: do not extrapolate"
            ));
        }
        fits.push(PolynomialFitSummary {
            unit,
            coefficients: fit.poly.coeffs.clone(),
            r: fit.r,
            rms_residual: fit.rms_residual,
        });
    }
    Ok(fits)
}

impl Estimate {
    /// The per-amplitude estimates as a parameter table (the format of Tables 1 and 3).
    pub fn to_table(&self) -> MountTable {
        let col = |f: &dyn Fn(&ParamSet<f64>) -> f64| self.amplitudes.iter().map(|a| f(&a.values)).collect::<Vec<_>>();
        MountTable {
            mount: self.mount,
            source: Some(format!(
                "estimated by mountfrf from {} (Eq. {} fitted per amplitude)",
                self.source,
                if self.mount == MountKind::InertiaTrack { 9 } else { 27 }
            )),
            x_pp_mm: self.amplitudes.iter().map(|a| a.x_pp_mm).collect(),
            k_r_n_per_mm: col(&|v| v.k_r),
            c_r_n_s_per_m: col(&|v| v.c_r),
            k_u_n_per_mm: col(&|v| v.k_u),
            c_ie_n_s_per_m: col(&|v| v.c_ie),
            m_ie_kg: col(&|v| v.m_ie),
            c_de_n_s_per_m: (self.mount == MountKind::FreeDecoupler)
                .then(|| self.amplitudes.iter().map(|a| a.values.c_de.unwrap()).collect()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::mount::QuasiLinearMount;
    use crate::model::table::paper_table;

    #[test]
    fn gradient_matches_finite_differences() {
        for kind in [MountKind::InertiaTrack, MountKind::FreeDecoupler] {
            let table = paper_table(kind);
            let p = table_column_si(&table, 1);
            for f in [0.5, 8.0, 20.0, 47.0] {
                let s = s_of(f);
                let (k, g) = model_stiffness(&p, s);
                for i in 0..p.len() {
                    let h = 1e-6 * p[i];
                    let mut pp = p.clone();
                    pp[i] += h;
                    let mut pm = p.clone();
                    pm[i] -= h;
                    let fd = (model_stiffness(&pp, s).0 - model_stiffness(&pm, s).0) / (2.0 * h);
                    // Relative to |K| times the parameter: the sensitivity that matters.
                    let err = (fd - g[i]).norm() * p[i] / k.norm();
                    assert!(err < 1e-7, "{kind:?} f={f} {}: {} vs {}", ESTIMATED_PARAMETERS[i], fd, g[i]);
                }
            }
        }
    }

    #[test]
    fn model_equals_the_mount_module() {
        // A two-column table with equal parameters gives exact constant polynomials.
        for kind in [MountKind::InertiaTrack, MountKind::FreeDecoupler] {
            let paper = paper_table(kind);
            let c = 2;
            let two = |v: &Vec<f64>| vec![v[c], v[c]];
            let table = MountTable {
                mount: kind,
                source: None,
                x_pp_mm: vec![1.0, 2.0],
                k_r_n_per_mm: two(&paper.k_r_n_per_mm),
                c_r_n_s_per_m: two(&paper.c_r_n_s_per_m),
                k_u_n_per_mm: two(&paper.k_u_n_per_mm),
                c_ie_n_s_per_m: two(&paper.c_ie_n_s_per_m),
                m_ie_kg: two(&paper.m_ie_kg),
                c_de_n_s_per_m: paper.c_de_n_s_per_m.as_ref().map(two),
            };
            let mount = QuasiLinearMount::from_table(&table, 1, "t").unwrap();
            let p = table_column_si(&paper, c);
            for f in [0.5, 5.0, 19.0, 50.0] {
                let a = model_stiffness(&p, s_of(f)).0;
                let b = mount.stiffness(s_of(f), 1.5e-3);
                assert!((a - b).norm() < 1e-9 * b.norm(), "{kind:?} {f} Hz: {a} vs {b}");
            }
        }
    }

    #[test]
    fn splitmix_is_the_reference_sequence_and_normals_are_standard() {
        // First outputs of splitmix64 seeded with 0 (Vigna's reference implementation).
        let mut rng = SplitMix64::new(0);
        assert_eq!(rng.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(rng.next_u64(), 0x6E78_9E6A_A1B9_65F4);
        let mut rng = SplitMix64::new(7);
        let n = 20_000;
        let (mut sum, mut sum2) = (0.0, 0.0);
        for _ in 0..n / 2 {
            let (a, b) = rng.normal_pair();
            sum += a + b;
            sum2 += a * a + b * b;
        }
        let mean = sum / n as f64;
        let var = sum2 / n as f64 - mean * mean;
        assert!(mean.abs() < 0.03 && (var - 1.0).abs() < 0.04, "mean {mean}, var {var}");
    }

    #[test]
    fn header_variants_are_recognised() {
        let cases = [
            ("x_pp_mm", Role::Amplitude),
            ("X (mm p-p)", Role::Amplitude),
            ("amplitude_mm", Role::Amplitude),
            ("Amplitude [mm]", Role::Amplitude),
            ("freq_hz", Role::Frequency),
            ("frequency (Hz)", Role::Frequency),
            ("f", Role::Frequency),
            ("abs_k_n_per_mm", Role::AbsK),
            ("|K| (N/mm)", Role::AbsK),
            ("loss_angle_deg", Role::LossAngle),
            ("phase (deg)", Role::LossAngle),
            ("Loss Angle (°)", Role::LossAngle),
            ("re_k_n_per_mm", Role::ReK),
            ("Re K", Role::ReK),
            ("im_k_n_per_mm", Role::ImK),
            ("Im K (N/mm)", Role::ImK),
        ];
        for (cell, role) in cases {
            match match_header(cell) {
                HeaderMatch::Role(r) => assert_eq!(r, role, "{cell}"),
                _ => panic!("`{cell}` not recognised"),
            }
        }
        assert!(matches!(match_header("|K| (N/m)"), HeaderMatch::WrongUnit { .. }));
        assert!(matches!(match_header("phase (rad)"), HeaderMatch::WrongUnit { .. }));
        assert!(matches!(match_header("temperature"), HeaderMatch::Unknown));
    }

    #[test]
    fn one_amplitude_is_exact_from_noise_free_data_and_from_a_poor_start() {
        let table = paper_table(MountKind::InertiaTrack);
        let p_true = table_column_si(&table, 3);
        let data: Vec<Measured> = paper_synthetic_frequencies_hz()
            .iter()
            .map(|&f| {
                let k = model_stiffness(&p_true, s_of(f)).0;
                Measured { s: s_of(f), k, weight: 1.0 / k.norm() }
            })
            .collect();
        // A single LM run from a start a factor 3 off in every fluid parameter.
        let start: Vec<f64> = p_true.iter().enumerate().map(|(i, v)| if i >= 2 { v * 3.0 } else { v * 0.7 }).collect();
        let run = levenberg_marquardt(&data, &start);
        assert!(run.converged, "{} iterations", run.iterations);
        for (a, b) in run.p.iter().zip(&p_true) {
            assert!((a / b - 1.0).abs() < 1e-8, "{a} vs {b}");
        }
    }

    #[test]
    fn t_quantile_is_close_to_tables() {
        // Student t, two-sided 95 %: dof 10 -> 2.228, 30 -> 2.042, 100 -> 1.984.
        assert!((t95(10) - 2.228).abs() < 2e-3, "{}", t95(10));
        assert!((t95(30) - 2.042).abs() < 1e-3);
        assert!((t95(100) - 1.984).abs() < 1e-3);
    }
}

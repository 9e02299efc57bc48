//! Measured spectra: the points, grouped by amplitude, read from CSV (tolerant of layout, strict
//! about content, every error naming line and column) and written back.

use super::*;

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
pub(super) enum Role {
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

pub(super) enum HeaderMatch {
    Role(Role),
    WrongUnit { role: Role, unit: String },
    Unknown,
}

/// Recognises a header cell: a name (any case, spaces, `_`, `-`) with the unit either in
/// brackets (`frequency (Hz)`) or as a suffix (`freq_hz`, `abs_k_n_per_mm`).
pub(super) fn match_header(cell: &str) -> HeaderMatch {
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

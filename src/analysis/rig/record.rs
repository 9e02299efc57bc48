//! Reading a rig record: CSV with `#` comment lines and a header, `freq_hz`, an optional
//! `direction` (`up` | `down`) and one column per measured response named as the model names it
//! with its unit (`engine.w_pp_mm`, `engine_pp_mm`, `body.ry_pp_mrad`, `lower_n`). Rows are in the
//! rig's order; a run of rows of one direction is one sweep and must step the frequency that way.
//! Every error names the file, the line and the column.

use super::{resolve_column, Column, Direction, RigRecord, RigSweep};
use crate::model::system::System;

/// Fewer rows than this cannot show a response's shape, let alone calibrate on it.
pub const MIN_ROWS: usize = 5;

/// A bad record: where, and why.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordError {
    pub path: String,
    pub line: usize,
    pub column: Option<String>,
    pub message: String,
}

impl std::fmt::Display for RecordError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.column {
            Some(c) => write!(f, "{}:{}: column `{c}`: {}", self.path, self.line, self.message),
            None => write!(f, "{}:{}: {}", self.path, self.line, self.message),
        }
    }
}

impl std::error::Error for RecordError {}

/// Parses the record `text` (read from `path`) against `system`'s responses. Long: one pass over
/// the header and rows, each check beside the cell it reads.
pub fn parse_record(text: &str, path: &str, system: &System) -> Result<RigRecord, RecordError> {
    let err = |line: usize, column: Option<&str>, message: String| RecordError {
        path: path.to_string(),
        line,
        column: column.map(str::to_string),
        message,
    };
    let mut lines = records(text).map(|r| r.map_err(|(line, message)| err(line, None, message)));
    let Some((header_line, header)) = lines.next().transpose()? else {
        return Err(err(1, None, "no header: the record is empty".into()));
    };
    let names: Vec<&str> = header.iter().collect();
    let freq_col = names
        .iter()
        .position(|n| *n == "freq_hz")
        .ok_or_else(|| err(header_line, None, "no `freq_hz` column".into()))?;
    let dir_col = names.iter().position(|n| *n == "direction");
    let mut columns: Vec<(usize, Column)> = Vec::new();
    for (i, name) in names.iter().enumerate() {
        if i == freq_col || Some(i) == dir_col {
            continue;
        }
        if names[..i].contains(name) {
            return Err(err(header_line, Some(name), "appears twice".into()));
        }
        let c = resolve_column(system, name).map_err(|e| err(header_line, Some(name), e))?;
        columns.push((i, c));
    }
    if columns.is_empty() {
        return Err(err(header_line, None, "no measured column (NAME_pp_mm, NAME_pp_mrad or NAME_n)".into()));
    }
    let mut sweeps: Vec<RigSweep> = Vec::new();
    let mut rows = 0;
    for row in lines {
        let (line, row) = row?;
        let cells: Vec<&str> = row.iter().collect();
        if cells.len() != names.len() {
            return Err(err(line, None, format!("{} cells, the header has {}", cells.len(), names.len())));
        }
        let number = |i: usize| -> Result<Option<f64>, RecordError> {
            let cell = cells[i];
            if cell.is_empty() {
                return Ok(None);
            }
            match cell.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(Some(v)),
                Ok(v) => Err(err(line, Some(names[i]), format!("`{cell}` is {v}: give a finite number"))),
                Err(_) => Err(err(line, Some(names[i]), format!("`{cell}` is not a number"))),
            }
        };
        let freq = number(freq_col)?
            .filter(|f| *f > 0.0)
            .ok_or_else(|| err(line, Some("freq_hz"), "give a positive frequency".into()))?;
        let direction = match dir_col.map(|i| cells[i]) {
            None => Direction::Steady,
            Some("up") => Direction::Up,
            Some("down") => Direction::Down,
            Some(other) => return Err(err(line, Some("direction"), format!("`{other}`: give up or down"))),
        };
        let mut values = Vec::with_capacity(columns.len());
        for (i, c) in &columns {
            let v = number(*i)?;
            if v.is_some_and(|v| v <= 0.0) {
                return Err(err(line, Some(&c.name), "an amplitude must be positive (it is compared in dB)".into()));
            }
            values.push(v);
        }
        let same = sweeps.last().is_some_and(|s| s.direction == direction);
        if !same {
            sweeps.push(RigSweep { direction, freq_hz: Vec::new(), values: Vec::new(), lines: Vec::new() });
        }
        let sweep = sweeps.last_mut().expect("pushed");
        if let Some(&prev) = sweep.freq_hz.last() {
            let up = match direction {
                Direction::Up => true,
                Direction::Down => false,
                Direction::Steady => sweep.freq_hz.get(1).map_or(freq > prev, |&f1| f1 > sweep.freq_hz[0]),
            };
            let monotone = if up { freq > prev } else { freq < prev };
            if !monotone {
                let way = if up { "up" } else { "down" };
                return Err(err(line, Some("freq_hz"), format!("{freq} Hz after {prev} Hz: a sweep {way} must step the frequency {way} (rows in the rig's order)")));
            }
        }
        sweep.freq_hz.push(freq);
        sweep.values.push(values);
        sweep.lines.push(line);
        rows += 1;
    }
    if rows < MIN_ROWS {
        return Err(err(header_line, None, format!("{rows} rows: a record needs at least {MIN_ROWS}")));
    }
    Ok(RigRecord { path: path.to_string(), columns: columns.into_iter().map(|(_, c)| c).collect(), sweeps })
}

/// The record's non-empty, non-comment lines as CSV records (RFC 4180: a name with a comma or
/// a quote is quoted, as the program writes it and as a spreadsheet or a rig's software may),
/// each cell trimmed, with its line number; a line that is not CSV says why. A record is one
/// line (a rig's rows are).
fn records(text: &str) -> impl Iterator<Item = Result<(usize, csv::StringRecord), (usize, String)>> + '_ {
    let mut csv_line = csv::ReaderBuilder::new();
    csv_line.has_headers(false).flexible(true).trim(csv::Trim::All);
    text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#')).map(
        move |(n, l)| {
            let mut cells = csv::StringRecord::new();
            match csv_line.from_reader(l.as_bytes()).read_record(&mut cells) {
                Ok(_) => Ok((n + 1, cells)),
                Err(e) => Err((n + 1, format!("not a CSV line: {e}"))),
            }
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::reference::duffing_like;

    fn record(text: &str) -> Result<RigRecord, RecordError> {
        let sys = duffing_like(1.0, 2.5, 3947.8, 1e5);
        parse_record(text, "r.csv", &sys)
    }

    #[test]
    fn sweeps_by_direction_and_errors_that_say_where() {
        let names = duffing_like(1.0, 2.5, 3947.8, 1e5).mounts[0].name.clone();
        let head = format!("# a rig\nfreq_hz,direction,{names}_pp_mm\n");
        let ok = format!("{head}1,up,0.1\n2,up,0.2\n3,up,0.3\n3,down,0.3\n2,down,0.2\n1,down,0.1\n");
        let r = record(&ok).unwrap();
        assert_eq!(r.sweeps.len(), 2);
        assert_eq!((r.sweeps[0].direction, r.sweeps[1].direction), (Direction::Up, Direction::Down));
        assert_eq!(r.sweeps[1].lines[0], 6);
        let e = record(&format!("{head}1,up,0.1\n2,up,x\n3,up,1\n4,up,1\n5,up,1\n")).unwrap_err();
        assert_eq!((e.line, e.column.as_deref()), (4, Some(format!("{names}_pp_mm").as_str())), "{e}");
        let e = record(&format!("{head}1,up,0.1\n2,up,NaN\n3,up,1\n4,up,1\n5,up,1\n")).unwrap_err();
        assert!(e.to_string().contains("r.csv:4"), "{e}");
        let e = record(&format!("{head}1,up,0.1\n3,up,1\n2,up,1\n4,up,1\n5,up,1\n")).unwrap_err();
        assert_eq!((e.line, e.column.as_deref()), (5, Some("freq_hz")), "{e}");
        let e = record(&format!("{head}1,up,0.1\n2,up,1\n")).unwrap_err();
        assert!(e.message.contains("at least 5"), "{e}");
        let e = record("freq_hz,nobody_pp_mm\n1,1\n").unwrap_err();
        assert_eq!(e.column.as_deref(), Some("nobody_pp_mm"), "{e}");
        let e = record("freq_hz,speed\n1,1\n").unwrap_err();
        assert!(e.message.contains("unknown column"), "{e}");
        // Quoted as a spreadsheet writes it, indented comments, blank lines: the same record.
        let quoted = format!("  # a rig\n\"freq_hz\",\"direction\",\"{names}_pp_mm\"\n\n1,up,0.1\n2,up,\"0.2\"\n3,up,0.3\n  # down\n3,down,0.3\n2,down,0.2\n1,down,0.1\n");
        let q = record(&quoted).unwrap();
        assert_eq!(
            (q.sweeps[0].freq_hz.clone(), q.sweeps[0].values.clone()),
            (r.sweeps[0].freq_hz.clone(), r.sweeps[0].values.clone())
        );
        assert_eq!(q.sweeps[1].lines[0], 8, "lines counted in the file");
        let e = record(&format!("{head}1,up,0.1,\"x\n")).unwrap_err();
        assert!(e.to_string().contains("r.csv:"), "{e}");
    }
}

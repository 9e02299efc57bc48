//! Progress on the terminal (stderr): one line per curve as it finishes, with the figure's
//! count, and a summary table at the end.

use crate::figure::{Figure, Panel, Series, SeriesRole};
use crate::figure::{FigureStart, RunObserver};
use crate::solve::continuation::StepRecord;
use std::io::Write;
use std::time::Instant;

pub struct TerminalProgress {
    started: Instant,
    figure_started: Instant,
    steps: usize,
    curves: usize,
    quiet: bool,
    /// On a terminal one status line is rewritten; in a log every curve gets its own line.
    tty: bool,
    pub rows: Vec<Row>,
}

/// One figure in the summary table.
pub struct Row {
    pub id: String,
    pub title: String,
    pub panels: usize,
    pub curves: usize,
    pub ms: f64,
    /// Nonlinear curves checked against the level set, and how many of them fail the check.
    pub checked: usize,
    pub disagree: usize,
    /// Of those, the curves of several-mount models, checked with every mount frozen at its
    /// `X_i` instead (no level set), and how many fail.
    pub frozen: usize,
    pub frozen_disagree: usize,
}

impl Row {
    /// The check column: which check, and how many curves agree (`level set 5/5`,
    /// `frozen mounts 1 of 3 DISAGREE`).
    fn check_text(&self) -> String {
        let part = |name: &str, n: usize, d: usize| match d {
            0 => format!("{name} {n}/{n}"),
            d => format!("{name} {d} of {n} DISAGREE"),
        };
        let level = (self.checked - self.frozen, self.disagree - self.frozen_disagree);
        let mut parts = Vec::new();
        if level.0 > 0 {
            parts.push(part("level set", level.0, level.1));
        }
        if self.frozen > 0 {
            parts.push(part("frozen mounts", self.frozen, self.frozen_disagree));
        }
        if parts.is_empty() {
            "-".into()
        } else {
            parts.join(", ")
        }
    }
}

/// `text` cut to at most `max` characters at a word's end, with `…` where it was cut.
pub fn shorten(text: &str, max: usize) -> String {
    if text.chars().count() <= max {
        return text.to_string();
    }
    let head: String = text.chars().take(max.saturating_sub(1)).collect();
    let cut = head.rfind(' ').filter(|&i| i > 0).map_or(head.as_str(), |i| head[..i].trim_end());
    format!("{cut}…")
}

impl TerminalProgress {
    pub fn new(quiet: bool) -> Self {
        use std::io::IsTerminal;
        TerminalProgress {
            tty: std::io::stderr().is_terminal(),
            started: Instant::now(),
            figure_started: Instant::now(),
            steps: 0,
            curves: 0,
            quiet,
            rows: Vec::new(),
        }
    }

    pub fn summary(&self) -> String {
        let checks: Vec<String> = self.rows.iter().map(Row::check_text).collect();
        let width = checks.iter().map(|c| c.chars().count()).chain([23]).max().unwrap_or(23);
        let mut s = format!("figure     panels  curves   time (ms)  {:<width$}  title\n", "check (curves that agree)");
        for (r, check) in self.rows.iter().zip(&checks) {
            s.push_str(&format!(
                "{:<10} {:>6}  {:>6}  {:>10.1}  {check:<width$}  {}\n",
                r.id, r.panels, r.curves, r.ms, r.title
            ));
        }
        let (checked, disagree) = (self.rows.iter().map(|r| r.checked).sum::<usize>(), self.disagreements());
        let frozen = self.rows.iter().map(|r| r.frozen).sum::<usize>();
        let how = if frozen > 0 {
            format!(" ({frozen} of them, of several-mount models, with every mount frozen at its X instead)")
        } else {
            String::new()
        };
        s.push_str(&format!(
            "total: {:.2} s; {checked} nonlinear curves checked against the level set{how}, {disagree} outside the tolerance {:.0e}\n",
            self.started.elapsed().as_secs_f64(),
            crate::analysis::AGREEMENT_TOLERANCE
        ));
        s
    }

    /// Nonlinear curves whose check against the level set failed, over the whole run.
    pub fn disagreements(&self) -> usize {
        self.rows.iter().map(|r| r.disagree).sum()
    }
}

impl RunObserver for TerminalProgress {
    fn figure_started(&mut self, scenario: &FigureStart) {
        self.figure_started = Instant::now();
        self.curves = 0;
        if !self.quiet {
            eprintln!("{} — {} panel(s) [{}]", scenario.title, scenario.panel_count, scenario.source);
        }
    }

    fn step(&mut self, _context: &str, _record: &StepRecord) {
        self.steps += 1;
    }

    fn series_done(&mut self, _figure_id: &str, panel: &Panel, series: &Series) {
        self.curves += 1;
        if !self.quiet && series.role != SeriesRole::Maxima {
            let text = shorten(&format!("{} {}", panel.title, series.label), 70);
            if self.tty {
                eprint!("\r  {text:<70} {:>5} points  ", series.point_count());
                let _ = std::io::stderr().flush();
            } else {
                eprintln!("  {text:<70} {:>5} points", series.point_count());
            }
        }
    }

    fn note(&mut self, _figure_id: &str, text: &str) {
        if !self.quiet {
            eprintln!("{}  note: {text}", if self.tty { "\r" } else { "" });
        }
    }

    fn figure_done(&mut self, figure: &Figure) {
        let ms = self.figure_started.elapsed().as_secs_f64() * 1e3;
        if !self.quiet {
            eprintln!("{}  done: {} curves in {ms:.0} ms{:60}", if self.tty { "\r" } else { "" }, self.curves, "");
        }
        self.rows.push(Row {
            id: figure.id.clone(),
            title: figure.title.clone(),
            panels: figure.panels.len(),
            curves: self.curves,
            ms,
            checked: figure.checks.len(),
            disagree: figure.checks.iter().filter(|c| !c.within_tolerance).count(),
            // The frozen-mount check has no level set: its X_max by the level set is NaN.
            frozen: figure.checks.iter().filter(|c| c.x_max_level_set_pp_mm.is_nan()).count(),
            frozen_disagree: figure
                .checks
                .iter()
                .filter(|c| c.x_max_level_set_pp_mm.is_nan() && !c.within_tolerance)
                .count(),
        });
    }
}

/// Progress of a study on stderr: cases done / total, rate and time left. Called from every
/// worker thread; on a terminal an `indicatif` bar (drawn at most 20 times a second), in a log a
/// line every 2 s.
pub struct StudyProgress {
    total: usize,
    quiet: bool,
    bar: Option<indicatif::ProgressBar>,
    started: Instant,
    last: std::sync::Mutex<Option<Instant>>,
}

impl StudyProgress {
    pub fn new(total: usize, quiet: bool) -> Self {
        use std::io::IsTerminal;
        let bar = (!quiet && std::io::stderr().is_terminal()).then(|| {
            let bar =
                indicatif::ProgressBar::with_draw_target(Some(total as u64), indicatif::ProgressDrawTarget::stderr());
            let style =
                indicatif::ProgressStyle::with_template("  study: [{bar:30}] {pos}/{len} cases, {per_sec}, {eta} left")
                    .map(|s| s.progress_chars("=> "));
            if let Ok(style) = style {
                bar.set_style(style);
            }
            bar
        });
        StudyProgress { total, quiet, bar, started: Instant::now(), last: std::sync::Mutex::new(None) }
    }

    /// `412/1000 cases, 530 cases/s, 1.1 s left`
    pub fn line(&self, done: usize) -> String {
        let elapsed = self.started.elapsed().as_secs_f64();
        let rate = done as f64 / elapsed.max(1e-9);
        let left = (self.total - done.min(self.total)) as f64 / rate.max(1e-9);
        format!("  study: {done}/{} cases, {rate:.0} cases/s, {left:.1} s left", self.total)
    }

    /// `done` cases finished (any thread).
    pub fn done(&self, done: usize) {
        if self.quiet {
            return;
        }
        if let Some(bar) = &self.bar {
            bar.set_position(done as u64);
            return;
        }
        let mut last = self.last.lock().unwrap_or_else(|e| e.into_inner());
        if last.is_some_and(|t| t.elapsed().as_secs_f64() < 2.0) && done < self.total {
            return;
        }
        *last = Some(Instant::now());
        eprintln!("{}", self.line(done));
    }

    /// Ends the progress line with the cases solved and the total time.
    pub fn finish(&self, solved: usize) {
        if self.quiet {
            return;
        }
        if let Some(bar) = &self.bar {
            bar.finish_and_clear();
        }
        eprintln!(
            "  study: {solved} of {} cases in {:.2} s ({:.0} cases/s)",
            self.total,
            self.started.elapsed().as_secs_f64(),
            solved as f64 / self.started.elapsed().as_secs_f64().max(1e-9)
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_are_cut_at_a_word_and_the_check_is_named() {
        let label = "Fig. 8(b) Xc/Fe nonlinear X_max = 1.5 mm p-p (isolated branch beyond the data)";
        let short = shorten(label, 40);
        assert_eq!(short, "Fig. 8(b) Xc/Fe nonlinear X_max = 1.5…");
        assert!(short.chars().count() <= 40);
        assert_eq!(shorten("short", 40), "short");
        let row = |checked, disagree, frozen, frozen_disagree| Row {
            id: "f".into(),
            title: "t".into(),
            panels: 1,
            curves: 1,
            ms: 1.0,
            checked,
            disagree,
            frozen,
            frozen_disagree,
        };
        assert_eq!(row(5, 0, 5, 0).check_text(), "frozen mounts 5/5");
        assert_eq!(row(5, 0, 0, 0).check_text(), "level set 5/5");
        assert_eq!(row(5, 2, 2, 1).check_text(), "level set 1 of 3 DISAGREE, frozen mounts 1 of 2 DISAGREE");
        assert_eq!(row(0, 0, 0, 0).check_text(), "-");
    }
}

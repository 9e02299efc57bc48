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
    pub rows: Vec<(String, String, usize, usize, f64)>,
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
        let mut s = String::from("figure     panels  curves   time (ms)  title\n");
        for (id, title, panels, curves, ms) in &self.rows {
            s.push_str(&format!("{id:<10} {panels:>6}  {curves:>6}  {ms:>10.1}  {title}\n"));
        }
        s.push_str(&format!("total: {:.2} s\n", self.started.elapsed().as_secs_f64()));
        s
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
            let text = format!("{} {}", panel.title, series.label).chars().take(70).collect::<String>();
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
        self.rows.push((figure.id.clone(), figure.title.clone(), figure.panels.len(), self.curves, ms));
    }
}

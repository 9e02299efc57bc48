//! The run is observed live: every continuation step (accepted and rejected) reaches the run's
//! observer while its curve is computed, before the curve itself; Ctrl-C reaches the sweeps in
//! flight; the layout of a recording goes out before the first curve.

use mountfrf::app::scenario::Scenario;
use mountfrf::app::{compute_figure, FigureError, Workspace};
use mountfrf::figure::{FigureStart, Panel, RunObserver, Series};
use mountfrf::model::reference;
use mountfrf::model::system::ForceOn;
use mountfrf::solve::continuation::{sweep, ContinuationSettings, Observer, StepRecord, StopReason};
use mountfrf::solve::hbm::HbmProblem;
use std::path::Path;

/// Everything a run reports, in order.
#[derive(Default)]
struct Log {
    events: Vec<Event>,
    cancel_after_steps: Option<usize>,
}

#[derive(Debug, PartialEq)]
enum Event {
    Started(usize),
    Step { context: String, accepted: bool },
    Series(String),
    Done,
}

impl RunObserver for Log {
    fn figure_started(&mut self, figure: &FigureStart) {
        self.events.push(Event::Started(figure.panels.len()));
    }
    fn step(&mut self, context: &str, record: &StepRecord) {
        assert_eq!(record.accepted, record.rejected.is_none(), "a rejected step says why, an accepted one does not");
        self.events.push(Event::Step { context: context.to_string(), accepted: record.accepted });
    }
    fn series_done(&mut self, _figure_id: &str, _panel: &Panel, series: &Series) {
        self.events.push(Event::Series(series.label.clone()));
    }
    fn figure_done(&mut self, _figure: &mountfrf::figure::Figure) {
        self.events.push(Event::Done);
    }
    fn cancelled(&self) -> bool {
        let steps = self.events.iter().filter(|e| matches!(e, Event::Step { .. })).count();
        self.cancel_after_steps.is_some_and(|n| steps >= n)
    }
}

fn scenario(name: &str) -> Scenario {
    Scenario::from_file(&Path::new(env!("CARGO_MANIFEST_DIR")).join("data/scenarios").join(name)).unwrap()
}

#[test]
fn steps_of_each_curve_arrive_before_the_curve() {
    let mut log = Log::default();
    let fig = compute_figure(&scenario("fig8.toml"), &mut Workspace::default(), &mut log).unwrap();
    assert_eq!(log.events[0], Event::Started(4), "the figure is announced with its four panels first");
    // The first curve of panel (a): the X_max = 0.5 case's steps (inverse problem sweeps) come
    // first, all before that curve is reported.
    let first_series = log.events.iter().position(|e| matches!(e, Event::Series(_))).unwrap();
    let steps_before: Vec<&Event> =
        log.events[..first_series].iter().filter(|e| matches!(e, Event::Step { .. })).collect();
    assert!(steps_before.len() > 100, "only {} steps before the first curve", steps_before.len());
    assert!(
        steps_before.iter().all(|e| matches!(e, Event::Step { context, .. } if context.contains("X_max = 0.5"))),
        "the steps before the first curve are that curve's"
    );
    let rejected = log.events.iter().filter(|e| matches!(e, Event::Step { accepted: false, .. })).count();
    let accepted = log.events.iter().filter(|e| matches!(e, Event::Step { accepted: true, .. })).count();
    assert!(accepted > 5 * 130, "{accepted} accepted steps for five levels");
    assert!(rejected > 0, "rejected steps reach the observer too");
    assert_eq!(log.events.last(), Some(&Event::Done));
    assert!(fig.panels.iter().all(|p| !p.series.is_empty()));
}

#[test]
fn ctrl_c_reaches_the_sweeps_in_flight() {
    let mut log = Log { cancel_after_steps: Some(20), ..Default::default() };
    let r = compute_figure(&scenario("fig8.toml"), &mut Workspace::default(), &mut log);
    assert!(matches!(r, Err(FigureError::Cancelled { .. })), "{:?}", r.err());
    let steps = log.events.iter().filter(|e| matches!(e, Event::Step { .. })).count();
    // Without the interrupt, fig8 takes tens of thousands of steps.
    assert!(steps < 2000, "{steps} steps after Ctrl-C at step 20");
}

struct StopAt(usize, usize);
impl Observer for StopAt {
    fn on_step(&mut self, _r: &StepRecord) {
        self.0 += 1;
    }
    fn interrupted(&self) -> bool {
        self.0 >= self.1
    }
}

#[test]
fn an_interrupted_sweep_keeps_its_points_and_says_where() {
    let system = reference::system_b(3, ForceOn::Engine);
    let s = sweep(&HbmProblem::new(&system, 200.0), &ContinuationSettings::default(), &mut StopAt(0, 10)).unwrap();
    let StopReason::Interrupted { freq_hz, .. } = s.stop else { panic!("{:?}", s.stop) };
    assert!(s.points.len() <= 11 && s.points.len() >= 2, "{} points", s.points.len());
    assert_eq!(freq_hz, s.points.last().unwrap().freq_hz());
    assert!(s.stop.describe().starts_with("interrupted at"));
}

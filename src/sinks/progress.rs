//! Progress of one analysed case on stderr (`sweep`): on a terminal an `indicatif` spinner line
//! with the phase, the continuation's place and the time; in a log (stderr not a terminal) a
//! plain line when a phase starts and one every 2 s within a phase, both only once the case
//! has run for a second (a quick sweep stays silent); nothing when quiet.

use crate::analysis::watch::{Phase, Watch};
use crate::solve::continuation::StepRecord;
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Nothing is said before a case has run this long.
const QUIET_START: Duration = Duration::from_secs(1);
/// A log gets a line at most this often within one phase.
const LOG_EVERY: Duration = Duration::from_secs(2);
/// A spinner's message follows the steps at most this often (it is drawn every 120 ms): a
/// sweep's step costs microseconds, formatting its place for every one would cost as much.
const BAR_EVERY: Duration = Duration::from_millis(40);

/// The progress of one case, and whether to stop (asked of `cancelled`, the command's Ctrl-C).
pub struct CaseProgress {
    inner: Arc<Inner>,
    /// A log's clock: writes the current phase every [`LOG_EVERY`] when no step does.
    ticker: Option<std::thread::JoinHandle<()>>,
    /// Dropped to wake the ticker at once when the case ends (a sleep would hold the exit).
    wake: Option<std::sync::mpsc::Sender<()>>,
}

struct Inner {
    what: &'static str,
    bar: Option<ProgressBar>,
    log: bool,
    started: Instant,
    cancelled: fn() -> bool,
    done: AtomicBool,
    state: Mutex<State>,
}

struct State {
    phase: Phase,
    /// Sweeps begun (the inverse problem runs several) and the last step's index.
    sweeps: usize,
    last_step: usize,
    /// The last step's frequency (Hz), mount amplitude (mm p-p) and index, formatted only
    /// when shown.
    place: Option<(f64, f64, usize)>,
    /// When the spinner's message was last set.
    drawn: Option<Instant>,
    /// The phase of the last log line and when it was written.
    logged: Option<(Phase, Instant)>,
}

impl CaseProgress {
    /// `what` names the command in each line (`sweep`).
    pub fn new(what: &'static str, quiet: bool, cancelled: fn() -> bool) -> Self {
        use std::io::IsTerminal;
        let tty = std::io::stderr().is_terminal();
        let bar = (!quiet && tty).then(|| {
            let bar = ProgressBar::with_draw_target(None, ProgressDrawTarget::stderr());
            bar.set_style(
                ProgressStyle::with_template("{spinner} {prefix}: {msg} [{elapsed}]")
                    .unwrap_or_else(|_| ProgressStyle::default_spinner()),
            );
            bar.set_prefix(what);
            bar.enable_steady_tick(Duration::from_millis(120));
            bar
        });
        let inner = Arc::new(Inner {
            what,
            bar,
            log: !quiet && !tty,
            started: Instant::now(),
            cancelled,
            done: AtomicBool::new(false),
            state: Mutex::new(State {
                phase: Phase::Continuation,
                sweeps: 0,
                last_step: 0,
                place: None,
                drawn: None,
                logged: None,
            }),
        });
        let (wake, woken) = std::sync::mpsc::channel::<()>();
        let ticker = inner.log.then(|| {
            let inner = inner.clone();
            std::thread::spawn(move || {
                // Every 100 ms until the case ends (the sender dropped: woken at once).
                while let Err(std::sync::mpsc::RecvTimeoutError::Timeout) =
                    woken.recv_timeout(Duration::from_millis(100))
                {
                    if inner.done.load(Ordering::Relaxed) {
                        break;
                    }
                    inner.show(&mut inner.state(), false);
                }
            })
        });
        CaseProgress { inner, ticker, wake: Some(wake) }
    }

    /// Clears the spinner; in a log, says how long the case took (if it was long).
    pub fn finish(mut self) {
        self.stop();
        let inner = &self.inner;
        if inner.log && inner.started.elapsed() >= QUIET_START {
            eprintln!("  {}: computed in {:.1} s", inner.what, inner.started.elapsed().as_secs_f64());
        }
    }

    fn stop(&mut self) {
        self.inner.done.store(true, Ordering::Relaxed);
        self.wake.take();
        if let Some(ticker) = self.ticker.take() {
            let _ = ticker.join();
        }
        if let Some(bar) = &self.inner.bar {
            bar.finish_and_clear();
        }
    }
}

/// A case that ended in an error: its line goes, without the time.
impl Drop for CaseProgress {
    fn drop(&mut self) {
        self.stop();
    }
}

impl Inner {
    fn state(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// The line of the current phase: `continuation (sweep 3): 12.345 Hz, X = 1.2345 mm p-p`.
    fn text(state: &State) -> String {
        let place = || {
            state.place.map_or(String::new(), |(freq_hz, x_pp_mm, step)| {
                format!("{freq_hz:.3} Hz, X = {x_pp_mm:.4} mm p-p, step {step}")
            })
        };
        match state.phase {
            Phase::Continuation if state.sweeps > 1 => {
                format!("continuation (sweep {} of the search for the force): {}", state.sweeps, place())
            }
            Phase::Continuation => format!("continuation: {}", place()),
            phase => phase.describe().to_string(),
        }
    }

    /// The spinner's message and the log's line, where due (`step`: told of a step, whose
    /// message may wait [`BAR_EVERY`]).
    fn show(&self, state: &mut State, step: bool) {
        if let Some(bar) = &self.bar {
            if !step || state.drawn.is_none_or(|at| at.elapsed() >= BAR_EVERY) {
                bar.set_message(Self::text(state));
                state.drawn = Some(Instant::now());
            }
        }
        if !self.log || self.started.elapsed() < QUIET_START {
            return;
        }
        let due = match state.logged {
            Some((phase, at)) => phase != state.phase || at.elapsed() >= LOG_EVERY,
            None => true,
        };
        if due {
            eprintln!("  {}: {} ({:.1} s)", self.what, Self::text(state), self.started.elapsed().as_secs_f64());
            state.logged = Some((state.phase, Instant::now()));
        }
    }
}

impl Watch for CaseProgress {
    fn phase(&self, phase: Phase) {
        let mut state = self.inner.state();
        state.phase = phase;
        self.inner.show(&mut state, false);
    }

    fn step(&self, record: &StepRecord) {
        let mut state = self.inner.state();
        if state.sweeps == 0 || record.step_index <= state.last_step {
            state.sweeps += 1;
        }
        state.last_step = record.step_index;
        state.place = Some((record.freq_hz, record.x_pp_mm, record.step_index));
        self.inner.show(&mut state, true);
    }

    fn cancelled(&self) -> bool {
        (self.inner.cancelled)()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(step_index: usize, freq_hz: f64) -> StepRecord {
        StepRecord {
            step_index,
            freq_hz,
            x_pp_mm: 1.23456,
            step_length: 0.01,
            newton_iters: 3,
            accepted: true,
            rejected: None,
        }
    }

    /// The place is kept as numbers and formatted when shown: the line says the last step's,
    /// and which sweep of an inverse problem it belongs to.
    #[test]
    fn the_line_shows_the_last_steps_place() {
        let progress = CaseProgress::new("sweep", true, || false);
        assert_eq!(Inner::text(&progress.inner.state()), "continuation: ");
        progress.step(&record(6, 12.0));
        progress.step(&record(7, 12.34567));
        assert_eq!(Inner::text(&progress.inner.state()), "continuation: 12.346 Hz, X = 1.2346 mm p-p, step 7");
        // A step index that falls back starts the next sweep.
        progress.step(&record(1, 0.5));
        assert_eq!(
            Inner::text(&progress.inner.state()),
            "continuation (sweep 2 of the search for the force): 0.500 Hz, X = 1.2346 mm p-p, step 1"
        );
        progress.phase(Phase::Stability);
        assert_eq!(Inner::text(&progress.inner.state()), Phase::Stability.describe());
    }
}

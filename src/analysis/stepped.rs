//! What a shaker rig records in a stepped-sine test at constant force: an upward and a downward
//! sweep that settle on a stable response, follow it, and at each fold jump to the other stable
//! response at that frequency (hysteresis between the two directions).
//!
//! The stepped curves are the connected branch's own points where they are stable and the
//! sweep's frequency moves the rig's way, with the folds and the jump targets added. A jump's
//! target is the stable part of the branch that crosses the fold's frequency moving the rig's
//! way; its state is refined by Newton at the fixed fold frequency (any system, several mounts
//! included), and for a system with one mount its amplitude is checked on the level set
//! `G(w, X) = F` there.

use crate::solve::continuation::{ContinuationSettings, Sweep, Tracer, TWO_PI};
use crate::solve::hbm::HbmProblem;
use crate::solve::levelset::amplitude_on_level;
use crate::solve::stability::{BranchStability, ChangeKind, StabilityChange};
use serde::Serialize;

/// Which way the rig steps the frequency.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SweepDirection {
    Up,
    Down,
}

/// One jump of the recorded response at a fold.
#[derive(Clone, Debug, Serialize)]
pub struct Jump {
    pub sweep: SweepDirection,
    pub freq_hz: f64,
    pub from_x_pp_mm: f64,
    pub to_x_pp_mm: f64,
}

#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct SteppedPoint {
    pub freq_hz: f64,
    pub x_pp_mm: f64,
}

/// The recorded responses of both sweeps.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Stepped {
    pub up: Vec<SteppedPoint>,
    pub down: Vec<SteppedPoint>,
}

/// Both stepped sweeps, their jumps, and what could not be followed.
#[derive(Clone, Debug, Default, Serialize)]
pub struct SteppedSine {
    pub jumps: Vec<Jump>,
    pub stepped: Stepped,
    /// A fold whose jump lands on no stable part of the connected branch (an isolated branch,
    /// or beyond the band): the stepped sweep ends there, and the note says where. And, once
    /// for both sweeps, each stretch where the steady response loses stability without a fold
    /// (a growing oscillating pair): the rig records a modulated response there.
    pub notes: Vec<String>,
    /// Those stretches, `(from_hz, to_hz)`.
    pub modulated_hz: Vec<(f64, f64)>,
}

/// One point of the branch as the rig sees it (shared with `rig::predict`, which steps the
/// same branch at a record's frequencies).
pub(crate) struct Node {
    pub index: usize,
    pub freq_hz: f64,
    pub x_pp_m: f64,
    pub stable: bool,
}

/// The branch's points as the rig sees them, in the branch's order.
pub(crate) fn nodes_of(sweep: &Sweep, stability: &BranchStability) -> Vec<Node> {
    sweep
        .points
        .iter()
        .enumerate()
        .map(|(index, p)| Node { index, freq_hz: p.freq_hz(), x_pp_m: p.x_pp_m, stable: stability.stable(index) })
        .collect()
}

/// The segments `(j - 1, j)` (in the rig's order) a rig may land on after the fold at `fold_f`
/// reached from node `k`: stable at both ends, ahead of `k`, crossing `fold_f` the rig's way
/// (`sign` +1 up, -1 down); with where along the segment `fold_f` lies (0 .. 1).
pub(crate) fn stable_crossings<N: std::borrow::Borrow<Node>>(
    nodes: &[N],
    k: usize,
    fold_f: f64,
    sign: f64,
) -> impl Iterator<Item = (usize, f64)> + '_ {
    ((k + 2)..nodes.len()).filter_map(move |j| {
        let (a, b) = (nodes[j - 1].borrow(), nodes[j].borrow());
        let crosses = (a.freq_hz - fold_f) * sign <= 0.0 && (b.freq_hz - fold_f) * sign > 0.0;
        (crosses && a.stable && b.stable).then(|| (j, (fold_f - a.freq_hz) / (b.freq_hz - a.freq_hz)))
    })
}

/// The stepped-sine responses of the connected branch `sweep` at its force.
pub fn stepped_sine(
    problem: &HbmProblem,
    sweep: &Sweep,
    stability: &BranchStability,
    settings: &ContinuationSettings,
) -> SteppedSine {
    let freqs: Vec<f64> = sweep.points.iter().map(|p| p.freq_hz()).collect();
    let stable: Vec<bool> = (0..freqs.len()).map(|i| stability.stable(i)).collect();
    let modulated_hz = modulated_stretches(&freqs, &stable, &stability.changes);
    let mut out = SteppedSine { modulated_hz, ..Default::default() };
    for dir in [SweepDirection::Up, SweepDirection::Down] {
        let (curve, jumps, note) = follow(problem, sweep, stability, settings, dir);
        match dir {
            SweepDirection::Up => out.stepped.up = curve,
            SweepDirection::Down => out.stepped.down = curve,
        }
        out.jumps.extend(jumps);
        out.notes.extend(note);
    }
    for &(lo, hi) in &out.modulated_hz {
        out.notes.push(format!(
            "between {lo:.3} and {hi:.3} Hz the steady response loses stability without a fold (a growing oscillating pair): a stepped-sine rig records a modulated response there, not a steady one, and no jump; the stepped curves stop at the edges of that stretch"
        ));
    }
    out
}

/// The stretches of the connected branch (its points' frequencies and stability, and the
/// changes between them) that are unstable and begin or end at a change of stability away from
/// a fold (a complex pair crossing): `(lowest, highest)` frequency, the bounds taken at the
/// changes (or at the branch's ends).
fn modulated_stretches(freqs: &[f64], stable: &[bool], changes: &[StabilityChange]) -> Vec<(f64, f64)> {
    let n = freqs.len().min(stable.len());
    let change_after = |i: usize| changes.iter().find(|c| c.after_index == i);
    let hopf = |c: Option<&StabilityChange>| c.is_some_and(|c| c.kind == ChangeKind::HopfLike);
    let mut out = Vec::new();
    let mut i = 0;
    while i < n {
        if stable[i] {
            i += 1;
            continue;
        }
        let mut j = i;
        while j + 1 < n && !stable[j + 1] {
            j += 1;
        }
        let (enter, leave) = (i.checked_sub(1).and_then(change_after), change_after(j));
        if hopf(enter) || hopf(leave) {
            let a = enter.map_or(freqs[i], |c| c.freq_hz);
            let b = leave.map_or(freqs[j], |c| c.freq_hz);
            out.push((a.min(b), a.max(b)));
        }
        i = j + 1;
    }
    out
}

/// One stepped sweep: the branch's nodes in the rig's order, followed while the frequency moves
/// the rig's way; at a fold, a jump to the stable crossing of the fold frequency.
fn follow(
    problem: &HbmProblem,
    sweep: &Sweep,
    stability: &BranchStability,
    settings: &ContinuationSettings,
    dir: SweepDirection,
) -> (Vec<SteppedPoint>, Vec<Jump>, Option<String>) {
    let mut nodes = nodes_of(sweep, stability);
    let ascending = nodes.first().map(|n| n.freq_hz) <= nodes.last().map(|n| n.freq_hz);
    if ascending != (dir == SweepDirection::Up) {
        nodes.reverse();
    }
    let sign = if dir == SweepDirection::Up { 1.0 } else { -1.0 };
    let ahead = |a: &Node, b: &Node| (b.freq_hz - a.freq_hz) * sign > 0.0;
    let mut curve = Vec::new();
    let mut jumps = Vec::new();
    let mut k = 0;
    let push = |c: &mut Vec<SteppedPoint>, f: f64, x: f64| c.push(SteppedPoint { freq_hz: f, x_pp_mm: x * 1e3 });
    while k < nodes.len() {
        push(&mut curve, nodes[k].freq_hz, nodes[k].x_pp_m);
        let Some(next) = nodes.get(k + 1) else { break };
        if ahead(&nodes[k], next) && (next.stable || !nodes[k].stable) {
            k += 1;
            continue;
        }
        // A fold between k and k + 1: where the branch turns back (or loses stability).
        let (fold_f, fold_x) = fold_between(sweep, &nodes[k], next);
        if (fold_f, fold_x) != (nodes[k].freq_hz, nodes[k].x_pp_m) {
            push(&mut curve, fold_f, fold_x);
        }
        let Some((j, to_x)) = landing(problem, sweep, settings, &nodes, k, fold_f, sign) else {
            let after = nodes[k].index.min(next.index);
            if stability.changes.iter().any(|c| c.after_index == after && c.kind == ChangeKind::HopfLike) {
                // No fold, no jump: the note on the modulated stretch, once for both sweeps, says it.
                return (curve, jumps, None);
            }
            let way = if dir == SweepDirection::Up { "upward" } else { "downward" };
            let note =
                format!("the {way} sweep's jump at {fold_f:.3} Hz (X = {:.4} mm p-p) lands on no stable part of the connected branch; the stepped sweep ends there", fold_x * 1e3);
            return (curve, jumps, Some(note));
        };
        jumps.push(Jump { sweep: dir, freq_hz: fold_f, from_x_pp_mm: fold_x * 1e3, to_x_pp_mm: to_x * 1e3 });
        push(&mut curve, fold_f, to_x);
        k = j;
    }
    (curve, jumps, None)
}

/// The turning point the continuation located between two nodes, or the first node.
pub(crate) fn fold_between(sweep: &Sweep, a: &Node, b: &Node) -> (f64, f64) {
    let after = a.index.min(b.index);
    sweep
        .turning_points
        .iter()
        .find(|t| t.after_index == after)
        .map_or((a.freq_hz, a.x_pp_m), |t| (t.freq_hz, t.x_pp_mm * 1e-3))
}

/// Where the rig lands after the fold at `fold_f` reached from node `k`: a segment
/// `(j - 1, j)` of stable nodes, ahead of `k`, that crosses `fold_f` moving the rig's way; the
/// nearest in amplitude to the fold if several. Returns the node to continue from and the
/// refined amplitude (m p-p).
fn landing(
    problem: &HbmProblem,
    sweep: &Sweep,
    settings: &ContinuationSettings,
    nodes: &[Node],
    k: usize,
    fold_f: f64,
    sign: f64,
) -> Option<(usize, f64)> {
    let fold_x = nodes[k].x_pp_m;
    let tracer = Tracer::new(problem, sweep.scales.clone(), settings.clone());
    let mut best: Option<(usize, f64)> = None;
    for (j, t) in stable_crossings(nodes, k, fold_f, sign) {
        let (a, b) = (&nodes[j - 1], &nodes[j]);
        let (pa, pb) = (&sweep.points[a.index], &sweep.points[b.index]);
        let guess = &pa.xi + (&pb.xi - &pa.xi) * t;
        let w = TWO_PI * fold_f;
        let x = match tracer.newton_at_fixed_w(&guess, w) {
            Some((xi, _)) => problem.mount_amplitude_pp(&xi),
            None => a.x_pp_m + t * (b.x_pp_m - a.x_pp_m),
        };
        // One mount: the level set has the exact amplitude at that frequency. With several, the
        // level function of one amplitude freezes every mount at the target's X, which is another
        // system: Newton's state stands.
        let x = if problem.system.is_multi_mount() {
            x
        } else {
            amplitude_on_level(problem.system, problem.force, fold_f, x).unwrap_or(x)
        };
        if best.is_none_or(|(_, bx)| (x - fold_x).abs() < (bx - fold_x).abs()) {
            best = Some((j, x));
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::reference::duffing_like;
    use crate::solve::continuation::{sweep, NoObserver};
    use crate::solve::stability::branch_stability;

    #[test]
    fn an_unstable_stretch_without_a_fold_is_modulated_between_its_changes() {
        let change = |after_index, freq_hz, kind| StabilityChange {
            after_index,
            freq_hz,
            x_pp_mm: 1.0,
            kind,
            becomes_stable: false,
        };
        let freqs = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0];
        let stable = [true, true, false, false, true, false, true, true];
        let changes = [
            change(1, 2.5, ChangeKind::HopfLike),
            change(3, 4.5, ChangeKind::HopfLike),
            change(4, 5.5, ChangeKind::Fold),
            change(5, 6.5, ChangeKind::Fold),
        ];
        // The growing-pair stretch is modulated; the stretch between two folds is not.
        assert_eq!(modulated_stretches(&freqs, &stable, &changes), vec![(2.5, 4.5)]);
        // Unstable to the band's end from a growing pair: up to the last point.
        let stable = [true, true, true, true, true, false, false, false];
        assert_eq!(modulated_stretches(&freqs, &stable, &[change(4, 5.5, ChangeKind::HopfLike)]), vec![(5.5, 8.0)]);
    }

    #[test]
    fn duffing_like_sweeps_jump_at_the_folds_and_agree_where_one_response_is_stable() {
        let sys = duffing_like(1.0, 2.5132741228718345, 3947.841760435743, 1e5);
        let problem = HbmProblem::new(&sys, 0.3);
        let settings = ContinuationSettings { freq_from_hz: 5.0, freq_to_hz: 25.0, ..Default::default() };
        let s = sweep(&problem, &settings, &mut NoObserver).unwrap();
        let st = branch_stability(&problem, &s);
        let r = stepped_sine(&problem, &s, &st, &settings);
        assert!(r.notes.is_empty(), "{:?}", r.notes);
        let (lo, hi) = (s.turning_points[1].freq_hz, s.turning_points[0].freq_hz);
        assert!(lo < hi);
        assert_eq!(r.jumps.len(), 2, "{:?}", r.jumps);
        let (up, down) = (&r.jumps[0], &r.jumps[1]);
        assert_eq!((up.sweep, down.sweep), (SweepDirection::Up, SweepDirection::Down));
        assert!((up.freq_hz - hi).abs() < 1e-12 && up.from_x_pp_mm > up.to_x_pp_mm, "{up:?}");
        assert!((down.freq_hz - lo).abs() < 1e-12 && down.from_x_pp_mm < down.to_x_pp_mm, "{down:?}");
        // The landing amplitude lies on the level set G(w, X) = F.
        for j in &r.jumps {
            let g = crate::solve::linear::level_function(&sys, TWO_PI * j.freq_hz, j.to_x_pp_mm * 1e-3);
            assert!((g / 0.3 - 1.0).abs() < 1e-9, "{j:?}: G = {g}");
        }
        // Outside [lo, hi] one response is stable: both sweeps record the branch there.
        let monotone =
            |c: &[SteppedPoint], sign: f64| c.windows(2).all(|w| (w[1].freq_hz - w[0].freq_hz) * sign >= 0.0);
        assert!(monotone(&r.stepped.up, 1.0) && monotone(&r.stepped.down, -1.0));
        let at = |c: &[SteppedPoint], f: f64| c.iter().find(|p| (p.freq_hz - f).abs() < 1e-12).map(|p| p.x_pp_mm);
        for p in s.points.iter().filter(|p| p.freq_hz() < lo || p.freq_hz() > hi) {
            let x = p.x_pp_m * 1e3;
            assert_eq!(at(&r.stepped.up, p.freq_hz()), Some(x), "up at {} Hz", p.freq_hz());
            assert_eq!(at(&r.stepped.down, p.freq_hz()), Some(x), "down at {} Hz", p.freq_hz());
        }
    }
}

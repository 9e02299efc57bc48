//! The independent check of the continuation: at a fixed amplitude every system is linear, so
//! the response curve for force `F` is the level set `G(w, X) = F` of
//! `G = (X_pp / 2) / |H_x(w, X)|`. The grid of `G` is computed once per system and contoured
//! for any force (marching squares, every vertex placed exactly on its grid edge), which gives
//! every branch on the band, including closed (isolated) ones no sweep from the band's start
//! can reach.

use crate::model::system::System;
use crate::solve::linear::{level_function, receptance, LevelAt};
use serde::Serialize;
use std::collections::HashMap;

mod blocks;
mod roots;
use blocks::Blocks;
pub use roots::{bisect_root, edge_root, root_with_ends};

pub const TWO_PI: f64 = 2.0 * std::f64::consts::PI;

/// `G` sampled on a frequency x amplitude grid.
#[derive(Clone, Debug)]
pub struct LevelGrid {
    pub freqs_hz: Vec<f64>,
    /// m p-p, log-spaced.
    pub xs_pp_m: Vec<f64>,
    values: Values,
}

/// `g[i * xs.len() + j] = G(freqs[i], xs[j])`, N 0-p: every node (a level function given from
/// outside), or the nodes a contour can need, computed by blocks as forces ask for them (a
/// grid of a system).
#[derive(Clone, Debug)]
enum Values {
    Full(Vec<f64>),
    Blocks(Blocks),
}

/// How a level-set branch sits in the band.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BranchKind {
    /// Contains the start of the band's lowest-amplitude solution: what a sweep follows.
    Connected,
    /// A closed curve inside the band.
    IsolatedClosed,
    /// An open curve that does not contain the start (ends at the band's edges or at the
    /// amplitude limit).
    IsolatedOpen,
}

#[derive(Clone, Debug, Serialize)]
pub struct LevelPoint {
    pub freq_hz: f64,
    pub x_pp_m: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct LevelBranch {
    pub kind: BranchKind,
    pub points: Vec<LevelPoint>,
    /// Whether an end lies on the amplitude limit of the grid (non-physical region or cap).
    pub reaches_amplitude_limit: bool,
    /// Frequency spacing of the grid it was contoured on, Hz.
    pub grid_step_hz: f64,
}

impl LevelBranch {
    pub fn max_x(&self) -> Option<&LevelPoint> {
        self.points.iter().max_by(|a, b| a.x_pp_m.total_cmp(&b.x_pp_m))
    }
}

#[derive(Clone, Copy, Debug, Serialize)]
pub struct GridSettings {
    pub freq_from_hz: f64,
    pub freq_to_hz: f64,
    pub freq_count: usize,
    pub x_from_pp_m: f64,
    /// Upper amplitude; lowered to the first amplitude where a constraint fails.
    pub x_to_pp_m: f64,
    pub x_count: usize,
}

impl Default for GridSettings {
    fn default() -> Self {
        GridSettings {
            freq_from_hz: 0.5,
            freq_to_hz: 50.0,
            freq_count: 400,
            x_from_pp_m: 1e-6,
            x_to_pp_m: 8e-3,
            x_count: 180,
        }
    }
}

/// The grid's frequencies: `count` evenly spaced over the first two decades of the band (all of
/// a band like 0.5-50 Hz), then 100 per decade, logarithmically, up to a wider band's end
/// (mass-line behaviour, where even spacing would leave the resonances a handful of cells).
fn grid_frequencies(f_lo: f64, f_hi: f64, count: usize) -> Vec<f64> {
    let linear_to = f_hi.min(100.0 * f_lo);
    let mut freqs = crate::solve::linear::linspace(f_lo, linear_to, count);
    if f_hi > linear_to * (1.0 + 1e-12) {
        let n = ((f_hi / linear_to).log10() * 100.0).ceil().max(1.0) as usize;
        freqs.extend((1..=n).map(|k| linear_to * (f_hi / linear_to).powf(k as f64 / n as f64)));
    }
    freqs
}

impl LevelGrid {
    pub fn new(system: &System, settings: &GridSettings) -> LevelGrid {
        let (f_lo, f_hi) = if settings.freq_from_hz <= settings.freq_to_hz {
            (settings.freq_from_hz, settings.freq_to_hz)
        } else {
            (settings.freq_to_hz, settings.freq_from_hz)
        };
        let mut x_hi = settings.x_to_pp_m;
        if let Some((limit, _)) = system.amplitude_limit(x_hi) {
            x_hi = limit * (1.0 - 1e-9);
        }
        let x_lo = settings.x_from_pp_m.min(0.5 * x_hi);
        let nf = settings.freq_count.max(2);
        let nx = settings.x_count.max(2);
        let freqs_hz = grid_frequencies(f_lo, f_hi, nf);
        let xs_pp_m: Vec<f64> = (0..nx).map(|j| x_lo * (x_hi / x_lo).powf(j as f64 / (nx - 1) as f64)).collect();
        let values = Values::Blocks(Blocks::new(system, &freqs_hz, &xs_pp_m));
        LevelGrid { freqs_hz, xs_pp_m, values }
    }

    /// A grid of any level function `G(w, X)` (several mounts: the target mount's `X`, the
    /// others' solved for at each node), on `settings`' frequencies and amplitudes up to
    /// `x_hi_pp_m`; the rows in parallel.
    pub fn from_level(settings: &GridSettings, x_hi_pp_m: f64, level: &(dyn Fn(f64, f64) -> f64 + Sync)) -> LevelGrid {
        let (f_lo, f_hi) =
            (settings.freq_from_hz.min(settings.freq_to_hz), settings.freq_from_hz.max(settings.freq_to_hz));
        let x_lo = settings.x_from_pp_m.min(0.5 * x_hi_pp_m);
        let nx = settings.x_count.max(2);
        let freqs_hz = grid_frequencies(f_lo, f_hi, settings.freq_count.max(2));
        let xs_pp_m: Vec<f64> = (0..nx).map(|j| x_lo * (x_hi_pp_m / x_lo).powf(j as f64 / (nx - 1) as f64)).collect();
        use rayon::prelude::*;
        let g = freqs_hz
            .par_iter()
            .flat_map_iter(|&f| xs_pp_m.iter().map(move |&x| level(TWO_PI * f, x)).collect::<Vec<_>>())
            .collect();
        LevelGrid { freqs_hz, xs_pp_m, values: Values::Full(g) }
    }

    /// All branches of `G = force` on the grid.
    pub fn branches(&self, system: &System, force: f64) -> Vec<LevelBranch> {
        self.branches_until(system, force, &|| false).expect("never cancelled")
    }

    /// [`branches`](Self::branches), or `None` once `cancelled` says so while the grid's nodes
    /// compute (the nodes computed by then are kept; a block is complete only when all its
    /// nodes are).
    pub fn branches_until(
        &self,
        system: &System,
        force: f64,
        cancelled: &(dyn Fn() -> bool + Sync),
    ) -> Option<Vec<LevelBranch>> {
        self.branches_with_until(EdgeLevel::System(system), force, cancelled)
    }

    /// [`branches`](Self::branches) of any level function `G(w, X)` (N 0-p at `w` rad/s and
    /// `X` m p-p): the one the grid was filled with.
    pub fn branches_with(&self, level: &(dyn Fn(f64, f64) -> f64 + Sync), force: f64) -> Vec<LevelBranch> {
        self.branches_with_until(EdgeLevel::Shared(level), force, &|| false).expect("never cancelled")
    }

    fn branches_with_until(
        &self,
        level: EdgeLevel,
        force: f64,
        cancelled: &(dyn Fn() -> bool + Sync),
    ) -> Option<Vec<LevelBranch>> {
        let chains = match &self.values {
            Values::Full(g) => self.chains(&Nodes { g, blocks: None }, force),
            Values::Blocks(blocks) => {
                let needed = blocks.fill_for(&self.freqs_hz, &self.xs_pp_m, force, cancelled)?;
                // The lock is let go before the vertices are placed in parallel: a worker
                // waiting there may run another contour of this grid, which may need to write.
                let store = blocks.store.read().expect("level-set grid lock");
                self.chains(&Nodes { g: &store.g, blocks: Some((blocks, &needed)) }, force)
            }
        };
        Some(self.contour(chains, level, force))
    }

    /// How many of the grid's nodes are computed so far, of how many.
    pub fn nodes_computed(&self) -> (usize, usize) {
        let total = self.freqs_hz.len() * self.xs_pp_m.len();
        match &self.values {
            Values::Full(_) => (total, total),
            Values::Blocks(b) => {
                (b.store.read().expect("level-set grid lock").g.iter().filter(|v| !v.is_nan()).count(), total)
            }
        }
    }

    /// The chains of edges `G = force` crosses on the grid's values `nodes`, with the values
    /// at each edge's nodes.
    fn chains(&self, nodes: &Nodes, force: f64) -> Chains {
        let nx = self.xs_pp_m.len();
        let (segments, adjacency) = self.crossing_segments(nodes, force);
        let mut index: EdgeMap<usize> = EdgeMap::default();
        let mut edges: Vec<Edge> = Vec::new();
        let mut edge = |e: usize| {
            *index.entry(e).or_insert_with(|| {
                let node = e / 2;
                let other = if e % 2 == 0 { node + nx } else { node + 1 };
                edges.push(Edge { id: e, ends: (nodes.g[node], nodes.g[other]) });
                edges.len() - 1
            })
        };
        let chains = chain_segments(&segments, &adjacency)
            .into_iter()
            .map(|(chain, closed)| (chain.into_iter().map(&mut edge).collect(), closed))
            .collect();
        Chains { chains, edges }
    }

    /// The branches of `G = force` along `chains`, every vertex placed exactly on its edge by
    /// `level`.
    fn contour(&self, chains: Chains, level: EdgeLevel, force: f64) -> Vec<LevelBranch> {
        let nx = self.xs_pp_m.len();
        let vertices = self.vertices(&chains.edges, level, force);
        let on_x_top = |k: usize| {
            let e = chains.edges[k].id;
            e % 2 == 1 && (e / 2) % nx == nx - 2 || e % 2 == 0 && (e / 2) % nx == nx - 1
        };
        let mut out: Vec<LevelBranch> = chains
            .chains
            .into_iter()
            .map(|(chain, closed)| {
                let ends_top = !closed && (on_x_top(chain[0]) || on_x_top(*chain.last().unwrap()));
                let points = chain.iter().map(|&k| vertices[k].clone()).collect();
                let kind = if closed { BranchKind::IsolatedClosed } else { BranchKind::IsolatedOpen };
                LevelBranch {
                    kind,
                    points,
                    reaches_amplitude_limit: ends_top,
                    grid_step_hz: self.freqs_hz[1] - self.freqs_hz[0],
                }
            })
            .collect();
        self.mark_connected(&mut out);
        out.sort_by_key(|b| b.kind != BranchKind::Connected);
        out
    }

    /// Marching squares: the segments of `G = force` in every cell, each joining two edge ids
    /// (horizontal (i,j)-(i+1,j) -> 2*(i*nx+j); vertical (i,j)-(i,j+1) -> 2*(i*nx+j)+1), and
    /// for each edge id the segments that touch it.
    fn crossing_segments(&self, nodes: &Nodes, force: f64) -> (Vec<(usize, usize)>, EdgeMap<Touching>) {
        let nf = self.freqs_hz.len();
        let nx = self.xs_pp_m.len();
        let at = |i: usize, j: usize| nodes.g[i * nx + j];
        let above = |i: usize, j: usize| at(i, j) > force;
        let h_edge = |i: usize, j: usize| 2 * (i * nx + j);
        let v_edge = |i: usize, j: usize| 2 * (i * nx + j) + 1;
        let mut adjacency: EdgeMap<Touching> = EdgeMap::default();
        let mut segments: Vec<(usize, usize)> = Vec::new();
        for i in 0..nf - 1 {
            for j in nodes.computed_in_row(i, nx - 1) {
                let c = [above(i, j), above(i + 1, j), above(i + 1, j + 1), above(i, j + 1)];
                if c[0] == c[1] && c[1] == c[2] && c[2] == c[3] {
                    continue;
                }
                // edges: bottom (x = xs[j]), right (f = freqs[i+1]), top, left
                let e = [h_edge(i, j), v_edge(i + 1, j), h_edge(i, j + 1), v_edge(i, j)];
                let mut crossing = [0usize; 4];
                let mut count = 0;
                for k in 0..4 {
                    if c[k] != c[(k + 1) % 4] {
                        crossing[count] = k;
                        count += 1;
                    }
                }
                let mut add = |a: usize, b: usize| {
                    let s = segments.len();
                    segments.push((e[a], e[b]));
                    adjacency.entry(e[a]).or_default().push(s);
                    adjacency.entry(e[b]).or_default().push(s);
                };
                match count {
                    2 => add(crossing[0], crossing[1]),
                    4 => {
                        // Saddle: decide by the centre value.
                        let centre = 0.25 * (at(i, j) + at(i + 1, j) + at(i + 1, j + 1) + at(i, j + 1));
                        if (centre > force) == c[0] {
                            add(0, 1);
                            add(2, 3);
                        } else {
                            add(0, 3);
                            add(1, 2);
                        }
                    }
                    _ => {}
                }
            }
        }
        (segments, adjacency)
    }

    /// The point of `G = force` on each edge, in order: each found the same way on its own
    /// (the same evaluations in the same order), the edges shared among the cores where there
    /// are enough of them.
    fn vertices(&self, edges: &[Edge], level: EdgeLevel, force: f64) -> Vec<LevelPoint> {
        use rayon::prelude::*;
        let edges = edges.par_iter().with_min_len(EDGES_PER_TASK);
        match level {
            // Each thread its own kept amplitudes (a horizontal edge's searches come back to
            // one amplitude).
            EdgeLevel::System(system) => edges
                .map_init(|| LevelAt::new(system), |at, e| self.edge_point(&|w, x| at.level(w, x), force, e))
                .collect(),
            EdgeLevel::Shared(level) => edges.map(|e| self.edge_point(level, force, e)).collect(),
        }
    }

    /// The point of `G = force` on edge `edge`, found on the edge from its nodes' values.
    fn edge_point(&self, level: &dyn Fn(f64, f64) -> f64, force: f64, edge: &Edge) -> LevelPoint {
        let nx = self.xs_pp_m.len();
        let (e, (ga, gb)) = (edge.id, edge.ends);
        let node = e / 2;
        let (i, j) = (node / nx, node % nx);
        let (f_a, x_a, f_b, x_b) = if e % 2 == 0 {
            (self.freqs_hz[i], self.xs_pp_m[j], self.freqs_hz[i + 1], self.xs_pp_m[j])
        } else {
            (self.freqs_hz[i], self.xs_pp_m[j], self.freqs_hz[i], self.xs_pp_m[j + 1])
        };
        // ln G is nearly linear along an edge: Brent's method on it from the known node
        // values converges in a few evaluations.
        let g = |t: f64| {
            let f = f_a + (f_b - f_a) * t;
            let x = x_a * (x_b / x_a).powf(t);
            (level(TWO_PI * f, x) / force).ln()
        };
        let t = edge_root(&g, (ga / force).ln(), (gb / force).ln());
        LevelPoint { freq_hz: f_a + (f_b - f_a) * t, x_pp_m: x_a * (x_b / x_a).powf(t) }
    }

    /// The connected branch: the one through the lowest crossing of the band's start edge,
    /// turned to start there.
    fn mark_connected(&self, out: &mut [LevelBranch]) {
        let f_start = self.freqs_hz[0];
        let mut best: Option<(usize, usize, f64)> = None;
        for (b, br) in out.iter().enumerate() {
            if br.kind == BranchKind::IsolatedClosed {
                continue;
            }
            for (k, p) in br.points.iter().enumerate() {
                if (p.freq_hz - f_start).abs() <= 1e-12 * f_start.max(1.0) && best.is_none_or(|(_, _, x)| p.x_pp_m < x)
                {
                    best = Some((b, k, p.x_pp_m));
                }
            }
        }
        if let Some((b, k, _)) = best {
            out[b].kind = BranchKind::Connected;
            if k != 0 {
                out[b].points.reverse();
            }
        }
    }
}

/// How a contour's vertices evaluate `G`.
#[derive(Clone, Copy)]
enum EdgeLevel<'a> {
    /// A system's level function: a [`LevelAt`] on each thread.
    System(&'a System),
    /// Any level function, shared by the threads.
    Shared(&'a (dyn Fn(f64, f64) -> f64 + Sync)),
}

/// Fewest edges in one thread's share of a contour's vertices (about 2-3 us each): fewer than
/// twice as many are placed on the calling thread alone.
const EDGES_PER_TASK: usize = 64;

/// An edge a contour crosses: its id (as [`LevelGrid::crossing_segments`] numbers them) and
/// `G` at its two nodes (the lower frequency or amplitude first).
struct Edge {
    id: usize,
    ends: (f64, f64),
}

/// A contour's chains before its vertices are placed: each chain's edges (indices into
/// `edges`) and whether it closes on itself; each edge once, in the order the chains meet it.
struct Chains {
    chains: Vec<(Vec<usize>, bool)>,
    edges: Vec<Edge>,
}

/// A grid's values as one contour reads them: every node, or the blocks computed for its force.
struct Nodes<'a> {
    g: &'a [f64],
    blocks: Option<(&'a Blocks, &'a [bool])>,
}

impl Nodes<'_> {
    /// Whether cell `(i, j)`'s corners are computed for this contour.
    fn computed(&self, i: usize, j: usize) -> bool {
        self.blocks.is_none_or(|(b, needed)| needed[b.block_of(i, j)])
    }

    /// The cells `(i, j)`, `j < cells`, of row `i` whose corners are computed, in the order of
    /// `j`: a block's cells of a row share its block, so blocks not computed are passed over
    /// whole.
    fn computed_in_row(&self, i: usize, cells: usize) -> impl Iterator<Item = usize> + '_ {
        let width = if self.blocks.is_some() { blocks::BLOCK } else { cells.max(1) };
        (0..cells)
            .step_by(width)
            .filter(move |&j0| self.computed(i, j0))
            .flat_map(move |j0| j0..(j0 + width).min(cells))
    }
}

/// Edge ids as hash keys: small distinct integers, spread by one multiplication (the keys are
/// the grid's own, so SipHash's defence against chosen keys buys nothing here). Only looked up
/// by key, never iterated: the contour does not depend on the table's order.
#[derive(Clone, Copy, Default)]
struct EdgeHasher(u64);

impl std::hash::Hasher for EdgeHasher {
    fn finish(&self) -> u64 {
        self.0
    }

    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(b as u64);
        }
    }

    fn write_u64(&mut self, i: u64) {
        // The product's high bits are the well-mixed ones; the table indexes by the low bits.
        self.0 = (self.0 ^ i).wrapping_mul(0x9E37_79B9_7F4A_7C15).rotate_left(32);
    }

    fn write_usize(&mut self, i: usize) {
        self.write_u64(i as u64);
    }
}

type EdgeMap<V> = HashMap<usize, V, std::hash::BuildHasherDefault<EdgeHasher>>;

/// The segments at one edge id, in the order they were found: at most two (an edge borders two
/// cells, and a cell's segments use each of its edges once), kept without an allocation.
#[derive(Clone, Copy, Debug, Default)]
struct Touching {
    ids: [usize; 2],
    count: usize,
}

impl Touching {
    fn push(&mut self, s: usize) {
        assert!(self.count < 2, "an edge borders two cells: at most two segments touch it");
        self.ids[self.count] = s;
        self.count += 1;
    }

    fn segments(&self) -> &[usize] {
        &self.ids[..self.count]
    }
}

/// Chains segments (edge-id pairs, with the segments at each edge id) into polylines of edge
/// ids, open chains started at their ends; each with whether it closes on itself.
fn chain_segments(segments: &[(usize, usize)], adjacency: &EdgeMap<Touching>) -> Vec<(Vec<usize>, bool)> {
    let mut used = vec![false; segments.len()];
    let mut chains: Vec<(Vec<usize>, bool)> = Vec::new();
    let degree = |e: usize| adjacency.get(&e).map_or(0, |v| v.segments().len());
    let mut order: Vec<usize> = (0..segments.len()).collect();
    // Start open chains at their ends first.
    order.sort_by_key(|&s| (degree(segments[s].0).min(degree(segments[s].1)) != 1) as u8);
    for &s0 in &order {
        if used[s0] {
            continue;
        }
        let (a, b) = segments[s0];
        let (start, mut cur) = if degree(b) == 1 && degree(a) != 1 { (b, a) } else { (a, b) };
        used[s0] = true;
        let mut chain = vec![start, cur];
        let mut closed = false;
        loop {
            let next = adjacency[&cur].segments().iter().copied().find(|&s| !used[s]);
            let Some(s) = next else { break };
            used[s] = true;
            let (p, q) = segments[s];
            cur = if p == cur { q } else { p };
            if cur == start {
                closed = true;
                chain.push(cur);
                break;
            }
            chain.push(cur);
        }
        chains.push((chain, closed));
    }
    chains
}

/// Central-difference partial derivatives of `G` in `w` (rad/s) and `X` (m).
pub fn level_gradient(system: &System, w: f64, x: f64) -> (f64, f64) {
    let hw = 1e-6 * w;
    let hx = 1e-6 * x;
    let gw = (level_function(system, w + hw, x) - level_function(system, w - hw, x)) / (2.0 * hw);
    let gx = (level_function(system, w, x + hx) - level_function(system, w, x - hx)) / (2.0 * hx);
    (gw, gx)
}

/// The amplitude on `G = force` at frequency `freq_hz` nearest `x_guess` (Newton in `ln X`).
pub fn amplitude_on_level(system: &System, force: f64, freq_hz: f64, x_guess: f64) -> Option<f64> {
    let w = TWO_PI * freq_hz;
    let mut lx = x_guess.ln();
    for _ in 0..60 {
        let x = lx.exp();
        let g = level_function(system, w, x) / force - 1.0;
        let h = 1e-6;
        let gp = level_function(system, w, (lx + h).exp()) / force - 1.0;
        let gm = level_function(system, w, (lx - h).exp()) / force - 1.0;
        let d = (gp - gm) / (2.0 * h);
        if d == 0.0 || !d.is_finite() {
            return None;
        }
        if g.abs() < 1e-14 {
            return Some(x);
        }
        let step = (g / d).clamp(-0.2, 0.2);
        lx -= step;
        if step.abs() < 1e-13 {
            return Some(lx.exp());
        }
    }
    let x = lx.exp();
    ((level_function(system, w, x) / force - 1.0).abs() < 1e-11).then_some(x)
}

/// Refines a peak of the mount amplitude on `G = force` near the vertex `(freq_hz, x_pp_m)`:
/// golden-section search of `ln X` along the curve itself (each trial point is a step along the
/// level set's tangent, corrected back onto it along the gradient), which works at sharp tips
/// next to folds where `X(w)` is not single-valued.
pub fn refine_mount_peak(system: &System, force: f64, freq_hz: f64, x_pp_m: f64, reach: f64) -> Option<LevelPoint> {
    along_level_curve(system, force, [freq_hz, x_pp_m], |objective| {
        let (a, b) = golden_section(objective, (-reach, reach), 1e-13 * reach);
        0.5 * (a + b)
    })
}

/// The amplitude of [`refine_mount_peak`]'s peak, in about half its level evaluations, where
/// only the amplitude is wanted (the highest point of the level set that the check compares
/// with the sweep's). Near the peak `ln X` is `ln X* - k (s - s*)^2` along the curve, so the
/// place is fixed only to about `sqrt(1e-14 / k)` (1e-8 of the frequency: what two searches of
/// one peak differ by) while the amplitude is fixed to its last bits. The golden section takes
/// [`refine_mount_peak`]'s steps until its bracket is `1e-5` of its start; the parabola through
/// three points of that bracket then places the top, which is the result where it is the
/// highest point evaluated. Where that parabola does not serve (a value not finite, no top
/// inside the bracket, or not the highest), a golden section of that bracket goes on to
/// `refine_mount_peak`'s width.
pub fn refine_mount_peak_amplitude(
    system: &System,
    force: f64,
    freq_hz: f64,
    x_pp_m: f64,
    reach: f64,
) -> Option<LevelPoint> {
    along_level_curve(system, force, [freq_hz, x_pp_m], |objective| {
        let (a, b) = golden_section(objective, (-reach, reach), 1e-5 * reach);
        let (sa, sm, sb) = (a + 0.25 * (b - a), 0.5 * (a + b), b - 0.25 * (b - a));
        let (fa, fm, fb) = (objective(sa), objective(sm), objective(sb));
        // The top of the parabola through the three equally spaced points.
        let curvature = fa - 2.0 * fm + fb;
        let top = sm - 0.5 * (sb - sm) * (fb - fa) / curvature;
        let finite = fa.is_finite() && fm.is_finite() && fb.is_finite() && curvature < 0.0;
        if finite && top > a && top < b {
            let ft = objective(top);
            if ft >= fa.max(fm).max(fb) {
                return top;
            }
        }
        let (a, b) = golden_section(objective, (a, b), 1e-13 * reach);
        0.5 * (a + b)
    })
}

/// A point of the level curve `h(f, ln X) = ln G - ln F = 0` through the vertex `(f, X)`,
/// placed by `search` along it: `search` is handed `ln X` at arc `s` along the curve (a step
/// along the tangent at the vertex's corrected point, corrected back onto the curve along the
/// gradient; `-inf` where that fails) and returns the arc of the point wanted.
fn along_level_curve(
    system: &System,
    force: f64,
    [freq_hz, x_pp_m]: [f64; 2],
    search: impl FnOnce(&dyn Fn(f64) -> f64) -> f64,
) -> Option<LevelPoint> {
    // Coordinates q = (f in Hz, ln X); h(q) = ln G - ln F (the differences in frequency at
    // the amplitude of q itself).
    let at = LevelAt::new(system);
    let h = |q: [f64; 2]| (at.level(TWO_PI * q[0], q[1].exp()) / force).ln();
    let grad = |q: [f64; 2]| {
        let (ef, el) = (1e-7 * q[0].abs().max(1e-3), 1e-7);
        [
            (h([q[0] + ef, q[1]]) - h([q[0] - ef, q[1]])) / (2.0 * ef),
            (h([q[0], q[1] + el]) - h([q[0], q[1] - el])) / (2.0 * el),
        ]
    };
    let correct = |mut q: [f64; 2]| -> Option<[f64; 2]> {
        for _ in 0..50 {
            let v = h(q);
            if !v.is_finite() {
                return None;
            }
            if v.abs() < 1e-14 {
                return Some(q);
            }
            let g = grad(q);
            let n2 = g[0] * g[0] + g[1] * g[1];
            if n2 == 0.0 || !n2.is_finite() {
                return None;
            }
            q = [q[0] - v * g[0] / n2, q[1] - v * g[1] / n2];
        }
        (h(q).abs() < 1e-11).then_some(q)
    };
    let q0 = correct([freq_hz, x_pp_m.ln()])?;
    let g0 = grad(q0);
    let n0 = g0[0].hypot(g0[1]);
    let t = [-g0[1] / n0, g0[0] / n0];
    let at = |s: f64| correct([q0[0] + s * t[0], q0[1] + s * t[1]]);
    let objective = |s: f64| at(s).map_or(f64::NEG_INFINITY, |q| q[1]);
    let q = at(search(&objective))?;
    Some(LevelPoint { freq_hz: q[0], x_pp_m: q[1].exp() })
}

/// Golden-section search for the largest `objective` in `bracket`, until narrower than `width`:
/// the last bracket.
fn golden_section(objective: &dyn Fn(f64) -> f64, (mut a, mut b): (f64, f64), width: f64) -> (f64, f64) {
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    let mut c = b - phi * (b - a);
    let mut d = a + phi * (b - a);
    let (mut fc, mut fd) = (objective(c), objective(d));
    for _ in 0..200 {
        if (b - a) < width {
            break;
        }
        if fc > fd {
            b = d;
            d = c;
            fd = fc;
            c = b - phi * (b - a);
            fc = objective(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + phi * (b - a);
            fd = objective(d);
        }
    }
    (a, b)
}

/// The largest mount amplitude on `G = force` at a fold tip near `(freq_hz, x_pp_m)`, exactly:
/// there the level curve runs along `w` (its gradient points along `X`), so the tip solves
/// `ln G = ln F` and `d(ln G)/df = 0`, by Newton with central differences. `None` if Newton
/// does not converge within a few steps or wanders off.
pub fn refine_fold_tip(system: &System, force: f64, freq_hz: f64, x_pp_m: f64) -> Option<LevelPoint> {
    let at = LevelAt::new(system);
    let h = |q: [f64; 2]| (at.level(TWO_PI * q[0], q[1].exp()) / force).ln();
    let (ef, el) = (1e-5 * freq_hz.abs().max(1e-3), 1e-5);
    let h_f = |q: [f64; 2]| (h([q[0] + ef, q[1]]) - h([q[0] - ef, q[1]])) / (2.0 * ef);
    let mut q = [freq_hz, x_pp_m.ln()];
    for _ in 0..30 {
        let r = [h(q), h_f(q)];
        if !(r[0].is_finite() && r[1].is_finite()) {
            return None;
        }
        let d = |f: &dyn Fn([f64; 2]) -> f64| {
            [
                (f([q[0] + ef, q[1]]) - f([q[0] - ef, q[1]])) / (2.0 * ef),
                (f([q[0], q[1] + el]) - f([q[0], q[1] - el])) / (2.0 * el),
            ]
        };
        let (j0, j1) = (d(&h), d(&h_f));
        let det = j0[0] * j1[1] - j0[1] * j1[0];
        if det == 0.0 || !det.is_finite() {
            return None;
        }
        let step = [(r[0] * j1[1] - r[1] * j0[1]) / det, (j0[0] * r[1] - j1[0] * r[0]) / det];
        q = [q[0] - step[0], q[1] - step[1]];
        if (step[0] / freq_hz).abs().max(step[1].abs()) > 0.2 {
            return None;
        }
        if (step[0] / freq_hz).abs() < 1e-13 && step[1].abs() < 1e-13 {
            return (h(q).abs() < 1e-11).then(|| LevelPoint { freq_hz: q[0], x_pp_m: q[1].exp() });
        }
    }
    None
}

/// How far along the curve (in `(f Hz, ln X)`) a vertex peak's refinement may look: the
/// distance to its neighbours, at least one grid step.
fn peak_reach(branch: &LevelBranch, before: &LevelPoint, at: &LevelPoint, after: &LevelPoint) -> f64 {
    let d = |p: &LevelPoint| (p.freq_hz - at.freq_hz).hypot((p.x_pp_m / at.x_pp_m).ln());
    d(before).max(d(after)).max(branch.grid_step_hz)
}

/// Local maxima of the mount amplitude along a level-set branch, refined.
pub fn branch_mount_maxima(system: &System, force: f64, branch: &LevelBranch) -> Vec<LevelPoint> {
    branch_mount_maxima_by(system, force, branch, refine_mount_peak)
}

/// The amplitudes of [`branch_mount_maxima`] (their places only to about 1e-8), refined by
/// [`refine_mount_peak_amplitude`].
pub fn branch_mount_maxima_amplitudes(system: &System, force: f64, branch: &LevelBranch) -> Vec<LevelPoint> {
    branch_mount_maxima_by(system, force, branch, refine_mount_peak_amplitude)
}

/// A refinement of a vertex peak: system, force, the vertex's frequency and amplitude, reach.
type PeakRefinement = fn(&System, f64, f64, f64, f64) -> Option<LevelPoint>;

fn branch_mount_maxima_by(
    system: &System,
    force: f64,
    branch: &LevelBranch,
    refine: PeakRefinement,
) -> Vec<LevelPoint> {
    let p = &branch.points;
    // The vertex peaks as (before, peak, after).
    let mut peaks: Vec<[usize; 3]> = (1..p.len().saturating_sub(1))
        .filter(|&k| p[k].x_pp_m >= p[k - 1].x_pp_m && p[k].x_pp_m > p[k + 1].x_pp_m)
        .map(|k| [k - 1, k, k + 1])
        .collect();
    if branch.kind == BranchKind::IsolatedClosed && p.len() > 2 {
        // The closing vertex repeats the first one: check the seam too.
        let n = p.len() - 1;
        if p[0].x_pp_m >= p[n - 1].x_pp_m && p[0].x_pp_m > p[1].x_pp_m {
            peaks.push([n - 1, 0, 1]);
        }
    }
    // Each refined on its own, on either core, in order.
    use rayon::prelude::*;
    peaks
        .into_par_iter()
        .map(|[before, k, after]| {
            let reach = peak_reach(branch, &p[before], &p[k], &p[after]);
            let refined = refine(system, force, p[k].freq_hz, p[k].x_pp_m, reach);
            refined.filter(|r| r.x_pp_m >= p[k].x_pp_m * (1.0 - 1e-12)).unwrap_or_else(|| p[k].clone())
        })
        .collect()
}

/// Amplitude (m p-p) of a response at a level-set point with force `force`.
pub fn response_amplitude_pp(system: &System, selector: &[f64], force: f64, p: &LevelPoint) -> f64 {
    receptance(system, selector, TWO_PI * p.freq_hz, p.x_pp_m).map_or(f64::NAN, |h| 2.0 * force * h.norm())
}

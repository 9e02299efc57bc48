//! A level-set grid computed where its contours can pass: `G` on a coarse grid first (every
//! [`BLOCK`]th node each way), then, for each force asked for, the fine nodes of the blocks of
//! cells the contour `G = F` can cross, kept for the next force. The contour is the one the
//! whole grid gives: a block is computed where its coarse corners lie on both sides of `F`,
//! or nearer `F` (in `ln G`) than the coarse grid's steps around it; and any block next to one
//! whose contour leaves through their shared edge is added until none is. Only a curve that
//! lies wholly inside blocks whose corners and neighbours all sit well away from `F` could be
//! missed: one smaller than a block, in a region where `G` varies less than its distance to
//! `F` (the tests compare the whole grid's contours on every shipped system).

use super::TWO_PI;
use crate::model::system::System;
use crate::solve::linear::Frozen;
use std::sync::RwLock;

/// Fine cells per block, each way.
pub const BLOCK: usize = 4;

/// How near `F` (in `ln G`), in units of the largest coarse step of `ln G` around a block, its
/// corners must come for the block to be computed.
const REACH: f64 = 3.0;

/// The fine values computed so far (NaN where not yet: `G` itself is never NaN, an infinite
/// `G` stands for a singular node) and which blocks are complete.
#[derive(Clone, Debug)]
pub struct BlockStore {
    pub g: Vec<f64>,
    done: Vec<bool>,
}

/// The values of a grid made from a system, by blocks.
#[derive(Debug)]
pub struct Blocks {
    system: System,
    nf: usize,
    nx: usize,
    /// Blocks each way.
    nbf: usize,
    nbx: usize,
    pub store: RwLock<BlockStore>,
}

impl Clone for Blocks {
    fn clone(&self) -> Self {
        let store = self.store.read().expect("level-set grid lock").clone();
        Blocks { system: self.system.clone(), store: RwLock::new(store), ..*self }
    }
}

fn block_count(nodes: usize) -> usize {
    (nodes - 1).div_ceil(BLOCK)
}

/// The fine index of coarse node `k`.
fn coarse(k: usize, nodes: usize) -> usize {
    (k * BLOCK).min(nodes - 1)
}

impl Blocks {
    /// The coarse nodes of the grid `freqs_hz` x `xs_pp_m`, the columns in parallel.
    pub fn new(system: &System, freqs_hz: &[f64], xs_pp_m: &[f64]) -> Blocks {
        let (nf, nx) = (freqs_hz.len(), xs_pp_m.len());
        let (nbf, nbx) = (block_count(nf), block_count(nx));
        let mut g = vec![f64::NAN; nf * nx];
        use rayon::prelude::*;
        // Each coarse column's coefficients once, then the rows in parallel: at each frequency
        // the rows the amplitude does not enter are eliminated once for every column.
        let columns: Vec<(usize, Frozen)> =
            (0..=nbx).map(|kj| coarse(kj, nx)).map(|j| (j, Frozen::new(system, xs_pp_m[j]))).collect();
        let rows: Vec<(usize, Vec<f64>)> = (0..=nbf)
            .into_par_iter()
            .map(|ki| {
                let i = coarse(ki, nf);
                let w = TWO_PI * freqs_hz[i];
                let shared = columns[0].1.eliminated(w);
                (i, columns.iter().map(|(j, frozen)| frozen.level_shared(shared.as_ref(), w, xs_pp_m[*j])).collect())
            })
            .collect();
        for (i, row) in rows {
            for ((j, _), v) in columns.iter().zip(row) {
                g[i * nx + j] = v;
            }
        }
        let store = BlockStore { g, done: vec![false; nbf * nbx] };
        Blocks { system: system.clone(), nf, nx, nbf, nbx, store: RwLock::new(store) }
    }

    /// The block of fine cell `(i, j)`.
    pub fn block_of(&self, i: usize, j: usize) -> usize {
        (i / BLOCK) * self.nbx + j / BLOCK
    }

    /// Computes the blocks the contour `G = force` can cross and returns which they are
    /// (indexed as [`block_of`](Self::block_of)); `None` once `cancelled` says so.
    pub fn fill_for(
        &self,
        freqs_hz: &[f64],
        xs_pp_m: &[f64],
        force: f64,
        cancelled: &(dyn Fn() -> bool + Sync),
    ) -> Option<Vec<bool>> {
        let mut needed = {
            let store = self.store.read().expect("level-set grid lock");
            self.near_contour(&store.g, force)
        };
        loop {
            if !self.compute(freqs_hz, xs_pp_m, &needed, cancelled) {
                return None;
            }
            let store = self.store.read().expect("level-set grid lock");
            let more = self.leaving(&store.g, force, &needed);
            if more.is_empty() {
                return Some(needed);
            }
            for b in more {
                needed[b] = true;
            }
        }
    }

    /// Blocks whose coarse corners straddle `ln F`, or come within [`REACH`] coarse steps of
    /// it (the largest step of `ln G` along the coarse edges of the block and its eight
    /// neighbours); every block with a corner where `G` is not finite.
    fn near_contour(&self, g: &[f64], force: f64) -> Vec<bool> {
        let (nbf, nbx, nx) = (self.nbf, self.nbx, self.nx);
        // ln(G / F) at each coarse node, once (a node is the corner of up to four blocks).
        let ln: Vec<f64> = (0..=nbf)
            .flat_map(|ki| (0..=nbx).map(move |kj| (ki, kj)))
            .map(|(ki, kj)| (g[coarse(ki, self.nf) * nx + coarse(kj, nx)] / force).ln())
            .collect();
        let c = |ki: usize, kj: usize| ln[ki * (nbx + 1) + kj];
        // Each block's coarse corners, and the largest coarse step of ln G on its four edges.
        let corners: Vec<[f64; 4]> = (0..nbf * nbx)
            .map(|b| {
                let (ki, kj) = (b / nbx, b % nbx);
                [c(ki, kj), c(ki + 1, kj), c(ki + 1, kj + 1), c(ki, kj + 1)]
            })
            .collect();
        let step: Vec<f64> =
            corners.iter().map(|cs| (0..4).map(|k| (cs[k] - cs[(k + 1) % 4]).abs()).fold(0.0, f64::max)).collect();
        (0..nbf * nbx)
            .map(|b| {
                let (ki, kj) = (b / nbx, b % nbx);
                let corners = corners[b];
                if corners.iter().any(|v| !v.is_finite()) {
                    return true;
                }
                if corners.iter().any(|v| v.signum() != corners[0].signum()) {
                    return true;
                }
                let mut around: f64 = 0.0;
                for bi in ki.saturating_sub(1)..(ki + 2).min(nbf) {
                    for bj in kj.saturating_sub(1)..(kj + 2).min(nbx) {
                        around = around.max(step[bi * nbx + bj]);
                    }
                }
                let nearest = corners.iter().map(|v| v.abs()).fold(f64::INFINITY, f64::min);
                !(nearest > REACH * around) || !around.is_finite()
            })
            .collect()
    }

    /// The fine nodes of the blocks `needed` not computed yet, the blocks in parallel. No lock
    /// is held while they compute: a worker waiting in the parallel loop may run another
    /// contour of this grid (a shared grid, contoured by several curves at once), which needs
    /// the lock itself. `false` where `cancelled` stopped it: the nodes computed are kept, and
    /// no block is marked complete.
    fn compute(
        &self,
        freqs_hz: &[f64],
        xs_pp_m: &[f64],
        needed: &[bool],
        cancelled: &(dyn Fn() -> bool + Sync),
    ) -> bool {
        let (nf, nx, nbx) = (self.nf, self.nx, self.nbx);
        // The blocks to do, and the nodes still missing in them, each once (a node on the side
        // two blocks share is marked by both), frequency by frequency: at each frequency the rows
        // the amplitude does not enter are eliminated once for all its nodes.
        let (blocks, nodes): (Vec<usize>, Vec<usize>) = {
            let store = self.store.read().expect("level-set grid lock");
            let blocks: Vec<usize> = (0..needed.len()).filter(|&b| needed[b] && !store.done[b]).collect();
            let mut listed = vec![false; nf * nx];
            for &b in &blocks {
                let (i0, j0) = ((b / nbx) * BLOCK, (b % nbx) * BLOCK);
                for j in j0..=(j0 + BLOCK).min(nx - 1) {
                    for i in i0..=(i0 + BLOCK).min(nf - 1) {
                        let k = i * nx + j;
                        if store.g[k].is_nan() {
                            listed[k] = true;
                        }
                    }
                }
            }
            (blocks, (0..nf * nx).filter(|&k| listed[k]).collect())
        };
        if blocks.is_empty() {
            return true;
        }
        // The coefficients at each amplitude the nodes need, once (blocks above one another
        // share their columns' amplitudes).
        let mut frozen: Vec<Option<Frozen>> = (0..nx).map(|_| None).collect();
        for &k in &nodes {
            let j = k % nx;
            if frozen[j].is_none() {
                frozen[j] = Some(Frozen::new(&self.system, xs_pp_m[j]));
            }
        }
        use rayon::prelude::*;
        let runs: Vec<&[usize]> = nodes.chunk_by(|a, b| a / nx == b / nx).collect();
        // A node left out once cancelled is NaN: not computed, as before.
        let values: Vec<f64> = runs
            .par_iter()
            .with_min_len(2)
            .flat_map_iter(|run| {
                let i = run[0] / nx;
                let w = TWO_PI * freqs_hz[i];
                let column = |k: usize| frozen[k % nx].as_ref().expect("every column's coefficients are evaluated");
                let shared = if cancelled() { None } else { column(run[0]).eliminated(w) };
                run.iter()
                    .map(|&k| {
                        if cancelled() {
                            return f64::NAN;
                        }
                        column(k).level_shared(shared.as_ref(), w, xs_pp_m[k % nx])
                    })
                    .collect::<Vec<f64>>()
            })
            .collect();
        let complete = !values.iter().any(|v| v.is_nan());
        let mut store = self.store.write().expect("level-set grid lock");
        for (&k, v) in nodes.iter().zip(values) {
            // Another contour may have computed it meanwhile: the same value, kept.
            if store.g[k].is_nan() {
                store.g[k] = v;
            }
        }
        if complete {
            for b in blocks {
                store.done[b] = true;
            }
        }
        complete
    }

    /// Blocks not in `needed` that the contour enters from one that is: a sign change of
    /// `G - force` on a fine edge of their shared side.
    fn leaving(&self, g: &[f64], force: f64, needed: &[bool]) -> Vec<usize> {
        let (nf, nx, nbf, nbx) = (self.nf, self.nx, self.nbf, self.nbx);
        let above = |i: usize, j: usize| g[i * nx + j] > force;
        let mut more = Vec::new();
        for b in (0..needed.len()).filter(|&b| needed[b]) {
            let (bi, bj) = (b / nbx, b % nbx);
            let (i0, i1) = (bi * BLOCK, ((bi + 1) * BLOCK).min(nf - 1));
            let (j0, j1) = (bj * BLOCK, ((bj + 1) * BLOCK).min(nx - 1));
            // (neighbour, whether its shared side has a crossing)
            let side_f = |i: usize| (j0..j1).any(|j| above(i, j) != above(i, j + 1));
            let side_x = |j: usize| (i0..i1).any(|i| above(i, j) != above(i + 1, j));
            let mut push = |nb: usize| {
                if !needed[nb] && !more.contains(&nb) {
                    more.push(nb);
                }
            };
            if bi > 0 && side_f(i0) {
                push(b - nbx);
            }
            if bi + 1 < nbf && side_f(i1) {
                push(b + nbx);
            }
            if bj > 0 && side_x(j0) {
                push(b - 1);
            }
            if bj + 1 < nbx && side_x(j1) {
                push(b + 1);
            }
        }
        more
    }
}

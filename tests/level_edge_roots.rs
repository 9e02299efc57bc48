//! Every level-set vertex is the root of `ln(G / F)` on its grid edge, placed from the edge's
//! known node values (Brent's method): it must be where the Illinois search the contour used
//! before places it, to 1e-12 relative, with `|ln(G / F)| < 1e-12` there, on every paper system at forces from small to
//! beyond the amplitude limit, and on a strongly hardening single mass.

use mountfrf::model::reference;
use mountfrf::model::system::System;
use mountfrf::solve::levelset::{edge_root, root_with_ends, GridSettings, LevelGrid, TWO_PI};
use mountfrf::solve::linear::{grid_level, level_function};
use std::cell::Cell;

/// Compares each vertex of the grid's branches at `force` with the Illinois root on its edge;
/// returns how many were compared and the largest relative difference of the vertices.
/// `evaluations` counts the level evaluations of the Illinois search and of the new one.
fn compare(name: &str, system: &System, force: f64, evaluations: &(Cell<usize>, Cell<usize>)) -> (usize, f64) {
    let grid = LevelGrid::new(system, &GridSettings::default());
    let (fs, xs) = (&grid.freqs_hz, &grid.xs_pp_m);
    let (mut compared, mut worst) = (0, 0.0f64);
    for branch in grid.branches(system, force) {
        for v in &branch.points {
            // A vertex on a horizontal edge keeps its amplitude exactly (x_a 1^t), one on a
            // vertical edge its frequency (f_a + 0 t).
            let (f_a, x_a, f_b, x_b) = if let Some(j) = xs.iter().position(|&x| x == v.x_pp_m) {
                let i = fs.partition_point(|&f| f <= v.freq_hz).saturating_sub(1).min(fs.len() - 2);
                (fs[i], xs[j], fs[i + 1], xs[j])
            } else {
                let i = fs.iter().position(|&f| f == v.freq_hz).unwrap_or_else(|| panic!("{name}: {v:?} on no edge"));
                let j = xs.partition_point(|&x| x <= v.x_pp_m).saturating_sub(1).min(xs.len() - 2);
                (fs[i], xs[j], fs[i], xs[j + 1])
            };
            let g = |t: f64| {
                (level_function(system, TWO_PI * (f_a + (f_b - f_a) * t), x_a * (x_b / x_a).powf(t)) / force).ln()
            };
            // The ends are the grid's nodes, as the grid computes them (x_a (x_b / x_a)^1 need
            // not be x_b to the bit).
            let node = |f: f64, x: f64| (grid_level(system, TWO_PI * f, x) / force).ln();
            let (ga, gb) = (node(f_a, x_a), node(f_b, x_b));
            let counted = |n: &Cell<usize>, t: f64| {
                n.set(n.get() + 1);
                g(t)
            };
            let old = root_with_ends(&|t| counted(&evaluations.0, t), 0.0, 1.0, ga, gb);
            let new = edge_root(&|t| counted(&evaluations.1, t), ga, gb);
            // The vertex is the new root's point.
            let at = |t: f64| (f_a + (f_b - f_a) * t, x_a * (x_b / x_a).powf(t));
            assert_eq!(at(new), (v.freq_hz, v.x_pp_m), "{name} at {force} N: the vertex is not the edge's root");
            // Where G is computed to its last bits only, ln(G / F) is noise within ~1e-13 of
            // the root (slopes of 0.05 an edge: a few 1e-12 of the edge): the two searches
            // may stop at different zeros of the noise. Both are the root to that accuracy:
            // the vertices agree to 1e-12 relative and the new one's residual is noise.
            let (p, q) = (at(old), at(new));
            let d = ((p.0 - q.0).abs() / p.0).max((p.1 - q.1).abs() / p.1);
            assert!(d <= 1e-12, "{name} at {force} N: vertex {v:?} {d:e} (relative) from the Illinois root");
            assert!(g(new).abs() < 1e-12, "{name} at {force} N: ln(G/F) = {} at the vertex {v:?}", g(new));
            worst = worst.max(d);
            compared += 1;
        }
    }
    (compared, worst)
}

#[test]
fn vertices_are_where_the_illinois_search_puts_them() {
    let (mut compared, mut worst) = (0, 0.0f64);
    let evaluations = (Cell::new(0), Cell::new(0));
    let mut systems: Vec<(String, System)> =
        reference::paper_cases().into_iter().map(|c| (c.name.to_string(), c.system)).collect();
    systems.push(("hardening single mass".into(), reference::duffing_like(10.0, 60.0, 1e5, 2e5)));
    for (name, system) in &systems {
        // The force for 1 mm p-p at the band's start, as a scale.
        let scale = level_function(system, TWO_PI * 0.5, 1e-3);
        for k in [2, 5, 8, 11] {
            let (n, w) = compare(name, system, scale * 10f64.powf(-3.0 + 0.45 * k as f64), &evaluations);
            compared += n;
            worst = worst.max(w);
        }
    }
    assert!(compared > 10_000, "{compared} vertices compared");
    // What the new search is for: fewer evaluations of G a vertex.
    let (old, new) = (evaluations.0.get(), evaluations.1.get());
    eprintln!(
        "level evaluations a vertex: Illinois {:.2}, Brent {:.2}",
        old as f64 / compared as f64,
        new as f64 / compared as f64
    );
    assert!(new < old, "{new} evaluations against the Illinois search's {old}");
    eprintln!("{compared} vertices within {worst:.2e} (relative) of the Illinois roots");
}

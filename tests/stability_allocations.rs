//! The stability samples allocate nothing a point but its eigenvalues' list once a thread's
//! buffers ([`PointWorkspace`]) have held a branch's pencils, and the reused buffers give the
//! bits of fresh ones: every paper case's branch, counted by a global allocator that counts the
//! allocations of the thread that asks.

mod common;

use common::{paper_cases, settings};
use mountfrf::analysis::{force_for_x_max, AnalysisError};
use mountfrf::solve::hbm::HbmProblem;
use mountfrf::solve::stability::{point_stability, point_stability_with, PointStability, PointWorkspace};
use std::alloc::{GlobalAlloc, Layout, System as Heap};
use std::cell::Cell;

thread_local! {
    static ALLOCATIONS: Cell<usize> = const { Cell::new(0) };
}

fn count() {
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

/// The system allocator, each allocation and reallocation counted on its thread.
struct Counting;

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        unsafe { Heap.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { Heap.dealloc(ptr, layout) }
    }

    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        unsafe { Heap.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static COUNTING: Counting = Counting;

fn allocations() -> usize {
    ALLOCATIONS.with(Cell::get)
}

fn bits(p: &PointStability) -> Vec<u64> {
    let counts = [p.unstable_real, p.unstable_complex_pairs, p.fast_unstable_pairs.unwrap_or(usize::MAX)];
    let lambdas = p.eigenvalues.iter().flat_map(|l| [l.re.to_bits(), l.im.to_bits()]);
    counts.iter().map(|&c| c as u64).chain([p.max_real_part.to_bits()]).chain(lambdas).collect()
}

#[test]
fn a_point_allocates_only_its_eigenvalues_once_the_buffers_have_held_the_branch() {
    let mut branches = 0;
    for (name, sys, targets) in paper_cases() {
        let x = targets[0];
        let r = match force_for_x_max(&sys, x * 1e-3, &settings()) {
            Ok(r) => r,
            Err(AnalysisError::Unreachable { .. }) => continue,
            Err(e) => panic!("{name} X_max {x}: {e}"),
        };
        let problem = HbmProblem::new(&sys, r.force);
        let points = &r.sweep.points;
        let mut ws = PointWorkspace::new(&problem);
        // The first pass sizes the buffers; the second, point by point, against fresh buffers.
        points.iter().for_each(|p| drop(point_stability_with(&problem, &p.xi, p.w, &mut ws)));
        let mut reused = 0;
        for (i, p) in points.iter().enumerate() {
            let fresh = point_stability(&problem, &p.xi, p.w);
            let before = allocations();
            let st = point_stability_with(&problem, &p.xi, p.w, &mut ws);
            reused += allocations() - before;
            assert!(!st.eigenvalues.is_empty(), "{name} point {i}: no eigenvalues");
            assert_eq!(bits(&st), bits(&fresh), "{name} point {i}: reused buffers give other bits");
        }
        assert_eq!(reused, points.len(), "{name} at {x} mm: {reused} allocations over {} points", points.len());
        branches += 1;
    }
    assert!(branches >= 4, "{branches} branches");
}

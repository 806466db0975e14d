//! A steady-state planning cycle allocates nothing: the buffers are reused.
#![allow(unsafe_code)] // the counting allocator below

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell as Flag;
use std::sync::atomic::{AtomicUsize, Ordering};

mod common;

use vern_core::*;
use vern_planner::{DwaConfig, DwaPlanner};

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    // Only the measuring thread counts: the test harness's own threads allocate as they like.
    static COUNTING: Flag<bool> = const { Flag::new(false) };
}

fn count() {
    if COUNTING.try_with(Flag::get).unwrap_or(false) {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
    }
}

// SAFETY: forwards every call to the system allocator unchanged; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        count();
        // SAFETY: the caller's contract is passed on.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: the caller's contract is passed on.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        count();
        // SAFETY: the caller's contract is passed on.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn cycles(cfg: DwaConfig, map: &Grid<f32>, regions: &[TileRegion]) -> usize {
    let mut planner = DwaPlanner::new(cfg, common::round_body()).unwrap();
    let mut velocity = Twist2::ZERO;
    let mut run = |planner: &mut DwaPlanner, n: usize| {
        for _ in 0..n {
            let req = PlanRequest {
                costmap: map,
                lethal_threshold: common::lethal(),
                goal: Point2::new(3.0, 1.0),
                velocity,
                regions,
                path: &[],
                speed_limit: None,
                distance: None,
            };
            if let Plan::Move(cmd) = planner.plan(&req).unwrap() {
                velocity = cmd.twist;
            }
        }
    };
    // Warm up: the first cycles size the buffers.
    run(&mut planner, 3);
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    COUNTING.with(|c| c.set(true));
    run(&mut planner, 20);
    COUNTING.with(|c| c.set(false));
    ALLOCATIONS.load(Ordering::Relaxed) - before
}

#[test]
fn steady_state_cycle_allocates_nothing() {
    let mut map = Grid::new(GridGeometry::centered(200, 200, 0.05).unwrap(), 0.0f32);
    for (i, v) in map.data_mut().iter_mut().enumerate() {
        // Grass everywhere, a few trees, and enough lethal cells for the distance transform.
        *v = match i % 97 {
            0 => 100.0,
            1..=30 => 20.0,
            _ => 0.0,
        };
    }
    let cells: Vec<Cell> = (0..2000)
        .map(|i| Cell::new(100 + i % 40, 100 + i / 40))
        .collect();
    let regions = [TileRegion {
        tile: 0,
        class: VegetationClass::DenseGrass,
        cost: 25.0,
        kappa: 0.6,
        cells,
    }];
    assert_eq!(cycles(DwaConfig::default(), &map, &regions), 0);
    assert_eq!(cycles(DwaConfig::spot_holonomic(), &map, &regions), 0);
    // And with few lethal cells (the list strategy).
    let sparse = Grid::new(*map.geometry(), 0.0f32);
    assert_eq!(cycles(DwaConfig::spot(), &sparse, &[]), 0);
}

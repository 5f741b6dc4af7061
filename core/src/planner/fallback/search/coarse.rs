//! The coarse pre-check of a grid search: whether the search could
//! succeed at all, judged on blocks of cells, so that a search that must
//! fail does not fill the robot's whole free space to find out.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use crate::focal_plane::FocalPlane;

use super::{GRID_DEG, STEPS};

/// Cells per side of the blocks of the coarse pre-check, coarsest first:
/// each level proves more searches fail (a finer block has less slack),
/// for more clearances. With 4 alone, failing searches that it let
/// through were most of the planning time at 500 robots; 4, 2 and 1 (the
/// last a flood of the cells that keep the margin, without the steps'
/// checks in between) planned `csa plan --layout hex:500 --seed 0` in 4.4
/// s against 6.5 s, and 100 bench scenarios in 6.8 s against 7.8 s
/// (`docs/algorithm.md`).
pub(super) const COARSE_BLOCKS: [i64; 3] = [4, 2, 1];

/// How far any point of a robot's capsule moves when each joint turns by
/// up to half a block (mm): from a block's centre to any of its cells.
pub(super) fn coarse_slack_mm(plane: &FocalPlane, block: i64) -> f64 {
    let half = (block - 1) as f64 / 2.0 * GRID_DEG;
    plane.geometry.arm_travel_mm(half, half)
}

/// Whether the grid search could succeed, judged on blocks of `block` x
/// `block` cells: `false` only when it surely fails. A failed search fills
/// the robot's whole free space (tens of thousands of cells, most of a
/// retraction's time where robots are stuck); this fills it in blocks (of 4
/// cells: a sixteenth of the clearances).
///
/// Why `false` is sure: a block is passable when the clearance at its
/// centre (`clearance(ka, kb)`, fractional cell offsets from the start) is
/// at least `floor_mm`, the margin less [`coarse_slack_mm`], or when it
/// holds the start cell. Every cell of a fine path but the start keeps the
/// margin, so its block's centre keeps the margin less the slack; steps
/// between neighbouring cells are steps between the same or neighbouring
/// blocks; and the path ends on a cell within a step of the goal
/// (`near_goal(ka, kb)`, whole cell offsets), whose block is searched
/// for. So a fine path maps onto a block path that this finds.
///
/// The grid is given as its cells' offsets from the start, lowest and
/// highest, in alpha and in beta; `seen` is working space.
pub(super) fn coarse_reachable(
    block: i64,
    ((a_lo, a_hi), (b_lo, b_hi)): ((i64, i64), (i64, i64)),
    mut clearance: impl FnMut(f64, f64) -> f64,
    near_goal: impl Fn(i64, i64) -> bool,
    towards: impl Fn(f64, f64) -> f64,
    floor_mm: f64,
    seen: &mut Marks,
) -> bool {
    let blocks = |lo: i64, hi: i64| (hi - lo) / block + 1;
    let (na, nb) = (blocks(a_lo, a_hi), blocks(b_lo, b_hi));
    // A block's cells, as offsets from the start: lo..=hi on each axis.
    let span = |lo: i64, hi: i64, k: i64| (lo + k * block, (lo + k * block + block - 1).min(hi));
    let is_goal = |x: i64, y: i64| {
        let ((a0, a1), (b0, b1)) = (span(a_lo, a_hi, x), span(b_lo, b_hi, y));
        (b0..=b1).any(|kb| (a0..=a1).any(|ka| near_goal(ka, kb)))
    };
    let start = ((-a_lo) / block, (-b_lo) / block);
    seen.clear((na * nb) as usize);
    let index = |x: i64, y: i64| (x + y * na) as usize;
    seen.mark(index(start.0, start.1));
    // Best first, nearest the goal (`towards`, fractional cell offsets):
    // the answer is the same in any order, and where it is yes this one
    // finds it soonest.
    let key = |x: i64, y: i64| {
        let ((a0, a1), (b0, b1)) = (span(a_lo, a_hi, x), span(b_lo, b_hi, y));
        Reverse(((towards((a0 + a1) as f64 / 2.0, (b0 + b1) as f64 / 2.0)) * 1e6) as i64)
    };
    let mut todo = BinaryHeap::from([(key(start.0, start.1), start)]);
    while let Some((_, (x, y))) = todo.pop() {
        if is_goal(x, y) {
            return true;
        }
        for (dx, dy) in STEPS {
            let (nx, ny) = (x + dx, y + dy);
            if nx < 0 || ny < 0 || nx >= na || ny >= nb || seen.seen(index(nx, ny)) {
                continue;
            }
            seen.mark(index(nx, ny));
            let ((a0, a1), (b0, b1)) = (span(a_lo, a_hi, nx), span(b_lo, b_hi, ny));
            let centre = ((a0 + a1) as f64 / 2.0, (b0 + b1) as f64 / 2.0);
            if clearance(centre.0, centre.1) >= floor_mm {
                todo.push((key(nx, ny), (nx, ny)));
            }
        }
    }
    false
}

/// The blocks a coarse pre-check has seen, kept between checks: a check
/// sees a few of up to 130,000 blocks, and a fresh array zeroed for each
/// was 2 % of the instructions of `csa plan --layout hex:500 --seed 0`. A
/// block is seen when its entry holds the current check's number; a
/// byte, cleared once every 255 checks (with 4 bytes, 0.9 MiB more peak
/// heap at 19 robots).
#[derive(Default)]
pub(super) struct Marks {
    check: u8,
    of: Vec<u8>,
}

impl Marks {
    /// Ready for a check of `n` blocks, none seen.
    pub(super) fn clear(&mut self, n: usize) {
        self.check = self.check.wrapping_add(1);
        if self.check == 0 {
            self.of.fill(0);
            self.check = 1;
        }
        if self.of.len() < n {
            self.of.resize(n, 0);
        }
    }

    pub(super) fn seen(&self, k: usize) -> bool {
        self.of[k] == self.check
    }

    pub(super) fn mark(&mut self, k: usize) {
        self.of[k] = self.check;
    }
}

//! What a lead's searches share: where a robot standing at a lattice
//! cell could not wait because of one neighbour, and whether a step
//! between two cells keeps clear of one.
//!
//! A lead ([`super::super::lead`]) searches the same robots again and
//! again, each time with one or two neighbours on other paths: the leader
//! seeing the robots in its way for longer, stopping short elsewhere, a
//! robot making room for one path of the leader and then for another. A
//! cell's safe intervals ([`super::around::Around::intervals`]) are the
//! steps no neighbour bars; which steps one neighbour bars depends on the
//! robot's pose, the steps looked at, and that neighbour alone (its path,
//! its speed, how long it is seen, the margin). Kept per neighbour, what
//! a search worked out is taken by the next one wherever that neighbour
//! is as it was. On `csa plan --layout hex:100 --seed 0 --revisions 0`
//! 58 % of the (cell, neighbour) checks that came near enough to check a
//! step were repeats within one lead (`docs/algorithm.md`). So with the
//! steps between cells: whether one keeps the margin from a neighbour is
//! kept where the quick bound does not settle it (130,000 such checks
//! there, 87,000 of them repeats).
//!
//! Kept for one lead only. Kept for the whole shortening instead (up to
//! [`MOST_KEPT`] entries), the same plans took fewer instructions on
//! `hex:100` seed 0 (11.04e9 against 11.06e9; 13.63e9 with nothing kept)
//! but more time (2.90 s against 2.56 s, 3.04 s with nothing kept; four
//! runs of each in turn): a larger table is slower to reach.

use std::cell::RefCell;

use rustc_hash::FxHashMap;

use crate::robot::JointAngles;
use crate::trajectory::RobotTrajectory;

/// A cell and its steps looked at for one neighbour as it stands: the
/// robot, the bits of the cell's joint angles, the first and the last
/// step, and the neighbour's [`Waits::standing`].
type Key = (u32, u64, u64, u32, u32, u32);

/// A step between two cells for one neighbour as it stands: the robot,
/// the bits of the two cells' joint angles, the step, and the
/// neighbour's [`Waits::standing`].
type Step = (u32, [u64; 4], u32, u32);

/// The most (cell, neighbour) entries kept, and the most steps between
/// cells, a guard on memory: past it they are all dropped, and the
/// searches start keeping them again. About 80 bytes each with their
/// steps, 10 MB at most (and 7.5 MB of steps). On `csa plan --layout
/// hex:100 --seed 0 --revisions 0` the largest of its 8 leads kept 93,394
/// (282,434 in all), on `hex:500` seeds 0 and 3 49,626 and 62,069.
const MOST_KEPT: usize = 1 << 17;

/// Per (cell, neighbour), the steps a wait there fails to keep the
/// margin from it; the neighbours as they stand, numbered.
#[derive(Default)]
pub(in crate::planner::shortcut) struct Waits {
    /// The numbers given so far, by standing: a number is never given
    /// again, even once the entries are dropped, so a search that holds
    /// one from before never reads another neighbour's entry.
    standings: RefCell<(FxHashMap<Vec<u64>, u32>, u32)>,
    barred: RefCell<FxHashMap<Key, Box<[u32]>>>,
    /// Per step between two cells, and neighbour, whether it keeps the
    /// margin.
    steps: RefCell<FxHashMap<Step, bool>>,
}

impl Waits {
    /// How many (cell, neighbour) entries are kept.
    #[cfg(test)]
    pub(super) fn len(&self) -> usize {
        self.barred.borrow().len()
    }

    /// The number of neighbour `n` on `path`, at its top capsule-point
    /// speed `speed_mm_s` (mm/s), seen for its first `seen` steps, with
    /// `margin_mm` kept (mm): the same number for the same bits.
    pub(super) fn standing(
        &self,
        n: usize,
        path: &RobotTrajectory,
        speed_mm_s: f64,
        seen: u32,
        margin_mm: f64,
    ) -> u32 {
        let points = path.alpha.points.iter().chain(&path.beta.points);
        let key: Vec<u64> = [
            n as u64,
            u64::from(seen),
            speed_mm_s.to_bits(),
            margin_mm.to_bits(),
            path.alpha.points.len() as u64,
        ]
        .into_iter()
        .chain(points.flat_map(|&(t, a)| [t.to_bits(), a.to_bits()]))
        .collect();
        let (standings, given) = &mut *self.standings.borrow_mut();
        *standings.entry(key).or_insert_with(|| {
            *given += 1;
            *given
        })
    }

    /// The steps from `first` to before `last` that robot `i` waiting at
    /// `a` cannot wait over for the neighbour numbered `standing`, worked
    /// out by `work_out` into `buffer` where not known yet, handed to
    /// `take`.
    pub(super) fn barred(
        &self,
        (i, a, (first, last), standing): (usize, JointAngles, (u32, u32), u32),
        buffer: &mut Vec<u32>,
        work_out: impl FnOnce(&mut Vec<u32>),
        take: impl FnOnce(&[u32]),
    ) {
        let key = (
            i as u32,
            a.alpha.to_bits(),
            a.beta.to_bits(),
            first,
            last,
            standing,
        );
        if let Some(steps) = self.barred.borrow().get(&key) {
            take(steps);
            return;
        }
        work_out(buffer);
        take(buffer);
        let mut barred = self.barred.borrow_mut();
        if barred.len() >= MOST_KEPT {
            *barred = FxHashMap::default();
            self.standings.borrow_mut().0.clear();
        }
        barred.insert(key, Box::from(&buffer[..]));
    }

    /// Whether robot `i` stepping from `a` to `b` over step `k` keeps the
    /// margin from the neighbour numbered `standing`, worked out by
    /// `work_out` where not known yet.
    pub(super) fn step_clear(
        &self,
        i: usize,
        (a, b): (JointAngles, JointAngles),
        k: u32,
        standing: u32,
        work_out: impl FnOnce() -> bool,
    ) -> bool {
        let bits = [a.alpha, a.beta, b.alpha, b.beta].map(f64::to_bits);
        let key = (i as u32, bits, k, standing);
        if let Some(&clear) = self.steps.borrow().get(&key) {
            return clear;
        }
        let clear = work_out();
        let mut steps = self.steps.borrow_mut();
        if steps.len() >= MOST_KEPT {
            *steps = FxHashMap::default();
        }
        steps.insert(key, clear);
        clear
    }
}

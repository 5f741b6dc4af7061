//! What a shortening's searches share: where a robot standing at a
//! lattice cell could not wait because of one neighbour, whether a step
//! between two cells keeps clear of one, and the pair searches that
//! found none ([`super::no_pair`]).
//!
//! The shortening searches the same robots again and again, each time
//! with one or two neighbours on other paths: a late robot tried again
//! once a neighbour in its way has moved, a leader
//! ([`super::super::lead`]) seeing the robots in its way for longer or
//! stopping short elsewhere, a robot making room for one path of the
//! leader and then for another. A cell's safe intervals
//! ([`super::around::Around::intervals`]) are the steps no neighbour
//! bars; which steps one neighbour bars depends on the robot's pose and
//! that neighbour alone (its path, its speed, how long it is seen, the
//! margin), each step's verdict on that step alone. Kept per neighbour,
//! what a search worked out is taken by the next one wherever that
//! neighbour is as it was: on `csa plan --layout hex:100 --seed 0
//! --revisions 0` 58 % of the (cell, neighbour) checks that came near
//! enough to check a step were repeats within one lead
//! (`docs/algorithm.md`). So with the steps between cells: whether one
//! keeps the margin from a neighbour is kept where the quick bound does
//! not settle it (130,000 such checks there, 87,000 of them repeats).
//!
//! One table for the whole shortening (on the coarse lattice, and
//! another on the fine one), each entry with the steps it was worked out
//! over: a search that looks at fewer steps (a robot's due time only
//! comes earlier) takes the entry's, and one that looks at more works
//! out only the steps past it. Against a table per lead for the same
//! cell and steps only, the same plans took 13 % fewer instructions on
//! 20 bench scenarios, 8 % fewer on `hex:100` seed 0 and 6 % fewer on
//! `hex:1000` seed 2, for a few MiB more memory and no clear change in
//! time (`docs/algorithm.md`, "What the shortening's searches share").

use std::cell::RefCell;

use rustc_hash::FxHashMap;

use crate::robot::JointAngles;
use crate::trajectory::RobotTrajectory;

use super::no_pair::{NoPairs, PairRead};

/// A cell for one neighbour as it stands: the robot, the bits of the
/// cell's joint angles, and the neighbour's [`Waits::standing`].
type Key = (u32, u64, u64, u32);

/// A robot and one neighbour as it stands ([`Waits::standing`]).
type Whose = (u32, u32);

/// A step between two cells: the bits of the two cells' joint angles,
/// and the step.
type Step = ([u64; 4], u32);

/// The most (cell, neighbour) entries kept, and the most steps between
/// cells, a guard on memory: past it they are all dropped, and the
/// searches start keeping them again. Seven eighths of 2^17, the most a
/// table of 2^17 places holds before it grows: 41 bytes a place for the
/// entries (5.1 MiB) and 57 for the steps (7.1 MiB; the steps, kept in
/// many small tables, counted over all of them). On `csa plan
/// --layout hex:100 --seed 0 --revisions 0` the largest of its 8 leads
/// kept 93,394 entries (282,434 in all), on `hex:500` seeds 0 and 3
/// 49,626 and 62,069.
const MOST_KEPT: usize = (1 << 17) - (1 << 14);

/// The most barred steps kept over all entries, a guard on memory as
/// [`MOST_KEPT`] is (4 MiB).
const MOST_BARRED: usize = 1 << 20;

/// The (cell, neighbour) entries: where each one's steps are, all of
/// them in one list (a list of its own for each entry was an allocation
/// each, and most of an entry's memory).
#[derive(Default)]
struct Kept {
    at: FxHashMap<Key, Span>,
    /// Each entry's barred steps, in order, one run after another (an
    /// entry worked out again for a wider window leaves its old run).
    steps: Vec<u32>,
}

/// Per robot and neighbour as it stands, then per step between two
/// cells, whether the step keeps the margin from it.
#[derive(Default)]
struct Steps {
    at: FxHashMap<Whose, FxHashMap<Step, bool>>,
    /// How many steps `at` holds in all.
    len: usize,
}

/// An entry's window (its first step and the step past its last) and
/// its run of barred steps in [`Kept::steps`].
#[derive(Clone, Copy)]
struct Span {
    first: u32,
    last: u32,
    start: u32,
    len: u32,
}

impl Span {
    fn run(&self) -> std::ops::Range<usize> {
        self.start as usize..(self.start + self.len) as usize
    }
}

/// Per (cell, neighbour), the steps a wait there fails to keep the
/// margin from it; the neighbours as they stand, numbered.
#[derive(Default)]
pub(in crate::planner::shortcut) struct Waits {
    /// The numbers given so far, by standing: a number is never given
    /// again, even once the entries are dropped, so a search that holds
    /// one from before never reads another neighbour's entry.
    standings: RefCell<(FxHashMap<Vec<u64>, u32>, u32)>,
    barred: RefCell<Kept>,
    /// Per step between two cells, and neighbour, whether it keeps the
    /// margin: a table per robot and neighbour. One table for all, its
    /// entries 57 bytes a place, held its old and its doubled room at
    /// once each time it grew on its way to [`MOST_KEPT`] (7.1 MiB), and
    /// again after each drop; many small tables grow one at a time,
    /// which is where we take the memory saved to come from. The same
    /// plans (20 bench scenarios, `hex:1000` seeds 0 to 2); largest
    /// resident set (GNU `time`) of the 20 bench scenarios 34.9 -> 24.0
    /// MB, for 0.2 % more instructions (`valgrind --tool=cachegrind`).
    /// Kept so for the (cell, neighbour) entries too, the instructions
    /// were 4.5 % more and the simulated first-level misses 13 % more:
    /// they are read for every cell, the steps only where the quick bound
    /// does not settle one.
    steps: RefCell<Steps>,
    /// The pair searches that found none.
    no_pairs: RefCell<NoPairs>,
}

impl Waits {
    /// How many (cell, neighbour) entries are kept.
    #[cfg(test)]
    pub(super) fn len(&self) -> usize {
        self.barred.borrow().at.len()
    }

    /// How many pair searches that found none are kept.
    #[cfg(test)]
    pub(in crate::planner::shortcut) fn no_pairs(&self) -> usize {
        self.no_pairs.borrow().len()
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
    /// `a` cannot wait over for the neighbour numbered `standing`, handed
    /// to `take`. What is not kept yet is worked out by `work_out` (the
    /// steps barred from a first step to before a last, appended to a
    /// list), `buffer` its working list: each step's verdict depends on
    /// that step alone, so steps kept from a wider window are taken as
    /// they are, and a window that reaches past the one kept is worked
    /// out only where it does.
    pub(super) fn barred(
        &self,
        (i, a, (first, last), standing): (usize, JointAngles, (u32, u32), u32),
        buffer: &mut Vec<u32>,
        work_out: impl Fn((u32, u32), &mut Vec<u32>),
        take: impl FnOnce(&[u32]),
    ) {
        let key = (i as u32, a.alpha.to_bits(), a.beta.to_bits(), standing);
        let mut kept = self.barred.borrow_mut();
        let Kept { at, steps } = &mut *kept;
        let span = at.get(&key).copied();
        let within = |run: &[u32]| {
            let (lo, hi) = (
                run.partition_point(|&k| k < first),
                run.partition_point(|&k| k < last),
            );
            lo..hi
        };
        // The argument checked where it is cheap to (tests): what is
        // handed on is what working the steps out whole gives.
        let whole = |answer: &[u32]| {
            let mut fresh = Vec::new();
            work_out((first, last), &mut fresh);
            fresh == answer
        };
        if let Some(s) = span
            && s.first <= first
            && last <= s.last
        {
            let run = &steps[s.run()];
            let answer = &run[within(run)];
            debug_assert!(whole(answer), "robot {i}: kept steps not worked out so");
            take(answer);
            return;
        }
        buffer.clear();
        let (lo, hi) = match span {
            Some(s) => {
                if first < s.first {
                    work_out((first, s.first), buffer);
                }
                buffer.extend_from_slice(&steps[s.run()]);
                if s.last < last {
                    work_out((s.last, last), buffer);
                }
                (first.min(s.first), last.max(s.last))
            }
            None => {
                work_out((first, last), buffer);
                (first, last)
            }
        };
        if at.len() >= MOST_KEPT || steps.len() + buffer.len() > MOST_BARRED {
            at.clear();
            steps.clear();
            self.standings.borrow_mut().0.clear();
        }
        let span = Span {
            first: lo,
            last: hi,
            start: steps.len() as u32,
            len: buffer.len() as u32,
        };
        at.insert(key, span);
        steps.extend_from_slice(buffer);
        let answer = &buffer[within(buffer)];
        debug_assert!(whole(answer), "robot {i}: widened steps not worked out so");
        take(answer);
    }

    /// Whether a pair search that reads `read` is known to find no pair
    /// ([`NoPairs::known`]).
    pub(super) fn found_no_pair(&self, read: &PairRead) -> bool {
        self.no_pairs.borrow().known(read)
    }

    /// Keeps a pair search that found none: what it read, and the
    /// neighbours that barred anything, per robot.
    pub(super) fn no_pair(&self, read: PairRead, barring: [Vec<usize>; 2]) {
        self.no_pairs.borrow_mut().add(read, barring);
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
        let (whose, key) = ((i as u32, standing), (bits, k));
        let known = self
            .steps
            .borrow()
            .at
            .get(&whose)
            .and_then(|s| s.get(&key).copied());
        if let Some(clear) = known {
            return clear;
        }
        let clear = work_out();
        let mut steps = self.steps.borrow_mut();
        if steps.len >= MOST_KEPT {
            *steps = Steps::default();
        }
        if steps
            .at
            .entry(whose)
            .or_default()
            .insert(key, clear)
            .is_none()
        {
            steps.len += 1;
        }
        clear
    }
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::*;

    /// An entry answers any steps within the ones it was worked out
    /// over, and steps reaching past them are worked out only where they
    /// do; each answer is what working the steps out whole gives. Another
    /// neighbour's entry is its own.
    #[test]
    fn kept_steps_answer_within_and_are_worked_out_only_past_them() {
        let waits = Waits::default();
        // A neighbour barring every third step.
        let bars = |(from, last): (u32, u32), into: &mut Vec<u32>| {
            into.extend((from..last).filter(|k| k % 3 == 0));
        };
        let mut asked = Vec::new();
        let a = JointAngles::new(10.0, 170.0);
        let mut buffer = Vec::new();
        let windows = [
            (5, 20),
            (8, 12),
            (5, 20),
            (2, 30),
            (0, 40),
            (10, 11),
            (35, 50),
        ];
        for (standing, window) in windows.into_iter().map(|w| (1, w)).chain([(2, (8, 12))]) {
            let (mut got, this) = (Vec::new(), RefCell::new(Vec::new()));
            let work_out = |w: (u32, u32), into: &mut Vec<u32>| {
                this.borrow_mut().push((standing, w));
                bars(w, into);
            };
            waits.barred((0, a, window, standing), &mut buffer, work_out, |steps| {
                got = steps.to_vec();
            });
            let mut whole = Vec::new();
            bars(window, &mut whole);
            assert_eq!(got, whole, "neighbour {standing}, steps {window:?}");
            // A debug build works the steps out whole once more, last, to
            // check its answer.
            let mut this = this.into_inner();
            if cfg!(debug_assertions) {
                assert_eq!(this.pop(), Some((standing, window)));
            }
            asked.extend(this);
        }
        assert_eq!(
            asked,
            [
                (1, (5, 20)),
                (1, (2, 5)),
                (1, (20, 30)),
                (1, (0, 2)),
                (1, (30, 40)),
                (1, (40, 50)),
                (2, (8, 12)),
            ]
        );
        assert_eq!(waits.len(), 2);
    }
}

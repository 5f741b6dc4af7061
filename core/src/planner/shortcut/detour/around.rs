//! What a step of the searched robot must keep from its neighbours,
//! step by step over the plan: their capsules at each step, how far they
//! move within it, and discs holding them over blocks of steps.

use std::cell::{Cell, RefCell};
use std::rc::Rc;

use glam::DVec2;

use crate::collision::{Capsule, Circle, least};
use crate::planner::sampling::{HAIR_MM, Mover, keeps_margin, proven_clear};
use crate::robot::JointAngles;
use crate::trajectory::JointPath;

use super::super::MIN_STEP_MM;
use super::Others;

/// A neighbour's capsule at a step, with its axis' midpoint and half
/// length for a quick bound: two capsules whose midpoints are farther
/// apart than the half lengths and radii keep at least the difference.
#[derive(Clone, Copy)]
pub(super) struct Standing {
    capsule: Capsule,
    mid: DVec2,
    reach: f64,
}

impl Standing {
    pub(super) fn of(capsule: Capsule) -> Self {
        let s = capsule.segment;
        Self {
            capsule,
            mid: (s.a + s.b) / 2.0,
            reach: s.a.distance(s.b) / 2.0 + capsule.radius_mm,
        }
    }

    /// The clearance to `other` (mm).
    pub(super) fn clearance(&self, other: &Standing) -> f64 {
        self.capsule.clearance(&other.capsule)
    }

    /// A lower bound of the clearance to `other` (mm), from the midpoints.
    fn bound(&self, other: &Standing) -> f64 {
        self.mid.distance(other.mid) - self.reach - other.reach
    }

    /// A lower bound of the clearance to `other` (mm), and the clearance
    /// itself where the quick bound is under `keep` (mm): the bound is
    /// then the clearance, so it keeps `keep` exactly where the clearance
    /// does.
    fn bounded(&self, other: &Standing, keep: f64) -> (f64, Option<f64>) {
        let bound = self.bound(other);
        if bound >= keep {
            return (bound, None);
        }
        let e = self.capsule.clearance(&other.capsule);
        (e, Some(e))
    }
}

/// Robot i's surroundings over time: its neighbours as they stand at each
/// step, and what a step of robot i must keep from them.
pub(super) struct Around<'a> {
    w: &'a Others<'a>,
    i: usize,
    /// Its neighbours but the ghosts ([`Others::ghosts`]), unless they are
    /// seen for a while ([`Others::ghosts_seen_s`]).
    nbrs: Vec<usize>,
    /// Per neighbour, the steps it is seen in: all but a ghost's.
    seen: Vec<u32>,
    /// Neighbour j at step k: `stand[k * nbrs.len() + j]`.
    stand: Vec<Standing>,
    /// The last step: every neighbour stands for good from there on.
    pub(super) steps: u32,
    moving_until: Vec<f64>,
    fiducials: Vec<Circle>,
    /// Robot i's top capsule-point speed (mm/s).
    v_i: f64,
    /// Neighbour j's capsule-point travel over step k (mm):
    /// `travel[k * nbrs.len() + j]`.
    travel: Vec<f64>,
    /// Per neighbour, per block of [`BLOCK`] steps (the steps of the
    /// block and the next one): a disc holding its capsule throughout,
    /// as centre and radius (mm).
    blocks: Vec<Vec<(DVec2, f64)>>,
    /// Per neighbour, whether it ever barred a step or a wait checked.
    barred: Vec<Cell<bool>>,
    /// Per neighbour, its number in [`Others::waits`], where there is one.
    standings: Vec<u32>,
    /// What [`Around::intervals`] works in, kept from cell to cell.
    scratch: RefCell<Scratch>,
}

/// [`Around::intervals`]' working buffers: a search works out the
/// intervals of thousands of cells, and allocating these for each was
/// most of a plan's allocations (`valgrind --tool=dhat`, bench seed 3).
#[derive(Default)]
struct Scratch {
    /// Per step, whether the wait is open yet.
    open: Vec<bool>,
    /// The steps one neighbour bars ([`Around::barred_waits`]).
    barred: Vec<u32>,
    /// The runs of open steps.
    runs: Vec<(u32, u32)>,
}

/// Steps per block of [`Around::blocks`]: a block whose disc is far
/// settles its steps at once, one that comes near is checked step by
/// step. Instructions (`valgrind --tool=cachegrind`, first 3 bench
/// scenarios, the same plans each): 2.517e9 with 2, 2.435e9 with 4,
/// 2.419e9 with 6, 2.418e9 with 8, 2.432e9 with 12, 2.451e9 with 16; on
/// `csa plan --layout hex:500 --seed 0 --revisions 0` 13.54e9 with 4,
/// 13.37e9 with 8.
const BLOCK: u32 = 8;

/// How many times [`Around::pair_clear`] halves a step to prove it clear
/// before it samples it by conservative advancement.
const PROOF_DEPTH: u32 = 6;

impl<'a> Around<'a> {
    pub(super) fn new(w: &'a Others<'a>, i: usize, horizon: u32) -> Self {
        let plane = w.plane;
        let g = &plane.geometry;
        let nbrs: Vec<usize> = plane
            .neighbours(i)
            .iter()
            .copied()
            .filter(|n| w.ghosts_seen_s > 0.0 || !w.ghosts.contains(n))
            .collect();
        let seen = nbrs
            .iter()
            .map(|n| {
                if w.ghosts.contains(n) {
                    (w.ghosts_seen_s / w.lattice_s).ceil() as u32
                } else {
                    u32::MAX
                }
            })
            .collect();
        let standings = w.waits.map_or_else(Vec::new, |waits| {
            nbrs.iter()
                .zip(&seen)
                .map(|(&n, &seen)| waits.standing(n, &w.paths[n], w.speed[n], seen, w.margin_mm))
                .collect()
        });
        let moving_until: Vec<f64> = nbrs.iter().map(|&n| w.paths[n].end_s()).collect();
        let last_end = moving_until.iter().copied().fold(0.0, f64::max);
        let step = w.lattice_s;
        let steps = ((last_end / step).ceil() as u32).max(horizon) + 1;
        let stand: Vec<Standing> = (0..=steps)
            .flat_map(|k| {
                let t = f64::from(k) * step;
                nbrs.iter()
                    .map(move |&n| Standing::of(plane.capsule(n, w.paths[n].at(t))))
            })
            .collect();
        let blocks = (0..nbrs.len())
            .map(|j| {
                (0..steps.div_ceil(BLOCK))
                    .map(|b| {
                        let ks = (b * BLOCK)..=((b + 1) * BLOCK).min(steps);
                        let of = |k: u32| &stand[k as usize * nbrs.len() + j];
                        let (lo, hi) = ks.clone().fold(
                            (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)),
                            |(lo, hi), k| (lo.min(of(k).mid), hi.max(of(k).mid)),
                        );
                        let centre = (lo + hi) / 2.0;
                        let radius = ks
                            .map(|k| of(k).mid.distance(centre) + of(k).reach)
                            .fold(0.0, f64::max);
                        (centre, radius)
                    })
                    .collect()
            })
            .collect();
        let turned: Vec<[Vec<f64>; 2]> = nbrs
            .iter()
            .map(|&n| {
                let p = &w.paths[n];
                [
                    turned_per_step(&p.alpha, steps, step),
                    turned_per_step(&p.beta, steps, step),
                ]
            })
            .collect();
        let travel = (0..steps as usize)
            .flat_map(|k| turned.iter().map(move |[a, b]| g.arm_travel_mm(a[k], b[k])))
            .collect();
        Self {
            seen,
            standings,
            barred: vec![Cell::new(false); nbrs.len()],
            travel,
            blocks,
            w,
            i,
            nbrs,
            stand,
            steps,
            moving_until,
            fiducials: plane
                .fiducials_near(i)
                .iter()
                .map(|&f| plane.fiducials[f].circle)
                .collect(),
            v_i: g.arm_travel_mm(g.alpha_speed_dps, g.beta_speed_dps),
            scratch: RefCell::default(),
        }
    }

    /// The neighbours (robot indices) that barred a step or a wait
    /// checked so far. Every check against the others passed: on any
    /// paths of theirs a search could find no more room than it did.
    pub(super) fn barring(&self) -> Vec<usize> {
        self.nbrs
            .iter()
            .zip(&self.barred)
            .filter(|(_, b)| b.get())
            .map(|(&n, _)| n)
            .collect()
    }

    /// The neighbours seen (robot indices), each with its number in
    /// [`Others::waits`] (none where there is none).
    pub(super) fn seen_as(&self) -> Vec<(usize, u32)> {
        self.nbrs
            .iter()
            .copied()
            .zip(self.standings.iter().copied())
            .collect()
    }

    fn at(&self, k: u32) -> &[Standing] {
        let k = k.min(self.steps) as usize;
        &self.stand[k * self.nbrs.len()..(k + 1) * self.nbrs.len()]
    }

    /// Robot i's capsule at `a`.
    pub(super) fn capsule(&self, a: JointAngles) -> Standing {
        Standing::of(self.w.plane.capsule(self.i, a))
    }

    /// Robot i's capsule at lattice pose `a` and its safe intervals there,
    /// over only the steps it could be reached in from `start` at full
    /// speed and, but at its target (`at_target`), could still arrive
    /// from before `due` (s), `go_s` (s) at full speed away, within
    /// `horizon` (steps).
    pub(super) fn cell(
        &self,
        start: JointAngles,
        a: JointAngles,
        (at_target, go_s): (bool, f64),
        due: f64,
        horizon: u32,
    ) -> (Standing, Rc<[(u32, u32)]>) {
        let g = &self.w.plane.geometry;
        let step = self.w.lattice_s;
        let from = (g.move_time_s(start, a) / step - 1e-9).floor().max(0.0) as u32;
        let last = if at_target {
            self.steps
        } else {
            horizon.min(((due - go_s) / step).ceil().max(0.0) as u32 + 1)
        };
        let standing = self.capsule(a);
        let runs = self.intervals(a, &standing, from, last);
        (standing, runs)
    }

    /// Whether the step from `from` at step k to `to` at step k + 1 keeps
    /// the margin (see [`Around::pair_clear`]).
    pub(super) fn step_clear(&self, from: JointAngles, to: JointAngles, k: u32) -> bool {
        self.step_clear_with((from, &self.capsule(from)), (to, &self.capsule(to)), k)
    }

    /// [`Around::step_clear`] with robot i's capsules at both ends.
    pub(super) fn step_clear_with(
        &self,
        from: (JointAngles, &Standing),
        to: (JointAngles, &Standing),
        k: u32,
    ) -> bool {
        let v_me = if from.0 != to.0 { self.v_i } else { 0.0 };
        let keep = self.w.margin_mm + v_me * self.w.lattice_s / 2.0;
        self.fiducials.iter().all(|f| {
            from.1.capsule.clearance_to_circle(f) >= keep
                && to.1.capsule.clearance_to_circle(f) >= keep
        }) && (0..self.nbrs.len()).all(|j| {
            if self.quickly_clear(from, to, k, j) {
                return true;
            }
            let past_bound = || self.pair_clear_past_bound(from, to, k, j, [None; 2]);
            let clear = match self.w.waits {
                Some(waits) => {
                    waits.step_clear(self.i, (from.0, to.0), k, self.standings[j], past_bound)
                }
                None => past_bound(),
            };
            self.marked(j, clear)
        })
    }

    /// `clear`, with neighbour j marked as barring ([`Around::barring`])
    /// where it is not.
    fn marked(&self, j: usize, clear: bool) -> bool {
        if !clear {
            self.barred[j].set(true);
        }
        clear
    }

    /// Whether the step keeps the margin from neighbour j by the quick
    /// bound alone (see [`Around::pair_clear`]), or the neighbour is not
    /// seen then.
    fn quickly_clear(
        &self,
        (from, c0): (JointAngles, &Standing),
        (to, c1): (JointAngles, &Standing),
        k: u32,
        j: usize,
    ) -> bool {
        if k >= self.seen[j] {
            return true;
        }
        let (_, _, need) = self.motion(from, to, k, j);
        c0.bound(&self.at(k)[j]) + c1.bound(&self.at(k + 1)[j]) >= need
    }

    /// Over step k from `from` to `to`: how far robot i's capsule points
    /// move at most, how far neighbour j's do, and what the clearances at
    /// the two ends must sum to for the step to keep the margin from it
    /// (mm): the clearance stays at least (c0 + c1 - moved) / 2.
    fn motion(&self, from: JointAngles, to: JointAngles, k: u32, j: usize) -> (f64, f64, f64) {
        let g = &self.w.plane.geometry;
        let mine = g.arm_travel_mm((to.alpha - from.alpha).abs(), (to.beta - from.beta).abs());
        let theirs = self.travel[k as usize * self.nbrs.len() + j];
        (mine, theirs, 2.0 * self.w.margin_mm + mine + theirs)
    }

    /// Whether the step keeps the margin from neighbour j: where both ends
    /// keep it plus the half-step of motion (the clearance can lose no more
    /// in between), from the ends alone, else by conservative advancement
    /// over the step. `known`: the clearances at the two ends (mm), where
    /// the caller has them.
    fn pair_clear(
        &self,
        from: (JointAngles, &Standing),
        to: (JointAngles, &Standing),
        k: u32,
        j: usize,
        known: [Option<f64>; 2],
    ) -> bool {
        self.quickly_clear(from, to, k, j) || self.pair_clear_past_bound(from, to, k, j, known)
    }

    /// [`Around::pair_clear`] where [`Around::quickly_clear`] does not
    /// settle it.
    fn pair_clear_past_bound(
        &self,
        (from, c0): (JointAngles, &Standing),
        (to, c1): (JointAngles, &Standing),
        k: u32,
        j: usize,
        known: [Option<f64>; 2],
    ) -> bool {
        let (w, plane, i) = (self.w, self.w.plane, self.i);
        let n = self.nbrs[j];
        let moving = from != to;
        let v_me = if moving { self.v_i } else { 0.0 };
        let step = w.lattice_s;
        let t0 = f64::from(k) * step;
        let t1 = t0 + step;
        let (mine, their_travel, need) = self.motion(from, to, k, j);
        let (n0, n1) = (&self.at(k)[j], &self.at(k + 1)[j]);
        let (e0, e1) = (
            known[0].unwrap_or_else(|| c0.capsule.clearance(&n0.capsule)),
            known[1].unwrap_or_else(|| c1.capsule.clearance(&n1.capsule)),
        );
        if least(e0, e1) < w.margin_mm {
            return false;
        }
        if e0 + e1 >= need {
            return true;
        }
        let me = Mover {
            end_s: if moving { t1 } else { t0 },
            speed_mm_s: v_me,
        };
        let them = Mover {
            end_s: self.moving_until[j].min(t1),
            speed_mm_s: w.speed[n],
        };
        // Whoever stands still over the step has its capsule at the step's
        // start at hand (the same bits): only a mover's is computed again.
        let bits = |a: JointAngles| (a.alpha.to_bits(), a.beta.to_bits());
        let n_start = bits(w.paths[n].at(t0));
        let clearance = |t: f64| {
            let mine = if moving {
                let s = ((t - t0) / step).clamp(0.0, 1.0);
                plane.capsule(
                    i,
                    JointAngles::new(
                        from.alpha + (to.alpha - from.alpha) * s,
                        from.beta + (to.beta - from.beta) * s,
                    ),
                )
            } else {
                c0.capsule
            };
            let there = w.paths[n].at(t.min(t1));
            let theirs = if bits(there) == n_start {
                n0.capsule
            } else {
                plane.capsule(n, there)
            };
            mine.clearance(&theirs)
        };
        // Robot i turns at a steady rate over the step, the neighbour
        // within its travel and its speed.
        let moved =
            |a: f64, b: f64| mine * (b - a) / step + least(their_travel, w.speed[n] * (b - a));
        proven_clear(
            (t0, e0),
            (t1, e1),
            PROOF_DEPTH,
            w.margin_mm,
            &moved,
            &clearance,
        ) || keeps_margin(t0, me, them, w.margin_mm, MIN_STEP_MM, clearance)
    }

    /// The safe intervals [first, last] (steps) of standing at `a` from
    /// step `from` to step `last`: the runs of steps it may be waited in. A
    /// neighbour is checked step by step only in the blocks of steps where
    /// its bounding disc comes near enough ([`Self::barred_waits`]), and
    /// what it bars is taken from [`Others::waits`] where that has it.
    pub(super) fn intervals(
        &self,
        a: JointAngles,
        c: &Standing,
        from: u32,
        last: u32,
    ) -> Rc<[(u32, u32)]> {
        let mut scratch = self.scratch.borrow_mut();
        let Scratch { open, barred, runs } = &mut *scratch;
        open.clear();
        open.extend((0..last).map(|k| k >= from));
        for j in 0..self.nbrs.len() {
            if self.near_blocks(c, j, from, last).next().is_none() {
                continue;
            }
            // Neighbour j is marked barring ([`Self::barring`]) where it
            // fails a step no neighbour before it failed: as when a step
            // was checked only while it was still open.
            let mut take = |steps: &[u32]| {
                let mut bars = false;
                for &k in steps {
                    bars |= std::mem::replace(&mut open[k as usize], false);
                }
                if bars {
                    self.barred[j].set(true);
                }
            };
            let work_out = |(from, last): (u32, u32), into: &mut Vec<u32>| {
                self.barred_waits(a, c, from, last, j, into);
            };
            match self.w.waits {
                Some(waits) => {
                    let key = (self.i, a, (from, last), self.standings[j]);
                    waits.barred(key, barred, work_out, take);
                }
                None => {
                    barred.clear();
                    work_out((from, last), barred);
                    take(barred);
                }
            }
        }
        let fiducials_ok = self
            .fiducials
            .iter()
            .all(|f| c.capsule.clearance_to_circle(f) >= self.w.margin_mm);
        runs.clear();
        let mut from = None;
        for k in 0..last {
            match (from, fiducials_ok && open[k as usize]) {
                (None, true) => from = Some(k),
                (Some(f), false) => {
                    runs.push((f, k));
                    from = None;
                }
                _ => {}
            }
        }
        if let Some(f) = from {
            runs.push((f, last));
        }
        Rc::from(&runs[..])
    }

    /// The first steps of the blocks from step `from` to before `last`
    /// where neighbour j's bounding disc comes near enough to a wait at
    /// `c` to be checked step by step.
    fn near_blocks(
        &self,
        c: &Standing,
        j: usize,
        from: u32,
        last: u32,
    ) -> impl Iterator<Item = u32> {
        let keep = self.keep_waiting(j);
        let until = last.min(self.seen[j]);
        self.blocks[j]
            .iter()
            .enumerate()
            .map(|(b, disc)| (b as u32 * BLOCK, disc))
            .take_while(move |&(first, _)| first < until)
            .filter(move |&(first, &(centre, radius))| {
                first + BLOCK > from && c.mid.distance(centre) - c.reach - radius < keep
            })
            .map(|(first, _)| first)
    }

    /// What a wait beside neighbour j keeps (mm): the margin, and half of
    /// the neighbour's top travel over a step.
    fn keep_waiting(&self, j: usize) -> f64 {
        self.w.margin_mm + self.w.speed[self.nbrs[j]] * self.w.lattice_s / 2.0
    }

    /// The steps from `from` to before `last` that a wait at `a` (capsule
    /// `c`) cannot be held over for neighbour j alone, in order, appended
    /// to `barred`.
    fn barred_waits(
        &self,
        a: JointAngles,
        c: &Standing,
        from: u32,
        last: u32,
        j: usize,
        barred: &mut Vec<u32>,
    ) {
        let keep = self.keep_waiting(j);
        let until = last.min(self.seen[j]);
        for first in self.near_blocks(c, j, from, last) {
            // A wait over step k keeps the margin where the capsule keeps
            // `keep` at both ends (each end's clearance worked out once,
            // and handed on). Over the step only the neighbour moves, by
            // at most its travel: the clearance after it is at least the
            // one before less that, and where that keeps `keep` by a
            // rounding hair nothing is worked out (a neighbour standing
            // still is checked once). Each step's verdict is the same
            // wherever the run starts: a bound under `keep` is the
            // clearance itself.
            let k0 = first.max(from);
            let mut end = c.bounded(&self.at(k0)[j], keep);
            for k in k0..(first + BLOCK).min(until) {
                let floor = end.0 - self.travel[k as usize * self.nbrs.len() + j];
                let next = if floor >= keep + HAIR_MM {
                    (floor, None)
                } else {
                    c.bounded(&self.at(k + 1)[j], keep)
                };
                if least(end.0, next.0) < keep
                    && !self.pair_clear((a, c), (a, c), k, j, [end.1, next.1])
                {
                    barred.push(k);
                }
                end = next;
            }
        }
    }
}

/// How far `path` turns within each of the first `steps` steps of `step`
/// (s) (degrees, the sum over its segments), a hair over: a bound on the
/// motion.
fn turned_per_step(path: &JointPath, steps: u32, step: f64) -> Vec<f64> {
    let mut out = vec![0.0; steps as usize];
    for w in path.points.windows(2) {
        let ((ta, a), (tb, b)) = (w[0], w[1]);
        if a == b || tb <= ta {
            continue;
        }
        let rate = (b - a).abs() / (tb - ta);
        let k0 = (ta / step).floor() as usize;
        let k1 = ((tb / step).ceil() as usize).min(out.len());
        for (k, turned) in out.iter_mut().enumerate().take(k1).skip(k0) {
            let lo = ta.max(k as f64 * step);
            let hi = tb.min((k + 1) as f64 * step);
            if hi > lo {
                *turned += rate * (hi - lo) * (1.0 + 1e-9) + 1e-12;
            }
        }
    }
    out
}

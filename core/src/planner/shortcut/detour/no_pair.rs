//! Pair searches ([`super::pair`]) that found no pair, and what they
//! read: a search that reads the same again is answered at once.
//!
//! Where no lead is found, the latest robot and a neighbour in its way
//! are searched as a pair, and then again blind to some of their
//! neighbours, who would make room afterwards ([`super::super::lead`]).
//! Where none of the neighbours set aside barred a step or a wait the
//! search before checked ([`super::around::Around::barring`]), the
//! search without them takes every verdict that one took, step for
//! step, and finds no pair again: each verdict is a conjunction over the
//! neighbours, and the first to fail it is the one marked, so each step
//! or wait that failed failed for a neighbour still seen. On `csa plan
//! --layout hex:5000 --seed 0 --revisions 0` robots 855 and 959 ran to
//! the cap four times, 2.1 to 2.6 s each, with neighbours 757 and 854
//! seen, both set aside, and each alone set aside (the third is now
//! answered so; 854 barred); on `hex:1000` seed 0 robots 761 and 760
//! twice, 2.2 and 2.5 s, with 668 seen and then set aside (the second
//! now answered so). Counted in a build that printed each pair search.

use crate::robot::JointAngles;

use super::Others;
use super::around::Around;
use super::waits::Waits;

/// What a pair search reads but its neighbours' paths: the pair, their
/// targets, the due time, the lattice, their own paths and how far each
/// one's surroundings reach ([`Around::steps`]), and where every
/// neighbour of either ends (what the times to go are worked out from);
/// then, per robot, the neighbours it sees, each with its number in
/// [`Waits`] (its path as it stands).
#[derive(Clone, Debug, PartialEq)]
pub(super) struct PairRead {
    fixed: Vec<u64>,
    seen: [Vec<(usize, u32)>; 2],
}

impl PairRead {
    /// What the search of robots `l` and `m` to `targets` before `due`
    /// (s) reads, its two robots' surroundings `around`.
    pub(super) fn new(
        waits: &Waits,
        w: &Others,
        (l, m): (usize, usize),
        around: [&Around; 2],
        targets: [JointAngles; 2],
        due: f64,
    ) -> Self {
        let own = |i: usize| waits.standing(i, &w.paths[i], w.speed[i], u32::MAX, w.margin_mm);
        let mut fixed = vec![
            l as u64,
            m as u64,
            due.to_bits(),
            w.lattice_s.to_bits(),
            w.margin_mm.to_bits(),
            u64::from(own(l)),
            u64::from(own(m)),
            u64::from(around[0].steps),
            u64::from(around[1].steps),
        ];
        fixed.extend(
            targets
                .iter()
                .flat_map(|t| [t.alpha.to_bits(), t.beta.to_bits()]),
        );
        for &n in w.plane.neighbours(l).iter().chain(w.plane.neighbours(m)) {
            let end = w.paths[n].at(f64::INFINITY);
            fixed.extend([n as u64, end.alpha.to_bits(), end.beta.to_bits()]);
        }
        Self {
            fixed,
            seen: around.map(Around::seen_as),
        }
    }
}

/// A pair search that found none: what it read, and per robot the
/// neighbours that barred anything it checked.
struct NoPair {
    read: PairRead,
    barring: [Vec<usize>; 2],
}

/// The most pair searches kept, a guard on memory (each a few hundred
/// bytes): past it they are all dropped. `hex:5000` seed 0 made 25.
const MOST_KEPT: usize = 1024;

/// The pair searches of a shortening that found none.
#[derive(Default)]
pub(super) struct NoPairs(Vec<NoPair>);

impl NoPairs {
    #[cfg(test)]
    pub(super) fn len(&self) -> usize {
        self.0.len()
    }

    /// Whether a search that reads `read` finds no pair: one before read
    /// the same but for neighbours seen then and not now, none of which
    /// barred anything.
    pub(super) fn known(&self, read: &PairRead) -> bool {
        self.0.iter().any(|before| {
            before.read.fixed == read.fixed
                && (0..2).all(|r| {
                    let (then, now) = (&before.read.seen[r], &read.seen[r]);
                    now.iter().all(|s| then.contains(s))
                        && before.barring[r]
                            .iter()
                            .all(|&n| now.iter().any(|&(seen, _)| seen == n))
                })
        })
    }

    /// Keeps a search that found none: what it read, and per robot the
    /// neighbours that barred anything ([`Around::barring`]).
    pub(super) fn add(&mut self, read: PairRead, barring: [Vec<usize>; 2]) {
        if self.0.len() >= MOST_KEPT {
            self.0.clear();
        }
        self.0.push(NoPair { read, barring });
    }
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::*;

    fn read(fixed: u64, seen: [&[(usize, u32)]; 2]) -> PairRead {
        PairRead {
            fixed: vec![fixed],
            seen: seen.map(<[_]>::to_vec),
        }
    }

    /// A search is known to find none where one before read the same
    /// but saw more neighbours, none of those it no longer sees barring.
    #[test]
    fn a_pair_is_known_none_only_without_neighbours_that_barred_nothing() {
        let mut none = NoPairs::default();
        none.add(
            read(7, [&[(1, 10), (2, 11), (3, 12)], &[(4, 13)]]),
            [vec![1], vec![]],
        );
        assert!(none.known(&read(7, [&[(1, 10), (2, 11), (3, 12)], &[(4, 13)]])));
        assert!(
            none.known(&read(7, [&[(1, 10)], &[]])),
            "2, 3 and 4 barred nothing"
        );
        assert!(
            !none.known(&read(7, [&[(2, 11), (3, 12)], &[(4, 13)]])),
            "1 barred"
        );
        assert!(
            !none.known(&read(7, [&[(1, 10), (5, 14)], &[(4, 13)]])),
            "5 not seen then"
        );
        assert!(
            !none.known(&read(7, [&[(1, 15)], &[(4, 13)]])),
            "1 on another path"
        );
        assert!(
            !none.known(&read(8, [&[(1, 10)], &[(4, 13)]])),
            "another pair or due time"
        );
    }
}

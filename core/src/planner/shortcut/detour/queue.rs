//! The open list's queues ([`super::Frontier`]), one per place, in
//! blocks of [`BLOCK`] entries from one pool: a block a queue has taken
//! all its entries from goes back to the pool for any queue's next ones.
//!
//! A `VecDeque` per place had room for up to twice its entries (it
//! doubles as it grows, and keeps its room as it empties): at the cap of
//! the pair search of `hex:1000` seed 0 that ran to it, room for
//! 3,578,196 entries (57 MB) held 2,471,169 in 13,686 queues (counted in
//! a build that printed them). With the blocks, the peak heap of
//! planning `hex:1000` seeds 0 to 2 went from 120.07 to 108.52 MiB, the
//! plans the same (`csa bench --sizes 1000`). Written here rather than
//! taken from a crate: what is needed is a queue per place sharing one
//! pool, in safe code, and it is a few lines.

use std::collections::VecDeque;

/// Entries per block: a queue holds at most a block it does not use, and
/// one spent at its front until it is handed back.
pub(super) const BLOCK: usize = 32;

/// One place's entries, first in first out.
pub(super) struct Queue<S> {
    blocks: VecDeque<Box<[S; BLOCK]>>,
    /// The first entry's index in the first block.
    head: usize,
    /// How many entries the last block holds.
    tail: usize,
}

/// The blocks given back, for the next queue that needs one.
pub(super) struct Pool<S>(Vec<Box<[S; BLOCK]>>);

impl<S> Default for Pool<S> {
    fn default() -> Self {
        Self(Vec::new())
    }
}

impl<S: Copy> Queue<S> {
    /// A queue holding `s`, its block from `pool` where it has one.
    pub(super) fn new(s: S, pool: &mut Pool<S>) -> Self {
        let mut queue = Self {
            blocks: VecDeque::new(),
            head: 0,
            tail: BLOCK,
        };
        queue.push(s, pool);
        queue
    }

    /// Adds `s` at the back.
    pub(super) fn push(&mut self, s: S, pool: &mut Pool<S>) {
        if self.tail == BLOCK {
            let block = pool.0.pop().unwrap_or_else(|| Box::new([s; BLOCK]));
            self.blocks.push_back(block);
            self.tail = 0;
        }
        let last = self.blocks.back_mut().expect("a block to push into");
        last[self.tail] = s;
        self.tail += 1;
    }

    /// Takes the front entry (the queue must hold one), handing a block
    /// it has taken everything from back to `pool`; then whether the
    /// queue is empty.
    pub(super) fn pop(&mut self, pool: &mut Pool<S>) -> (S, bool) {
        let first = self.blocks.front().expect("no queue is kept empty");
        let s = first[self.head];
        self.head += 1;
        let last = self.blocks.len() == 1;
        if self.head == BLOCK || (last && self.head == self.tail) {
            pool.0.extend(self.blocks.pop_front());
            self.head = 0;
            if last {
                self.tail = BLOCK;
            }
        }
        (s, self.blocks.is_empty())
    }
}

#[cfg(test)]
mod tests {
    #[cfg(target_arch = "wasm32")]
    use wasm_bindgen_test::wasm_bindgen_test as test;

    use super::*;

    /// Queues sharing a pool give their entries back in the order they
    /// were put in, across blocks, emptied and filled again, and take
    /// from the pool before they allocate.
    #[test]
    fn queues_sharing_blocks_are_first_in_first_out() {
        let mut pool = Pool::default();
        let mut a = Queue::new(0u32, &mut pool);
        let mut b = Queue::new(1000u32, &mut pool);
        for i in 1..(3 * BLOCK as u32 + 5) {
            a.push(i, &mut pool);
            b.push(1000 + i, &mut pool);
        }
        for i in 0..(3 * BLOCK as u32 + 5) {
            assert_eq!(a.pop(&mut pool), (i, i == 3 * BLOCK as u32 + 4));
        }
        assert_eq!(pool.0.len(), 4, "every block of the emptied queue back");
        let mut c = Queue::new(7u32, &mut pool);
        assert_eq!(pool.0.len(), 3, "a block taken from the pool");
        for i in 0..(2 * BLOCK as u32) {
            assert_eq!(b.pop(&mut pool), (1000 + i, false));
        }
        c.push(8, &mut pool);
        assert_eq!(c.pop(&mut pool), (7, false));
        assert_eq!(c.pop(&mut pool), (8, true));
        assert_eq!(b.pop(&mut pool), (1000 + 2 * BLOCK as u32, false));
    }
}

//! A bounded first-in first-out queue with its capacity fixed at compile time.

/// What a [`Fifo`] has counted since it was made or since [`Fifo::reset_counters`].
///
/// Counters saturate at `u64::MAX` instead of wrapping.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct Counters {
    /// Items accepted by `push`.
    pub pushed: u64,
    /// Items handed out by `pop`.
    pub popped: u64,
    /// `push` calls refused because the queue was full (the item was handed back).
    pub overruns: u64,
    /// `pop` calls that found the queue empty.
    pub underruns: u64,
}

/// A bounded FIFO of `N` slots of `T`, stored inline: it never allocates.
///
/// `push` on a full queue hands the item back and counts an overrun; `pop` on an empty queue
/// returns `None` and counts an underrun. It is meant for one owner (the actuation loop), so it
/// takes `&mut self` and needs neither locks nor atomics.
///
/// `N` must be at least 1; a zero capacity is refused at compile time:
///
/// ```compile_fail
/// let fifo = loch_buffer::Fifo::<u8, 0>::new();
/// ```
///
/// ```
/// use loch_buffer::Fifo;
///
/// let mut fifo = Fifo::<u32, 2>::new();
/// assert_eq!(fifo.push(1), Ok(()));
/// assert_eq!(fifo.push(2), Ok(()));
/// assert_eq!(fifo.push(3), Err(3)); // full: handed back
/// assert_eq!(fifo.pop(), Some(1));
/// assert_eq!(fifo.pop(), Some(2));
/// assert_eq!(fifo.pop(), None); // empty
/// assert_eq!(fifo.counters().overruns, 1);
/// assert_eq!(fifo.counters().underruns, 1);
/// ```
#[derive(Debug, Clone)]
pub struct Fifo<T: Copy, const N: usize> {
    /// Ring storage; exactly the `len` slots from `head` (wrapping) are `Some`.
    slots: [Option<T>; N],
    /// Index of the oldest item.
    head: usize,
    /// Number of items held, `0..=N`.
    len: usize,
    counters: Counters,
}

impl<T: Copy, const N: usize> Default for Fifo<T, N> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T: Copy, const N: usize> Fifo<T, N> {
    /// Capacity in items.
    pub const CAPACITY: usize = N;

    /// An empty queue with zeroed counters.
    #[must_use]
    pub const fn new() -> Self {
        const { assert!(N > 0, "Fifo capacity N must be at least 1") };
        Self {
            slots: [None; N],
            head: 0,
            len: 0,
            counters: Counters { pushed: 0, popped: 0, overruns: 0, underruns: 0 },
        }
    }

    /// Appends `item`, or hands it back in `Err` (and counts an overrun) when the queue is full.
    ///
    /// # Errors
    ///
    /// `Err(item)` when all `N` slots are taken; the queue is left unchanged.
    pub fn push(&mut self, item: T) -> Result<(), T> {
        if self.len >= N {
            self.counters.overruns = self.counters.overruns.saturating_add(1);
            return Err(item);
        }
        let tail = wrap::<N>(self.head + self.len);
        match self.slots.get_mut(tail) {
            Some(slot) => *slot = Some(item),
            None => return Err(item), // unreachable: `wrap` keeps `tail < N`
        }
        self.len += 1;
        self.counters.pushed = self.counters.pushed.saturating_add(1);
        Ok(())
    }

    /// Removes and returns the oldest item, or `None` (and counts an underrun) when empty.
    pub fn pop(&mut self) -> Option<T> {
        let item = if self.len == 0 { None } else { self.slots.get_mut(self.head).and_then(Option::take) };
        match item {
            Some(_) => {
                self.head = wrap::<N>(self.head + 1);
                self.len -= 1;
                self.counters.popped = self.counters.popped.saturating_add(1);
            }
            None => self.counters.underruns = self.counters.underruns.saturating_add(1),
        }
        item
    }

    /// The oldest item, without removing it.
    #[must_use]
    pub fn peek(&self) -> Option<&T> {
        if self.len == 0 { None } else { self.slots.get(self.head).and_then(Option::as_ref) }
    }

    /// Number of items held.
    #[must_use]
    pub const fn len(&self) -> usize {
        self.len
    }

    /// Whether no item is held.
    #[must_use]
    pub const fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Whether all `N` slots are taken.
    #[must_use]
    pub const fn is_full(&self) -> bool {
        self.len >= N
    }

    /// Capacity in items (`N`).
    #[must_use]
    pub const fn capacity(&self) -> usize {
        N
    }

    /// Drops every item held. The counters are kept (see [`reset_counters`](Self::reset_counters)).
    pub fn clear(&mut self) {
        self.slots = [None; N];
        self.head = 0;
        self.len = 0;
    }

    /// Counters since construction or the last [`reset_counters`](Self::reset_counters).
    #[must_use]
    pub const fn counters(&self) -> Counters {
        self.counters
    }

    /// Zeroes the counters; the items are kept.
    pub fn reset_counters(&mut self) {
        self.counters = Counters::default();
    }
}

/// `index` reduced into `0..N`, for `index < 2 * N` (all callers); `0` for `N == 0`.
const fn wrap<const N: usize>(index: usize) -> usize {
    if index >= N { index.saturating_sub(N) } else { index }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fifo_order_across_wrap_around() {
        let mut fifo = Fifo::<u32, 3>::new();
        let mut next_in = 0;
        let mut next_out = 0;
        // Keep 2 items inside while cycling many times around the ring.
        for _ in 0..2 {
            assert_eq!(fifo.push(next_in), Ok(()));
            next_in += 1;
        }
        for _ in 0..10 {
            assert_eq!(fifo.push(next_in), Ok(()));
            next_in += 1;
            assert_eq!(fifo.pop(), Some(next_out));
            next_out += 1;
            assert_eq!(fifo.len(), 2);
        }
        assert_eq!(fifo.pop(), Some(next_out));
        assert_eq!(fifo.pop(), Some(next_out + 1));
        assert_eq!(fifo.pop(), None);
        assert_eq!(fifo.counters(), Counters { pushed: 12, popped: 12, overruns: 0, underruns: 1 });
    }

    #[test]
    fn full_hands_the_item_back_and_counts() {
        let mut fifo = Fifo::<(u8, f32), 2>::new();
        assert!(fifo.is_empty());
        assert_eq!(fifo.push((1, 0.5)), Ok(()));
        assert_eq!(fifo.push((2, 1.5)), Ok(()));
        assert!(fifo.is_full());
        assert_eq!(fifo.push((3, 2.5)), Err((3, 2.5)));
        assert_eq!(fifo.push((4, 3.5)), Err((4, 3.5)));
        assert_eq!(fifo.len(), 2);
        assert_eq!(fifo.counters().overruns, 2);
        assert_eq!(fifo.counters().pushed, 2);
        // Refused items did not displace the held ones.
        assert_eq!(fifo.peek(), Some(&(1, 0.5)));
        assert_eq!(fifo.pop(), Some((1, 0.5)));
        assert_eq!(fifo.pop(), Some((2, 1.5)));
    }

    #[test]
    fn empty_counts_underruns() {
        let mut fifo = Fifo::<u8, 4>::new();
        assert_eq!(fifo.pop(), None);
        assert_eq!(fifo.pop(), None);
        assert_eq!(fifo.peek(), None);
        assert_eq!(fifo.counters().underruns, 2);
        assert_eq!(fifo.counters().popped, 0);
    }

    #[test]
    fn clear_empties_but_keeps_counters() {
        let mut fifo = Fifo::<u8, 4>::new();
        for i in 0..4 {
            assert_eq!(fifo.push(i), Ok(()));
        }
        assert_eq!(fifo.pop(), Some(0));
        fifo.clear();
        assert!(fifo.is_empty());
        assert_eq!(fifo.pop(), None);
        assert_eq!(fifo.counters(), Counters { pushed: 4, popped: 1, overruns: 0, underruns: 1 });
        assert_eq!(fifo.push(9), Ok(()));
        assert_eq!(fifo.pop(), Some(9));
        fifo.reset_counters();
        assert_eq!(fifo.counters(), Counters::default());
    }

    #[test]
    fn capacity_one() {
        let mut fifo = Fifo::<i64, 1>::new();
        assert_eq!(fifo.capacity(), 1);
        assert_eq!(Fifo::<i64, 1>::CAPACITY, 1);
        assert_eq!(fifo.push(-1), Ok(()));
        assert_eq!(fifo.push(-2), Err(-2));
        assert_eq!(fifo.pop(), Some(-1));
        assert_eq!(fifo.push(-3), Ok(()));
        assert_eq!(fifo.pop(), Some(-3));
        assert_eq!(fifo.pop(), None);
    }
}

//! The FIFO and the period adapter combined: what the actuation loop calls once per period.

use crate::adapt::{AdaptiveConfig, PeriodAdapter};
use crate::error::ConfigError;
use crate::fifo::{Counters, Fifo};

/// What one [`AdaptiveBuffer::take`] returns.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Take<T> {
    /// The oldest item, or `None` on an underrun (the buffer was empty).
    pub item: Option<T>,
    /// Seconds to wait until the next take.
    pub period_s: f64,
    /// Items held when the take started (before the item was removed).
    pub fill: usize,
}

/// Smallest and largest fill seen by [`AdaptiveBuffer::take`] since the last reset.
///
/// Both are `None` until the first take.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct FillStats {
    /// Smallest fill seen, in items.
    pub min: Option<usize>,
    /// Largest fill seen, in items.
    pub max: Option<usize>,
}

impl FillStats {
    fn record(&mut self, fill: usize) {
        self.min = Some(self.min.map_or(fill, |m| m.min(fill)));
        self.max = Some(self.max.map_or(fill, |m| m.max(fill)));
    }
}

/// A snapshot for status reporting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BufferStatus {
    /// Items held now.
    pub fill: usize,
    /// Fill extremes since the last [`AdaptiveBuffer::reset_fill_stats`].
    pub fill_stats: FillStats,
    /// FIFO counters (overruns, underruns, ...).
    pub counters: Counters,
    /// Current actuation period, in seconds.
    pub actuation_period_s: f64,
    /// Current fractional adjustment of the period from nominal.
    pub adjust: f64,
    /// Items dropped unsent by [`AdaptiveBuffer::discard_while`] (stale ones).
    pub discarded: u64,
}

/// A [`Fifo`] of `N` items of `T` and a [`PeriodAdapter`] steering its fill.
///
/// The producer side calls [`push`](Self::push) whenever a command arrives; the consumer calls
/// [`take`](Self::take) once per period and then waits the returned `period_s`.
///
/// ```
/// use loch_buffer::{AdaptiveBuffer, AdaptiveConfig};
///
/// let mut buffer = AdaptiveBuffer::<u32, 16>::new(AdaptiveConfig::default())?;
/// for command in 0..8 {
///     buffer.push(command).ok();
/// }
/// let take = buffer.take();
/// assert_eq!(take.item, Some(0));
/// assert!((take.period_s - 0.005).abs() < 0.005 * 0.05 + 1e-12);
/// # Ok::<(), loch_buffer::ConfigError>(())
/// ```
#[derive(Debug, Clone)]
pub struct AdaptiveBuffer<T: Copy, const N: usize> {
    fifo: Fifo<T, N>,
    adapter: PeriodAdapter,
    fill_stats: FillStats,
    discarded: u64,
}

impl<T: Copy, const N: usize> AdaptiveBuffer<T, N> {
    /// An empty buffer.
    ///
    /// # Errors
    ///
    /// The first field of `config` that [`AdaptiveConfig::validate`] refuses for capacity `N`.
    pub fn new(config: AdaptiveConfig) -> Result<Self, ConfigError> {
        Ok(Self {
            fifo: Fifo::new(),
            adapter: PeriodAdapter::new(config, N)?,
            fill_stats: FillStats::default(),
            discarded: 0,
        })
    }

    /// Appends `item`, or hands it back when full (counted as an overrun).
    ///
    /// # Errors
    ///
    /// `Err(item)` when the buffer holds `N` items already.
    pub fn push(&mut self, item: T) -> Result<(), T> {
        self.fifo.push(item)
    }

    /// The consumer's once-per-period call: samples the fill, takes the oldest item (or
    /// counts an underrun) and returns the period until the next take.
    pub fn take(&mut self) -> Take<T> {
        let fill = self.fifo.len();
        self.fill_stats.record(fill);
        let period_s = self.adapter.next_period_s(fill);
        Take { item: self.fifo.pop(), period_s, fill }
    }

    /// Drops the oldest items for as long as `stale` says so (a consumer that will not send
    /// items too old to be of use); returns how many went. The adapter does not see it: the
    /// next [`take`](Self::take) steers from the fill that is left.
    pub fn discard_while(&mut self, mut stale: impl FnMut(&T) -> bool) -> usize {
        let mut n = 0;
        while self.fifo.peek().is_some_and(&mut stale) {
            self.fifo.pop();
            n += 1;
        }
        self.discarded += n as u64;
        n
    }

    /// Items dropped by [`discard_while`](Self::discard_while) so far.
    #[must_use]
    pub const fn discarded(&self) -> u64 {
        self.discarded
    }

    /// Items held.
    #[must_use]
    pub const fn len(&self) -> usize {
        self.fifo.len()
    }

    /// Whether no item is held.
    #[must_use]
    pub const fn is_empty(&self) -> bool {
        self.fifo.is_empty()
    }

    /// Capacity in items (`N`).
    #[must_use]
    pub const fn capacity(&self) -> usize {
        N
    }

    /// Drops every item held; counters, fill statistics and adapter state are kept.
    pub fn clear(&mut self) {
        self.fifo.clear();
    }

    /// FIFO counters.
    #[must_use]
    pub const fn counters(&self) -> Counters {
        self.fifo.counters()
    }

    /// Fill extremes since construction or the last [`reset_fill_stats`](Self::reset_fill_stats).
    #[must_use]
    pub const fn fill_stats(&self) -> FillStats {
        self.fill_stats
    }

    /// Forgets the fill extremes.
    pub fn reset_fill_stats(&mut self) {
        self.fill_stats = FillStats::default();
    }

    /// Current actuation period, in seconds (nominal before the first take).
    #[must_use]
    pub fn actuation_period_s(&self) -> f64 {
        self.adapter.period_s()
    }

    /// The FIFO, read-only.
    #[must_use]
    pub const fn fifo(&self) -> &Fifo<T, N> {
        &self.fifo
    }

    /// The period adapter, read-only.
    #[must_use]
    pub const fn adapter(&self) -> &PeriodAdapter {
        &self.adapter
    }

    /// Turns adaptation on or off (off also drops the integrator state).
    pub fn set_enabled(&mut self, enabled: bool) {
        self.adapter.set_enabled(enabled);
    }

    /// Everything a status message needs.
    #[must_use]
    pub fn status(&self) -> BufferStatus {
        BufferStatus {
            fill: self.fifo.len(),
            fill_stats: self.fill_stats,
            counters: self.fifo.counters(),
            actuation_period_s: self.adapter.period_s(),
            adjust: self.adapter.adjust(),
            discarded: self.discarded,
        }
    }

    /// Back to the freshly built state: empty, counters and statistics zeroed, no adjustment.
    pub fn reset(&mut self) {
        self.fifo.clear();
        self.fifo.reset_counters();
        self.adapter.reset();
        self.fill_stats = FillStats::default();
        self.discarded = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discard_drops_only_the_stale_front_and_counts_it() {
        let mut b =
            AdaptiveBuffer::<u32, 8>::new(AdaptiveConfig { low_fill: 1, high_fill: 4, ..Default::default() })
                .expect("config");
        for t in [1, 2, 3, 10, 4] {
            b.push(t).expect("room");
        }
        // Stale: below 5. The 4 behind the fresh 10 stays: only the oldest items go.
        assert_eq!(b.discard_while(|&t| t < 5), 3);
        assert_eq!(b.len(), 2);
        assert_eq!(b.take().item, Some(10));
        assert_eq!(b.take().item, Some(4));
        assert_eq!(b.discard_while(|_| true), 0, "empty");
        assert_eq!(b.discarded(), 3);
        assert_eq!(b.status().discarded, 3);
        // Discarding is not a take: no underrun.
        assert_eq!(b.counters().underruns, 0);
        b.reset();
        assert_eq!(b.discarded(), 0);
    }
}

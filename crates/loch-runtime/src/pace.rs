//! A loop's own timer on the monotonic clock, the grid its deadlines lie on, and a count
//! logged at most once a second.

/// A loop's own timer: one wake-up per period on the monotonic clock. A loop woken late runs
/// its missed periods back to back, up to `catch_up` periods; later than that it starts the
/// clock again from now. On a grid ([`Pacer::grid`]) a loop woken late instead drops the
/// periods it missed and waits for the next one on the grid: two wake-ups are never closer
/// than a period (the CANopen master's SYNC, whose every interval is an interpolation period
/// to the drives).
#[derive(Debug, Clone, Copy)]
pub struct Pacer {
    period: std::time::Duration,
    catch_up: u32,
    grid: bool,
    next: std::time::Instant,
    /// Periods dropped on the grid since the start.
    dropped: u64,
    /// `next` at construction, and the monotonic clock's reading then (ns).
    origin: (std::time::Instant, u64),
    /// How late the last wait returned after its deadline (ns).
    late_ns: u64,
}

impl Pacer {
    /// A timer of `period` that catches up at most `catch_up` periods.
    #[must_use]
    pub fn new(period: std::time::Duration, catch_up: u32) -> Self {
        let now = std::time::Instant::now();
        Self {
            period,
            catch_up,
            grid: false,
            next: now,
            dropped: 0,
            origin: (now, loch_msg::monotonic_ns()),
            late_ns: 0,
        }
    }

    /// A timer of `period` that keeps its grid: woken late, it drops the missed periods and
    /// waits for the next one on the grid, never catching up.
    #[must_use]
    pub fn grid(period: std::time::Duration) -> Self {
        Self { grid: true, ..Self::new(period, 0) }
    }

    /// Periods a grid timer dropped since it started (each a wake-up it was too late for).
    #[must_use]
    pub fn dropped(&self) -> u64 {
        self.dropped
    }

    /// The scheduled start of the current period on the monotonic clock of
    /// [`loch_msg::monotonic_ns`] (ns): the deadline the last [`wait`](Self::wait) waited for
    /// (its wake-up time when the clock started again), the construction time before the
    /// first. A loop catching up gives each missed period its own time this way.
    #[must_use]
    pub fn scheduled_ns(&self) -> u64 {
        let since = self.next.saturating_duration_since(self.origin.0).as_nanos();
        self.origin.1.saturating_add(u64::try_from(since).unwrap_or(u64::MAX))
    }

    /// How late the last [`wait`](Self::wait) returned after the deadline it waited for (ns):
    /// the loop's lateness for [`crate::LoopReport::record`].
    #[must_use]
    pub fn late_ns(&self) -> u64 {
        self.late_ns
    }

    /// Sleeps until the next period is due. Returns `false` when it was due already (the loop
    /// ran late: a missed deadline).
    pub fn wait(&mut self) -> bool {
        self.wait_for(self.period)
    }

    /// As [`wait_for`](Self::wait_for) on a grid, dropping besides every slot closer than
    /// `min_spacing` to `last` (when the loop last did what must not come twice within a
    /// period: the master's SYNC). A cycle woken late by nearly a period is then not followed
    /// by one on time a moment later; the slot after goes instead.
    pub fn wait_spaced(
        &mut self,
        period: std::time::Duration,
        last: std::time::Instant,
        min_spacing: std::time::Duration,
    ) -> bool {
        if self.grid {
            let (due, dropped) = spaced_on_grid(self.next + period, last + min_spacing, period);
            // `wait_for` adds the period again.
            self.next = due.checked_sub(period).unwrap_or(due);
            self.dropped = self.dropped.saturating_add(dropped);
        }
        self.wait_for(period)
    }

    /// As [`wait`](Self::wait), with this period's length `period` (a loop whose period
    /// adapts).
    pub fn wait_for(&mut self, period: std::time::Duration) -> bool {
        self.period = period;
        self.next += self.period;
        let now = std::time::Instant::now();
        let late_since = |due: std::time::Instant| {
            u64::try_from(std::time::Instant::now().saturating_duration_since(due).as_nanos())
                .unwrap_or(u64::MAX)
        };
        if self.next > now {
            std::thread::sleep(self.next - now);
            self.late_ns = late_since(self.next);
            return true;
        }
        self.late_ns = late_since(self.next);
        if self.grid {
            // The deadline waited for has passed: the loop runs at the next one on the grid,
            // as late as that is after the one it missed.
            let missed = self.next;
            let (next, dropped) = next_on_grid(self.next, now, period);
            self.next = next;
            self.dropped = self.dropped.saturating_add(dropped);
            std::thread::sleep(self.next.saturating_duration_since(now));
            self.late_ns = late_since(missed);
            return false;
        }
        if now - self.next > self.period * self.catch_up {
            self.next = now;
        }
        false
    }
}

/// The first deadline on the grid of `period` through `due` that is after `now`, and how many
/// deadlines of the grid it skips (those at or before `now`). A zero period has no grid: `now`
/// itself, nothing skipped.
#[must_use]
pub fn next_on_grid(
    due: std::time::Instant,
    now: std::time::Instant,
    period: std::time::Duration,
) -> (std::time::Instant, u64) {
    if period.is_zero() || due > now {
        return (due.max(now), 0);
    }
    let late_ns = (now - due).as_nanos();
    let skipped = late_ns / period.as_nanos() + 1;
    let skipped = u64::try_from(skipped).unwrap_or(u64::MAX);
    let ahead = period.saturating_mul(u32::try_from(skipped).unwrap_or(u32::MAX));
    (due + ahead, skipped)
}

/// The first deadline on the grid of `period` through `due` that is not before `earliest`, and
/// how many deadlines of the grid it skips. A zero period has no grid: `due`, nothing skipped.
#[must_use]
pub fn spaced_on_grid(
    due: std::time::Instant,
    earliest: std::time::Instant,
    period: std::time::Duration,
) -> (std::time::Instant, u64) {
    if period.is_zero() || due >= earliest {
        return (due, 0);
    }
    let skipped = (earliest - due).as_nanos().div_ceil(period.as_nanos());
    let skipped = u64::try_from(skipped).unwrap_or(u64::MAX);
    (due + period.saturating_mul(u32::try_from(skipped).unwrap_or(u32::MAX)), skipped)
}

/// A growing count logged at most once a second: what it grew by since it was last logged.
#[derive(Debug)]
pub struct CountLog {
    logged: u64,
    at: std::time::Instant,
}

impl Default for CountLog {
    fn default() -> Self {
        Self { logged: 0, at: std::time::Instant::now() }
    }
}

impl CountLog {
    /// The growth since the last log, when `total` has grown and a second has passed.
    #[must_use]
    pub fn due(&mut self, total: u64) -> Option<u64> {
        if total <= self.logged || self.at.elapsed() <= std::time::Duration::from_secs(1) {
            return None;
        }
        let new = total - self.logged;
        self.logged = total;
        self.at = std::time::Instant::now();
        Some(new)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use loch_msg::monotonic_ns;

    #[test]
    fn a_pacer_woken_too_late_starts_its_clock_again() {
        let period = std::time::Duration::from_millis(200);
        let mut pacer = Pacer::new(period, 1);
        // Far more than one period late: a missed deadline, and the clock restarts from now ...
        std::thread::sleep(period * 3);
        assert!(!pacer.wait(), "late");
        // ... so the next period is a whole period away, not due at once.
        assert!(pacer.wait(), "on time after the restart");
    }

    #[test]
    fn a_pacer_catching_up_gives_each_missed_period_its_own_time() {
        let period = std::time::Duration::from_millis(10);
        let mut pacer = Pacer::new(period, 1_000_000);
        let start = pacer.scheduled_ns();
        assert!(start <= monotonic_ns());
        // At least three periods late: the next three waits return at once, each period
        // scheduled one period after the last, not at the (same) wake-up time.
        std::thread::sleep(period * 3);
        for k in 1..=3u64 {
            assert!(!pacer.wait(), "late");
            assert_eq!(pacer.scheduled_ns() - start, k * 10_000_000);
        }
    }

    #[test]
    fn on_a_grid_a_late_wake_up_drops_the_missed_periods() {
        let t0 = std::time::Instant::now();
        let ms = std::time::Duration::from_millis;
        let period = ms(5);
        // Due at 10 ms, woken at 12 ms: the 10 ms slot is dropped, the next is at 15 ms.
        assert_eq!(next_on_grid(t0 + ms(10), t0 + ms(12), period), (t0 + ms(15), 1));
        // Woken exactly on the slot: too late for it, the next one.
        assert_eq!(next_on_grid(t0 + ms(10), t0 + ms(10), period), (t0 + ms(15), 1));
        // 23 ms late: slots 10, 15, 20, 25, 30 dropped, 35 next; on the grid, not 5 ms after now.
        let (next, dropped) = next_on_grid(t0 + ms(10), t0 + ms(33), period);
        assert_eq!((next, dropped), (t0 + ms(35), 5));
        assert!(next - (t0 + ms(33)) <= period, "never more than a period to wait");
        // Not late: the slot itself.
        assert_eq!(next_on_grid(t0 + ms(10), t0 + ms(7), period), (t0 + ms(10), 0));
        // No period, no grid.
        assert_eq!(next_on_grid(t0 + ms(10), t0 + ms(12), std::time::Duration::ZERO), (t0 + ms(12), 0));
    }

    #[test]
    fn a_slot_too_close_to_the_last_sync_is_dropped() {
        let t0 = std::time::Instant::now();
        let us = std::time::Duration::from_micros;
        let period = us(5000);
        // The last SYNC went out 4.8 ms late for the 10 ms slot; 0.9 of a period after it is
        // 19.3 ms: the 15 ms slot is dropped, the 20 ms one goes.
        assert_eq!(spaced_on_grid(t0 + us(15_000), t0 + us(14_800) + us(4500), period), (t0 + us(20_000), 1));
        // On time (0.1 ms late): the next slot is far enough.
        assert_eq!(spaced_on_grid(t0 + us(15_000), t0 + us(10_100) + us(4500), period), (t0 + us(15_000), 0));
        // Exactly the spacing: kept.
        assert_eq!(spaced_on_grid(t0 + us(15_000), t0 + us(15_000), period), (t0 + us(15_000), 0));
        // Several periods off (a slot long behind a late SYNC): on the grid, the first after.
        assert_eq!(spaced_on_grid(t0 + us(15_000), t0 + us(31_000), period), (t0 + us(35_000), 4));
        assert_eq!(
            spaced_on_grid(t0 + us(15_000), t0 + us(31_000), std::time::Duration::ZERO),
            (t0 + us(15_000), 0)
        );
    }

    #[test]
    fn a_grid_pacer_woken_late_stays_on_its_grid() {
        let period = std::time::Duration::from_millis(10);
        let mut pacer = Pacer::grid(period);
        let start = pacer.scheduled_ns();
        std::thread::sleep(period * 3);
        assert!(!pacer.wait(), "late");
        assert!(pacer.dropped() >= 2, "{} dropped", pacer.dropped());
        // The slot it waited for is on the grid, and so is the next, however late that is.
        let since = pacer.scheduled_ns() - start;
        assert_eq!(since % 10_000_000, 0, "{since} ns");
        pacer.wait();
        let next = pacer.scheduled_ns() - start;
        assert!(next > since && next.is_multiple_of(10_000_000), "{next} ns");
    }
}

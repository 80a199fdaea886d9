//! How late a daemon's loop runs: a fixed histogram of each iteration's lateness since the
//! start (no allocation, a few adds per record), its quantiles, and the [`LoopHealth`]
//! message that carries them on `loch/health` ten times a second.

use loch_msg::{Daemon, LoopHealth, MAX_LATENESS_S as LATENESS_LIMIT_S};

/// Sub-buckets per power of two: a quantile is read to within 1/8 (12.5 %) of its value.
const SUB: u64 = 8;
/// Powers of two covered above the first eight nanoseconds: up to 2^41 ns (37 minutes).
const OCTAVES: usize = 38;
/// Buckets: 0..8 ns one each, then eight per octave.
const BUCKETS: usize = SUB as usize * (OCTAVES + 1);

/// The lateness of a loop's iterations since the start: how long after it was due each one
/// began. Values beyond the last bucket count in it (and in [`Lateness::max_ns`] exactly).
#[derive(Debug, Clone)]
pub struct Lateness {
    buckets: [u64; BUCKETS],
    count: u64,
    max_ns: u64,
}

impl Default for Lateness {
    fn default() -> Self {
        Self { buckets: [0; BUCKETS], count: 0, max_ns: 0 }
    }
}

fn bucket(ns: u64) -> usize {
    if ns < SUB {
        return ns as usize;
    }
    let e = 63 - u64::from(ns.leading_zeros()); // 2^e <= ns
    let m = (ns >> (e - 3)) & (SUB - 1);
    (((e - 2) * SUB + m) as usize).min(BUCKETS - 1)
}

/// The largest value of bucket `i` (ns).
fn upper_ns(i: usize) -> u64 {
    let i = i as u64;
    if i < SUB {
        return i;
    }
    let (e, m) = (i / SUB + 2, i % SUB);
    ((SUB + m) << (e - 3)) + (1 << (e - 3)) - 1
}

impl Lateness {
    /// Counts one iteration that began `late_ns` after it was due.
    pub fn record(&mut self, late_ns: u64) {
        self.buckets[bucket(late_ns)] += 1;
        self.count += 1;
        self.max_ns = self.max_ns.max(late_ns);
    }

    /// Iterations counted.
    #[must_use]
    pub fn count(&self) -> u64 {
        self.count
    }

    /// The latest any iteration began (ns).
    #[must_use]
    pub fn max_ns(&self) -> u64 {
        self.max_ns
    }

    /// The lateness that a fraction `q` (0..=1) of the iterations stayed within (ns): the
    /// upper end of its bucket, never above the maximum; 0 before the first.
    #[must_use]
    pub fn quantile_ns(&self, q: f64) -> u64 {
        if self.count == 0 {
            return 0;
        }
        let rank = ((q.clamp(0.0, 1.0) * self.count as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (i, n) in self.buckets.iter().enumerate() {
            seen += n;
            if seen >= rank {
                return upper_ns(i).min(self.max_ns);
            }
        }
        self.max_ns
    }

    /// The [`LoopHealth`] of `daemon` at `t_ns`, number `seq`.
    #[must_use]
    pub fn health(&self, daemon: Daemon, seq: u64, t_ns: u64) -> LoopHealth {
        // Within what the message carries (an hour): a stall beyond says "an hour or more".
        let s = |ns: u64| (ns as f64 / 1e9).min(LATENESS_LIMIT_S);
        LoopHealth {
            seq,
            t_ns,
            iterations: self.count,
            late_p50_s: s(self.quantile_ns(0.5)),
            late_p99_s: s(self.quantile_ns(0.99)),
            late_p999_s: s(self.quantile_ns(0.999)),
            late_max_s: s(self.max_ns),
            daemon: daemon.code(),
            reserved: [0; 7],
        }
    }
}

/// A daemon's loop lateness and its publication on `loch/health`, every [`HEALTH_PERIOD_NS`].
#[derive(Debug)]
pub struct LoopReport {
    daemon: Daemon,
    lateness: Lateness,
    seq: u64,
    next_ns: u64,
}

/// How often a daemon publishes its [`LoopHealth`] (ns): often enough that `loch-ctrl
/// status` has every daemon's within a tenth of a second.
pub const HEALTH_PERIOD_NS: u64 = 100_000_000;

impl LoopReport {
    /// The report of `daemon`.
    #[must_use]
    pub fn new(daemon: Daemon) -> Self {
        Self { daemon, lateness: Lateness::default(), seq: 0, next_ns: 0 }
    }

    /// Counts one iteration that began `late_ns` after it was due.
    pub fn record(&mut self, late_ns: u64) {
        self.lateness.record(late_ns);
    }

    /// The lateness so far.
    #[must_use]
    pub fn lateness(&self) -> &Lateness {
        &self.lateness
    }

    /// The health to publish at `now_ns`, once a [`HEALTH_PERIOD_NS`] has passed since the
    /// last (the first at once).
    pub fn due(&mut self, now_ns: u64) -> Option<LoopHealth> {
        if now_ns < self.next_ns {
            return None;
        }
        self.next_ns = now_ns.saturating_add(HEALTH_PERIOD_NS);
        self.seq += 1;
        Some(self.lateness.health(self.daemon, self.seq, now_ns))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn buckets_cover_every_value_in_order() {
        let mut prev = 0;
        for v in (0..5000).chain([1 << 20, (1 << 20) + 1, 123_456_789, 1 << 39]) {
            let b = bucket(v);
            assert!(b >= prev, "{v}: buckets in the order of the values");
            assert!(upper_ns(b) >= v, "{v} in bucket {b} up to {}", upper_ns(b));
            if b > 0 {
                assert!(upper_ns(b - 1) < v, "{v}: the bucket before ends below it");
            }
            if v >= 8 {
                assert!((upper_ns(b) - v) as f64 <= v as f64 / 8.0, "{v}: within 1/8");
            }
            prev = b;
        }
        assert_eq!(bucket(u64::MAX), BUCKETS - 1);
    }

    #[test]
    fn quantiles_of_a_known_spread() {
        let mut l = Lateness::default();
        assert_eq!((l.quantile_ns(0.5), l.count()), (0, 0));
        // 1000 iterations: 990 at 50 µs, 9 at 2 ms, 1 at 30 ms.
        for _ in 0..990 {
            l.record(50_000);
        }
        for _ in 0..9 {
            l.record(2_000_000);
        }
        l.record(30_000_000);
        let near = |got: u64, want: u64| got >= want && got - want <= want / 8;
        assert!(near(l.quantile_ns(0.5), 50_000), "{}", l.quantile_ns(0.5));
        assert!(near(l.quantile_ns(0.99), 50_000), "{}", l.quantile_ns(0.99));
        assert!(near(l.quantile_ns(0.995), 2_000_000), "{}", l.quantile_ns(0.995));
        assert_eq!(l.quantile_ns(1.0), 30_000_000, "the maximum exactly");
        let h = l.health(Daemon::Planner, 3, 77);
        assert_eq!((h.seq, h.t_ns, h.iterations, h.late_max_s), (3, 77, 1000, 0.03));
        assert!(h.validate().is_ok(), "{:?}", h.validate());
    }

    #[test]
    fn the_report_is_due_once_a_period() {
        let mut r = LoopReport::new(Daemon::Can);
        r.record(10);
        assert_eq!(r.due(5).map(|h| h.seq), Some(1), "the first at once");
        assert!(r.due(5 + HEALTH_PERIOD_NS - 1).is_none());
        let h = r.due(5 + HEALTH_PERIOD_NS).expect("a period later");
        assert_eq!((h.seq, h.iterations, h.daemon), (2, 1, Daemon::Can.code()));
    }
}

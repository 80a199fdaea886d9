//! Event-time simulation of a drifting, jittery producer feeding the adaptive buffer and a
//! consumer taking one item per adapted period. Deterministic: a hand-written PRNG, simulated
//! time only.

use loch_buffer::{AdaptiveBuffer, AdaptiveConfig, Counters};

const N: usize = 16;
const PERIODS: u64 = 1_000_000;
/// Consumer periods allowed for convergence before the band is enforced (10 s at 200 Hz,
/// about 100 time constants of the default gain).
const CONVERGE_PERIODS: u64 = 2_000;

/// splitmix64 (Steele, Lea, Flood 2014).
struct SplitMix64(u64);

impl SplitMix64 {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`.
    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in `[-a, a)`.
    fn symmetric(&mut self, a: f64) -> f64 {
        a * (2.0 * self.unit() - 1.0)
    }
}

#[derive(Clone, Copy)]
struct Scenario {
    /// Fractional rate error of the producer's clock: +0.02 = 2 % more items per second.
    drift: f64,
    /// Producer jitter, uniform within ± this fraction of its period, not accumulated
    /// (each push is late or early against its own ideal grid).
    producer_jitter: f64,
    /// Consumer wake-up latency, uniform in [0, this) fractions of the nominal period, not
    /// accumulated (the next deadline is computed from the scheduled one).
    consumer_latency: f64,
    /// Consumer's first take, in nominal periods after the producer's first push.
    start_after_periods: f64,
    /// From this simulated time on (seconds), the producer's drift becomes the second value.
    drift_step: Option<(f64, f64)>,
    /// Every `.0` seconds the producer is blocked for `.1` seconds; what it should have pushed
    /// meanwhile comes in one burst when it resumes.
    stall: Option<(f64, f64)>,
    seed: u64,
}

impl Scenario {
    fn new(drift: f64, seed: u64) -> Self {
        Self {
            drift,
            producer_jitter: 0.2,
            consumer_latency: 0.0,
            start_after_periods: 8.0,
            drift_step: None,
            stall: None,
            seed,
        }
    }
}

struct Outcome {
    /// Counters over the whole run.
    total: Counters,
    /// Counters after the convergence window.
    after: Counters,
    /// Fill extremes seen by the consumer after the convergence window.
    fill_min: usize,
    fill_max: usize,
    /// Last consumer period (index) whose fill was outside [low, high], if any.
    last_outside: Option<u64>,
    /// Extremes of the adapted period after convergence, as fractions of nominal.
    period_min: f64,
    period_max: f64,
    /// Mean adapted period after convergence, as a fraction of nominal.
    period_mean: f64,
    /// RMS of the period-to-period change after convergence, as a fraction of nominal.
    period_step_rms: f64,
}

fn simulate(config: AdaptiveConfig, scenario: Scenario) -> Outcome {
    let mut rng = SplitMix64(scenario.seed);
    let mut buffer = AdaptiveBuffer::<u64, N>::new(config).expect("valid config");
    let t0 = config.nominal_period_s;
    let producer_period_s = |at_s: f64| match scenario.drift_step {
        Some((step_s, drift)) if at_s >= step_s => t0 / (1.0 + drift),
        _ => t0 / (1.0 + scenario.drift),
    };
    // Jitter around the producer's ideal grid, then pushed back past a stall window.
    let push_time_s = |ideal_s: f64, rng: &mut SplitMix64| {
        let jittered_s = ideal_s + rng.symmetric(scenario.producer_jitter) * producer_period_s(ideal_s);
        match scenario.stall {
            Some((every_s, length_s)) if jittered_s.rem_euclid(every_s) < length_s => {
                jittered_s - jittered_s.rem_euclid(every_s) + length_s
            }
            _ => jittered_s,
        }
    };

    let mut next_item: u64 = 0;
    let mut ideal_push_s = 0.0;
    let mut next_push_s = push_time_s(ideal_push_s, &mut rng).max(0.0);
    let mut scheduled_take_s = scenario.start_after_periods * t0;
    let mut last_taken: Option<u64> = None;
    let mut at_convergence = Counters::default();
    let (mut fill_min, mut fill_max) = (usize::MAX, 0);
    let mut last_outside = None;
    let (mut period_min, mut period_max) = (f64::INFINITY, 0.0_f64);
    let mut period_sum = 0.0;
    let (mut step_sq_sum, mut step_count, mut previous_period_s) = (0.0, 0u64, t0);

    for k in 0..PERIODS {
        let take_at_s = scheduled_take_s + rng.unit() * scenario.consumer_latency * t0;
        while next_push_s <= take_at_s {
            // An overrun drops the newest item; the consumer must still see increasing ids.
            let _ = buffer.push(next_item);
            next_item += 1;
            ideal_push_s += producer_period_s(ideal_push_s);
            next_push_s = push_time_s(ideal_push_s, &mut rng);
        }
        if k == CONVERGE_PERIODS {
            at_convergence = buffer.counters();
        }
        let take = buffer.take();
        if let Some(item) = take.item {
            assert!(last_taken.is_none_or(|last| item > last), "reordered: {item} after {last_taken:?}");
            last_taken = Some(item);
        }
        if !(config.low_fill..=config.high_fill).contains(&take.fill) {
            last_outside = Some(k);
        }
        let period_fraction = take.period_s / t0;
        assert!(
            (period_fraction - 1.0).abs() <= config.max_adjust + 1e-12,
            "period {} s outside nominal ± {}",
            take.period_s,
            config.max_adjust
        );
        if k >= CONVERGE_PERIODS {
            fill_min = fill_min.min(take.fill);
            fill_max = fill_max.max(take.fill);
            period_min = period_min.min(period_fraction);
            period_max = period_max.max(period_fraction);
            period_sum += period_fraction;
            step_sq_sum += ((take.period_s - previous_period_s) / t0).powi(2);
            step_count += 1;
        }
        previous_period_s = take.period_s;
        scheduled_take_s += take.period_s;
    }

    let total = buffer.counters();
    let after = Counters {
        pushed: total.pushed - at_convergence.pushed,
        popped: total.popped - at_convergence.popped,
        overruns: total.overruns - at_convergence.overruns,
        underruns: total.underruns - at_convergence.underruns,
    };
    Outcome {
        total,
        after,
        fill_min,
        fill_max,
        last_outside,
        period_min,
        period_max,
        period_mean: period_sum / step_count.max(1) as f64,
        period_step_rms: (step_sq_sum / step_count.max(1) as f64).sqrt(),
    }
}

fn report(name: &str, o: &Outcome) {
    println!(
        "{name}: total {:?}; after convergence {:?}; fill [{}, {}], last outside band at {:?}; \
         period x nominal [{:.4}, {:.4}] mean {:.6}, step rms {:.5}",
        o.total,
        o.after,
        o.fill_min,
        o.fill_max,
        o.last_outside,
        o.period_min,
        o.period_max,
        o.period_mean,
        o.period_step_rms
    );
}

fn assert_locked(config: &AdaptiveConfig, o: &Outcome) {
    assert_eq!(o.after.underruns, 0, "underruns after convergence");
    assert_eq!(o.after.overruns, 0, "overruns after convergence");
    assert!(
        o.fill_min >= config.low_fill && o.fill_max <= config.high_fill,
        "fill [{}, {}] left the band [{}, {}]",
        o.fill_min,
        o.fill_max,
        config.low_fill,
        config.high_fill
    );
    assert!(o.last_outside.is_none_or(|k| k < CONVERGE_PERIODS));
}

#[test]
fn adaptation_locks_to_a_fast_producer() {
    let config = AdaptiveConfig::default();
    let o = simulate(config, Scenario::new(0.02, 1));
    report("+2 %, adaptive", &o);
    assert_locked(&config, &o);
    // The consumer really runs faster, on average at the producer's period, 1/1.02 of nominal.
    assert!((o.period_mean - 1.0 / 1.02).abs() < 1e-4, "mean period {}", o.period_mean);
}

#[test]
fn adaptation_locks_to_a_slow_producer() {
    let config = AdaptiveConfig::default();
    let o = simulate(config, Scenario::new(-0.02, 2));
    report("-2 %, adaptive", &o);
    assert_locked(&config, &o);
    assert!((o.period_mean - 1.0 / 0.98).abs() < 1e-4, "mean period {}", o.period_mean);
}

#[test]
fn adaptation_locks_with_consumer_latency_and_a_cold_start() {
    let config = AdaptiveConfig::default();
    for (drift, seed) in [(0.02, 3), (-0.02, 4), (0.0, 5)] {
        let scenario =
            Scenario { consumer_latency: 0.3, start_after_periods: 0.5, ..Scenario::new(drift, seed) };
        let o = simulate(config, scenario);
        report(&format!("{drift:+}, cold start, consumer latency"), &o);
        assert_locked(&config, &o);
    }
}

#[test]
fn without_adaptation_a_fast_producer_overruns() {
    let config = AdaptiveConfig { enabled: false, ..AdaptiveConfig::default() };
    let o = simulate(config, Scenario::new(0.02, 1));
    report("+2 %, fixed period", &o);
    // 2 % of 10^6 periods is 20 000 surplus items; all but the 8 free slots are refused.
    assert!(o.total.overruns > 19_000, "overruns {}", o.total.overruns);
    assert!(o.fill_max > config.high_fill);
}

#[test]
fn without_adaptation_a_slow_producer_underruns() {
    let config = AdaptiveConfig { enabled: false, ..AdaptiveConfig::default() };
    let o = simulate(config, Scenario::new(-0.02, 2));
    report("-2 %, fixed period", &o);
    assert!(o.total.underruns > 19_000, "underruns {}", o.total.underruns);
    assert!(o.fill_min < config.low_fill);
}

#[test]
fn adaptation_follows_a_drift_step_inside_the_band() {
    // From +2 % to -2 % half-way through (2500 s): a 4 % step in rate. The critically damped
    // loop's worst excursion is about 0.04 / (e sqrt(k_i)) = 1.5 slots beyond the dead band.
    let config = AdaptiveConfig::default();
    let scenario = Scenario { drift_step: Some((2_500.0, -0.02)), ..Scenario::new(0.02, 6) };
    let o = simulate(config, scenario);
    report("+2 % then -2 %, adaptive", &o);
    assert_locked(&config, &o);
    assert!(o.period_min < 1.0 && o.period_max > 1.0);
}

#[test]
fn a_producer_stall_shorter_than_the_target_fill_does_not_underrun() {
    // Every 10 s the producer is blocked for 6 periods (30 ms), then catches up in a burst.
    // The fill dips below the band (by design: there is nothing to adapt to) but the 8 items
    // kept at the target carry the consumer through.
    let config = AdaptiveConfig::default();
    for drift in [0.02, -0.02] {
        let scenario = Scenario { stall: Some((10.0, 0.030)), ..Scenario::new(drift, 7) };
        let o = simulate(config, scenario);
        report(&format!("{drift:+}, 30 ms stall every 10 s"), &o);
        assert_eq!(o.after.underruns, 0);
        assert_eq!(o.after.overruns, 0);
        assert!(o.fill_min < config.low_fill, "the stall should show in the fill");
    }
}

//! Hot paths of `loch-buffer`: a FIFO push+pop and one consumer step of the adaptive buffer.
//!
//! Run with `cargo bench --bench buffer`.

use divan::{Bencher, black_box};
use loch_buffer::{AdaptiveBuffer, AdaptiveConfig, Fifo, PeriodAdapter};

fn main() {
    divan::main();
}

/// Capacity used by the actuation daemon's default config.
const N: usize = 16;

/// A command-sized payload: one target per joint of 14, a sequence number and a timestamp.
#[derive(Debug, Clone, Copy)]
struct Command {
    seq: u64,
    stamp_s: f64,
    targets_rad: [f32; 14],
}

const COMMAND: Command = Command { seq: 0, stamp_s: 0.0, targets_rad: [0.1; 14] };

/// One push and one pop on a half-full FIFO of `u64`.
#[divan::bench]
fn fifo_push_pop_u64(bencher: Bencher) {
    let mut fifo = Fifo::<u64, N>::new();
    for i in 0..8 {
        let _ = fifo.push(i);
    }
    bencher.bench_local(|| {
        let _ = black_box(&mut fifo).push(black_box(7));
        fifo.pop()
    });
}

/// One push and one pop on a half-full FIFO of 72-byte commands.
#[divan::bench]
fn fifo_push_pop_command(bencher: Bencher) {
    let mut fifo = Fifo::<Command, N>::new();
    for _ in 0..8 {
        let _ = fifo.push(COMMAND);
    }
    bencher.bench_local(|| {
        let _ = black_box(&mut fifo).push(black_box(COMMAND));
        fifo.pop().map(|c| (c.seq, c.stamp_s, c.targets_rad[13]))
    });
}

/// The adaptation law alone, fed a fill that moves around the band.
#[divan::bench]
fn adapter_next_period(bencher: Bencher) {
    let mut adapter = PeriodAdapter::new(AdaptiveConfig::default(), N).unwrap_or_else(|e| panic!("{e}"));
    let fills = [8, 9, 10, 9, 8, 7, 6, 7];
    let mut k = 0;
    bencher.bench_local(|| {
        k = (k + 1) % fills.len();
        black_box(&mut adapter).next_period_s(black_box(fills[k]))
    });
}

/// One consumer step with adaptation on (`take`: fill sample, law, pop), plus the producer's
/// push that keeps the fill steady.
#[divan::bench]
fn adaptive_push_take_command(bencher: Bencher) {
    let mut buffer =
        AdaptiveBuffer::<Command, N>::new(AdaptiveConfig::default()).unwrap_or_else(|e| panic!("{e}"));
    for _ in 0..8 {
        let _ = buffer.push(COMMAND);
    }
    bencher.bench_local(|| {
        let _ = black_box(&mut buffer).push(black_box(COMMAND));
        let take = buffer.take();
        (take.item.map(|c| c.seq), take.period_s)
    });
}

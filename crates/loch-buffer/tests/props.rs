//! Property tests: the FIFO against a `VecDeque` model, the adapter's bounds.

use std::collections::VecDeque;

use loch_buffer::{AdaptiveBuffer, AdaptiveConfig, Fifo, PeriodAdapter};
use proptest::prelude::*;

#[derive(Debug, Clone, Copy)]
enum Op {
    Push(u32),
    Pop,
    Clear,
}

fn ops() -> impl Strategy<Value = Vec<Op>> {
    let op = prop_oneof![
        5 => any::<u32>().prop_map(Op::Push),
        4 => Just(Op::Pop),
        1 => Just(Op::Clear),
    ];
    proptest::collection::vec(op, 0..400)
}

/// Runs `ops` on a `Fifo<_, N>` and on a bounded `VecDeque`, comparing every result.
fn check_against_model<const N: usize>(ops: &[Op]) -> Result<(), TestCaseError> {
    let mut fifo = Fifo::<u32, N>::new();
    let mut model = VecDeque::new();
    let (mut overruns, mut underruns, mut pushed, mut popped) = (0, 0, 0, 0);
    for &op in ops {
        match op {
            Op::Push(item) => {
                let expected = if model.len() < N {
                    model.push_back(item);
                    pushed += 1;
                    Ok(())
                } else {
                    overruns += 1;
                    Err(item)
                };
                prop_assert_eq!(fifo.push(item), expected);
            }
            Op::Pop => {
                let expected = model.pop_front();
                match expected {
                    Some(_) => popped += 1,
                    None => underruns += 1,
                }
                prop_assert_eq!(fifo.pop(), expected);
            }
            Op::Clear => {
                model.clear();
                fifo.clear();
            }
        }
        prop_assert_eq!(fifo.len(), model.len());
        prop_assert_eq!(fifo.is_full(), model.len() == N);
        prop_assert_eq!(fifo.peek(), model.front());
    }
    let counters = fifo.counters();
    prop_assert_eq!(
        (counters.pushed, counters.popped, counters.overruns, counters.underruns),
        (pushed, popped, overruns, underruns)
    );
    // Whatever is left comes out in order.
    while let Some(expected) = model.pop_front() {
        prop_assert_eq!(fifo.pop(), Some(expected));
    }
    prop_assert_eq!(fifo.pop(), None);
    Ok(())
}

proptest! {
    #[test]
    fn fifo_never_loses_or_reorders(ops in ops()) {
        check_against_model::<1>(&ops)?;
        check_against_model::<5>(&ops)?;
        check_against_model::<16>(&ops)?;
    }

    #[test]
    fn adaptive_buffer_hands_out_what_went_in(ops in ops()) {
        // Same model through the combined type, with `take` as the pop.
        let mut buffer = AdaptiveBuffer::<u32, 16>::new(AdaptiveConfig::default()).expect("valid");
        let mut model = VecDeque::new();
        for op in ops {
            match op {
                Op::Push(item) => {
                    let expected = if model.len() < 16 { model.push_back(item); Ok(()) } else { Err(item) };
                    prop_assert_eq!(buffer.push(item), expected);
                }
                Op::Pop => {
                    let fill = model.len();
                    let take = buffer.take();
                    prop_assert_eq!(take.fill, fill);
                    prop_assert_eq!(take.item, model.pop_front());
                }
                Op::Clear => {
                    model.clear();
                    buffer.clear();
                }
            }
        }
    }

    #[test]
    fn validate_never_panics_and_accepted_configs_stay_bounded(
        nominal_period_s in prop_oneof![1 => any::<f64>(), 4 => 1e-4..1.0f64],
        low_fill in 0usize..20,
        high_fill in 0usize..20,
        gain in prop_oneof![1 => any::<f64>(), 4 => 1e-6..0.01f64],
        max_adjust in prop_oneof![1 => any::<f64>(), 4 => 1e-3..0.5f64],
        fills in proptest::collection::vec(prop_oneof![0usize..=16, any::<usize>()], 1..300),
    ) {
        let config = AdaptiveConfig { nominal_period_s, low_fill, high_fill, gain, max_adjust, enabled: true };
        if let Ok(mut adapter) = PeriodAdapter::new(config, 16) {
            let low_s = nominal_period_s * (1.0 - max_adjust);
            let high_s = nominal_period_s * (1.0 + max_adjust);
            for fill in fills {
                let period_s = adapter.next_period_s(fill);
                prop_assert!(period_s.is_finite() && period_s > 0.0);
                prop_assert!(period_s >= low_s * (1.0 - 1e-12) && period_s <= high_s * (1.0 + 1e-12));
                prop_assert!(adapter.integral().abs() <= max_adjust);
            }
        } else {
            let error = config.validate(16).expect_err("new and validate agree");
            prop_assert!(error.to_string().contains(error.field().name()));
        }
    }
}

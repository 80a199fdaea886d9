//! When the planner ticks: on the sensor frames it uses, on a grid one control period apart in
//! the frames' sensed time. A tick runs on the first frame sensed at its slot or after (half a
//! sensor period early counts, for the frames' jitter): every n-th frame as they normally come.
//! A frame past several slots (a gap in the stream, a late wake-up) runs one tick for each, so
//! the actuation gets one command per period on average; a frame too far ahead starts the grid
//! again from itself. While no frame comes the fallback timer serves the slots.

/// The grid of tick slots.
#[derive(Debug, Clone)]
pub struct TickGrid {
    period_ns: u64,
    sensor_period_ns: u64,
    early_ns: u64,
    /// The next slot (sensed time, ns); none before the first frame.
    next_ns: Option<u64>,
}

impl TickGrid {
    /// Slots `period_s` apart for frames at `sensor_rate_hz`.
    #[must_use]
    pub fn new(period_s: f64, sensor_rate_hz: f64) -> Self {
        Self {
            period_ns: (period_s * 1e9).round() as u64,
            sensor_period_ns: ((1e9 / sensor_rate_hz).round() as u64).max(1),
            early_ns: (0.5e9 / sensor_rate_hz).round() as u64,
            next_ns: None,
        }
    }

    /// The frame sensed at `t_ns` arrived: calls `tick(slot_ns)` for each slot it reaches, in
    /// order, at most `room` of them (the rest of a long gap is dropped and the grid starts
    /// again a period after this frame). Returns how many.
    pub fn on_frame(&mut self, t_ns: u64, room: usize, mut tick: impl FnMut(u64)) -> usize {
        let next = self.next_ns.get_or_insert(t_ns);
        let mut n = 0;
        while t_ns.saturating_add(self.early_ns) >= *next {
            if n == room {
                *next = t_ns + self.period_ns;
                break;
            }
            tick(*next);
            *next += self.period_ns;
            n += 1;
        }
        n
    }

    /// When the frame that ticks the next slot is expected (sensed time, ns), the last frame
    /// having been sensed at `last_ns`: the first time a whole number of sensor periods after
    /// it that reaches the slot. The frames keep their own phase, which need not be the slots'
    /// (the grid starts on a frame that may have come late). None before the first frame.
    #[must_use]
    pub fn expected_ns(&self, last_ns: u64) -> Option<u64> {
        let reach = self.next_ns?.saturating_sub(self.early_ns);
        let periods = reach.saturating_sub(last_ns).div_ceil(self.sensor_period_ns);
        Some(last_ns + periods * self.sensor_period_ns)
    }

    /// The fallback timer served the next slot (no fresh frame came for it).
    pub fn on_timer(&mut self) {
        if let Some(next) = &mut self.next_ns {
            *next += self.period_ns;
        }
    }

    /// The time to stamp on the tick of `slot_ns` when the newest tick run now is that of
    /// `newest_slot_ns`: now for the newest, a period earlier for each slot before it.
    #[must_use]
    pub fn stamp(now_ns: u64, newest_slot_ns: u64, slot_ns: u64) -> u64 {
        now_ns.saturating_sub(newest_slot_ns.saturating_sub(slot_ns))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: u64 = 1_000_000;

    fn slots(grid: &mut TickGrid, t_ns: u64, room: usize) -> Vec<u64> {
        let mut v = Vec::new();
        let n = grid.on_frame(t_ns, room, |s| v.push(s));
        assert_eq!(n, v.len());
        v
    }

    #[test]
    fn every_fifth_frame_ticks_whatever_its_jitter() {
        let mut g = TickGrid::new(0.005, 1000.0);
        let mut ticks = Vec::new();
        // Frames 1 ms apart, each up to 0.45 ms early or late (a cycle of 7 against the 5
        // frames of a tick, so every frame meets every jitter).
        let jitter_ns: [i64; 7] = [0, 450_000, -450_000, 200_000, -300_000, 400_000, -100_000];
        for k in 0..50u64 {
            let t = (1000 * MS + k * MS).saturating_add_signed(jitter_ns[(k % 7) as usize]);
            if !slots(&mut g, t, 40).is_empty() {
                ticks.push(k);
            }
        }
        assert_eq!(ticks, (0..50).step_by(5).collect::<Vec<_>>());
    }

    #[test]
    fn the_frame_of_the_next_slot_is_expected_on_the_frames_own_phase() {
        let mut g = TickGrid::new(0.005, 1000.0);
        assert_eq!(g.expected_ns(0), None, "no grid before the first frame");
        // The grid starts on a frame 0.8 ms late; the frames after it are on time.
        assert_eq!(slots(&mut g, 100 * MS + 800_000, 40).len(), 1);
        // The slot is at 105.8 ms; the frame that reaches it (105.3 ms or later) is the one at
        // 106 ms, five periods after 101 ms, not one at the slot.
        assert_eq!(g.expected_ns(101 * MS), Some(106 * MS));
        assert_eq!(g.expected_ns(104 * MS), Some(106 * MS));
        assert!(slots(&mut g, 105 * MS, 40).is_empty());
        assert_eq!(slots(&mut g, 106 * MS, 40).len(), 1, "the expected frame ticks");
        // On time: the slot's own frame.
        let mut on_time = TickGrid::new(0.005, 1000.0);
        on_time.on_frame(200 * MS, 40, |_| {});
        assert_eq!(on_time.expected_ns(203 * MS + 20_000), Some(205 * MS + 20_000));
    }

    #[test]
    fn a_gap_in_the_frames_runs_one_tick_per_slot_it_spans() {
        let mut g = TickGrid::new(0.005, 1000.0);
        assert_eq!(slots(&mut g, 100 * MS, 40), [100 * MS]);
        assert!(slots(&mut g, 101 * MS, 40).is_empty());
        // The next frame comes 17 ms later: the slots at 105, 110 and 115 ms tick on it.
        assert_eq!(slots(&mut g, 118 * MS, 40), [105 * MS, 110 * MS, 115 * MS]);
        assert_eq!(slots(&mut g, 120 * MS, 40), [120 * MS]);
        // The stamps: a period apart, the newest now.
        let now = 500 * MS;
        assert_eq!(TickGrid::stamp(now, 115 * MS, 105 * MS), now - 10 * MS);
        assert_eq!(TickGrid::stamp(now, 115 * MS, 115 * MS), now);
    }

    #[test]
    fn too_far_behind_starts_again_and_the_timer_serves_slots() {
        let mut g = TickGrid::new(0.005, 1000.0);
        assert_eq!(slots(&mut g, 0, 3).len(), 1);
        // A second later, room for three: those caught up, then the grid starts a period after
        // the frame.
        assert_eq!(slots(&mut g, 1000 * MS, 3), [5 * MS, 10 * MS, 15 * MS]);
        assert!(slots(&mut g, 1004 * MS, 40).is_empty());
        assert_eq!(slots(&mut g, 1005 * MS, 40), [1005 * MS]);
        // Room for two: the same.
        assert_eq!(slots(&mut g, 1030 * MS, 2).len(), 2);
        // The timer served 1035 and 1040: a frame at 1041 ticks 1045's slot only when it comes.
        g.on_timer();
        g.on_timer();
        assert!(slots(&mut g, 1041 * MS, 40).is_empty());
        assert_eq!(slots(&mut g, 1045 * MS, 40), [1045 * MS]);
        // Before any frame the timer has no grid to move.
        let mut fresh = TickGrid::new(0.005, 1000.0);
        fresh.on_timer();
        assert_eq!(slots(&mut fresh, 7 * MS, 40), [7 * MS]);
    }
}

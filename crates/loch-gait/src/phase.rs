//! The walking phases of Table I, with their base foot and the roles of the legs.
//!
//! | phase | left leg | right leg | type | base foot |
//! |---|---|---|---|---|
//! | 1 | push | support | double support | right |
//! | 2 | swing | carry | single support | right |
//! | 3 | support | push | double support | left |
//! | 4 | carry | swing | single support | left |
//!
//! Starting from standing and stopping to standing are planned double-support phases too
//! (numbered 0): the start phase stands in for phase 1 of the first cycle (base right, the left
//! foot swings first), the stop phase follows the closing step with the landed foot as base.

use loch_model::Side;

/// Double or single support.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PhaseKind {
    /// Both feet on the floor.
    Dsp,
    /// One foot on the floor, the other swinging.
    Ssp,
}

impl PhaseKind {
    /// "dsp" or "ssp".
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            PhaseKind::Dsp => "dsp",
            PhaseKind::Ssp => "ssp",
        }
    }
}

/// What a leg does in a phase (Table I).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Role {
    /// Double support, the rear leg pushing off.
    Push,
    /// Double support, the leg taking the weight: the base link.
    Support,
    /// Single support, the leg in the air.
    Swing,
    /// Single support, the leg on the floor carrying the body: the base link.
    Carry,
}

/// A walking phase.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Phase {
    /// Start from standing (number 0, double support, base right).
    Start,
    /// Phase 1: double support, base right, left pushes.
    One,
    /// Phase 2: single support, base right, left swings.
    Two,
    /// Phase 3: double support, base left, right pushes.
    Three,
    /// Phase 4: single support, base left, right swings.
    Four,
    /// Stop to standing (number 0, double support) on the given base foot.
    Stop(Side),
}

/// "phase 2 (single support on the right foot)", "the start phase (double support on the right
/// foot)", "the stop phase (..)".
impl std::fmt::Display for Phase {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Phase::Start => write!(f, "the start phase")?,
            Phase::Stop(_) => write!(f, "the stop phase")?,
            _ => write!(f, "phase {}", self.number())?,
        }
        let kind = match self.kind() {
            PhaseKind::Dsp => "double",
            PhaseKind::Ssp => "single",
        };
        write!(f, " ({kind} support on the {} foot)", self.base())
    }
}

impl Phase {
    /// The phase number of Table I; 0 for start and stop.
    #[must_use]
    pub fn number(self) -> u8 {
        match self {
            Phase::Start | Phase::Stop(_) => 0,
            Phase::One => 1,
            Phase::Two => 2,
            Phase::Three => 3,
            Phase::Four => 4,
        }
    }

    /// Double or single support.
    #[must_use]
    pub fn kind(self) -> PhaseKind {
        match self {
            Phase::Two | Phase::Four => PhaseKind::Ssp,
            _ => PhaseKind::Dsp,
        }
    }

    /// The foot on the floor whose frame the phase is planned in.
    #[must_use]
    pub fn base(self) -> Side {
        match self {
            Phase::Start | Phase::One | Phase::Two => Side::Right,
            Phase::Three | Phase::Four => Side::Left,
            Phase::Stop(side) => side,
        }
    }

    /// The role of a leg in this phase.
    #[must_use]
    pub fn role(self, leg: Side) -> Role {
        let base = leg == self.base();
        match (self.kind(), base) {
            (PhaseKind::Dsp, true) => Role::Support,
            (PhaseKind::Dsp, false) => Role::Push,
            (PhaseKind::Ssp, true) => Role::Carry,
            (PhaseKind::Ssp, false) => Role::Swing,
        }
    }

    /// The single support phase that follows a double support phase on the same base, and the
    /// double support phase that follows a single support phase on the other base.
    #[must_use]
    pub fn next_walking(self) -> Phase {
        match self {
            Phase::Start | Phase::One => Phase::Two,
            Phase::Two => Phase::Three,
            Phase::Three => Phase::Four,
            Phase::Four => Phase::One,
            Phase::Stop(Side::Right) => Phase::Two,
            Phase::Stop(Side::Left) => Phase::Four,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_one() {
        use Role::*;
        let rows = [
            (Phase::One, Push, Support, PhaseKind::Dsp, Side::Right),
            (Phase::Two, Swing, Carry, PhaseKind::Ssp, Side::Right),
            (Phase::Three, Support, Push, PhaseKind::Dsp, Side::Left),
            (Phase::Four, Carry, Swing, PhaseKind::Ssp, Side::Left),
        ];
        for (phase, left, right, kind, base) in rows {
            assert_eq!(phase.role(Side::Left), left, "{phase:?}");
            assert_eq!(phase.role(Side::Right), right, "{phase:?}");
            assert_eq!(phase.kind(), kind);
            assert_eq!(phase.base(), base);
        }
        assert_eq!(Phase::Start.role(Side::Left), Push);
        assert_eq!(Phase::Stop(Side::Left).role(Side::Left), Support);
    }

    #[test]
    fn cycle_order_and_base_switch() {
        let mut p = Phase::Start;
        let mut seen = Vec::new();
        for _ in 0..8 {
            p = p.next_walking();
            seen.push(p.number());
        }
        assert_eq!(seen, [2, 3, 4, 1, 2, 3, 4, 1]);
        // The base switches exactly at the end of each single support phase.
        assert_eq!(Phase::One.base(), Phase::Two.base());
        assert_ne!(Phase::Two.base(), Phase::Three.base());
        assert_eq!(Phase::Three.base(), Phase::Four.base());
        assert_ne!(Phase::Four.base(), Phase::One.base());
    }
}

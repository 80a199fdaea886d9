//! `[control]`: gains, limits and switches of the balance controller and the supervisor;
//! `[landing]`: everything about how a swing foot comes down and is landed.

use loch_gait::SwingLanding;
use serde::{Deserialize, Serialize};

/// `[control]`: settings of the control tick but the landing. Units in the names; ranges in
/// [`ControlConfig::validate`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControlConfig {
    /// Run the balance controller (Eqs 12-15).
    pub balance: bool,
    /// k_p of the balance controller: pelvis offset per ZMP error (m/m), [0, 0.5].
    pub balance_kp: f64,
    /// k_i of the balance controller: pelvis offset rate per ZMP error (1/s), [0, 10].
    pub balance_ki_per_s: f64,
    /// Time constant of the low-pass filter on the measured ZMP (s), [0, 1].
    pub zmp_filter_s: f64,
    /// Largest pelvis offset the balance controller may command, per axis (m), [0, 0.1].
    pub balance_max_offset_m: f64,
    /// Vertical force below which a foot carries no load for the measured ZMP (N), [1, 200].
    pub min_foot_load_n: f64,
    /// Sensor data older than this many control periods is stale: safe stop, [1, 100].
    pub stale_periods: u32,
    /// Sensor frame height above the sole: the ankle F/T sensor's origin (m), [0, 0.3].
    pub ft_height_m: f64,
    /// Largest trunk tilt from vertical before a safe stop (rad), [0.05, 1.0].
    pub max_tilt_rad: f64,
}

impl Default for ControlConfig {
    fn default() -> Self {
        Self {
            balance: true,
            balance_kp: 0.005,
            balance_ki_per_s: 0.2,
            zmp_filter_s: 0.25,
            balance_max_offset_m: 0.04,
            min_foot_load_n: 30.0,
            stale_periods: 5,
            ft_height_m: 0.10,
            max_tilt_rad: 0.35,
        }
    }
}

/// A field out of its range: (name, value, min, max).
pub type RangeError = (&'static str, f64, f64, f64);

impl ControlConfig {
    /// Checks every numeric field against its range; the error names the field, the value
    /// and the range.
    pub fn validate(&self) -> Result<(), RangeError> {
        let checks: [(&'static str, f64, f64, f64); 9] = [
            ("balance_kp", self.balance_kp, 0.0, 0.5),
            ("balance_ki_per_s", self.balance_ki_per_s, 0.0, 10.0),
            ("zmp_filter_s", self.zmp_filter_s, 0.0, 1.0),
            ("balance_max_offset_m", self.balance_max_offset_m, 0.0, 0.1),
            ("min_foot_load_n", self.min_foot_load_n, 1.0, 200.0),
            ("stale_periods", f64::from(self.stale_periods), 1.0, 100.0),
            ("ft_height_m", self.ft_height_m, 0.0, 0.3),
            ("max_tilt_rad", self.max_tilt_rad, 0.05, 1.0),
            // Stability of the integral loop through the cart-table (see `balance`).
            (
                "zmp_filter_s (at least balance_ki_per_s / 10 for a stable loop)",
                self.zmp_filter_s,
                self.balance_ki_per_s / 10.0,
                1.0,
            ),
        ];
        first_out_of_range(checks)
    }
}

/// The first (name, value, min, max) whose value is outside [min, max] (or not a number).
fn first_out_of_range(checks: impl IntoIterator<Item = RangeError>) -> Result<(), RangeError> {
    match checks.into_iter().find(|&(_, value, min, max)| !(min..=max).contains(&value)) {
        Some(out) => Err(out),
        None => Ok(()),
    }
}

/// `[landing]`: the landing (Section V) from the swing foot's approach to firm contact, as
/// one state machine ([`crate::landing::LandingState`]) runs it. Units in the names; ranges
/// in [`LandingConfig::validate`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LandingConfig {
    /// Run the landing controller (Eqs 16-18) and end single support on firm sole contact;
    /// off, single support ends on time at the planned landing (the approach still shapes
    /// the swing).
    pub enabled: bool,
    /// Fraction of single support, counted from its end, in which the landing controller is
    /// active ("the rear part of phases 2 and 4"), [0.05, 0.9].
    pub fraction: f64,
    /// Height above the planned landing from which the swing foot comes straight down at
    /// `descent_m_s` (m), [0, 0.05]; 0: the swing spline lands the foot at rest
    /// ([`SwingLanding::approach_m`]).
    pub approach_m: f64,
    /// Speed of the approach, and of the descent past the planned landing while the landing
    /// waits for firm contact (m/s), [0.01, 0.5].
    pub descent_m_s: f64,
    /// Deepest descent below the planned landing; past it (and ten periods more) the landing
    /// ends in a safe stop, no floor contact (m), [0, 0.1].
    pub max_extra_m: f64,
    /// k_γ^p, k_β^p: ankle rotation rate per swing-ankle torque (rad/(N m s)), [0, 0.1].
    /// The sampled loop against the floor's rotational stiffness K stays stable while
    /// `k^p K period < 1`.
    pub kp_rad_per_nm_s: f64,
    /// k_γ^d, k_β^d: ankle rotation per torque change (rad/(N m)), [0, 0.01].
    pub kd_rad_per_nm: f64,
    /// Time constant of the filter on the torque derivative (s), [0.001, 0.2].
    pub derivative_filter_s: f64,
    /// Largest landing correction per axis (rad), [0, 0.35].
    pub max_rad: f64,
    /// Command latency up to which the landing gains apply as set (s), [0.001, 1]. Behind a
    /// longer latency (the actuation buffer's fill times its period, in the joint feedback)
    /// both gains are scaled by this over the latency, so that the loop through the floor,
    /// whose stability depends on its gain times its delay, stays as stable as at this one.
    pub latency_ref_s: f64,
    /// Once a sole sensor of the landing foot reads contact, the foot is commanded no lower
    /// than where the measured joints had it then (less `lead_m`), going on down at only
    /// `press_m_s` while the sole touches and at `descent_m_s` while it does not, until the
    /// contact is firm: the ankle turns the foot onto the floor before the foot goes much
    /// further down. Behind the actuation buffer the commands already in flight still carry
    /// the descent, so without the hold a foot that meets the floor early (a hump) is driven
    /// on into it, on the corner that touched.
    pub touch_hold: bool,
    /// Speed at which a held landing foot goes on down while its sole touches (m/s),
    /// [0, 0.1]: slow enough that the commands in flight press little further, fast enough
    /// that a foot resting on an edge the ankle cannot turn off gets firm contact.
    pub press_m_s: f64,
    /// While a landing waits for contact past its planned end (and from the first touch), the
    /// swing foot is commanded at most this far below where the measured joints put it (m),
    /// [0.0005, 0.05]. Behind the actuation buffer the drives lag the commands: unbounded, the
    /// commands in flight when the contact shows would drive the foot the buffer's latency
    /// times the descent speed into the floor and lift the robot off its other foot.
    pub lead_m: f64,
    /// A sole pressure sensor reading at or above this is in contact (N), [1, 500].
    pub contact_threshold_n: f64,
    /// Sole sensors of the landing foot that must be in contact for firm contact, [1, 4].
    pub contact_sensors: u8,
    /// Load that two diagonally opposite sole sensors in contact must carry together to be
    /// firm contact too (N), [0, 2000]; 0: off. A foot that comes down across the edge of a
    /// hump rests on two opposite corners and no turn of the ankle lays it flat.
    pub contact_load_n: f64,
    /// Consecutive ticks of firm contact that end the landing, [1, 50].
    pub contact_ticks: u16,
}

impl Default for LandingConfig {
    fn default() -> Self {
        let swing = SwingLanding::default();
        Self {
            enabled: true,
            fraction: 0.4,
            approach_m: swing.approach_m,
            descent_m_s: swing.descent_m_s,
            max_extra_m: swing.max_extra_m,
            kp_rad_per_nm_s: 0.04,
            kd_rad_per_nm: 0.0002,
            derivative_filter_s: 0.02,
            max_rad: 0.2,
            latency_ref_s: 0.008,
            touch_hold: true,
            press_m_s: 0.01,
            lead_m: 0.0015,
            contact_threshold_n: 20.0,
            contact_sensors: 3,
            contact_load_n: 200.0,
            contact_ticks: 2,
        }
    }
}

impl LandingConfig {
    /// How the planner brings the swing foot down ([`loch_gait::GaitPlanner::set_landing`]).
    #[must_use]
    pub fn swing(&self) -> SwingLanding {
        SwingLanding {
            approach_m: self.approach_m,
            descent_m_s: self.descent_m_s,
            max_extra_m: self.max_extra_m,
            on_contact: self.enabled,
        }
    }

    /// Checks every numeric field against its range; the error names the field, the value
    /// and the range.
    pub fn validate(&self) -> Result<(), RangeError> {
        let checks: [(&'static str, f64, f64, f64); 12] = [
            ("fraction", self.fraction, 0.05, 0.9),
            ("kp_rad_per_nm_s", self.kp_rad_per_nm_s, 0.0, 0.1),
            ("kd_rad_per_nm", self.kd_rad_per_nm, 0.0, 0.01),
            ("derivative_filter_s", self.derivative_filter_s, 0.001, 0.2),
            ("max_rad", self.max_rad, 0.0, 0.35),
            ("latency_ref_s", self.latency_ref_s, 0.001, 1.0),
            ("press_m_s", self.press_m_s, 0.0, 0.1),
            ("lead_m", self.lead_m, 0.0005, 0.05),
            ("contact_threshold_n", self.contact_threshold_n, 1.0, 500.0),
            ("contact_sensors", f64::from(self.contact_sensors), 1.0, 4.0),
            ("contact_load_n", self.contact_load_n, 0.0, 2000.0),
            ("contact_ticks", f64::from(self.contact_ticks), 1.0, 50.0),
        ];
        let swing = self.swing().ranges().map(|(name, value, min, max, _unit)| (name, value, min, max));
        first_out_of_range(checks.into_iter().chain(swing))
    }
}

//! The landing controller (Section V, Eqs 16-18) and the sole contact that ends a landing.
//!
//! In the rear part of single support the swing ankle mimics a passive joint: its roll and
//! pitch give way to the torques the floor puts on the foot, `Δγ(t) = k^p τ_x + k^d dτ_x/dt`
//! (Eq 16) and `Δβ(t) = k^p τ_y + k^d dτ_y/dt` (Eq 17), in the swing foot's own frame, with a
//! first-order filter on the derivative. Δγ(t), Δβ(t) are taken as the rate at which the
//! correction changes, accumulated every period (`correction += (k^p τ + k^d τ̇) dt`): like a
//! passive joint, the foot turns until the floor's torque vanishes, flat on the floor.
//! Read as a plain offset proportional to the torque, the law would leave a residual tilt of
//! `slope / (1 + k^p K)` against a floor of rotational stiffness K, and a gain large enough to
//! make that small makes the sampled loop oscillate. The amended foot orientation relative to
//! the base foot is `R^m = R_LF R(Δγ, Δβ, 0)` (Eq 18). Positive gains comply: a floor higher
//! on the foot's left pushes its left edge (τ_x > 0) and the foot rolls left edge up (Δγ > 0).
//!
//! [`latency_gain_scale`] keeps the loop stable behind a command latency: the loop through the
//! floor's stiffness stays stable while its gain times its delay is small, so beyond a
//! reference latency both gains shrink in proportion.
//!
//! [`LandingControl`] is the whole landing as one state machine ([`LandingState`]), stepped
//! once a tick: idle outside the rear of single support; descending (complying) until a sole
//! sensor touches; touched (the foot held near where it touched, pressed down slowly) until
//! the contact is firm, which ends the landing; or, no floor within the continued descent, a
//! safe stop. Every setting is in `[landing]` ([`LandingConfig`]).

use crate::config::LandingConfig;
use crate::error::Fault;
use loch_gait::{GaitSample, PhaseKind};
use loch_model::{Rpy, rot_from_rpy};
use nalgebra::{Isometry3, UnitQuaternion};

/// PD on the swing-ankle torques.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandingPd {
    /// k^p (rad/(N m s)), both axes.
    pub kp_rad_per_nm_s: f64,
    /// k^d (rad/(N m)), both axes.
    pub kd_rad_per_nm: f64,
    /// Time constant of the derivative filter (s).
    pub derivative_filter_s: f64,
    /// Bound on each correction (rad).
    pub max_rad: f64,
    /// Last torques (τ_x, τ_y) (N m).
    pub last_torque_nm: [f64; 2],
    /// Filtered torque derivatives (N m/s).
    pub torque_rate_nm_s: [f64; 2],
    /// The correction (Δγ, Δβ) (rad).
    pub correction_rad: [f64; 2],
    /// Whether the derivative has a previous sample.
    pub primed: bool,
}

impl LandingPd {
    /// A controller at rest.
    #[must_use]
    pub fn new(kp_rad_per_nm_s: f64, kd_rad_per_nm: f64, derivative_filter_s: f64, max_rad: f64) -> Self {
        Self {
            kp_rad_per_nm_s,
            kd_rad_per_nm,
            derivative_filter_s,
            max_rad,
            last_torque_nm: [0.0; 2],
            torque_rate_nm_s: [0.0; 2],
            correction_rad: [0.0; 2],
            primed: false,
        }
    }

    /// Zero correction, no history (at the start of each landing).
    pub fn reset(&mut self) {
        self.last_torque_nm = [0.0; 2];
        self.torque_rate_nm_s = [0.0; 2];
        self.correction_rad = [0.0; 2];
        self.primed = false;
    }

    /// One step with the swing ankle's torques (τ_x, τ_y) in its own frame; returns (Δγ, Δβ).
    /// Non-finite torques hold the last correction.
    pub fn update(&mut self, torque_nm: [f64; 2], dt_s: f64) -> [f64; 2] {
        if !(torque_nm.iter().all(|t| t.is_finite()) && dt_s > 0.0 && dt_s.is_finite()) {
            return self.correction_rad;
        }
        let a = dt_s / (self.derivative_filter_s + dt_s);
        for (k, &torque) in torque_nm.iter().enumerate() {
            let raw = if self.primed { (torque - self.last_torque_nm[k]) / dt_s } else { 0.0 };
            self.torque_rate_nm_s[k] += (raw - self.torque_rate_nm_s[k]) * a;
            let rate = self.kp_rad_per_nm_s * torque + self.kd_rad_per_nm * self.torque_rate_nm_s[k];
            self.correction_rad[k] =
                (self.correction_rad[k] + rate * dt_s).clamp(-self.max_rad, self.max_rad);
        }
        self.last_torque_nm = torque_nm;
        self.primed = true;
        self.correction_rad
    }
}

/// Eq 18: the swing foot's pose with the landing correction applied in its own frame.
#[must_use]
pub fn amend(base_from_foot: &Isometry3<f64>, correction_rad: [f64; 2]) -> Isometry3<f64> {
    let r = rot_from_rpy(Rpy::new(correction_rad[0], correction_rad[1], 0.0));
    Isometry3::from_parts(
        base_from_foot.translation,
        base_from_foot.rotation * UnitQuaternion::from_rotation_matrix(&r),
    )
}

/// The factor on the landing gains behind a command latency of `latency_s`: 1 up to
/// `reference_s`, `reference_s / latency_s` beyond (so the gains times the delay stay as they
/// are at the reference). A latency that is not a finite number counts as none.
#[must_use]
pub fn latency_gain_scale(latency_s: f64, reference_s: f64) -> f64 {
    if latency_s.is_finite() && latency_s > reference_s && reference_s > 0.0 {
        reference_s / latency_s
    } else {
        1.0
    }
}

/// Firm foot-floor contact from the sole pressure sensors (in the order front left, front
/// right, rear left, rear right): for `ticks` consecutive ticks, at least `sensors` of the four
/// above `threshold_n`, or two diagonally opposite corners above it carrying `load_n` or more
/// together (a foot resting across the edge of a hump, which no turn of the ankle lays flat;
/// 0: off).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactDetector {
    /// Reading that counts as contact (N).
    pub threshold_n: f64,
    /// Sensors needed.
    pub sensors: u8,
    /// Load on two diagonally opposite sensors in contact that is firm contact too (N); 0: off.
    pub load_n: f64,
    /// Consecutive ticks needed.
    pub ticks: u16,
    /// Consecutive ticks seen so far.
    pub count: u16,
}

impl ContactDetector {
    /// A detector with nothing seen.
    #[must_use]
    pub fn new(threshold_n: f64, sensors: u8, load_n: f64, ticks: u16) -> Self {
        Self { threshold_n, sensors, load_n, ticks, count: 0 }
    }

    /// Forgets what it has seen.
    pub fn reset(&mut self) {
        self.count = 0;
    }

    /// Sensors of one foot that read contact now.
    #[must_use]
    pub fn pressed(&self, sole_n: &[f64; 4]) -> u8 {
        sole_n.iter().map(|&p| u8::from(p >= self.threshold_n)).sum()
    }

    /// Whether one tick's readings are firm contact, however long.
    #[must_use]
    pub fn firm(&self, sole_n: &[f64; 4]) -> bool {
        let across = |a: usize, b: usize| {
            sole_n[a] >= self.threshold_n
                && sole_n[b] >= self.threshold_n
                && sole_n[a] + sole_n[b] >= self.load_n
        };
        self.pressed(sole_n) >= self.sensors || (self.load_n > 0.0 && (across(0, 3) || across(1, 2)))
    }

    /// One tick's readings; true once contact has been firm long enough.
    pub fn update(&mut self, sole_n: &[f64; 4]) -> bool {
        if self.firm(sole_n) {
            self.count = self.count.saturating_add(1);
        } else {
            self.count = 0;
        }
        self.count >= self.ticks
    }
}

/// Where the landing of the swing foot is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LandingState {
    /// No landing under way: standing, double support, the front of single support, a fault,
    /// or the landing controller off.
    Idle,
    /// The rear of single support, no sole sensor touching yet: the ankle complies with the
    /// floor's torques (Eqs 16-18) while the foot comes down.
    Descending,
    /// A sole sensor has touched ([`LandingConfig::touch_hold`]): the foot is commanded no
    /// lower than `hold_z_m` (plan frame), which sinks at `press_m_s` while the sole touches
    /// and at `descent_m_s` while it does not, until the contact is firm.
    Touched {
        /// The lowest height the swing foot is commanded to now (m, plan frame).
        hold_z_m: f64,
    },
}

/// What the swing foot is doing this tick, as [`LandingControl::update`] found it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LandingStep {
    /// No landing: the swing foot follows the plan.
    Idle,
    /// Landing: command the swing foot at this pose (plan frame) instead of the plan's; the
    /// correction (Δγ, Δβ) is in it.
    Comply {
        /// The commanded swing foot (plan frame).
        plan_from_other: Isometry3<f64>,
        /// The landing correction (Δγ, Δβ) (rad).
        correction_rad: [f64; 2],
    },
    /// Firm contact: the landing has ended; report the landed pose to the planner.
    Landed,
}

/// What the landing reads each tick, of the swing foot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SwingReading<'a> {
    /// Ankle torques (τ_x, τ_y) in the foot's own frame (N m).
    pub torque_nm: [f64; 2],
    /// The four sole pressure sensors (N).
    pub sole_n: &'a [f64; 4],
    /// Height of the foot in the plan frame from the measured joints, the base foot where the
    /// plan has it (m).
    pub measured_z_m: f64,
    /// How long a command takes to reach the drives (s), from the joint feedback.
    pub command_latency_s: f64,
}

/// The landing of each swing foot (Section V): one state machine, its settings from
/// `[landing]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandingControl {
    config: LandingConfig,
    pd: LandingPd,
    contact: ContactDetector,
    state: LandingState,
}

impl LandingControl {
    /// Idle, with these settings (validated by the caller).
    #[must_use]
    pub fn new(config: LandingConfig) -> Self {
        Self {
            pd: LandingPd::new(
                config.kp_rad_per_nm_s,
                config.kd_rad_per_nm,
                config.derivative_filter_s,
                config.max_rad,
            ),
            contact: ContactDetector::new(
                config.contact_threshold_n,
                config.contact_sensors,
                config.contact_load_n,
                config.contact_ticks,
            ),
            config,
            state: LandingState::Idle,
        }
    }

    /// The settings.
    #[must_use]
    pub fn config(&self) -> &LandingConfig {
        &self.config
    }

    /// Where the landing is.
    #[must_use]
    pub fn state(&self) -> LandingState {
        self.state
    }

    /// Back to idle, forgetting the landing under way (a fault, a new plan).
    pub fn reset(&mut self) {
        self.state = LandingState::Idle;
        self.pd.reset();
        self.contact.reset();
    }

    /// One tick of the landing on the plan sample `s`, with what the swing foot reads. A
    /// landing overdue past its continued descent (and ten periods more) is the fault
    /// [`Fault::NoContact`].
    pub fn update(
        &mut self,
        s: &GaitSample,
        swing: &SwingReading<'_>,
        dt_s: f64,
    ) -> Result<LandingStep, Fault> {
        let rear = s.phase.kind() == PhaseKind::Ssp
            && s.phase_time_s >= (1.0 - self.config.fraction) * s.phase_duration_s;
        if !(self.config.enabled && rear) {
            self.state = LandingState::Idle;
            return Ok(LandingStep::Idle);
        }
        if self.state == LandingState::Idle {
            // A landing begins: the gains for it, from the latency its corrections will meet.
            self.pd.reset();
            let k = latency_gain_scale(swing.command_latency_s, self.config.latency_ref_s);
            self.pd.kp_rad_per_nm_s = self.config.kp_rad_per_nm_s * k;
            self.pd.kd_rad_per_nm = self.config.kd_rad_per_nm * k;
            self.contact.reset();
            self.state = LandingState::Descending;
        }
        let correction_rad = self.pd.update(swing.torque_nm, dt_s);
        if self.contact.update(swing.sole_n) {
            self.state = LandingState::Idle;
            return Ok(LandingStep::Landed);
        }
        let overdue_s = s.phase_time_s - s.phase_duration_s;
        if s.landing_overdue && overdue_s > self.config.swing().max_overdue_s() + 10.0 * dt_s {
            return Err(Fault::NoContact { overdue_s });
        }
        let touched = self.contact.pressed(swing.sole_n) > 0;
        let lowest_z_m = swing.measured_z_m - self.config.lead_m;
        if self.config.touch_hold {
            // Touched: on down only at the press speed while the sole touches, so the ankle
            // turns the foot onto the floor before it goes much further and the commands in
            // flight do not drive the touching edge on into it. Touching no more: on down at
            // the descent speed (not at once to where the plan has got to meanwhile).
            self.state = match (self.state, touched) {
                (LandingState::Touched { hold_z_m }, true) => {
                    LandingState::Touched { hold_z_m: hold_z_m - self.config.press_m_s * dt_s }
                }
                (LandingState::Touched { hold_z_m }, false) => {
                    LandingState::Touched { hold_z_m: hold_z_m - self.config.descent_m_s * dt_s }
                }
                (_, true) => LandingState::Touched { hold_z_m: lowest_z_m },
                (state, false) => state,
            };
        }
        let mut plan = s.plan_from_other;
        if let LandingState::Touched { hold_z_m } = self.state {
            plan.translation.vector.z = plan.translation.vector.z.max(hold_z_m);
        }
        let mut plan_from_other = amend(&plan, correction_rad);
        if s.landing_overdue {
            // Waiting for contact: never far below where the drives have the foot.
            let z = &mut plan_from_other.translation.vector.z;
            *z = z.max(lowest_z_m);
        }
        Ok(LandingStep::Comply { plan_from_other, correction_rad })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use loch_gait::{GaitLimits, GaitPlanner, GaitSample, Phase, PlannerConfig, WalkParams};

    const DT: f64 = 0.005;

    /// A sample of single support `progress` of the way through its 0.9 s, the swing foot
    /// planned 1 cm up.
    fn ssp(progress: f64) -> GaitSample {
        let model = loch_model::nominal().expect("model");
        let limits = GaitLimits::from_model(&model);
        let mut planner =
            GaitPlanner::new(limits, PlannerConfig::default(), WalkParams::default(), 0.0).expect("planner");
        let mut s = planner.sample(0.0);
        s.phase = Phase::Two;
        s.phase_duration_s = 0.9;
        s.phase_time_s = progress * 0.9;
        s.landing_overdue = progress > 1.0;
        s.plan_from_other.translation.vector.z = 0.01;
        s
    }

    fn reading(sole_n: &[f64; 4], measured_z_m: f64) -> SwingReading<'_> {
        SwingReading { torque_nm: [0.0; 2], sole_n, measured_z_m, command_latency_s: 0.0 }
    }

    fn commanded_z(step: LandingStep) -> f64 {
        match step {
            LandingStep::Comply { plan_from_other, .. } => plan_from_other.translation.z,
            other => panic!("not landing: {other:?}"),
        }
    }

    #[test]
    fn a_landing_goes_idle_descending_touched_landed_idle() {
        let config = LandingConfig::default();
        let mut l = LandingControl::new(config);
        let free = [0.0; 4];
        let one = [30.0, 0.0, 0.0, 0.0];
        let three = [30.0, 30.0, 30.0, 0.0];
        assert_eq!(l.update(&ssp(0.3), &reading(&free, 0.05), DT), Ok(LandingStep::Idle));
        assert_eq!(l.state(), LandingState::Idle);
        // The rear of single support: descending, the foot where the plan has it.
        let z = commanded_z(l.update(&ssp(0.7), &reading(&free, 0.012), DT).expect("no fault"));
        assert_eq!(l.state(), LandingState::Descending);
        assert!((z - 0.01).abs() < 1e-12, "{z}");
        // One sensor touches at 8 mm (measured): held there, less the lead, above the plan.
        let z = commanded_z(l.update(&ssp(0.8), &reading(&one, 0.008), DT).expect("no fault"));
        let hold = 0.008 - config.lead_m;
        assert_eq!(l.state(), LandingState::Touched { hold_z_m: hold });
        let mut plan = ssp(0.8);
        plan.plan_from_other.translation.vector.z = 0.0;
        let z_low = commanded_z(l.update(&plan, &reading(&one, 0.008), DT).expect("no fault"));
        let pressed = hold - config.press_m_s * DT;
        assert!((z - 0.01).abs() < 1e-12 && (z_low - pressed).abs() < 1e-12, "{z} {z_low}");
        // Touching no more: on down at the descent speed.
        let z = commanded_z(l.update(&plan, &reading(&free, 0.008), DT).expect("no fault"));
        assert!((z - (pressed - config.descent_m_s * DT)).abs() < 1e-12, "{z}");
        // Firm contact for contact_ticks ticks ends the landing.
        assert!(matches!(l.update(&plan, &reading(&three, 0.0), DT), Ok(LandingStep::Comply { .. })));
        assert_eq!(l.update(&plan, &reading(&three, 0.0), DT), Ok(LandingStep::Landed));
        assert_eq!(l.state(), LandingState::Idle);
    }

    #[test]
    fn no_floor_within_the_descent_is_a_safe_stop_and_off_is_always_idle() {
        let config = LandingConfig::default();
        let mut l = LandingControl::new(config);
        let free = [0.0; 4];
        // Overdue, waiting: never more than the lead below the measured foot.
        let z = commanded_z(l.update(&ssp(1.01), &reading(&free, 0.02), DT).expect("waits"));
        assert!((z - (0.02 - config.lead_m)).abs() < 1e-12, "{z}");
        let limit_s = config.max_extra_m / config.descent_m_s + 10.0 * DT;
        let late = ssp(1.0 + (limit_s + DT) / 0.9);
        assert!(matches!(l.update(&late, &reading(&free, 0.0), DT), Err(Fault::NoContact { .. })));
        let mut off = LandingControl::new(LandingConfig { enabled: false, ..config });
        for progress in [0.7, 1.01] {
            assert_eq!(off.update(&ssp(progress), &reading(&[30.0; 4], 0.0), DT), Ok(LandingStep::Idle));
            assert_eq!(off.state(), LandingState::Idle);
        }
        // Without the touch hold a touch leaves the landing descending.
        let mut no_hold = LandingControl::new(LandingConfig { touch_hold: false, ..config });
        no_hold.update(&ssp(0.8), &reading(&[30.0, 0.0, 0.0, 0.0], 0.0), DT).expect("no fault");
        assert_eq!(no_hold.state(), LandingState::Descending);
    }

    #[test]
    fn latency_scales_the_gains_beyond_the_reference_only() {
        assert_eq!(latency_gain_scale(0.0, 0.008), 1.0);
        assert_eq!(latency_gain_scale(0.008, 0.008), 1.0);
        assert!((latency_gain_scale(0.08, 0.008) - 0.1).abs() < 1e-15);
        // Gain times delay stays what it is at the reference.
        for latency in [0.01, 0.05, 0.2, 1.0] {
            assert!((latency_gain_scale(latency, 0.008) * latency - 0.008).abs() < 1e-15);
        }
        for bad in [f64::NAN, f64::INFINITY, -1.0] {
            assert_eq!(latency_gain_scale(bad, 0.008), 1.0, "{bad}");
        }
    }

    #[test]
    fn pd_complies_in_the_right_direction() {
        let mut pd = LandingPd::new(0.8, 0.0, 0.02, 0.2);
        let c = pd.update([10.0, -5.0], 0.005);
        assert!((c[0] - 0.04).abs() < 1e-12 && (c[1] + 0.02).abs() < 1e-12, "{c:?}");
        // It accumulates while the torque lasts, like a passive joint giving way.
        let c = pd.update([10.0, -5.0], 0.005);
        assert!((c[0] - 0.08).abs() < 1e-12 && (c[1] + 0.04).abs() < 1e-12, "{c:?}");
        let c = pd.update([1000.0, -1000.0], 0.005);
        assert_eq!(c, [0.2, -0.2], "bounded");
        let held = pd.update([f64::NAN, 0.0], 0.005);
        assert_eq!(held, c);
        pd.reset();
        assert_eq!(pd.correction_rad, [0.0, 0.0]);
    }

    #[test]
    fn derivative_term_is_filtered() {
        let mut pd = LandingPd::new(0.0, 0.01, 0.02, 0.2);
        pd.update([0.0, 0.0], 0.005);
        let c = pd.update([10.0, 0.0], 0.005);
        // Raw rate 2000 N m/s, filtered by a = 0.005 / 0.025 = 0.2, for one period.
        assert!((c[0] - 0.01 * 2000.0 * 0.2 * 0.005).abs() < 1e-12, "{c:?}");
    }

    #[test]
    fn contact_needs_sensors_and_ticks() {
        let mut d = ContactDetector::new(20.0, 3, 200.0, 2);
        assert!(!d.update(&[30.0, 30.0, 0.0, 0.0]));
        assert!(!d.update(&[30.0, 30.0, 25.0, 0.0]));
        assert!(d.update(&[30.0, 30.0, 25.0, 0.0]));
        assert!(!d.update(&[30.0, 0.0, 0.0, 0.0]), "broken contact starts over");
        // Two opposite corners carrying the load are firm contact; one corner, or both heel
        // corners (a heel strike), are not.
        d.reset();
        assert!(!d.update(&[300.0, 0.0, 0.0, 0.0]) && !d.update(&[300.0, 0.0, 0.0, 0.0]));
        assert!(!d.update(&[0.0, 0.0, 300.0, 300.0]) && !d.update(&[0.0, 0.0, 300.0, 300.0]));
        assert!(!d.update(&[150.0, 0.0, 0.0, 60.0]) && d.update(&[150.0, 0.0, 0.0, 60.0]));
        d.reset();
        assert!(!d.update(&[0.0, 150.0, 60.0, 0.0]) && d.update(&[0.0, 150.0, 60.0, 0.0]));
        let mut off = ContactDetector::new(20.0, 3, 0.0, 1);
        assert!(!off.update(&[400.0, 0.0, 0.0, 400.0]), "off");
    }

    #[test]
    fn eq18_in_the_foot_frame() {
        let foot = Isometry3::from_parts(
            nalgebra::Translation3::new(0.1, 0.18, 0.02),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5),
        );
        let m = amend(&foot, [0.1, 0.0]);
        // Rolled about the foot's own x axis, which is turned by the yaw.
        let x_axis = m.rotation * nalgebra::Vector3::x();
        let expected = foot.rotation * nalgebra::Vector3::x();
        assert!((x_axis - expected).norm() < 1e-12);
        assert_eq!(m.translation, foot.translation);
        assert!(((foot.rotation.inverse() * m.rotation).angle() - 0.1).abs() < 1e-12);
    }
}

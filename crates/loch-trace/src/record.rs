//! The record of each topic: plain serde structs whose JSON is what the trace holds.
//!
//! Numbers are written at full precision: serde_json writes the shortest text that reads
//! back to the same `f64`, and this crate turns on serde_json's `float_roundtrip` so that
//! reading gives exactly those bits back. JSON has no NaN or infinity: a non-finite `f64` is
//! written as `null` and read back as NaN (see [`json_f64`]). `-0.0` is kept.

use crate::topic::RecordKind;
use loch_msg::{PlannerState, SensorSource, Side, WalkKind};
use loch_params::WalkParam;
use serde::{Deserialize, Serialize};

use loch_model::JOINT_COUNT;

/// The most data bytes of a CAN FD frame.
pub const MAX_CAN_DATA: usize = 64;

/// What every record type tells the writer.
pub trait TraceRecord: Serialize {
    /// The kind (and so the schema) of the record.
    fn kind(&self) -> RecordKind;

    /// The publisher's sequence number; its low 32 bits become the MCAP message sequence.
    fn seq(&self) -> u64;

    /// Checks what serde cannot (only CAN frames have such rules).
    ///
    /// # Errors
    /// A [`RecordError`] that says what is wrong.
    fn check(&self) -> Result<(), RecordError> {
        Ok(())
    }
}

/// A record that breaks a rule its type cannot express.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct RecordError(pub String);

/// `loch/sensor` (schema `loch.SensorFrame`): one sample of the walking sensors.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SensorRecord {
    /// The publisher's sequence number.
    pub seq: u64,
    /// When the sample was taken, on the publisher's clock (ns).
    pub t_ns: u64,
    /// Where the sample came from.
    #[serde(with = "json_code")]
    pub source: SensorSource,
    /// Wrench of the floor on the left foot at the ankle sensor, in {LF}:
    /// f_x, f_y, f_z (N), τ_x, τ_y, τ_z (N m).
    #[serde(with = "json_f64_array", alias = "ft_left")]
    pub ft_left_lf: [f64; 6],
    /// As `ft_left_lf`, right foot, in {RF}.
    #[serde(with = "json_f64_array", alias = "ft_right")]
    pub ft_right_rf: [f64; 6],
    /// Left sole pressure sensors: front left, front right, rear left, rear right (N).
    #[serde(with = "json_f64_array", alias = "sole_left")]
    pub sole_left_n: [f64; 4],
    /// Right sole pressure sensors, same order (N).
    #[serde(with = "json_f64_array", alias = "sole_right")]
    pub sole_right_n: [f64; 4],
    /// Trunk attitude from the gyro: roll, pitch, yaw of {PV} in {W} (rad).
    #[serde(with = "json_f64_array", alias = "gyro_rpy")]
    pub gyro_rpy_w_rad: [f64; 3],
    /// Trunk rates about x, y, z (rad/s).
    #[serde(with = "json_f64_array", alias = "gyro_rate")]
    pub gyro_rate_rad_s: [f64; 3],
}

/// `loch/command` (schema `loch.JointCommand`): the joint positions sent to the drives.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CommandRecord {
    /// The publisher's sequence number.
    pub seq: u64,
    /// The control tick the command is for, on the planner's clock (ns).
    pub t_ns: u64,
    /// The `seq` of the sensor frame the command was computed from.
    pub sensor_seq: u64,
    /// The `seq` of the joint state the command was computed from (None in traces made before
    /// the commands recorded it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub joint_seq: Option<u64>,
    /// Walk requests the planning core had served before the tick.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub walks_served: Option<u64>,
    /// The `t_ns` of the last of them (0: none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub walk_t_ns: Option<u64>,
    /// When the planning core was made, on the planner's clock (ns).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub core_t0_ns: Option<u64>,
    /// `command_flags` (1 hold, 2 sensor stale, 4 shutdown).
    #[serde(default)]
    pub flags: u32,
    /// Joint positions in the project's joint order (rad).
    #[serde(with = "json_f64_array", alias = "q")]
    pub q_rad: [f64; JOINT_COUNT],
}

/// `loch/joint_state` (schema `loch.JointState`): what the drives report, and the actuation
/// buffer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JointStateRecord {
    /// The publisher's sequence number.
    pub seq: u64,
    /// When the positions were read, on the actuation daemon's clock (ns).
    pub t_ns: u64,
    /// Measured joint positions in the project's joint order (rad).
    #[serde(with = "json_f64_array", alias = "q")]
    pub q_rad: [f64; JOINT_COUNT],
    /// Per joint: 0 when fine, else the fault code (EMCY error code, heartbeat lost, ...).
    pub fault_code: [u16; JOINT_COUNT],
    /// Commands waiting in the adaptive buffer.
    pub buffer_fill: u32,
    /// The actuation period the adaptive buffer runs at now (ns).
    pub period_ns: u64,
    /// The same period exactly as the planner read it (s; None in older traces).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub actuation_period_s: Option<f64>,
    /// Per joint: the CiA 402 state code (None in older traces).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drive_state: Option<[u8; JOINT_COUNT]>,
}

/// The walking parameters of a request (Section III.B of the paper), indexed by
/// [`WalkParam`]: in JSON an object with one number per parameter, named by
/// [`WalkParam::name`] (NaN, "not given", as `null`). The parameters, their names and units
/// are loch-msg's; nothing here lists them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WalkParamsRecord(pub [f64; WalkParam::ALL.len()]);

impl WalkParamsRecord {
    /// Each parameter's value from `value`.
    #[must_use]
    pub fn from_fn(mut value: impl FnMut(WalkParam) -> f64) -> Self {
        Self(WalkParam::ALL.map(&mut value))
    }

    /// The value of `param` (NaN: not given).
    #[must_use]
    pub fn get(&self, param: WalkParam) -> f64 {
        self.0[param.index()]
    }
}

impl Serialize for WalkParamsRecord {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut m = s.serialize_map(Some(WalkParam::ALL.len()))?;
        for p in WalkParam::ALL {
            m.serialize_entry(p.name(), &Nullable(self.get(p)))?;
        }
        m.end()
    }
}

impl<'de> Deserialize<'de> for WalkParamsRecord {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Params;
        impl<'de> serde::de::Visitor<'de> for Params {
            type Value = WalkParamsRecord;

            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("an object with every walking parameter")
            }

            fn visit_map<A: serde::de::MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
                use serde::de::Error;
                let mut values = [None; WalkParam::ALL.len()];
                while let Some(key) = map.next_key::<String>()? {
                    let p = WalkParam::from_name(&key)
                        .ok_or_else(|| A::Error::unknown_field(&key, &loch_params::NAMES))?;
                    let slot = &mut values[p.index()];
                    if slot.is_some() {
                        return Err(A::Error::custom(format_args!("duplicate field `{}`", p.name())));
                    }
                    *slot = Some(map.next_value::<Nullable>()?.0);
                }
                let mut out = [f64::NAN; WalkParam::ALL.len()];
                for (p, (v, o)) in WalkParam::ALL.iter().zip(values.iter().zip(out.iter_mut())) {
                    *o = v.ok_or_else(|| A::Error::missing_field(p.name()))?;
                }
                Ok(WalkParamsRecord(out))
            }
        }
        d.deserialize_map(Params)
    }
}

/// `loch/walk` (schema `loch.WalkRequest`): an operator request.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WalkRecord {
    /// The publisher's sequence number.
    pub seq: u64,
    /// When the request was made, on the publisher's clock (ns).
    pub t_ns: u64,
    /// What is asked for.
    #[serde(with = "json_code")]
    pub action: WalkKind,
    /// The walking parameters.
    pub params: WalkParamsRecord,
    /// Steps to walk; 0 walks until a stop request.
    pub steps: u32,
}

/// `loch/status` (schema `loch.PlannerStatus`): the planner's state once per control tick.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StatusRecord {
    /// The publisher's sequence number.
    pub seq: u64,
    /// The control tick, on the planner's clock (ns).
    pub t_ns: u64,
    /// What the planner is doing.
    #[serde(with = "json_code")]
    pub state: PlannerState,
    /// The walking phase of Table I (1..4); 0 for start and stop.
    pub phase: u8,
    /// The base foot: the one on the floor that the plan is made in (`support` in older
    /// traces).
    #[serde(with = "json_code", alias = "support")]
    pub base_foot: Side,
    /// Desired (cart-table) ZMP x, y in {W} (m).
    #[serde(with = "json_f64_array", alias = "zmp_ref")]
    pub zmp_ref_w_m: [f64; 2],
    /// Measured ZMP x, y in {W} (m); NaN (null) when no foot carries load.
    #[serde(with = "json_f64_array", alias = "zmp_meas")]
    pub zmp_meas_w_m: [f64; 2],
    /// Planned centre of mass x, y, z in {W} (m).
    #[serde(with = "json_f64_array", alias = "com")]
    pub com_w_m: [f64; 3],
    /// Signed distance of the measured ZMP to the support polygon's edge (m); NaN if unknown.
    #[serde(with = "json_f64")]
    pub zmp_margin_m: f64,
    /// Steps (landings) done in this walk.
    pub steps_done: u32,
    /// Why the controller is (or last was) in safe stop; `None` (null) if it never was.
    pub last_fault: Option<String>,
    /// The base foot's ankle in {W}, as planned (m); NaN (null) in older traces.
    #[serde(with = "json_f64_array", default = "unknown")]
    pub base_foot_w_m: [f64; 3],
    /// The base foot's roll, pitch, yaw in {W}, as planned (rad); NaN in older traces.
    #[serde(with = "json_f64_array", default = "unknown")]
    pub base_foot_w_rpy_rad: [f64; 3],
    /// The other foot's ankle in {W}, as planned (m): its height is the swing foot's; NaN in
    /// older traces.
    #[serde(with = "json_f64_array", default = "unknown")]
    pub other_foot_w_m: [f64; 3],
    /// Where the plan lands the other foot's ankle, in {W} (m): in single support the step's
    /// target, else where it stands; NaN in older traces.
    #[serde(with = "json_f64_array", default = "unknown")]
    pub target_foot_w_m: [f64; 3],
    /// The landed other foot's roll, pitch, yaw in {W}, as planned (rad); NaN in older traces.
    #[serde(with = "json_f64_array", default = "unknown")]
    pub target_foot_w_rpy_rad: [f64; 3],
    /// The balance controller's pelvis offset x, y (m); NaN in older traces.
    #[serde(with = "json_f64_array", default = "unknown")]
    pub balance_offset_m: [f64; 2],
    /// The landing controller's ankle corrections (Δγ roll, Δβ pitch) (rad); NaN in older
    /// traces.
    #[serde(with = "json_f64_array", default = "unknown")]
    pub landing_rad: [f64; 2],
}

/// An array a trace does not have: every number unknown (NaN).
fn unknown<const N: usize>() -> [f64; N] {
    [f64::NAN; N]
}

/// `loch/sim/state` (schema `loch.SimState`): the simulated robot's ground truth, what the
/// sensors cannot tell. Only the simulator publishes it (`loch-sim run`, and the lockstep
/// runs' traces); a trace of the robot has no such channel.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimStateRecord {
    /// The publisher's sequence number.
    pub seq: u64,
    /// The simulated instant, on the publisher's clock (ns).
    pub t_ns: u64,
    /// True (cart-table) ZMP x, y in {W} (m).
    #[serde(with = "json_f64_array", alias = "zmp")]
    pub zmp_w_m: [f64; 2],
    /// True centre of mass x, y, z in {W} (m).
    #[serde(with = "json_f64_array", alias = "com")]
    pub com_w_m: [f64; 3],
    /// The origin of {PV} (the pelvis) x, y, z in {W} (m).
    #[serde(with = "json_f64_array", alias = "pelvis")]
    pub pelvis_w_m: [f64; 3],
    /// Signed distance of the true ZMP to the edge of the support polygon of the feet in
    /// contact (m), positive inside; NaN (null) if unknown.
    #[serde(with = "json_f64")]
    pub zmp_margin_m: f64,
    /// Deepest sole point below the floor now, over both feet (m).
    #[serde(with = "json_f64")]
    pub penetration_m: f64,
    /// Deepest sole point below the floor since the run started (m).
    #[serde(with = "json_f64")]
    pub max_penetration_m: f64,
    /// The robot has fallen (the run is over).
    pub fallen: bool,
    /// Why it fell; `None` (null) while it has not (or when the simulator gave no reason).
    pub fall: Option<String>,
}

/// `loch/viz/transforms` (Foxglove's own schema `foxglove.FrameTransforms`, which its 3D panel
/// draws without any set-up): the robot's frames at one tick, `world` -> `pelvis` and every
/// URDF link from its parent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameTransformsRecord {
    /// The tick's number: the MCAP sequence (Foxglove's schema has no such field; 0 when read).
    #[serde(skip)]
    pub seq: u64,
    /// One transform per child frame.
    pub transforms: Vec<FrameTransformRecord>,
}

/// One frame of a [`FrameTransformsRecord`]: the child frame in the parent frame.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FrameTransformRecord {
    /// When (Foxglove's time: seconds and nanoseconds).
    pub timestamp: FoxgloveTime,
    /// The parent frame.
    pub parent_frame_id: String,
    /// The child frame.
    pub child_frame_id: String,
    /// The child frame's origin in the parent frame (m).
    pub translation: Xyz,
    /// The child frame's orientation in the parent frame (unit quaternion).
    pub rotation: Xyzw,
}

impl FrameTransformRecord {
    /// `parent <- child` at `t_ns` (nanoseconds on the publisher's clock): the child's origin
    /// `[x, y, z]` (m) and orientation `[x, y, z, w]` in the parent frame.
    #[must_use]
    pub fn new(
        t_ns: u64,
        parent: &str,
        child: &str,
        translation_m: [f64; 3],
        rotation_xyzw: [f64; 4],
    ) -> Self {
        let ([x, y, z], [qx, qy, qz, qw]) = (translation_m, rotation_xyzw);
        Self {
            timestamp: FoxgloveTime::from_ns(t_ns),
            parent_frame_id: parent.to_string(),
            child_frame_id: child.to_string(),
            translation: Xyz { x, y, z },
            rotation: Xyzw { x: qx, y: qy, z: qz, w: qw },
        }
    }
}

impl FrameTransformsRecord {
    /// Every number finite (JSON has no NaN, and Foxglove's schema wants numbers).
    ///
    /// # Errors
    /// The first frame with a number that is not finite.
    pub fn validate(&self) -> Result<(), RecordError> {
        for t in &self.transforms {
            let (v, q) = (&t.translation, &t.rotation);
            if ![v.x, v.y, v.z, q.x, q.y, q.z, q.w].iter().all(|x| x.is_finite()) {
                return Err(RecordError(format!(
                    "the transform {} -> {} is not finite",
                    t.parent_frame_id, t.child_frame_id
                )));
            }
        }
        Ok(())
    }
}

/// `loch/log` (Foxglove's own schema `foxglove.Log`, which its Log panel lists): one line of a
/// daemon's log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LogRecord {
    /// The publisher's sequence number: the MCAP sequence (the schema has no such field; 0
    /// when read).
    #[serde(skip)]
    pub seq: u64,
    /// When the daemon wrote it, on its clock.
    pub timestamp: FoxgloveTime,
    /// 1 debug, 2 info, 3 warning, 4 error, 5 fatal (Foxglove's levels, LOCH's
    /// [`loch_msg::LogLevel`] codes).
    pub level: u8,
    /// The line.
    pub message: String,
    /// The daemon (`loch-planner`, ...).
    pub name: String,
    /// The source file (empty: not recorded).
    pub file: String,
    /// The source line (0: not recorded).
    pub line: u32,
}

/// `/robot_description` (`std_msgs/msg/String`): the robot's URDF, from which Foxglove's 3D
/// panel draws the robot's links at the frames of `loch/viz/transforms`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotDescriptionRecord {
    /// Always 0: the description is written once (the schema has no such field).
    #[serde(skip)]
    pub seq: u64,
    /// The URDF (XML).
    pub data: String,
}

/// `loch/viz/scene` (Foxglove's own schema `foxglove.SceneUpdate`): what lies on the floor at
/// one tick, as entities of spheres and boxes in `world` (the ZMPs, the centre of mass, the
/// soles). Each entity keeps its id from tick to tick, so each update replaces the last.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneUpdateRecord {
    /// The tick's number: the MCAP sequence (not in Foxglove's schema; 0 when read).
    #[serde(skip)]
    pub seq: u64,
    /// Entities removed (none are: each is replaced by its id).
    pub deletions: Vec<serde_json::Value>,
    /// The entities.
    pub entities: Vec<SceneEntityRecord>,
}

/// One entity of a [`SceneUpdateRecord`]. Foxglove's schema requires every list; the ones
/// LOCH does not draw with are empty.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneEntityRecord {
    /// When.
    pub timestamp: FoxgloveTime,
    /// The frame its primitives are given in (`world`).
    pub frame_id: String,
    /// Its id: an update with the same id replaces it.
    pub id: String,
    /// How long it stays after `timestamp` (zero: until it is replaced).
    pub lifetime: FoxgloveTime,
    /// Whether it moves with its frame.
    pub frame_locked: bool,
    /// Key-value pairs (none).
    pub metadata: Vec<serde_json::Value>,
    /// Arrows (none).
    pub arrows: Vec<serde_json::Value>,
    /// Boxes.
    pub cubes: Vec<ShapeRecord>,
    /// Spheres.
    pub spheres: Vec<ShapeRecord>,
    /// Cylinders (none).
    pub cylinders: Vec<serde_json::Value>,
    /// Lines.
    pub lines: Vec<LineRecord>,
    /// Triangle meshes.
    pub triangles: Vec<TriangleRecord>,
    /// Texts (none).
    pub texts: Vec<serde_json::Value>,
    /// Models (none).
    pub models: Vec<serde_json::Value>,
}

impl SceneEntityRecord {
    /// An entity `id` in `frame_id` at `t_ns` with these boxes and spheres, until replaced.
    #[must_use]
    pub fn new(
        t_ns: u64,
        frame_id: &str,
        id: &str,
        cubes: Vec<ShapeRecord>,
        spheres: Vec<ShapeRecord>,
    ) -> Self {
        Self {
            timestamp: FoxgloveTime::from_ns(t_ns),
            frame_id: frame_id.to_string(),
            id: id.to_string(),
            lifetime: FoxgloveTime { sec: 0, nsec: 0 },
            frame_locked: false,
            metadata: Vec::new(),
            arrows: Vec::new(),
            cubes,
            spheres,
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: Vec::new(),
            texts: Vec::new(),
            models: Vec::new(),
        }
    }
}

/// A box or a sphere: its centre and orientation, its size along its axes (m), its colour.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ShapeRecord {
    /// Where.
    pub pose: PoseRecord,
    /// Size along x, y, z (m).
    pub size: Xyz,
    /// Colour.
    pub color: Rgba,
}

/// Foxglove's `foxglove.LinePrimitive`: a line through `points` (in the entity's frame,
/// placed by `pose`), `thickness` metres wide, one colour.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LineRecord {
    /// 0: a strip (0-1, 1-2, ..), 1: a closed loop (.., n-0), 2: separate segments.
    #[serde(rename = "type")]
    pub kind: u8,
    /// Where the points are given.
    pub pose: PoseRecord,
    /// Width (m, or pixels with `scale_invariant`).
    pub thickness: f64,
    /// Whether `thickness` is in screen pixels.
    pub scale_invariant: bool,
    /// The points (m).
    pub points: Vec<Xyz>,
    /// Colour.
    pub color: Rgba,
    /// Per-point colours (none: `color` for all).
    pub colors: Vec<Rgba>,
    /// Indices into `points` (none: the points in order).
    pub indices: Vec<u32>,
}

impl LineRecord {
    /// A closed loop through `points`, `thickness_m` wide.
    #[must_use]
    pub fn closed(points: Vec<Xyz>, thickness_m: f64, color: Rgba) -> Self {
        Self {
            kind: 1,
            pose: PoseRecord::IDENTITY,
            thickness: thickness_m,
            scale_invariant: false,
            points,
            color,
            colors: Vec::new(),
            indices: Vec::new(),
        }
    }
}

/// Foxglove's `foxglove.TriangleListPrimitive`: triangles, each three consecutive `points`
/// (or three `indices`), in the entity's frame placed by `pose`, one colour.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TriangleRecord {
    /// Where the points are given.
    pub pose: PoseRecord,
    /// The vertices (m).
    pub points: Vec<Xyz>,
    /// Colour.
    pub color: Rgba,
    /// Per-vertex colours (none: `color` for all).
    pub colors: Vec<Rgba>,
    /// Indices into `points`, three per triangle.
    pub indices: Vec<u32>,
}

/// A pose in Foxglove's form.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseRecord {
    /// Position (m).
    pub position: Xyz,
    /// Orientation (unit quaternion).
    pub orientation: Xyzw,
}

impl PoseRecord {
    /// The origin, not turned.
    pub const IDENTITY: PoseRecord = PoseRecord {
        position: Xyz { x: 0.0, y: 0.0, z: 0.0 },
        orientation: Xyzw { x: 0.0, y: 0.0, z: 0.0, w: 1.0 },
    };
}

/// A colour, each channel 0..=1.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rgba {
    /// Red.
    pub r: f64,
    /// Green.
    pub g: f64,
    /// Blue.
    pub b: f64,
    /// Opacity.
    pub a: f64,
}

impl SceneUpdateRecord {
    /// Every number finite (JSON has no NaN, and Foxglove's schema wants numbers), every index
    /// within its points.
    ///
    /// # Errors
    /// The first entity with a number that is not finite or an index past its points.
    pub fn validate(&self) -> Result<(), RecordError> {
        let finite = |xs: &[f64]| xs.iter().all(|x| x.is_finite());
        let pose = |p: &PoseRecord| {
            let (a, q) = (p.position, p.orientation);
            finite(&[a.x, a.y, a.z, q.x, q.y, q.z, q.w])
        };
        let colour = |c: &Rgba| finite(&[c.r, c.g, c.b, c.a]);
        let points = |ps: &[Xyz]| ps.iter().all(|p| finite(&[p.x, p.y, p.z]));
        for e in &self.entities {
            let bad = || RecordError(format!("the scene entity {} is not finite", e.id));
            for s in e.cubes.iter().chain(&e.spheres) {
                if !(pose(&s.pose) && finite(&[s.size.x, s.size.y, s.size.z]) && colour(&s.color)) {
                    return Err(bad());
                }
            }
            for l in &e.lines {
                if !(pose(&l.pose) && l.thickness.is_finite() && points(&l.points) && colour(&l.color)) {
                    return Err(bad());
                }
                if l.indices.iter().any(|&i| i as usize >= l.points.len()) {
                    return Err(RecordError(format!("the scene entity {}: an index past its points", e.id)));
                }
            }
            for t in &e.triangles {
                if !(pose(&t.pose) && points(&t.points) && colour(&t.color)) {
                    return Err(bad());
                }
                if t.indices.iter().any(|&i| i as usize >= t.points.len()) {
                    return Err(RecordError(format!("the scene entity {}: an index past its points", e.id)));
                }
            }
        }
        Ok(())
    }
}

/// Foxglove's time: whole seconds and the nanoseconds past them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct FoxgloveTime {
    /// Seconds.
    pub sec: u64,
    /// Nanoseconds, 0..=999 999 999.
    pub nsec: u32,
}

impl FoxgloveTime {
    /// `t_ns` as seconds and nanoseconds.
    #[must_use]
    pub fn from_ns(t_ns: u64) -> Self {
        Self { sec: t_ns / 1_000_000_000, nsec: u32::try_from(t_ns % 1_000_000_000).unwrap_or(0) }
    }
}

/// A vector in Foxglove's form.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Xyz {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// A quaternion in Foxglove's form.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Xyzw {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

/// Flag bits of [`CanRecord::flags`].
pub mod can_flags {
    /// A 29-bit (extended) identifier.
    pub const EXTENDED: u8 = 1 << 0;
    /// A CAN FD frame.
    pub const FD: u8 = 1 << 1;
    /// CAN FD bit rate switch (only with [`FD`]).
    pub const BRS: u8 = 1 << 2;
    /// Every defined bit.
    pub const ALL: u8 = EXTENDED | FD | BRS;
}

/// `loch/can/<bus>` (schema `loch.CanFrame`): one raw data frame on a bus.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "CanRecordUnchecked")]
pub struct CanRecord {
    /// The recorder's sequence number for this bus.
    pub seq: u64,
    /// When the frame was seen, on the recorder's clock (ns).
    pub t_ns: u64,
    /// The identifier: 11 bits, or 29 with [`can_flags::EXTENDED`].
    pub id: u32,
    /// [`can_flags`] bits.
    pub flags: u8,
    /// The number of data bytes: 0..8, or a CAN FD length up to 64.
    pub len: u8,
    /// The data bytes, exactly `len` of them.
    pub data: Vec<u8>,
}

impl CanRecord {
    /// Checks the frame: known flags only, BRS only with FD, the identifier fits its width,
    /// `len` equals the number of data bytes and is a valid classic or FD length.
    ///
    /// # Errors
    /// A [`RecordError`] naming the broken rule.
    pub fn validate(&self) -> Result<(), RecordError> {
        let fd = self.flags & can_flags::FD != 0;
        let max_id = if self.flags & can_flags::EXTENDED != 0 { 0x1FFF_FFFF } else { 0x7FF };
        let len = usize::from(self.len);
        let err = |what: String| Err(RecordError(what));
        if self.flags & !can_flags::ALL != 0 {
            return err(format!("CAN flags {:#04x} has unknown bits", self.flags));
        }
        if self.flags & can_flags::BRS != 0 && !fd {
            return err("CAN flag BRS without FD".to_string());
        }
        if self.id > max_id {
            return err(format!("CAN id {:#x} exceeds {max_id:#x}", self.id));
        }
        if len != self.data.len() {
            return err(format!("CAN len {len} but {} data bytes", self.data.len()));
        }
        let valid_len =
            if fd { len <= 8 || matches!(len, 12 | 16 | 20 | 24 | 32 | 48 | 64) } else { len <= 8 };
        if !valid_len {
            return err(format!("CAN len {len} is not a valid {} length", if fd { "FD" } else { "classic" }));
        }
        Ok(())
    }
}

/// The wire form of [`CanRecord`], checked on the way in.
#[derive(Deserialize)]
struct CanRecordUnchecked {
    seq: u64,
    t_ns: u64,
    id: u32,
    flags: u8,
    len: u8,
    data: Vec<u8>,
}

impl TryFrom<CanRecordUnchecked> for CanRecord {
    type Error = RecordError;

    fn try_from(r: CanRecordUnchecked) -> Result<Self, Self::Error> {
        if r.data.len() > MAX_CAN_DATA {
            return Err(RecordError(format!("CAN frame with {} data bytes", r.data.len())));
        }
        let rec = CanRecord { seq: r.seq, t_ns: r.t_ns, id: r.id, flags: r.flags, len: r.len, data: r.data };
        rec.validate()?;
        Ok(rec)
    }
}

/// A record of any topic.
#[derive(Debug, Clone, PartialEq)]
pub enum Record {
    /// `loch/sensor`.
    Sensor(SensorRecord),
    /// `loch/command`.
    Command(CommandRecord),
    /// `loch/joint_state`.
    JointState(JointStateRecord),
    /// `loch/walk`.
    Walk(WalkRecord),
    /// `loch/status`.
    Status(StatusRecord),
    /// `loch/sim/state`.
    SimState(SimStateRecord),
    /// `loch/can/<bus>`.
    Can(CanRecord),
    /// `loch/viz/transforms` (Foxglove's `foxglove.FrameTransforms`).
    Transforms(FrameTransformsRecord),
    /// `loch/viz/scene` (Foxglove's `foxglove.SceneUpdate`).
    Scene(SceneUpdateRecord),
    /// `/robot_description` (`std_msgs/msg/String`).
    RobotDescription(RobotDescriptionRecord),
    /// `loch/log` (Foxglove's `foxglove.Log`).
    Log(LogRecord),
}

impl Record {
    /// Decodes the JSON of a message of the given kind.
    ///
    /// # Errors
    /// The serde_json error: not JSON, a missing or mistyped field, a CAN rule broken.
    pub fn from_json(kind: RecordKind, json: &[u8]) -> Result<Record, serde_json::Error> {
        Ok(match kind {
            RecordKind::Sensor => Record::Sensor(serde_json::from_slice(json)?),
            RecordKind::Command => Record::Command(serde_json::from_slice(json)?),
            RecordKind::JointState => Record::JointState(serde_json::from_slice(json)?),
            RecordKind::Walk => Record::Walk(serde_json::from_slice(json)?),
            RecordKind::Status => Record::Status(serde_json::from_slice(json)?),
            RecordKind::SimState => Record::SimState(serde_json::from_slice(json)?),
            RecordKind::Can => Record::Can(serde_json::from_slice(json)?),
            RecordKind::Transforms => Record::Transforms(serde_json::from_slice(json)?),
            RecordKind::Scene => Record::Scene(serde_json::from_slice(json)?),
            RecordKind::RobotDescription => Record::RobotDescription(serde_json::from_slice(json)?),
            RecordKind::Log => Record::Log(serde_json::from_slice(json)?),
        })
    }

    /// The sensor frame, if it is one.
    #[must_use]
    pub fn as_sensor(&self) -> Option<&SensorRecord> {
        if let Record::Sensor(r) = self { Some(r) } else { None }
    }

    /// The joint command, if it is one.
    #[must_use]
    pub fn as_command(&self) -> Option<&CommandRecord> {
        if let Record::Command(r) = self { Some(r) } else { None }
    }

    /// The joint state, if it is one.
    #[must_use]
    pub fn as_joint_state(&self) -> Option<&JointStateRecord> {
        if let Record::JointState(r) = self { Some(r) } else { None }
    }

    /// The walk request, if it is one.
    #[must_use]
    pub fn as_walk(&self) -> Option<&WalkRecord> {
        if let Record::Walk(r) = self { Some(r) } else { None }
    }

    /// The planner status, if it is one.
    #[must_use]
    pub fn as_status(&self) -> Option<&StatusRecord> {
        if let Record::Status(r) = self { Some(r) } else { None }
    }

    /// The simulator's ground truth, if it is one.
    #[must_use]
    pub fn as_sim_state(&self) -> Option<&SimStateRecord> {
        if let Record::SimState(r) = self { Some(r) } else { None }
    }

    /// The CAN frame, if it is one.
    #[must_use]
    pub fn as_can(&self) -> Option<&CanRecord> {
        if let Record::Can(r) = self { Some(r) } else { None }
    }

    /// The frame transforms, if they are.
    #[must_use]
    pub fn as_transforms(&self) -> Option<&FrameTransformsRecord> {
        if let Record::Transforms(r) = self { Some(r) } else { None }
    }
}

impl Serialize for Record {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        match self {
            Record::Sensor(r) => r.serialize(s),
            Record::Command(r) => r.serialize(s),
            Record::JointState(r) => r.serialize(s),
            Record::Walk(r) => r.serialize(s),
            Record::Status(r) => r.serialize(s),
            Record::SimState(r) => r.serialize(s),
            Record::Can(r) => r.serialize(s),
            Record::Transforms(r) => r.serialize(s),
            Record::Scene(r) => r.serialize(s),
            Record::RobotDescription(r) => r.serialize(s),
            Record::Log(r) => r.serialize(s),
        }
    }
}

macro_rules! trace_record {
    ($t:ty, $kind:ident) => {
        impl TraceRecord for $t {
            fn kind(&self) -> RecordKind {
                RecordKind::$kind
            }
            fn seq(&self) -> u64 {
                self.seq
            }
        }

        impl From<$t> for Record {
            fn from(r: $t) -> Record {
                Record::$kind(r)
            }
        }
    };
}

trace_record!(SensorRecord, Sensor);
trace_record!(CommandRecord, Command);
trace_record!(JointStateRecord, JointState);
trace_record!(WalkRecord, Walk);
trace_record!(StatusRecord, Status);
trace_record!(SimStateRecord, SimState);
trace_record!(FrameTransformsRecord, Transforms);
trace_record!(SceneUpdateRecord, Scene);
trace_record!(RobotDescriptionRecord, RobotDescription);
trace_record!(LogRecord, Log);

impl TraceRecord for CanRecord {
    fn kind(&self) -> RecordKind {
        RecordKind::Can
    }
    fn seq(&self) -> u64 {
        self.seq
    }
    fn check(&self) -> Result<(), RecordError> {
        self.validate()
    }
}

impl From<CanRecord> for Record {
    fn from(r: CanRecord) -> Record {
        Record::Can(r)
    }
}

impl TraceRecord for Record {
    fn kind(&self) -> RecordKind {
        match self {
            Record::Sensor(_) => RecordKind::Sensor,
            Record::Command(_) => RecordKind::Command,
            Record::JointState(_) => RecordKind::JointState,
            Record::Walk(_) => RecordKind::Walk,
            Record::Status(_) => RecordKind::Status,
            Record::SimState(_) => RecordKind::SimState,
            Record::Can(_) => RecordKind::Can,
            Record::Transforms(_) => RecordKind::Transforms,
            Record::Scene(_) => RecordKind::Scene,
            Record::RobotDescription(_) => RecordKind::RobotDescription,
            Record::Log(_) => RecordKind::Log,
        }
    }

    fn seq(&self) -> u64 {
        match self {
            Record::Sensor(r) => r.seq,
            Record::Command(r) => r.seq,
            Record::JointState(r) => r.seq,
            Record::Walk(r) => r.seq,
            Record::Status(r) => r.seq,
            Record::SimState(r) => r.seq,
            Record::Can(r) => r.seq,
            Record::Transforms(r) => r.seq,
            Record::Scene(r) => r.seq,
            Record::RobotDescription(r) => r.seq,
            Record::Log(r) => r.seq,
        }
    }

    fn check(&self) -> Result<(), RecordError> {
        match self {
            Record::Can(r) => r.validate(),
            Record::Transforms(r) => r.validate(),
            Record::Scene(r) => r.validate(),
            _ => Ok(()),
        }
    }
}

/// A code of loch-msg ([`loch_msg::Code`]) in JSON: its name. Reading also takes a name with
/// `_` where the code has `-` (`emergency_stop`), as older traces wrote it. Use with
/// `#[serde(with = "json_code")]`.
pub mod json_code {
    use loch_msg::Code;
    use serde::{Deserialize, Deserializer, Serializer};

    /// Writes the code's name.
    ///
    /// # Errors
    /// The serializer's.
    pub fn serialize<C: Code, S: Serializer>(code: &C, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(code.name())
    }

    /// Reads a code by its name.
    ///
    /// # Errors
    /// For a string that names none of the code's values (the message lists them).
    pub fn deserialize<'de, C: Code, D: Deserializer<'de>>(d: D) -> Result<C, D::Error> {
        let text = std::borrow::Cow::<'de, str>::deserialize(d)?;
        let same = |name: &str| {
            name.len() == text.len()
                && name.bytes().zip(text.bytes()).all(|(a, b)| a == b || (a == b'-' && b == b'_'))
        };
        C::ALL.iter().copied().find(|c| same(c.name())).ok_or_else(|| {
            let names: Vec<&str> = C::ALL.iter().map(|c| c.name()).collect();
            serde::de::Error::custom(format_args!("unknown {} `{text}`, expected one of {names:?}", C::WHAT))
        })
    }

    /// The names of every value as a JSON array (`["a", "b"]`), for the schemas.
    #[must_use]
    pub fn names_json<C: Code>() -> String {
        let names: Vec<String> = C::ALL.iter().map(|c| format!("\"{}\"", c.name())).collect();
        format!("[{}]", names.join(", "))
    }
}

/// One `f64` field in JSON: finite values as numbers (shortest round-trip text), NaN and
/// ±infinity as `null`; `null` reads back as NaN. Use with `#[serde(with = "json_f64")]`.
pub mod json_f64 {
    use serde::{Deserialize, Deserializer, Serializer};

    /// Writes a finite value as a number, anything else as `null`.
    ///
    /// # Errors
    /// The serializer's.
    pub fn serialize<S: Serializer>(value: &f64, s: S) -> Result<S::Ok, S::Error> {
        if value.is_finite() { s.serialize_f64(*value) } else { s.serialize_none() }
    }

    /// Reads a number, or `null` as NaN.
    ///
    /// # Errors
    /// The deserializer's, for anything but a number or `null`.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::NAN))
    }
}

/// A fixed-size `[f64; N]` field in JSON: an array of exactly N numbers, each as
/// [`json_f64`]. Use with `#[serde(with = "json_f64_array")]`.
pub mod json_f64_array {
    use super::Nullable;
    use serde::de::{self, SeqAccess, Visitor};
    use serde::ser::SerializeTuple;
    use serde::{Deserializer, Serializer};
    use std::fmt;

    /// Writes the array.
    ///
    /// # Errors
    /// The serializer's.
    pub fn serialize<S: Serializer, const N: usize>(values: &[f64; N], s: S) -> Result<S::Ok, S::Error> {
        let mut t = s.serialize_tuple(N)?;
        for v in values {
            t.serialize_element(&Nullable(*v))?;
        }
        t.end()
    }

    /// Reads an array of exactly N numbers or `null`s.
    ///
    /// # Errors
    /// For another length or an element that is neither a number nor `null`.
    pub fn deserialize<'de, D: Deserializer<'de>, const N: usize>(d: D) -> Result<[f64; N], D::Error> {
        struct ArrayVisitor<const N: usize>;

        impl<'de, const N: usize> Visitor<'de> for ArrayVisitor<N> {
            type Value = [f64; N];

            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                write!(f, "an array of {N} numbers (null for NaN)")
            }

            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[f64; N], A::Error> {
                let mut out = [0.0; N];
                for (i, slot) in out.iter_mut().enumerate() {
                    let v: Option<Nullable> = seq.next_element()?;
                    match v {
                        Some(Nullable(x)) => *slot = x,
                        None => return Err(de::Error::invalid_length(i, &self)),
                    }
                }
                if seq.next_element::<de::IgnoredAny>()?.is_some() {
                    return Err(de::Error::invalid_length(N + 1, &self));
                }
                Ok(out)
            }
        }

        d.deserialize_tuple(N, ArrayVisitor::<N>)
    }
}

/// An `f64` that is `null` in JSON when it is not finite.
#[derive(Clone, Copy)]
struct Nullable(f64);

impl Serialize for Nullable {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        json_f64::serialize(&self.0, s)
    }
}

impl<'de> Deserialize<'de> for Nullable {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        json_f64::deserialize(d).map(Nullable)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn sensor(x: f64) -> SensorRecord {
        SensorRecord {
            seq: 7,
            t_ns: 1_000_000,
            source: SensorSource::Sim,
            ft_left_lf: [x; 6],
            ft_right_rf: [1.0, -0.0, 0.1, 1e-300, 5e-324, -1.7976931348623157e308],
            sole_left_n: [0.0; 4],
            sole_right_n: [1.0; 4],
            gyro_rpy_w_rad: [0.1, 0.2, 0.3],
            gyro_rate_rad_s: [f64::NAN, f64::INFINITY, f64::NEG_INFINITY],
        }
    }

    fn same_bits_or_nan(a: f64, b: f64) -> bool {
        if a.is_finite() { a.to_bits() == b.to_bits() } else { b.is_nan() }
    }

    #[test]
    fn non_finite_is_null_and_reads_back_nan() {
        let json = serde_json::to_string(&sensor(0.5)).unwrap();
        assert!(json.contains(r#""gyro_rate_rad_s":[null,null,null]"#), "{json}");
        assert!(json.contains("-0.0"), "{json}");
        let back: SensorRecord = serde_json::from_str(&json).unwrap();
        assert!(back.gyro_rate_rad_s.iter().all(|v| v.is_nan()));
        assert_eq!(back.ft_right_rf[1].to_bits(), (-0.0f64).to_bits());
        assert_eq!(back.ft_right_rf[4].to_bits(), 5e-324f64.to_bits());
    }

    #[test]
    fn codes_are_named_by_loch_msg_and_older_spellings_still_read() {
        #[derive(Debug, PartialEq, Serialize, Deserialize)]
        struct Holder {
            #[serde(with = "json_code")]
            kind: WalkKind,
        }
        for &kind in WalkKind::ALL {
            let json = serde_json::to_string(&Holder { kind }).unwrap();
            assert_eq!(json, format!(r#"{{"kind":"{}"}}"#, kind.name()));
            assert_eq!(serde_json::from_str::<Holder>(&json).unwrap(), Holder { kind });
        }
        // Older traces wrote `_` where the code has `-`.
        let old: Holder = serde_json::from_str(r#"{"kind":"emergency_stop"}"#).unwrap();
        assert_eq!(old.kind, WalkKind::EmergencyStop);
        let e = serde_json::from_str::<Holder>(r#"{"kind":"run"}"#).unwrap_err().to_string();
        assert!(e.contains("unknown walk request kind `run`") && e.contains("\"emergency-stop\""), "{e}");
        // The schema lists the same names.
        assert!(crate::schema::WALK.contains(&json_code::names_json::<WalkKind>()));
        assert!(crate::schema::SENSOR.contains(r#""enum": ["sim", "replay", "hardware"]"#));
    }

    #[test]
    fn walking_parameters_are_named_by_loch_msg_and_every_one_is_required() {
        let params =
            WalkParamsRecord::from_fn(|p| if p == WalkParam::TurnRad { f64::NAN } else { p.index() as f64 });
        let json = serde_json::to_string(&params).unwrap();
        assert_eq!(
            json,
            r#"{"step_length_m":0.0,"step_width_m":1.0,"step_height_m":2.0,"pelvis_height_m":3.0,"pelvis_lateral_m":4.0,"ssp_s":5.0,"dsp_s":6.0,"turn_rad":null}"#
        );
        let back: WalkParamsRecord = serde_json::from_str(&json).unwrap();
        assert_eq!(back.0[..7], params.0[..7]);
        assert!(back.get(WalkParam::TurnRad).is_nan(), "null is not given");
        // In any order.
        let shuffled = r#"{"turn_rad":7,"dsp_s":6,"ssp_s":5,"pelvis_lateral_m":4,"pelvis_height_m":3,"step_height_m":2,"step_width_m":1,"step_length_m":0}"#;
        let back: WalkParamsRecord = serde_json::from_str(shuffled).unwrap();
        assert_eq!(back, WalkParamsRecord::from_fn(|p| p.index() as f64));
        // A missing, an unknown or a repeated parameter is refused, by name.
        let missing = json.replace(r#","turn_rad":null"#, "");
        let e = serde_json::from_str::<WalkParamsRecord>(&missing).unwrap_err().to_string();
        assert!(e.contains("missing field `turn_rad`"), "{e}");
        let unknown = json.replace("turn_rad", "turn_deg");
        let e = serde_json::from_str::<WalkParamsRecord>(&unknown).unwrap_err().to_string();
        assert!(e.contains("unknown field `turn_deg`") && e.contains("step_length_m"), "{e}");
        let twice = json.replace(r#""turn_rad":null"#, r#""turn_rad":null,"ssp_s":1"#);
        let e = serde_json::from_str::<WalkParamsRecord>(&twice).unwrap_err().to_string();
        assert!(e.contains("duplicate field `ssp_s`"), "{e}");
    }

    #[test]
    fn fields_read_by_their_older_names_too() {
        let json = serde_json::to_string(&sensor(0.5)).unwrap();
        let old = json.replace("ft_left_lf", "ft_left").replace("gyro_rate_rad_s", "gyro_rate");
        assert_ne!(old, json);
        let a: SensorRecord = serde_json::from_str(&json).unwrap();
        let b: SensorRecord = serde_json::from_str(&old).unwrap();
        assert_eq!(format!("{a:?}"), format!("{b:?}"));
    }

    #[test]
    fn arrays_of_the_wrong_length_are_refused() {
        let json = serde_json::to_string(&sensor(0.5)).unwrap();
        let short = json.replace(r#""gyro_rpy_w_rad":[0.1,0.2,0.3]"#, r#""gyro_rpy_w_rad":[0.1,0.2]"#);
        let long = json.replace(r#""gyro_rpy_w_rad":[0.1,0.2,0.3]"#, r#""gyro_rpy_w_rad":[0.1,0.2,0.3,0.4]"#);
        let text = json.replace(r#""gyro_rpy_w_rad":[0.1,0.2,0.3]"#, r#""gyro_rpy_w_rad":[0.1,"x",0.3]"#);
        assert_ne!(short, json);
        for bad in [short, long, text] {
            assert!(serde_json::from_str::<SensorRecord>(&bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn can_frames_are_checked_both_ways() {
        let ok = CanRecord { seq: 1, t_ns: 2, id: 0x181, flags: 0, len: 2, data: vec![1, 2] };
        assert!(ok.validate().is_ok());
        let json = serde_json::to_string(&ok).unwrap();
        assert_eq!(serde_json::from_str::<CanRecord>(&json).unwrap(), ok);
        let bad = [
            CanRecord { len: 3, ..ok.clone() },
            CanRecord { id: 0x800, ..ok.clone() },
            CanRecord { flags: can_flags::BRS, ..ok.clone() },
            CanRecord { flags: 0x80, ..ok.clone() },
            CanRecord { len: 9, data: vec![0; 9], ..ok.clone() },
            CanRecord { flags: can_flags::FD, len: 13, data: vec![0; 13], ..ok.clone() },
        ];
        for b in bad {
            assert!(b.validate().is_err(), "{b:?}");
            let json = serde_json::to_string(&b).unwrap();
            assert!(serde_json::from_str::<CanRecord>(&json).is_err(), "{json}");
        }
        let fd = CanRecord { id: 0x1234_5678, flags: can_flags::ALL, len: 64, data: vec![0xAA; 64], ..ok };
        assert!(fd.validate().is_ok());
    }

    fn sim_state() -> SimStateRecord {
        SimStateRecord {
            seq: 12,
            t_ns: 3_000_000_000,
            zmp_w_m: [0.031, -0.0],
            com_w_m: [0.02, 0.001, 0.81],
            pelvis_w_m: [0.0, 5e-324, 0.72],
            zmp_margin_m: f64::NAN,
            penetration_m: 0.0034,
            max_penetration_m: 0.0051,
            fallen: true,
            fall: Some("left foot 5.1 mm into the floor, \"hump\" ä".to_string()),
        }
    }

    #[test]
    fn sim_state_round_trips_with_nan_and_the_fall_text() {
        let r = sim_state();
        let json = serde_json::to_string(&r).unwrap();
        assert!(json.contains(r#""zmp_margin_m":null"#), "{json}");
        assert!(json.contains(r#""fallen":true"#), "{json}");
        let back = match Record::from_json(RecordKind::SimState, json.as_bytes()).unwrap() {
            Record::SimState(b) => b,
            other => panic!("{other:?}"),
        };
        assert!(back.zmp_margin_m.is_nan());
        assert_eq!(back.zmp_w_m[1].to_bits(), (-0.0f64).to_bits());
        assert_eq!(back.pelvis_w_m[1].to_bits(), 5e-324f64.to_bits());
        let back = SimStateRecord { zmp_margin_m: 0.0, ..back };
        assert_eq!(back, SimStateRecord { zmp_margin_m: 0.0, ..r.clone() });
        let standing = SimStateRecord { fallen: false, fall: None, zmp_margin_m: 0.04, ..r };
        let json = serde_json::to_string(&standing).unwrap();
        assert!(json.contains(r#""fall":null"#), "{json}");
        assert_eq!(serde_json::from_str::<SimStateRecord>(&json).unwrap(), standing);
        assert_eq!(Record::from(standing.clone()).kind(), RecordKind::SimState);
        assert_eq!(Record::from(standing.clone()).as_sim_state(), Some(&standing));
        assert_eq!(TraceRecord::seq(&standing), 12);
    }

    #[test]
    fn malformed_sim_state_is_an_error_not_a_panic() {
        let json = serde_json::to_string(&sim_state()).unwrap();
        let cases = [
            // Another topic's message.
            serde_json::to_string(&sensor(0.5)).unwrap(),
            // A field missing.
            json.replace(r#""fallen":true,"#, ""),
            // The C message's 0/1 instead of a boolean.
            json.replace(r#""fallen":true"#, r#""fallen":1"#),
            // Arrays of the wrong length or type.
            json.replace(r#""zmp_w_m":[0.031,-0.0]"#, r#""zmp_w_m":[0.031]"#),
            json.replace(r#""com_w_m":[0.02,0.001,0.81]"#, r#""com_w_m":[0.02,0.001,0.81,1.0]"#),
            json.replace(r#""pelvis_w_m":[0.0,5e-324,0.72]"#, r#""pelvis_w_m":"here""#),
            // A number where text belongs, a negative sequence number.
            json.replace(r#""fall":"left"#, r#""fall":7,"x":"left"#),
            json.replace(r#""seq":12"#, r#""seq":-12"#),
            // Not an object, not JSON, cut short, empty.
            "[]".to_string(),
            "\u{0}\u{ff}garbage".to_string(),
            json[..json.len() / 2].to_string(),
            String::new(),
        ];
        for bad in cases {
            assert_ne!(bad, json);
            let e = Record::from_json(RecordKind::SimState, bad.as_bytes()).unwrap_err();
            assert!(!e.to_string().is_empty(), "{bad}");
        }
        let missing = Record::from_json(RecordKind::SimState, br#"{"seq": 1, "t_ns": 2}"#).unwrap_err();
        assert!(missing.to_string().contains("missing field"), "{missing}");
    }

    proptest! {
        #[test]
        fn any_f64_bits_round_trip(bits in proptest::collection::vec(any::<u64>(), 6)) {
            let mut r = sensor(0.0);
            for (slot, b) in r.ft_left_lf.iter_mut().zip(&bits) {
                *slot = f64::from_bits(*b);
            }
            let json = serde_json::to_vec(&r).unwrap();
            let back: SensorRecord = serde_json::from_slice(&json).unwrap();
            for (a, b) in r.ft_left_lf.iter().zip(&back.ft_left_lf) {
                prop_assert!(same_bits_or_nan(*a, *b), "{a:e} -> {b:e}");
            }
        }
    }
}

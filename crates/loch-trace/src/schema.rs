//! The JSON schemas (draft-07) written into the trace, one per record type.
//!
//! Each property has one `"type"`: Foxglove derives its datatypes from the schema and refuses
//! a list of types (`["number", "null"]`). So a number that may be `null` (a NaN: JSON has
//! none) is declared `"number"` and says so in its description; a strict validator would
//! flag such a message, Foxglove and this crate's reader take it. The tests check that every
//! schema lists exactly the fields the record serializes, with matching types and lengths.

use crate::record::json_code::names_json;
use std::sync::LazyLock;

/// `loch.SensorFrame` on `loch/sensor`.
pub static SENSOR: LazyLock<String> =
    LazyLock::new(|| SENSOR_TEXT.replace("@SOURCE@", &names_json::<loch_msg::SensorSource>()));

const SENSOR_TEXT: &str = r#"{
  "$schema": "http://json-schema.org/draft-07/schema#",
  "title": "loch.SensorFrame",
  "description": "One sample of the walking sensors (loch/sensor). A null number stands for NaN (JSON has no NaN).",
  "type": "object",
  "properties": {
    "seq": { "type": "integer", "minimum": 0, "description": "Publisher's sequence number" },
    "t_ns": { "type": "integer", "minimum": 0, "description": "Sample time on the publisher's clock (ns)" },
    "source": { "type": "string", "enum": @SOURCE@, "description": "Where the sample came from" },
    "ft_left_lf": { "type": "array", "items": { "type": "number" }, "minItems": 6, "maxItems": 6, "description": "Wrench of the floor on the left foot in {LF}: fx, fy, fz (N), tx, ty, tz (N m)" },
    "ft_right_rf": { "type": "array", "items": { "type": "number" }, "minItems": 6, "maxItems": 6, "description": "Wrench of the floor on the right foot in {RF}: fx, fy, fz (N), tx, ty, tz (N m)" },
    "sole_left_n": { "type": "array", "items": { "type": "number" }, "minItems": 4, "maxItems": 4, "description": "Left sole pressure: front left, front right, rear left, rear right (N)" },
    "sole_right_n": { "type": "array", "items": { "type": "number" }, "minItems": 4, "maxItems": 4, "description": "Right sole pressure: front left, front right, rear left, rear right (N)" },
    "gyro_rpy_w_rad": { "type": "array", "items": { "type": "number" }, "minItems": 3, "maxItems": 3, "description": "Trunk roll, pitch, yaw of {PV} in {W} (rad)" },
    "gyro_rate_rad_s": { "type": "array", "items": { "type": "number" }, "minItems": 3, "maxItems": 3, "description": "Trunk rates about x, y, z (rad/s)" }
  },
  "required": ["seq", "t_ns", "source", "ft_left_lf", "ft_right_rf", "sole_left_n", "sole_right_n", "gyro_rpy_w_rad", "gyro_rate_rad_s"],
  "additionalProperties": false
}"#;

/// `loch.JointCommand` on `loch/command`.
pub const COMMAND: &str = r#"{
  "$schema": "http://json-schema.org/draft-07/schema#",
  "title": "loch.JointCommand",
  "description": "Joint positions sent to the drives (loch/command). Joint order: l_hip_yaw, l_hip_roll, l_hip_pitch, l_knee, l_ankle_pitch, l_ankle_roll, r_hip_yaw, r_hip_roll, r_hip_pitch, r_knee, r_ankle_pitch, r_ankle_roll, waist_yaw, waist_pitch. A null number stands for NaN.",
  "type": "object",
  "properties": {
    "seq": { "type": "integer", "minimum": 0, "description": "Publisher's sequence number" },
    "t_ns": { "type": "integer", "minimum": 0, "description": "Control tick on the planner's clock (ns)" },
    "sensor_seq": { "type": "integer", "minimum": 0, "description": "seq of the sensor frame the command was computed from" },
    "joint_seq": { "type": "integer", "minimum": 0, "description": "seq of the joint state the command was computed from (absent in traces made before it was recorded)" },
    "walks_served": { "type": "integer", "minimum": 0, "description": "Walk requests the planning core had served before the tick (absent in traces made before it was recorded)" },
    "walk_t_ns": { "type": "integer", "minimum": 0, "description": "t_ns of the last walk request served, 0 for none (absent in traces made before it was recorded)" },
    "core_t0_ns": { "type": "integer", "minimum": 0, "description": "When the planning core was made, on the planner's clock (ns; absent in traces made before it was recorded)" },
    "flags": { "type": "integer", "minimum": 0, "description": "command_flags: 1 hold, 2 sensor stale, 4 shutdown" },
    "q_rad": { "type": "array", "items": { "type": "number" }, "minItems": 14, "maxItems": 14, "description": "Joint positions (rad)" }
  },
  "required": ["seq", "t_ns", "sensor_seq", "flags", "q_rad"],
  "additionalProperties": false
}"#;

/// `loch.JointState` on `loch/joint_state`.
pub const JOINT_STATE: &str = r#"{
  "$schema": "http://json-schema.org/draft-07/schema#",
  "title": "loch.JointState",
  "description": "What the drives report, and the adaptive buffer (loch/joint_state). Joint order as loch.JointCommand. A null number stands for NaN.",
  "type": "object",
  "properties": {
    "seq": { "type": "integer", "minimum": 0, "description": "Publisher's sequence number" },
    "t_ns": { "type": "integer", "minimum": 0, "description": "Read time on the actuation daemon's clock (ns)" },
    "q_rad": { "type": "array", "items": { "type": "number" }, "minItems": 14, "maxItems": 14, "description": "Measured joint positions (rad)" },
    "fault_code": { "type": "array", "items": { "type": "integer", "minimum": 0, "maximum": 65535 }, "minItems": 14, "maxItems": 14, "description": "Per joint: 0 when fine, else the fault code" },
    "buffer_fill": { "type": "integer", "minimum": 0, "description": "Commands waiting in the adaptive buffer" },
    "period_ns": { "type": "integer", "minimum": 0, "description": "Actuation period now (ns)" },
    "actuation_period_s": { "type": "number", "description": "Actuation period now, exactly as the planner read it (s; absent in older traces)" },
    "drive_state": { "type": "array", "items": { "type": "integer", "minimum": 0, "maximum": 255 }, "minItems": 14, "maxItems": 14, "description": "Per joint: the CiA 402 state code (0 unknown .. 6 operation enabled, 8 fault; absent in older traces)" }
  },
  "required": ["seq", "t_ns", "q_rad", "fault_code", "buffer_fill", "period_ns"],
  "additionalProperties": false
}"#;

/// `loch.WalkRequest` on `loch/walk`. Its walking parameters are loch-msg's
/// [`WalkParam`](loch_msg::WalkParam)s: names, units and descriptions.
pub static WALK: LazyLock<String> = LazyLock::new(|| {
    use loch_msg::WalkParam;
    let properties: Vec<String> = WalkParam::ALL
        .iter()
        .map(|p| {
            format!(
                r#"        "{}": {{ "type": "number", "description": "{} ({})" }}"#,
                p.name(),
                p.description(),
                p.unit()
            )
        })
        .collect();
    let required: Vec<String> = WalkParam::ALL.iter().map(|p| format!(r#""{}""#, p.name())).collect();
    format!(
        r#"{{
  "$schema": "http://json-schema.org/draft-07/schema#",
  "title": "loch.WalkRequest",
  "description": "An operator request (loch/walk). A null number stands for NaN.",
  "type": "object",
  "properties": {{
    "seq": {{ "type": "integer", "minimum": 0, "description": "Publisher's sequence number" }},
    "t_ns": {{ "type": "integer", "minimum": 0, "description": "Request time on the publisher's clock (ns)" }},
    "action": {{ "type": "string", "enum": {}, "description": "What is asked for" }},
    "params": {{
      "type": "object",
      "description": "Walking parameters; null: not given",
      "properties": {{
{}
      }},
      "required": [{}],
      "additionalProperties": false
    }},
    "steps": {{ "type": "integer", "minimum": 0, "description": "Steps to walk; 0 until a stop request" }}
  }},
  "required": ["seq", "t_ns", "action", "params", "steps"],
  "additionalProperties": false
}}"#,
        names_json::<loch_msg::WalkKind>(),
        properties.join(",\n"),
        required.join(", ")
    )
});

/// `loch.PlannerStatus` on `loch/status`.
pub static STATUS: LazyLock<String> = LazyLock::new(|| {
    STATUS_TEXT
        .replace("@STATE@", &names_json::<loch_msg::PlannerState>())
        .replace("@SIDE@", &names_json::<loch_msg::Side>())
});

const STATUS_TEXT: &str = r#"{
  "$schema": "http://json-schema.org/draft-07/schema#",
  "title": "loch.PlannerStatus",
  "description": "The planner's state once per control tick (loch/status). A null number stands for NaN; last_fault is null when there was no fault.",
  "type": "object",
  "properties": {
    "seq": { "type": "integer", "minimum": 0, "description": "Publisher's sequence number" },
    "t_ns": { "type": "integer", "minimum": 0, "description": "Control tick on the planner's clock (ns)" },
    "state": { "type": "string", "enum": @STATE@, "description": "What the planner is doing" },
    "phase": { "type": "integer", "minimum": 0, "maximum": 255, "description": "Walking phase of Table I (1..4); 0 for start and stop" },
    "base_foot": { "type": "string", "enum": @SIDE@, "description": "The base foot: the one on the floor that the plan is made in" },
    "zmp_ref_w_m": { "type": "array", "items": { "type": "number" }, "minItems": 2, "maxItems": 2, "description": "Desired ZMP x, y in {W} (m)" },
    "zmp_meas_w_m": { "type": "array", "items": { "type": "number" }, "minItems": 2, "maxItems": 2, "description": "Measured ZMP x, y in {W} (m); null when no foot carries load" },
    "com_w_m": { "type": "array", "items": { "type": "number" }, "minItems": 3, "maxItems": 3, "description": "Planned centre of mass x, y, z in {W} (m)" },
    "zmp_margin_m": { "type": "number", "description": "Signed distance of the measured ZMP to the support polygon's edge (m); null if unknown" },
    "steps_done": { "type": "integer", "minimum": 0, "description": "Steps done in this walk" },
    "last_fault": { "type": "string", "description": "Why the controller is or last was in safe stop; null if never" },
    "base_foot_w_m": { "type": "array", "items": { "type": "number" }, "minItems": 3, "maxItems": 3, "description": "The base foot's ankle x, y, z in {W}, as planned (m; absent in older traces)" },
    "base_foot_w_rpy_rad": { "type": "array", "items": { "type": "number" }, "minItems": 3, "maxItems": 3, "description": "The base foot's roll, pitch, yaw in {W}, as planned (rad; absent in older traces)" },
    "other_foot_w_m": { "type": "array", "items": { "type": "number" }, "minItems": 3, "maxItems": 3, "description": "The other foot's ankle x, y, z in {W}, as planned: z is the swing foot's height (m; absent in older traces)" },
    "target_foot_w_m": { "type": "array", "items": { "type": "number" }, "minItems": 3, "maxItems": 3, "description": "Where the plan lands the other foot's ankle, x, y, z in {W}: the step's target in single support, else where it stands (m; absent in older traces)" },
    "target_foot_w_rpy_rad": { "type": "array", "items": { "type": "number" }, "minItems": 3, "maxItems": 3, "description": "The landed other foot's roll, pitch, yaw in {W}, as planned (rad; absent in older traces)" },
    "balance_offset_m": { "type": "array", "items": { "type": "number" }, "minItems": 2, "maxItems": 2, "description": "The balance controller's pelvis offset x, y (m; absent in older traces)" },
    "landing_rad": { "type": "array", "items": { "type": "number" }, "minItems": 2, "maxItems": 2, "description": "The landing controller's ankle corrections, roll and pitch (rad; absent in older traces)" }
  },
  "required": ["seq", "t_ns", "state", "phase", "base_foot", "zmp_ref_w_m", "zmp_meas_w_m", "com_w_m", "zmp_margin_m", "steps_done", "last_fault"],
  "additionalProperties": false
}"#;

/// `loch.SimState` on `loch/sim/state`.
pub const SIM_STATE: &str = r#"{
  "$schema": "http://json-schema.org/draft-07/schema#",
  "title": "loch.SimState",
  "description": "The simulated robot's ground truth (loch/sim/state), only from the simulator. {W} is the simulator's world frame. A null number stands for NaN; fall is null while the robot has not fallen.",
  "type": "object",
  "properties": {
    "seq": { "type": "integer", "minimum": 0, "description": "Publisher's sequence number" },
    "t_ns": { "type": "integer", "minimum": 0, "description": "Simulated instant on the publisher's clock (ns)" },
    "zmp_w_m": { "type": "array", "items": { "type": "number" }, "minItems": 2, "maxItems": 2, "description": "True cart-table ZMP x, y in {W} (m)" },
    "com_w_m": { "type": "array", "items": { "type": "number" }, "minItems": 3, "maxItems": 3, "description": "True centre of mass x, y, z in {W} (m)" },
    "pelvis_w_m": { "type": "array", "items": { "type": "number" }, "minItems": 3, "maxItems": 3, "description": "Origin of {PV} (the pelvis) x, y, z in {W} (m)" },
    "zmp_margin_m": { "type": "number", "description": "Signed distance of the true ZMP to the edge of the support polygon of the feet in contact (m), positive inside; null if unknown" },
    "penetration_m": { "type": "number", "description": "Deepest sole point below the floor now, over both feet (m)" },
    "max_penetration_m": { "type": "number", "description": "Deepest sole point below the floor since the run started (m)" },
    "fallen": { "type": "boolean", "description": "The robot has fallen (the run is over)" },
    "fall": { "type": "string", "description": "Why it fell; null while it has not" }
  },
  "required": ["seq", "t_ns", "zmp_w_m", "com_w_m", "pelvis_w_m", "zmp_margin_m", "penetration_m", "max_penetration_m", "fallen", "fall"],
  "additionalProperties": false
}"#;

/// `loch.CanFrame` on `loch/can/<bus>`.
pub const CAN: &str = r#"{
  "$schema": "http://json-schema.org/draft-07/schema#",
  "title": "loch.CanFrame",
  "description": "One raw CAN data frame (loch/can/<bus>). flags: bit 0 extended 29-bit id, bit 1 CAN FD, bit 2 bit rate switch.",
  "type": "object",
  "properties": {
    "seq": { "type": "integer", "minimum": 0, "description": "Recorder's sequence number for this bus" },
    "t_ns": { "type": "integer", "minimum": 0, "description": "When the frame was seen, on the recorder's clock (ns)" },
    "id": { "type": "integer", "minimum": 0, "maximum": 536870911, "description": "Identifier: 11 bits, or 29 when extended" },
    "flags": { "type": "integer", "minimum": 0, "maximum": 7, "description": "bit 0 extended, bit 1 FD, bit 2 BRS" },
    "len": { "type": "integer", "minimum": 0, "maximum": 64, "description": "Number of data bytes" },
    "data": { "type": "array", "items": { "type": "integer", "minimum": 0, "maximum": 255 }, "maxItems": 64, "description": "The data bytes, len of them" }
  },
  "required": ["seq", "t_ns", "id", "flags", "len", "data"],
  "additionalProperties": false
}"#;

/// `foxglove.FrameTransforms` on `loch/viz/transforms`: Foxglove's own schema, as its npm
/// package `@foxglove/schemas` publishes it (`scripts/foxglove_schemas.py vendor` copies it
/// here; a test compares the copy with the package that `scripts/setup` fetches).
pub const FOXGLOVE_FRAME_TRANSFORMS: &str = include_str!("../schemas/foxglove/FrameTransforms.json");

/// `foxglove.Log` on `loch/log`: Foxglove's own schema, from the same package.
pub const FOXGLOVE_LOG: &str = include_str!("../schemas/foxglove/Log.json");

/// `foxglove.SceneUpdate` on `loch/viz/scene`: Foxglove's own schema, from the same package.
pub const FOXGLOVE_SCENE_UPDATE: &str = include_str!("../schemas/foxglove/SceneUpdate.json");

/// `std_msgs/msg/String` on `/robot_description`: the URDF text in `data`, the message from
/// which Foxglove's 3D panel loads a robot model (ROS's `std_msgs/String` as JSON).
pub const ROBOT_DESCRIPTION: &str = r#"{
  "$schema": "http://json-schema.org/draft-07/schema#",
  "title": "std_msgs/msg/String",
  "description": "The robot's URDF, for Foxglove's 3D panel",
  "type": "object",
  "properties": {
    "data": { "type": "string", "description": "The URDF (XML)" }
  },
  "required": ["data"],
  "additionalProperties": false
}"#;

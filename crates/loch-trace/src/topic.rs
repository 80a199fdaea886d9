//! Topics (MCAP channels named after the iceoryx2 service names) and the kinds of record.

use crate::schema;
use std::borrow::Cow;
use std::fmt;

/// The MCAP message encoding of every LOCH channel.
pub const MESSAGE_ENCODING: &str = "json";

/// The MCAP schema encoding of every LOCH schema.
pub const SCHEMA_ENCODING: &str = "jsonschema";

/// The prefix of the raw CAN channels: `loch/can/<bus>` (the service names of loch-msg).
pub const CAN_PREFIX: &str = loch_msg::CAN_SERVICE_PREFIX;

/// The longest CAN bus name, in bytes.
pub const MAX_BUS_NAME_LEN: usize = loch_msg::MAX_BUS_NAME_LEN;

/// The channel of the robot's frames (Foxglove's `foxglove.FrameTransforms`): no service
/// carries them, the recorders compute them.
pub const TRANSFORMS_CHANNEL: &str = "loch/viz/transforms";

/// The channel of what lies on the floor (Foxglove's `foxglove.SceneUpdate`): the recorders
/// compute it.
pub const SCENE_CHANNEL: &str = "loch/viz/scene";

/// The channel of the robot's URDF, by the name and in the schema (`std_msgs/msg/String`)
/// that Foxglove's 3D panel loads a robot model from: written once, at the start of a trace.
pub const ROBOT_DESCRIPTION_CHANNEL: &str = "/robot_description";

/// The channels named after a fixed service, with the service's name from loch-msg.
const NAMED: [(&str, Topic); 7] = [
    (loch_msg::SENSOR_SERVICE, Topic::Sensor),
    (loch_msg::COMMAND_SERVICE, Topic::Command),
    (loch_msg::JOINT_STATE_SERVICE, Topic::JointState),
    (loch_msg::WALK_SERVICE, Topic::Walk),
    (loch_msg::STATUS_SERVICE, Topic::Status),
    (loch_msg::SIM_STATE_SERVICE, Topic::SimState),
    (loch_msg::LOG_SERVICE, Topic::Log),
];

/// What a message is: one per record type and schema.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum RecordKind {
    /// [`SensorRecord`](crate::SensorRecord) on `loch/sensor`.
    Sensor,
    /// [`CommandRecord`](crate::CommandRecord) on `loch/command`.
    Command,
    /// [`JointStateRecord`](crate::JointStateRecord) on `loch/joint_state`.
    JointState,
    /// [`WalkRecord`](crate::WalkRecord) on `loch/walk`.
    Walk,
    /// [`StatusRecord`](crate::StatusRecord) on `loch/status`.
    Status,
    /// [`SimStateRecord`](crate::SimStateRecord) on `loch/sim/state`.
    SimState,
    /// [`CanRecord`](crate::CanRecord) on `loch/can/<bus>`.
    Can,
    /// [`FrameTransformsRecord`](crate::FrameTransformsRecord) on `loch/viz/transforms`.
    Transforms,
    /// [`SceneUpdateRecord`](crate::SceneUpdateRecord) on `loch/viz/scene`.
    Scene,
    /// [`RobotDescriptionRecord`](crate::RobotDescriptionRecord) on `/robot_description`.
    RobotDescription,
    /// [`LogRecord`](crate::LogRecord) on `loch/log`.
    Log,
}

impl RecordKind {
    /// Every kind, in a fixed order.
    pub const ALL: [RecordKind; 11] = [
        RecordKind::Sensor,
        RecordKind::Command,
        RecordKind::JointState,
        RecordKind::Walk,
        RecordKind::Status,
        RecordKind::SimState,
        RecordKind::Can,
        RecordKind::Transforms,
        RecordKind::Scene,
        RecordKind::RobotDescription,
        RecordKind::Log,
    ];

    /// The MCAP schema name, e.g. `loch.SensorFrame`.
    #[must_use]
    pub fn schema_name(self) -> &'static str {
        match self {
            RecordKind::Sensor => "loch.SensorFrame",
            RecordKind::Command => "loch.JointCommand",
            RecordKind::JointState => "loch.JointState",
            RecordKind::Walk => "loch.WalkRequest",
            RecordKind::Status => "loch.PlannerStatus",
            RecordKind::SimState => "loch.SimState",
            RecordKind::Can => "loch.CanFrame",
            RecordKind::Transforms => "foxglove.FrameTransforms",
            RecordKind::Scene => "foxglove.SceneUpdate",
            RecordKind::RobotDescription => "std_msgs/msg/String",
            RecordKind::Log => "foxglove.Log",
        }
    }

    /// The JSON schema (draft-07) of the record, as written into the MCAP schema record.
    #[must_use]
    pub fn schema(self) -> &'static str {
        match self {
            RecordKind::Sensor => schema::SENSOR.as_str(),
            RecordKind::Command => schema::COMMAND,
            RecordKind::JointState => schema::JOINT_STATE,
            RecordKind::Walk => schema::WALK.as_str(),
            RecordKind::Status => schema::STATUS.as_str(),
            RecordKind::SimState => schema::SIM_STATE,
            RecordKind::Can => schema::CAN,
            RecordKind::Transforms => schema::FOXGLOVE_FRAME_TRANSFORMS,
            RecordKind::Scene => schema::FOXGLOVE_SCENE_UPDATE,
            RecordKind::RobotDescription => schema::ROBOT_DESCRIPTION,
            RecordKind::Log => schema::FOXGLOVE_LOG,
        }
    }

    /// The kind whose schema has this name.
    #[must_use]
    pub fn from_schema_name(name: &str) -> Option<RecordKind> {
        RecordKind::ALL.into_iter().find(|k| k.schema_name() == name)
    }

    /// Index into per-kind tables (`0..RecordKind::ALL.len()`).
    pub(crate) fn index(self) -> usize {
        self as usize
    }
}

impl fmt::Display for RecordKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.schema_name())
    }
}

/// A CAN bus name: 1 to [`MAX_BUS_NAME_LEN`] bytes of ASCII letters, digits, `_` and `-`
/// (`can0`, `left_leg`). Stored inline, so a [`Topic`] is `Copy`.
#[derive(Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct BusName {
    len: u8,
    bytes: [u8; MAX_BUS_NAME_LEN],
}

impl BusName {
    /// Checks and stores a bus name.
    ///
    /// # Errors
    /// [`TopicError::BadBusName`] for a name the bus services refuse
    /// ([`loch_msg::can_service_name`]: empty, too long, a character other than ASCII letters,
    /// digits, `_`, `-`, `.`).
    pub fn new(name: &str) -> Result<Self, TopicError> {
        if loch_msg::can_service_name(name).is_err() {
            return Err(TopicError::BadBusName { name: name.chars().take(64).collect() });
        }
        let mut bytes = [0u8; MAX_BUS_NAME_LEN];
        bytes[..name.len()].copy_from_slice(name.as_bytes());
        // The length was checked against MAX_BUS_NAME_LEN (32) above.
        Ok(Self { len: name.len() as u8, bytes })
    }

    /// The name.
    #[must_use]
    pub fn as_str(&self) -> &str {
        // Only ASCII bytes were stored, so this never fails; the fallback keeps it panic-free.
        std::str::from_utf8(&self.bytes[..usize::from(self.len)]).unwrap_or("")
    }
}

impl fmt::Debug for BusName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "BusName({:?})", self.as_str())
    }
}

impl fmt::Display for BusName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A LOCH topic: an MCAP channel named after its iceoryx2 service.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Topic {
    /// `loch/sensor`: sensor frames, ~1 kHz.
    Sensor,
    /// `loch/command`: joint commands, at the control rate.
    Command,
    /// `loch/joint_state`: what the drives report.
    JointState,
    /// `loch/walk`: operator requests.
    Walk,
    /// `loch/status`: planner status.
    Status,
    /// `loch/sim/state`: the simulated robot's ground truth (only from the simulator).
    SimState,
    /// `loch/can/<bus>`: raw CAN frames of one bus.
    Can(BusName),
    /// `loch/viz/transforms`: the robot's frames, for Foxglove's 3D panel.
    Transforms,
    /// `loch/viz/scene`: what lies on the floor (the ZMPs, the centre of mass, the soles, the
    /// footprints, the support polygon, the floor's features), for the 3D panel.
    Scene,
    /// `/robot_description`: the URDF, for the 3D panel.
    RobotDescription,
    /// `loch/log`: the daemons' log lines (Foxglove's `foxglove.Log`).
    Log,
}

impl Topic {
    /// The raw CAN topic of a bus.
    ///
    /// # Errors
    /// As [`BusName::new`].
    pub fn can(bus: &str) -> Result<Topic, TopicError> {
        Ok(Topic::Can(BusName::new(bus)?))
    }

    /// The channel (service) name, e.g. `loch/sensor` or `loch/can/can0`.
    #[must_use]
    pub fn channel(&self) -> Cow<'static, str> {
        match self {
            Topic::Can(bus) => Cow::Owned(format!("{CAN_PREFIX}{bus}")),
            Topic::Transforms => Cow::Borrowed(TRANSFORMS_CHANNEL),
            Topic::Scene => Cow::Borrowed(SCENE_CHANNEL),
            Topic::RobotDescription => Cow::Borrowed(ROBOT_DESCRIPTION_CHANNEL),
            fixed => Cow::Borrowed(NAMED.iter().find(|(_, t)| t == fixed).map_or("", |(name, _)| name)),
        }
    }

    /// The topic of a channel name; `None` for a channel that is not a LOCH topic.
    #[must_use]
    pub fn from_channel(name: &str) -> Option<Topic> {
        if name == TRANSFORMS_CHANNEL {
            return Some(Topic::Transforms);
        }
        if name == SCENE_CHANNEL {
            return Some(Topic::Scene);
        }
        if name == ROBOT_DESCRIPTION_CHANNEL {
            return Some(Topic::RobotDescription);
        }
        match NAMED.iter().find(|(n, _)| *n == name) {
            Some((_, topic)) => Some(*topic),
            None => Some(Topic::Can(BusName::new(name.strip_prefix(CAN_PREFIX)?).ok()?)),
        }
    }

    /// Whether the messages' sequence numbers count one publisher's messages, one apart, so
    /// that a gap is a message lost. Not so for the walk requests (each `loch-ctrl` request
    /// is a publisher of its own), the log lines (one publisher per daemon), and what a
    /// recorder makes itself: the 3D view (at its own pace, numbered by the status it shows)
    /// and the URDF (once).
    #[must_use]
    pub fn counts_one_publisher(&self) -> bool {
        !matches!(self, Topic::Walk | Topic::Log | Topic::Transforms | Topic::Scene | Topic::RobotDescription)
    }

    /// The kind of record this topic carries.
    #[must_use]
    pub fn kind(&self) -> RecordKind {
        match self {
            Topic::Sensor => RecordKind::Sensor,
            Topic::Command => RecordKind::Command,
            Topic::JointState => RecordKind::JointState,
            Topic::Walk => RecordKind::Walk,
            Topic::Status => RecordKind::Status,
            Topic::SimState => RecordKind::SimState,
            Topic::Can(_) => RecordKind::Can,
            Topic::Transforms => RecordKind::Transforms,
            Topic::Scene => RecordKind::Scene,
            Topic::RobotDescription => RecordKind::RobotDescription,
            Topic::Log => RecordKind::Log,
        }
    }
}

impl fmt::Display for Topic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.channel())
    }
}

/// A topic name that is not valid.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum TopicError {
    /// A CAN bus name that is empty, too long or has a character outside `[A-Za-z0-9_-]`.
    #[error(
        "CAN bus name {name:?} must be 1 to {MAX_BUS_NAME_LEN} characters of letters, digits, `_` and `-`"
    )]
    BadBusName {
        /// The name (at most its first 64 characters).
        name: String,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One topic of each kind, a CAN bus's as `can0`.
    fn one_of_each() -> [Topic; 11] {
        [
            Topic::Sensor,
            Topic::Command,
            Topic::JointState,
            Topic::Walk,
            Topic::Status,
            Topic::SimState,
            Topic::can("can0").unwrap(),
            Topic::Transforms,
            Topic::Scene,
            Topic::RobotDescription,
            Topic::Log,
        ]
    }

    #[test]
    fn only_a_single_publishers_count_has_gaps_that_are_losses() {
        let counted: Vec<Topic> = one_of_each().into_iter().filter(Topic::counts_one_publisher).collect();
        let names: Vec<String> = counted.iter().map(ToString::to_string).collect();
        assert_eq!(
            names,
            [
                "loch/sensor",
                "loch/command",
                "loch/joint_state",
                "loch/status",
                "loch/sim/state",
                "loch/can/can0"
            ]
        );
    }

    #[test]
    fn channel_names_round_trip() {
        for t in one_of_each().into_iter().chain([Topic::can("left_leg-2").unwrap()]) {
            assert_eq!(Topic::from_channel(&t.channel()), Some(t), "{t}");
        }
        assert_eq!(Topic::Sensor.channel(), "loch/sensor");
        assert_eq!(Topic::can("can1").unwrap().channel(), "loch/can/can1");
        assert_eq!(Topic::SimState.channel(), "loch/sim/state");
        assert_eq!(Topic::SimState.kind().schema_name(), "loch.SimState");
    }

    #[test]
    fn foreign_channels_are_not_topics() {
        for name in [
            "",
            "/tf",
            "loch/",
            "loch/can/",
            "loch/can/a b",
            "loch/sensors",
            "loch/can/x/y",
            "loch/sim",
            "loch/sim/state/",
            "loch/sim/sensor",
        ] {
            assert_eq!(Topic::from_channel(name), None, "{name:?}");
        }
    }

    #[test]
    fn bus_names_are_checked() {
        assert!(BusName::new("").is_err());
        assert!(BusName::new(&"a".repeat(33)).is_err());
        assert!(BusName::new("can0!").is_err());
        assert!(BusName::new("ä").is_err());
        assert_eq!(BusName::new(&"b".repeat(32)).unwrap().as_str(), "b".repeat(32));
        // The rule of the bus services themselves: a name loch-can runs on can be traced.
        for name in ["can0", "left_leg", "sim-0", "leg.l"] {
            assert_eq!(BusName::new(name).is_ok(), loch_msg::can_service_name(name).is_ok(), "{name}");
            assert_eq!(
                Topic::from_channel(&format!("loch/can/{name}")).map(|t| t.channel()),
                Some(format!("loch/can/{name}").into())
            );
        }
    }

    #[test]
    fn schema_names_are_unique_and_found() {
        for k in RecordKind::ALL {
            assert_eq!(RecordKind::from_schema_name(k.schema_name()), Some(k));
            assert_eq!(RecordKind::ALL[k.index()], k);
        }
        assert_eq!(RecordKind::from_schema_name("loch.Nope"), None);
    }
}

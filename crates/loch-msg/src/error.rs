//! The crate's errors: [`MsgError`] (a message refused by `validate`), [`IpcError`] (the hot
//! path: publish and receive, `Copy`) and [`IpcSetupError`] (set-up: config, root directory,
//! node, service and port creation, with the names and paths involved).

use std::io;
use std::path::PathBuf;

use iceoryx2::node::{NodeCreationFailure, NodeListFailure};
use iceoryx2::port::listener::{ListenerCreateError, ListenerWaitError};
use iceoryx2::port::notifier::{NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::{LoanError, ReceiveError, SendError};
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;

/// Why a message failed [`validate`](crate::Message::validate): which message, which field
/// (and element, for arrays) and what is wrong with the value.
///
/// `Copy` and allocation-free, so a daemon can refuse a message in its tick and log it later.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MsgError {
    /// The message type, e.g. `"SensorFrame"`.
    pub message: &'static str,
    /// The field, e.g. `"ft_left_lf"`.
    pub field: &'static str,
    /// The element of an array field, if the field is an array.
    pub index: Option<u8>,
    /// What is wrong, with the value found.
    pub problem: Problem,
}

/// What is wrong with a field; each variant carries the offending value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Problem {
    /// NaN or infinite.
    NotFinite(f64),
    /// Finite but outside the plausible range `[min, max]`.
    OutOfRange {
        /// The value.
        value: f64,
        /// Smallest accepted value.
        min: f64,
        /// Largest accepted value.
        max: f64,
    },
    /// A byte that is not one of the field's enum codes.
    InvalidCode(u8),
    /// Flag bits without a meaning.
    UnknownFlags {
        /// The whole flag word.
        value: u32,
        /// The bits that have a meaning.
        known: u32,
    },
    /// A length above the field's capacity or not allowed for the frame kind.
    BadLength {
        /// The length.
        len: u32,
        /// The largest allowed.
        max: u32,
    },
    /// A CAN identifier too large for its kind (11 or 29 bits).
    IdTooLarge {
        /// The identifier.
        id: u32,
        /// The largest allowed.
        max: u32,
    },
    /// Text that is not UTF-8, or not NUL-padded after its end.
    BadText {
        /// Offset of the first bad byte.
        at: u8,
    },
    /// A byte that must be zero (reserved, or past a frame's length) is not.
    NotZero(u8),
    /// The value contradicts another field; the text says how.
    Inconsistent(&'static str),
}

impl core::fmt::Display for MsgError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "{}.{}", self.message, self.field)?;
        if let Some(i) = self.index {
            write!(f, "[{i}]")?;
        }
        match self.problem {
            Problem::NotFinite(v) => write!(f, " = {v}: not finite"),
            Problem::OutOfRange { value, min, max } => {
                write!(f, " = {value}: outside the plausible range [{min}, {max}]")
            }
            Problem::InvalidCode(v) => write!(f, " = {v}: not a valid code"),
            Problem::UnknownFlags { value, known } => {
                write!(f, " = {value:#x}: unknown flag bits {:#x}", value & !known)
            }
            Problem::BadLength { len, max } => write!(f, " = {len}: length not allowed (max {max})"),
            Problem::IdTooLarge { id, max } => write!(f, " = {id:#x}: identifier above {max:#x}"),
            Problem::BadText { at } => write!(f, ": not NUL-padded UTF-8 (bad byte at {at})"),
            Problem::NotZero(v) => write!(f, " = {v:#04x}: must be zero"),
            Problem::Inconsistent(why) => write!(f, ": {why}"),
        }
    }
}

impl core::error::Error for MsgError {}

/// A failure on the hot path (publish, receive). `Copy`, no allocation; iceoryx2's own
/// per-operation errors are kept as they are.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum IpcError {
    /// The message failed `validate`: refused, not sent or not handed on.
    #[error("refused message seq {seq}: {error}")]
    Invalid {
        /// The message's `seq`.
        seq: u64,
        /// What is wrong with it.
        error: MsgError,
    },
    /// No shared-memory sample could be loaned for publishing.
    #[error("cannot loan a sample: {0}")]
    Loan(LoanError),
    /// Sending failed.
    #[error("send failed: {0}")]
    Send(SendError),
    /// Receiving failed.
    #[error("receive failed: {0}")]
    Receive(ReceiveError),
    /// Announcing a sent sample failed.
    #[error("announcing a sample failed: {0}")]
    Notify(NotifierNotifyError),
    /// Waiting for samples failed.
    #[error("waiting for samples failed: {0}")]
    Wait(ListenerWaitError),
    /// Sleeping on the announcements failed: `ppoll`'s errno.
    #[error("waiting for announced samples failed: {}", std::io::Error::from_raw_os_error(*.0))]
    Poll(i32),
}

/// A failure while setting up the IPC: resolving the config, securing the root directory,
/// creating the node, the service or a port. Carries the names and paths involved.
#[derive(Debug, thiserror::Error)]
pub enum IpcSetupError {
    /// The prefix cannot be used (characters, length).
    #[error("IPC prefix {prefix:?} is not usable: {reason}")]
    InvalidPrefix {
        /// The prefix.
        prefix: String,
        /// Why not.
        reason: &'static str,
    },
    /// The root directory path cannot be used (not absolute, too long, not UTF-8).
    #[error("IPC root {root:?} is not usable: {reason}")]
    InvalidRoot {
        /// The path.
        root: PathBuf,
        /// Why not.
        reason: &'static str,
    },
    /// An environment variable is set but unusable.
    #[error("environment variable {var} is not usable: {reason}")]
    Env {
        /// The variable.
        var: &'static str,
        /// Why not.
        reason: &'static str,
    },
    /// A file-system operation on the root directory or a shared-memory file failed.
    #[error("{action} {path:?}: {source}")]
    Io {
        /// What was being done.
        action: &'static str,
        /// The path.
        path: PathBuf,
        /// The error.
        #[source]
        source: io::Error,
    },
    /// A directory or file that the IPC would trust is open to other users, or not ours.
    #[error(
        "{path:?} is not safe for the IPC: {reason} (mode {mode:o}, owner uid {owner}, this process uid {euid})"
    )]
    Insecure {
        /// The path.
        path: PathBuf,
        /// What is wrong.
        reason: &'static str,
        /// Its permission bits.
        mode: u32,
        /// Its owner.
        owner: u32,
        /// Our effective user.
        euid: u32,
    },
    /// iceoryx2 refused a name (node, service).
    #[error("invalid {what} name {name:?}: {reason}")]
    InvalidName {
        /// "node" or "service".
        what: &'static str,
        /// The name.
        name: String,
        /// Why.
        reason: String,
    },
    /// The iceoryx2 node could not be created.
    #[error("cannot create iceoryx2 node {name:?} (prefix {prefix:?}, root {root:?}): {source}")]
    Node {
        /// The node name.
        name: String,
        /// The prefix.
        prefix: String,
        /// The root.
        root: PathBuf,
        /// iceoryx2's error.
        #[source]
        source: NodeCreationFailure,
    },
    /// Nodes still exist under the config (for [`remove_leftovers`](crate::remove_leftovers)).
    #[error("iceoryx2 nodes still exist under prefix {prefix:?} ({nodes})")]
    InUse {
        /// The prefix.
        prefix: String,
        /// How many nodes.
        nodes: usize,
    },
    /// The nodes could not be listed (for the dead-node clean-up).
    #[error("cannot list iceoryx2 nodes (prefix {prefix:?}, root {root:?}): {source}")]
    ListNodes {
        /// The prefix.
        prefix: String,
        /// The root.
        root: PathBuf,
        /// iceoryx2's error.
        #[source]
        source: NodeListFailure,
    },
    /// The publish-subscribe service could not be opened or created (for instance another
    /// process created it with a different message type or smaller capacities).
    #[error("cannot open or create service {service:?} for {type_name}: {source}")]
    Service {
        /// The service name.
        service: String,
        /// The message type.
        type_name: &'static str,
        /// iceoryx2's error.
        #[source]
        source: PublishSubscribeOpenOrCreateError,
    },
    /// A publisher could not be created (for instance the service's publishers are all taken).
    #[error("cannot create a publisher on {service:?}: {source}")]
    Publisher {
        /// The service name.
        service: String,
        /// iceoryx2's error.
        #[source]
        source: PublisherCreateError,
    },
    /// A subscriber could not be created.
    #[error("cannot create a subscriber on {service:?}: {source}")]
    Subscriber {
        /// The service name.
        service: String,
        /// iceoryx2's error.
        #[source]
        source: SubscriberCreateError,
    },
    /// The event service that announces a service's samples could not be opened or created.
    #[error("cannot open or create the event service {service:?}: {source}")]
    Event {
        /// The event service's name.
        service: String,
        /// iceoryx2's error.
        #[source]
        source: EventOpenOrCreateError,
    },
    /// The notifier that announces samples could not be created.
    #[error("cannot create a notifier on {service:?}: {source}")]
    Notifier {
        /// The event service's name.
        service: String,
        /// iceoryx2's error.
        #[source]
        source: NotifierCreateError,
    },
    /// The listener for announced samples could not be created.
    #[error("cannot create a listener on {service:?}: {source}")]
    Listener {
        /// The event service's name.
        service: String,
        /// iceoryx2's error.
        #[source]
        source: ListenerCreateError,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn msg_error_names_field_and_value() {
        let e = MsgError {
            message: "SensorFrame",
            field: "ft_left_lf",
            index: Some(2),
            problem: Problem::NotFinite(f64::NAN),
        };
        assert_eq!(e.to_string(), "SensorFrame.ft_left_lf[2] = NaN: not finite");
        let e = MsgError {
            message: "CanFrameMsg",
            field: "flags",
            index: None,
            problem: Problem::UnknownFlags { value: 0x81, known: 0x1f },
        };
        assert_eq!(e.to_string(), "CanFrameMsg.flags = 0x81: unknown flag bits 0x80");
    }

    #[test]
    fn hot_error_is_copy() {
        fn is_copy<T: Copy>() {}
        is_copy::<IpcError>();
        is_copy::<MsgError>();
    }
}

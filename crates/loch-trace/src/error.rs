//! The one error type of the crate. Every variant names the file; reading errors also name
//! the byte offset of the record that broke and how many messages came before it.

use crate::record::RecordError;
use crate::topic::{RecordKind, Topic};
use std::io;
use std::path::PathBuf;

/// Why a trace could not be written or read.
#[derive(Debug, thiserror::Error)]
pub enum TraceError {
    /// The file could not be created (it exists and overwriting was not asked for, no
    /// permission, no such directory, ...).
    #[error("cannot create trace {}: {source}", .path.display())]
    Create {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: io::Error,
    },
    /// The file could not be opened or read from the start.
    #[error("cannot open trace {}: {source}", .path.display())]
    Open {
        /// The file.
        path: PathBuf,
        /// What the OS said.
        source: io::Error,
    },
    /// Reading failed part-way (a disk error, not damage in the file).
    #[error("trace {}: read error at byte {at_byte}: {source}", .path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// How far it had read.
        at_byte: u64,
        /// What the OS said.
        source: io::Error,
    },
    /// The MCAP writer failed (disk full, I/O error); the writer takes nothing more.
    #[error("trace {}: write failed: {source}", .path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// What the MCAP writer said.
        source: mcap::McapError,
    },
    /// A record could not be turned into JSON.
    #[error("trace {}: {topic} record seq {seq} could not be encoded: {source}", .path.display())]
    Encode {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: Topic,
        /// The record's sequence number.
        seq: u64,
        /// What serde_json said.
        source: serde_json::Error,
    },
    /// A record was refused before writing (a CAN frame breaking a rule).
    #[error("trace {}: {topic} record seq {seq} refused: {source}", .path.display())]
    InvalidRecord {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: Topic,
        /// The record's sequence number.
        seq: u64,
        /// The broken rule.
        source: RecordError,
    },
    /// A record written to a topic of another kind.
    #[error("trace {}: a {kind} record cannot go on topic {topic}", .path.display())]
    TopicMismatch {
        /// The file.
        path: PathBuf,
        /// The topic asked for.
        topic: Topic,
        /// The record's kind.
        kind: RecordKind,
    },
    /// A message whose log time is before the previous message's: the writer keeps the file
    /// in log-time order, so that reading it in file order is reading it in time order.
    #[error(
        "trace {}: log time {log_time_ns} ns on {topic} is before the previous message's {last_log_time_ns} ns",
        .path.display()
    )]
    LogTimeBackwards {
        /// The file.
        path: PathBuf,
        /// The topic.
        topic: Topic,
        /// The refused log time (ns).
        log_time_ns: u64,
        /// The log time of the message before (ns).
        last_log_time_ns: u64,
    },
    /// The file does not start as an MCAP file.
    #[error("{} is not an MCAP file: {detail}", .path.display())]
    NotMcap {
        /// The file.
        path: PathBuf,
        /// What was found.
        detail: String,
    },
    /// The file ends part-way (a recording that was killed); what came before is readable.
    #[error(
        "trace {} is truncated: it ends in the record at byte {at_byte}, after {after_messages} messages",
        .path.display()
    )]
    Truncated {
        /// The file.
        path: PathBuf,
        /// Where the incomplete record starts.
        at_byte: u64,
        /// Messages read before it.
        after_messages: u64,
    },
    /// The file is damaged; what came before the damage is readable.
    #[error(
        "trace {} is corrupt in the record at byte {at_byte}, after {after_messages} messages: {detail}",
        .path.display()
    )]
    Corrupt {
        /// The file.
        path: PathBuf,
        /// Where the damaged record starts (for a record inside a chunk: the chunk).
        at_byte: u64,
        /// Messages read before it.
        after_messages: u64,
        /// What is wrong.
        detail: String,
    },
    /// A message on a LOCH channel whose JSON is not a valid record of its topic.
    #[error(
        "trace {}: message seq {sequence} on {channel} at log time {log_time_ns} ns (record at byte {at_byte}) does not decode: {source}",
        .path.display()
    )]
    Decode {
        /// The file.
        path: PathBuf,
        /// The channel.
        channel: String,
        /// The MCAP message sequence.
        sequence: u32,
        /// The log time (ns).
        log_time_ns: u64,
        /// The record holding it (for a message in a chunk: the chunk).
        at_byte: u64,
        /// What serde_json said.
        source: serde_json::Error,
    },
}

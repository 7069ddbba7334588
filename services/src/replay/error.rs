//! What can go wrong when reading a recording.

use std::fmt;
use std::io;
use std::path::PathBuf;

/// Where in a file a problem was found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Location {
    /// A byte offset from the start of the file (of the unpacked bag for a `.bag.zip`).
    Byte(u64),
    /// A line number of a text log, counted from 1.
    Line(u64),
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Byte(offset) => write!(f, "byte {offset}"),
            Self::Line(line) => write!(f, "line {line}"),
        }
    }
}

/// Why a recording could not be read, or why reading it stopped early.
///
/// A bad line in the middle of a CARMEN log is not an error: it is skipped and counted in
/// [`RecordingSummary::skipped_lines`](super::RecordingSummary::skipped_lines).
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The file could not be opened or read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system reported.
        #[source]
        source: io::Error,
    },
    /// Neither the file name nor the first bytes match a supported format.
    #[error(
        "{path}: unknown recording format ({detail}); expected a CARMEN log (.log, .log.gz) \
         or a ROS 1 bag v2.0 (.bag, .bag.zip)"
    )]
    UnknownFormat {
        /// The file.
        path: PathBuf,
        /// What was found instead.
        detail: String,
    },
    /// The file holds no bytes at all.
    #[error("{path} is empty")]
    Empty {
        /// The file.
        path: PathBuf,
    },
    /// The file ends in the middle of something.
    #[error("{path} is truncated: it ends inside {what} at {at}")]
    Truncated {
        /// The file (for a `.bag.zip`, the zip's path joined with the bag's name inside it).
        path: PathBuf,
        /// What was being read when the bytes ran out.
        what: String,
        /// Where that started.
        at: Location,
    },
    /// Bytes that do not form what the format says must be there.
    #[error("{path} is corrupted at {at}: {what}")]
    Corrupt {
        /// The file (for a `.bag.zip`, the zip's path joined with the bag's name inside it).
        path: PathBuf,
        /// What is wrong.
        what: String,
        /// Where.
        at: Location,
    },
    /// The zip around a bag is unreadable or does not hold exactly one bag.
    #[error("{path}: {detail}")]
    Zip {
        /// The zip file.
        path: PathBuf,
        /// What is wrong with it.
        detail: String,
    },
    /// A bag chunk is compressed; only uncompressed chunks are decoded.
    #[error(
        "{path}: the chunk at byte {offset} is compressed with '{compression}'; only \
         uncompressed chunks are supported (`rosbag decompress` makes such a copy)"
    )]
    UnsupportedCompression {
        /// The file.
        path: PathBuf,
        /// The chunk's `compression` field, e.g. `bz2` or `lz4`.
        compression: String,
        /// Where the chunk record starts.
        offset: u64,
    },
    /// A topic the caller asked for is not in the bag, or carries another message type.
    #[error("{path} has no {message_type} topic '{topic}' (it has: {available})")]
    TopicNotFound {
        /// The file.
        path: PathBuf,
        /// The topic asked for.
        topic: String,
        /// The message type it should carry.
        message_type: &'static str,
        /// The topics the bag has, with their types.
        available: String,
    },
    /// The recording was read without error but holds no laser scan.
    #[error("{path} holds no laser scans ({detail})")]
    NoScans {
        /// The file.
        path: PathBuf,
        /// What it held instead.
        detail: String,
    },
}

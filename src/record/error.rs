//! Why a recording could not be written or read back.

use std::path::PathBuf;

/// What went wrong decoding one recorded message.
#[derive(Debug, thiserror::Error)]
pub enum DecodeError {
    #[error("truncated varint")]
    TruncatedVarint,
    #[error("varint longer than 10 bytes")]
    LongVarint,
    #[error("truncated field")]
    TruncatedField,
    /// A protobuf wire type smiarc never writes (in message `message`).
    #[error("{message}: wire type {wire} not used by smiarc")]
    WireType { message: &'static str, wire: u8 },
    /// A JSON-encoded message that is not JSON.
    #[error("{0}")]
    Json(#[from] serde_json::Error),
    /// A channel's message encoding that smiarc does not write.
    #[error("message encoding `{0}` is not one smiarc writes")]
    Encoding(String),
    /// A telemetry array field of the wrong length.
    #[error("telemetry `{name}` does not have {n} entries")]
    Length { name: String, n: usize },
}

/// Why a recording failed.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// A file could not be created.
    #[error("cannot create {}: {source}", path.display())]
    Create { path: PathBuf, source: std::io::Error },
    /// A recording could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Read { path: PathBuf, source: std::io::Error },
    /// The mcap library refused a write or a read of `path`.
    #[error("{}: {source}", path.display())]
    Mcap { path: PathBuf, source: mcap::McapError },
    /// A message of `path` could not be decoded.
    #[error("{}: {source}", path.display())]
    Decode { path: PathBuf, source: DecodeError },
    /// `trace.csv` could not be written.
    #[error("cannot write trace.csv: {0}")]
    Csv(std::io::Error),
    /// The recorder thread could not be started.
    #[error("cannot start the recorder thread: {0}")]
    Thread(std::io::Error),
    /// The recorder thread ended before the loop did (without an error of its own).
    #[error("the recorder thread ended")]
    ThreadEnded,
    #[error("the recorder thread panicked")]
    ThreadPanicked,
    /// A period or the finish after the recorder was closed.
    #[error("the recorder was already closed")]
    Closed,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_name_the_file() {
        let e = RecordError::Decode {
            path: "runs/x/run.mcap".into(),
            source: DecodeError::Length { name: "xbar".into(), n: 2 },
        };
        assert_eq!(e.to_string(), "runs/x/run.mcap: telemetry `xbar` does not have 2 entries");
        let e = RecordError::Csv(std::io::Error::other("disk full"));
        assert_eq!(e.to_string(), "cannot write trace.csv: disk full");
    }
}

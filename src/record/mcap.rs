//! `run.mcap`: the channels of a run, written with the `mcap` crate: zstd-compressed
//! chunks, message indexes and the summary section (statistics, chunk indexes, schema and
//! channel records), so readers can seek and list channels without a full scan.

use super::encode::Encoding;
use super::error::RecordError;
use super::schema::{Event, Recorded};
use mcap::records::MessageHeader;
use smiarc_contract::messages::{Bounds, Command, PlantSample, ProcessStatus, Telemetry};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::Path;

/// The file name in a run folder.
pub const FILE: &str = "run.mcap";

/// zstd level of the chunks: 1 (fastest; the measurements in docs/recording.md).
const ZSTD_LEVEL: u32 = 1;

/// Uncompressed chunk size: 4 MiB (fewer, larger chunks compress better).
const CHUNK_BYTES: u64 = 4 << 20;

/// The channels a recording may hold.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Channel {
    Sample,
    Command,
    Telemetry,
    Bounds,
    Status,
    Events,
}

impl Channel {
    pub const ALL: [Channel; 6] =
        [Channel::Sample, Channel::Command, Channel::Telemetry, Channel::Bounds, Channel::Status, Channel::Events];

    pub fn topic(self) -> &'static str {
        self.meta().0
    }

    /// The schema's name (`smiarc.PlantSample`, …).
    pub fn schema_name(self) -> &'static str {
        self.meta().1
    }

    fn meta(self) -> (&'static str, &'static str) {
        match self {
            Channel::Sample => (PlantSample::TOPIC, PlantSample::NAME),
            Channel::Command => (Command::TOPIC, Command::NAME),
            Channel::Telemetry => (Telemetry::TOPIC, Telemetry::NAME),
            Channel::Bounds => (Bounds::TOPIC, Bounds::NAME),
            Channel::Status => (ProcessStatus::TOPIC, ProcessStatus::NAME),
            Channel::Events => (Event::TOPIC, Event::NAME),
        }
    }

    /// The schema record's data in encoding `enc`.
    pub fn schema(self, enc: Encoding) -> Vec<u8> {
        match self {
            Channel::Sample => enc.schema::<PlantSample>(),
            Channel::Command => enc.schema::<Command>(),
            Channel::Telemetry => enc.schema::<Telemetry>(),
            Channel::Bounds => enc.schema::<Bounds>(),
            Channel::Status => enc.schema::<ProcessStatus>(),
            Channel::Events => enc.schema::<Event>(),
        }
    }
}

/// An open `run.mcap`.
pub struct McapOut {
    w: mcap::Writer<BufWriter<File>>,
    enc: Encoding,
    ids: BTreeMap<Channel, (u16, u32)>,
    buf: Vec<u8>,
}

impl McapOut {
    /// Creates `dir/run.mcap` with the given channels (their schemas and channel records
    /// are written first, and repeated in the summary section).
    pub fn create(
        dir: &Path,
        enc: Encoding,
        channels: &[Channel],
        meta: BTreeMap<String, String>,
    ) -> Result<Self, RecordError> {
        let path = dir.join(FILE);
        let err = |source| RecordError::Mcap { path: path.clone(), source };
        let f = File::create(&path).map_err(|source| RecordError::Create { path: path.clone(), source })?;
        let mut w = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_level(ZSTD_LEVEL)
            .compression_threads(0)
            .chunk_size(Some(CHUNK_BYTES))
            .profile("")
            .create(BufWriter::with_capacity(1 << 20, f))
            .map_err(err)?;
        let (msg_enc, schema_enc) = enc.names();
        let mut ids = BTreeMap::new();
        for c in channels {
            let (topic, name) = c.meta();
            let schema = w.add_schema(name, schema_enc, &c.schema(enc)).map_err(err)?;
            let id = w.add_channel(schema, topic, msg_enc, &BTreeMap::new()).map_err(err)?;
            ids.insert(*c, (id, 0));
        }
        w.write_metadata(&mcap::records::Metadata { name: "smiarc".into(), metadata: meta }).map_err(err)?;
        Ok(McapOut { w, enc, ids, buf: Vec::with_capacity(4096) })
    }

    /// Writes `m` on channel `c` (ignored if the recording has no such channel).
    /// `log_ns`: the message's own time (plant time for per-period messages); `publish_ns`:
    /// its header stamp.
    pub fn write<T: Recorded>(&mut self, c: Channel, m: &T, log_ns: u64, publish_ns: u64) -> Result<(), RecordError> {
        let Some((id, seq)) = self.ids.get_mut(&c) else {
            return Ok(());
        };
        *seq += 1;
        let header = MessageHeader { channel_id: *id, sequence: *seq, log_time: log_ns, publish_time: publish_ns };
        self.enc.encode(m, &mut self.buf);
        self.w.write_to_known_channel(&header, &self.buf).map_err(mcap_error)
    }

    /// Writes the summary section and closes the file.
    pub fn finish(mut self) -> Result<(), RecordError> {
        use std::io::Write as _;
        self.w.finish().map_err(mcap_error)?;
        self.w.into_inner().flush().map_err(|e| mcap_error(e.into()))
    }
}

/// A write to `run.mcap` failed (the message names the file, not its folder).
fn mcap_error(source: mcap::McapError) -> RecordError {
    RecordError::Mcap { path: FILE.into(), source }
}

//! The MCAP log: zstd chunks, message and chunk indexes, statistics and the summary
//! section (the `mcap` crate's defaults, kept on), JSON messages with JSON Schemas.
//!
//! | topic | schema | content |
//! |---|---|---|
//! | `/tank` | `vlm.Tank` | tank pressure and propellant |
//! | `/thruster/0..3` | `vlm.Thruster` | thrust, mass flows, chamber pressure and temperature, heater |
//! | `/valve/0..3` | `vlm.Valve` | voltage, duty, current, plunger position and velocity, liquid flow |
//! | `/attitude` | `vlm.Attitude` | quaternion, rate, Euler angles, commanded attitude, error |
//! | `/control` | `vlm.Control` | torque command, per-thruster thrust commands |
//! | `/totals` | `vlm.Totals` | total thrust, impulse, propellant expelled, mean Isp |
//! | `/tf` | `foxglove.FrameTransform` | `inertial` -> `body`, the body-to-inertial quaternion |
//! | `/log` | `foxglove.Log` | scenario start, command changes, warnings, failure |
//!
//! Floats are rounded to 12 significant digits ([`messages::payloads::SIGNIFICANT_DIGITS`]).
//!
//! Chunks: the log ends a chunk itself once it holds [`CHUNK_BYTES`] of message records
//! (the `mcap` crate's own target size, whose automatic chunking is turned off) and flushes
//! the file there, so that every completed chunk has reached the operating system (not
//! necessarily the disk: `finish` syncs the file, a chunk does not). A run
//! killed outright (SIGKILL, an abort) leaves its temporary file readable by a streaming
//! reader up to the last completed chunk (`mcap recover`, or the Python package's
//! `StreamReader`); only the chunk being filled is lost.
//!
//! Time: `log_time = publish_time` = simulated time in ns from 0, from the core's integer
//! tick (`Sample::time_ns`); each channel has its own sequence counter from 0.
//! Metadata `vlm.run` (start: wall-clock time, software version, ...) comes first and
//! `vlm.summary` (the run summary) last; the scenario as run is the attachment
//! `scenario.json`.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Seek, Write};

use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, Compression, McapError, WriteOptions, Writer};
use serde::Serialize;
use vlm_core::system::Sample;

use crate::messages::layout::topics;
use crate::messages::{self, FrameTransform, Level, LogMsg, SchemaDef, Stamped};

/// Message encoding of every channel.
const MESSAGE_ENCODING: &str = "json";
/// Schema encoding of every schema.
const SCHEMA_ENCODING: &str = "jsonschema";
/// Name of the attachment holding the scenario.
pub const SCENARIO_ATTACHMENT: &str = "scenario.json";
/// Name of the metadata record written first.
pub const START_METADATA: &str = "vlm.run";
/// Name of the metadata record written last.
pub const SUMMARY_METADATA: &str = "vlm.summary";
/// Uncompressed size of message records after which the open chunk is finished and the
/// file flushed: the `mcap` crate's default chunk size, 1 MiB.
pub const CHUNK_BYTES: u64 = WriteOptions::DEFAULT_CHUNK_SIZE;
/// Bytes of a message record besides its data: opcode and length (1 + 8), channel id,
/// sequence, log and publish time (2 + 4 + 8 + 8).
const MESSAGE_RECORD_OVERHEAD: u64 = 31;

/// An error while writing the log, as text (the `mcap` crate's I/O error hides its cause).
pub fn describe(e: &McapError) -> String {
    match e {
        McapError::Io(io) => io.to_string(),
        other => other.to_string(),
    }
}

#[derive(Debug, Clone, Copy)]
struct Channel {
    id: u16,
    sequence: u32,
    last_ns: u64,
}

#[derive(Debug, Clone)]
struct Channels {
    tank: Channel,
    thruster: Vec<Channel>,
    valve: Vec<Channel>,
    attitude: Channel,
    control: Channel,
    totals: Channel,
    tf: Channel,
    log: Channel,
}

/// The `mcap` writer and the size of the chunk it has open.
struct Chunked<W: Write + Seek> {
    writer: Writer<W>,
    /// Uncompressed bytes of the message records in the open chunk.
    open_bytes: u64,
}

impl<W: Write + Seek> Chunked<W> {
    /// Writes one message; finishes the chunk and flushes the writer once the chunk holds
    /// [`CHUNK_BYTES`].
    fn message(&mut self, header: &MessageHeader, data: &[u8]) -> Result<(), McapError> {
        self.writer.write_to_known_channel(header, data)?;
        self.open_bytes += MESSAGE_RECORD_OVERHEAD + data.len() as u64;
        if self.open_bytes >= CHUNK_BYTES {
            // `Writer::flush` finishes the chunk (header, message indexes) and flushes the
            // `BufWriter` into the file.
            self.writer.flush()?;
            self.open_bytes = 0;
        }
        Ok(())
    }
}

/// An open log, in a file (the default) or any seekable writer.
pub struct McapLog<W: Write + Seek = BufWriter<File>> {
    writer: Chunked<W>,
    channels: Channels,
    buf: Vec<u8>,
    /// The scenario file, for `/log`'s `file` field.
    source: String,
}

/// What goes into the log before the first message.
#[derive(Debug, Clone)]
pub struct LogStart<'a> {
    /// The `vlm.run` metadata.
    pub metadata: BTreeMap<String, String>,
    /// The scenario as run, defaults filled in (`Scenario::to_json`).
    pub scenario_json: &'a str,
    /// Wall-clock start, ns since the Unix epoch (the attachment's create time).
    pub start_unix_ns: u64,
    /// The scenario file as given, or the built-in scenario's name.
    pub source: &'a str,
    /// Each thruster's position (m) and direction of its force on the body, body axes:
    /// a topic pair per thruster, and its frame on `/tf`.
    pub thrusters: Vec<([f64; 3], [f64; 3])>,
}

fn add_schema<W: Write + Seek>(w: &mut Writer<W>, def: &SchemaDef) -> Result<u16, McapError> {
    let text = serde_json::to_vec_pretty(&def.schema).map_err(std::io::Error::from)?;
    w.add_schema(def.name, SCHEMA_ENCODING, &text)
}

fn add_channel<W: Write + Seek>(w: &mut Writer<W>, schema: u16, topic: &str) -> Result<Channel, McapError> {
    let id = w.add_channel(schema, topic, MESSAGE_ENCODING, &BTreeMap::new())?;
    Ok(Channel { id, sequence: 0, last_ns: 0 })
}

fn put<T: Serialize, W: Write + Seek>(
    w: &mut Chunked<W>,
    buf: &mut Vec<u8>,
    ch: &mut Channel,
    time_ns: u64,
    msg: &T,
) -> Result<(), McapError> {
    buf.clear();
    serde_json::to_writer(&mut *buf, msg).map_err(std::io::Error::from)?;
    // Per-channel log times never decrease (they cannot, from the core's tick; kept safe).
    let t = time_ns.max(ch.last_ns);
    w.message(
        &MessageHeader { channel_id: ch.id, sequence: ch.sequence, log_time: t, publish_time: t },
        buf,
    )?;
    ch.sequence = ch.sequence.wrapping_add(1);
    ch.last_ns = t;
    Ok(())
}

impl McapLog {
    /// Starts a log in `file` (through a 1 MiB buffer): header, `vlm.run` metadata, the
    /// scenario attachment, the schemas and channels.
    ///
    /// # Errors
    ///
    /// An I/O error.
    pub fn create(file: File, start: &LogStart<'_>) -> Result<Self, McapError> {
        Self::with_writer(BufWriter::with_capacity(1 << 20, file), start)
    }

    /// Writes the `vlm.summary` metadata, the summary section and the footer, and flushes
    /// the file to disk.
    ///
    /// # Errors
    ///
    /// An I/O error.
    pub fn finish(mut self, summary: BTreeMap<String, String>) -> Result<(), McapError> {
        let w = &mut self.writer.writer;
        w.write_metadata(&Metadata { name: SUMMARY_METADATA.to_owned(), metadata: summary })?;
        w.finish()?;
        let file = self.writer.writer.into_inner().into_inner().map_err(|e| McapError::Io(e.into_error()))?;
        file.sync_all()?;
        Ok(())
    }
}

impl<W: Write + Seek> McapLog<W> {
    /// Starts a log in `out` ([`McapLog::create`] for files).
    ///
    /// # Errors
    ///
    /// An I/O error.
    pub fn with_writer(out: W, start: &LogStart<'_>) -> Result<Self, McapError> {
        // Chunks are ended by `Chunked::message`, which flushes there (see the module notes).
        let mut w = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .profile("")
            .chunk_size(None)
            .create(out)?;
        w.write_metadata(&Metadata { name: START_METADATA.to_owned(), metadata: start.metadata.clone() })?;
        w.attach(&Attachment {
            log_time: 0,
            create_time: start.start_unix_ns,
            name: SCENARIO_ATTACHMENT.to_owned(),
            media_type: "application/json".to_owned(),
            data: Cow::Borrowed(start.scenario_json.as_bytes()),
        })?;
        let tank = add_schema(&mut w, &messages::tank_schema())?;
        let thruster = add_schema(&mut w, &messages::thruster_schema())?;
        let valve = add_schema(&mut w, &messages::valve_schema())?;
        let attitude = add_schema(&mut w, &messages::attitude_schema())?;
        let control = add_schema(&mut w, &messages::control_schema(start.thrusters.len()))?;
        let totals = add_schema(&mut w, &messages::totals_schema())?;
        let tf = add_schema(&mut w, &messages::tf_schema())?;
        let log = add_schema(&mut w, &messages::log_schema_def())?;
        let n = start.thrusters.len();
        let mut thruster_ch = Vec::with_capacity(n);
        let mut valve_ch = Vec::with_capacity(n);
        for c in 0..n {
            thruster_ch.push(add_channel(&mut w, thruster, &topics::thruster(c))?);
        }
        for c in 0..n {
            valve_ch.push(add_channel(&mut w, valve, &topics::valve(c))?);
        }
        let mut channels = Channels {
            tank: add_channel(&mut w, tank, topics::TANK)?,
            thruster: thruster_ch,
            valve: valve_ch,
            attitude: add_channel(&mut w, attitude, topics::ATTITUDE)?,
            control: add_channel(&mut w, control, topics::CONTROL)?,
            totals: add_channel(&mut w, totals, topics::TOTALS)?,
            tf: add_channel(&mut w, tf, topics::TF)?,
            log: add_channel(&mut w, log, topics::LOG)?,
        };
        let mut writer = Chunked { writer: w, open_bytes: 0 };
        let mut buf = Vec::with_capacity(1024);
        // The layout: each thruster's frame in the body frame, once at t = 0 (it is fixed).
        for (c, (p, e)) in start.thrusters.iter().enumerate() {
            put(&mut writer, &mut buf, &mut channels.tf, 0, &FrameTransform::thruster(0, c, *p, *e))?;
        }
        Ok(Self { writer, channels, buf, source: start.source.to_owned() })
    }

    /// Writes every topic but the valves for one sample.
    ///
    /// # Errors
    ///
    /// An I/O error.
    pub fn write_state(&mut self, s: &Sample) -> Result<(), McapError> {
        let (w, b, ch) = (&mut self.writer, &mut self.buf, &mut self.channels);
        let (t, time_s) = (s.time_ns, s.time_s);
        put(w, b, &mut ch.tank, t, &Stamped { time_s, part: &s.tank })?;
        for (c, sample) in s.channels().iter().enumerate().take(ch.thruster.len()) {
            put(w, b, &mut ch.thruster[c], t, &Stamped { time_s, part: &sample.thruster })?;
        }
        put(w, b, &mut ch.attitude, t, &Stamped { time_s, part: &s.attitude })?;
        put(w, b, &mut ch.control, t, &messages::control(s))?;
        put(w, b, &mut ch.totals, t, &Stamped { time_s, part: &s.totals })?;
        put(w, b, &mut ch.tf, t, &FrameTransform::new(t, s.attitude.quaternion))
    }

    /// Writes the valve topics for one sample.
    ///
    /// # Errors
    ///
    /// An I/O error.
    pub fn write_valves(&mut self, s: &Sample) -> Result<(), McapError> {
        let (w, b, ch) = (&mut self.writer, &mut self.buf, &mut self.channels);
        for (c, sample) in s.channels().iter().enumerate().take(ch.valve.len()) {
            put(w, b, &mut ch.valve[c], s.time_ns, &Stamped { time_s: s.time_s, part: &sample.valve })?;
        }
        Ok(())
    }

    /// Writes an event on `/log` at simulated time `time_ns`.
    ///
    /// # Errors
    ///
    /// An I/O error.
    pub fn log(&mut self, time_ns: u64, level: Level, name: &str, message: &str) -> Result<(), McapError> {
        let msg = LogMsg {
            timestamp: messages::Time::from_ns(time_ns.max(self.channels.log.last_ns)),
            level: level as u8,
            message,
            name,
            file: &self.source,
            line: 0,
        };
        put(&mut self.writer, &mut self.buf, &mut self.channels.log, time_ns, &msg)
    }
}

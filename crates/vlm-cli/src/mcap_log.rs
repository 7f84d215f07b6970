//! The MCAP log: zstd chunks, message and chunk indexes, statistics and the summary
//! section (the `mcap` crate's defaults, kept on), in one of two message encodings
//! ([`Encoding`]).
//!
//! **Protobuf** (the default), with each schema a `FileDescriptorSet`
//! ([`messages::protobuf`]):
//!
//! | topic | schema | content |
//! |---|---|---|
//! | `/state` | `vlm.State` | one sample: `tank`, `thrusters[c]` (thrust, mass flows, chamber, heater), `attitude` (with the torque command), `totals`, `valves[c]` (voltage, duty, current, plunger, liquid flow) |
//! | `/valves` | `vlm.Valves` | with `--pwm-detail` only: `valves[c]` at every PWM period start and edge |
//! | `/tf` | `foxglove.FrameTransform` | `inertial` -> `body`, the body-to-inertial quaternion |
//! | `/log` | `foxglove.Log` | scenario start, command changes, warnings, failure |
//!
//! The `vlm.*` numbers are `float` or `double` ([`Precision`]); time is always a `double`.
//!
//! **JSON** (`--log-encoding json`), with JSON Schemas, one topic per part and thruster:
//!
//! | topic | schema | content |
//! |---|---|---|
//! | `/tank` | `vlm.Tank` | tank pressure and propellant |
//! | `/thruster/0..3` | `vlm.Thruster` | thrust, mass flows, chamber pressure and temperature, heater |
//! | `/valve/0..3` | `vlm.Valve` | voltage, duty, current, plunger position and velocity, liquid flow |
//! | `/attitude` | `vlm.Attitude` | quaternion, rate, Euler angles, commanded attitude, error |
//! | `/control` | `vlm.Control` | torque command, per-thruster thrust commands |
//! | `/totals` | `vlm.Totals` | total thrust, impulse, propellant expelled, mean Isp |
//! | `/tf`, `/log` | as above, in JSON | |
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
//! Metadata `vlm.run` (start: wall-clock time, software version, encoding, ...) comes first
//! and `vlm.summary` (the run summary) last; the scenario as run is the attachment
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
use crate::messages::protobuf::{self, Precision};
use crate::messages::{self, FrameTransform, Level, LogMsg, SchemaDef, Stamped};

/// How the log's messages are encoded (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Encoding {
    /// Protobuf (the default): one `/state` message a sample (and `/valves` with the valve
    /// detail), the numbers in the given precision.
    Protobuf(Precision),
    /// JSON with JSON Schemas: a message per sample part and thruster.
    Json,
}

impl Encoding {
    /// The MCAP message encoding of every channel.
    const fn message_encoding(self) -> &'static str {
        match self {
            Self::Protobuf(_) => "protobuf",
            Self::Json => "json",
        }
    }

    /// The MCAP schema encoding of every schema.
    const fn schema_encoding(self) -> &'static str {
        match self {
            Self::Protobuf(_) => "protobuf",
            Self::Json => "jsonschema",
        }
    }

    /// In words, for the `vlm.run` metadata.
    pub fn describe(self) -> &'static str {
        match self {
            Self::Protobuf(Precision::Single) => "protobuf, vlm.* numbers as float",
            Self::Protobuf(Precision::Double) => "protobuf, vlm.* numbers as double",
            Self::Json => "json, numbers to 12 significant digits",
        }
    }
}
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

/// The channels of the samples, by encoding (module docs).
#[derive(Debug, Clone)]
enum SampleChannels {
    Protobuf {
        state: Channel,
        /// `/valves`, with the valve detail only.
        valves: Option<Channel>,
        precision: Precision,
        /// The numbers of one sample part, reused.
        scratch: Vec<f64>,
    },
    Json {
        tank: Channel,
        thruster: Vec<Channel>,
        valve: Vec<Channel>,
        attitude: Channel,
        control: Channel,
        totals: Channel,
    },
}

#[derive(Debug, Clone)]
struct Channels {
    samples: SampleChannels,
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
    encoding: Encoding,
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
    /// its frame on `/tf` (and, in JSON, a topic pair per thruster).
    pub thrusters: Vec<([f64; 3], [f64; 3])>,
    /// The message encoding.
    pub encoding: Encoding,
    /// The valves are logged at every PWM period start and edge as well (`--pwm-detail`):
    /// samples come with `state` false in between (a `/valves` topic in protobuf).
    pub valve_detail: bool,
}

fn add_json_schema<W: Write + Seek>(w: &mut Writer<W>, def: &SchemaDef) -> Result<u16, McapError> {
    let text = serde_json::to_vec_pretty(&def.schema).map_err(std::io::Error::from)?;
    w.add_schema(def.name, Encoding::Json.schema_encoding(), &text)
}

fn add_channel<W: Write + Seek>(
    w: &mut Writer<W>,
    encoding: Encoding,
    schema: u16,
    topic: &str,
) -> Result<Channel, McapError> {
    let id = w.add_channel(schema, topic, encoding.message_encoding(), &BTreeMap::new())?;
    Ok(Channel { id, sequence: 0, last_ns: 0 })
}

/// Writes `data`, one message on `ch` at `time_ns`.
fn put_bytes<W: Write + Seek>(
    w: &mut Chunked<W>,
    ch: &mut Channel,
    time_ns: u64,
    data: &[u8],
) -> Result<(), McapError> {
    // Per-channel log times never decrease (they cannot, from the core's tick; kept safe).
    let t = time_ns.max(ch.last_ns);
    w.message(
        &MessageHeader { channel_id: ch.id, sequence: ch.sequence, log_time: t, publish_time: t },
        data,
    )?;
    ch.sequence = ch.sequence.wrapping_add(1);
    ch.last_ns = t;
    Ok(())
}

/// Writes `msg` as JSON, one message on `ch` at `time_ns`.
fn put<T: Serialize, W: Write + Seek>(
    w: &mut Chunked<W>,
    buf: &mut Vec<u8>,
    ch: &mut Channel,
    time_ns: u64,
    msg: &T,
) -> Result<(), McapError> {
    buf.clear();
    serde_json::to_writer(&mut *buf, msg).map_err(std::io::Error::from)?;
    put_bytes(w, ch, time_ns, buf)
}

/// Writes a `/tf` transform in the log's encoding.
fn put_tf<W: Write + Seek>(
    w: &mut Chunked<W>,
    buf: &mut Vec<u8>,
    ch: &mut Channel,
    encoding: Encoding,
    time_ns: u64,
    tf: &FrameTransform,
) -> Result<(), McapError> {
    match encoding {
        Encoding::Json => put(w, buf, ch, time_ns, tf),
        Encoding::Protobuf(_) => {
            protobuf::frame_transform(buf, tf);
            put_bytes(w, ch, time_ns, buf)
        }
    }
}

/// The schemas and channels of `encoding`.
fn add_channels<W: Write + Seek>(
    w: &mut Writer<W>,
    encoding: Encoding,
    n: usize,
    valve_detail: bool,
) -> Result<Channels, McapError> {
    match encoding {
        Encoding::Protobuf(precision) => {
            let pb = encoding.schema_encoding();
            let vlm = protobuf::vlm_schema(precision);
            let state = w.add_schema("vlm.State", pb, &vlm)?;
            let tf = w.add_schema("foxglove.FrameTransform", pb, &protobuf::frame_transform_schema())?;
            let log = w.add_schema("foxglove.Log", pb, &protobuf::log_schema())?;
            Ok(Channels {
                samples: SampleChannels::Protobuf {
                    state: add_channel(w, encoding, state, topics::STATE)?,
                    valves: if valve_detail {
                        let valves = w.add_schema("vlm.Valves", pb, &vlm)?;
                        Some(add_channel(w, encoding, valves, topics::VALVES)?)
                    } else {
                        None
                    },
                    precision,
                    scratch: Vec::with_capacity(64),
                },
                tf: add_channel(w, encoding, tf, topics::TF)?,
                log: add_channel(w, encoding, log, topics::LOG)?,
            })
        }
        Encoding::Json => {
            let tank = add_json_schema(w, &messages::tank_schema())?;
            let thruster = add_json_schema(w, &messages::thruster_schema())?;
            let valve = add_json_schema(w, &messages::valve_schema())?;
            let attitude = add_json_schema(w, &messages::attitude_schema())?;
            let control = add_json_schema(w, &messages::control_schema(n))?;
            let totals = add_json_schema(w, &messages::totals_schema())?;
            let tf = add_json_schema(w, &messages::tf_schema())?;
            let log = add_json_schema(w, &messages::log_schema_def())?;
            let mut thruster_ch = Vec::with_capacity(n);
            let mut valve_ch = Vec::with_capacity(n);
            for c in 0..n {
                thruster_ch.push(add_channel(w, encoding, thruster, &topics::thruster(c))?);
            }
            for c in 0..n {
                valve_ch.push(add_channel(w, encoding, valve, &topics::valve(c))?);
            }
            Ok(Channels {
                samples: SampleChannels::Json {
                    tank: add_channel(w, encoding, tank, topics::TANK)?,
                    thruster: thruster_ch,
                    valve: valve_ch,
                    attitude: add_channel(w, encoding, attitude, topics::ATTITUDE)?,
                    control: add_channel(w, encoding, control, topics::CONTROL)?,
                    totals: add_channel(w, encoding, totals, topics::TOTALS)?,
                },
                tf: add_channel(w, encoding, tf, topics::TF)?,
                log: add_channel(w, encoding, log, topics::LOG)?,
            })
        }
    }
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
        // zstd compresses on the writer's own thread: the crate's default, a worker per
        // physical CPU, adds threads that contend with the simulation for two cores and
        // copies every chunk between them (the paper run with `--fast` and its log: 1.03-1.10 s
        // with the workers, 0.75-0.88 s without; docs/performance.md).
        let mut w = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .compression_threads(0)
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
        let mut channels = add_channels(&mut w, start.encoding, start.thrusters.len(), start.valve_detail)?;
        let mut writer = Chunked { writer: w, open_bytes: 0 };
        let mut buf = Vec::with_capacity(1024);
        // The layout: each thruster's frame in the body frame, once at t = 0 (it is fixed).
        for (c, (p, e)) in start.thrusters.iter().enumerate() {
            let tf = FrameTransform::thruster(0, c, *p, *e);
            put_tf(&mut writer, &mut buf, &mut channels.tf, start.encoding, 0, &tf)?;
        }
        Ok(Self { writer, channels, buf, source: start.source.to_owned(), encoding: start.encoding })
    }

    /// Writes one sample: every topic with `state` (a sample at the state rate), else the
    /// valves only (a sample of the valve detail, [`LogStart::valve_detail`]).
    ///
    /// # Errors
    ///
    /// An I/O error.
    pub fn write_sample(&mut self, s: &Sample, state: bool) -> Result<(), McapError> {
        let (w, b, ch) = (&mut self.writer, &mut self.buf, &mut self.channels);
        let (t, time_s) = (s.time_ns, s.time_s);
        match &mut ch.samples {
            SampleChannels::Protobuf { state: state_ch, valves, precision, scratch } => {
                if state {
                    protobuf::state(b, s, *precision, scratch);
                    put_bytes(w, state_ch, t, b)?;
                }
                if let Some(valves) = valves {
                    protobuf::valves(b, s, *precision, scratch);
                    put_bytes(w, valves, t, b)?;
                }
            }
            SampleChannels::Json { tank, thruster, valve, attitude, control, totals } => {
                if state {
                    put(w, b, tank, t, &Stamped { time_s, part: &s.tank })?;
                    for (ch, sample) in thruster.iter_mut().zip(s.channels()) {
                        put(w, b, ch, t, &Stamped { time_s, part: &sample.thruster })?;
                    }
                    put(w, b, attitude, t, &Stamped { time_s, part: &s.attitude })?;
                    put(w, b, control, t, &messages::control(s))?;
                    put(w, b, totals, t, &Stamped { time_s, part: &s.totals })?;
                }
                for (ch, sample) in valve.iter_mut().zip(s.channels()) {
                    put(w, b, ch, t, &Stamped { time_s, part: &sample.valve })?;
                }
            }
        }
        if state {
            put_tf(w, b, &mut ch.tf, self.encoding, t, &FrameTransform::new(t, s.attitude.quaternion))?;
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
        match self.encoding {
            Encoding::Json => put(&mut self.writer, &mut self.buf, &mut self.channels.log, time_ns, &msg),
            Encoding::Protobuf(_) => {
                protobuf::log(&mut self.buf, &msg);
                put_bytes(&mut self.writer, &mut self.channels.log, time_ns, &self.buf)
            }
        }
    }
}

//! `vlm run`: one scenario, a progress bar, the summary, the MCAP log (its file's life from
//! start to rename is [`crate::run_log`]'s, shared with the Python package's stepped runs).

use std::io::{self, IsTerminal, Write};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::time::Instant;

use mcap::McapError;
use vlm_core::scenario::{Decimation, RecorderParams, Scenario};
use vlm_core::system::{CheckedScenario, Observer, RunSummary, Sample, Simulation, SimulationError};

use crate::error::{CliError, InputError};
use crate::input;
use crate::mcap_log::{self, McapLog};
use crate::messages::Level;
use crate::progress::Progress;
use crate::report;
use crate::run_log::{self, LogSettings, Outcome, RunLog, ns};

/// Options of `vlm run`.
#[derive(Debug, Clone, Default)]
#[allow(clippy::struct_excessive_bools, reason = "command-line flags")]
pub struct RunOptions {
    /// Scenario file; `None`: the built-in paper scenario.
    pub file: Option<PathBuf>,
    /// Log path; `None`: `out/<scenario name>.mcap`.
    pub output: Option<PathBuf>,
    /// Write no log.
    pub no_log: bool,
    /// Rate of the state topics, Hz (overrides `recorder.rate_hz`).
    pub log_rate_hz: Option<f64>,
    /// Log the valves at every PWM period and edge.
    pub pwm_detail: bool,
    /// The JSON encoding instead of protobuf.
    pub log_json: bool,
    /// The protobuf log's precision.
    pub log_precision: crate::run_log::PrecisionChoice,
    /// Fast stepping (`integrator.stepping = "fast"`).
    pub fast: bool,
    /// Print the summary as one JSON object.
    pub json: bool,
    /// No progress bar, no notes on stderr.
    pub quiet: bool,
}

/// What the simulation thread hands the log writer.
#[allow(
    clippy::large_enum_variant,
    reason = "nearly every item is a sample: boxing would allocate per sample"
)]
enum LogItem {
    /// A sample; with `state`, the state topics are written too (else only the valves).
    Sample { sample: Sample, state: bool },
    /// A scenario event (a command taking effect).
    Event { time_ns: u64, message: String },
}

/// Items in one batch handed to the log writer: the writer thread is woken once a batch, not
/// once a sample (a wake-up costs the simulation's thread a system call, about as much as
/// the writing of the sample costs the writer).
const LOG_BATCH: usize = 32;

/// Batches in the queue between the simulation and the log writer: with [`LOG_BATCH`], 256
/// samples (about 1.3 MB), so that memory stays fixed (a simulation faster than the writer
/// waits for it) while the writer's bursts (zstd chunks) do not stall the simulation. The
/// writer hands each emptied batch back for reuse, so that after the first few no batch is
/// allocated.
const LOG_QUEUE: usize = 8;

/// A batch of items, in the order the simulation produced them.
type Batch = Vec<LogItem>;

/// The log writer thread: encodes, compresses and writes what the simulation sends, so that
/// with a second core the log costs the simulation next to nothing, and hands each batch
/// back emptied. Returns the first write error, after which it stops reading (the
/// simulation sees `failed` and stops).
fn write_log_items<W: Write + io::Seek>(
    log: &mut McapLog<W>,
    batches: &Receiver<Batch>,
    emptied: &SyncSender<Batch>,
    failed: &AtomicBool,
) -> Option<McapError> {
    for mut batch in batches {
        for item in &batch {
            let r = match item {
                LogItem::Sample { sample, state } => log.write_sample(sample, *state),
                LogItem::Event { time_ns, message } => log.log(*time_ns, Level::Info, "scenario", message),
            };
            if let Err(e) = r {
                failed.store(true, Ordering::SeqCst);
                return Some(e);
            }
        }
        batch.clear();
        // The simulation may have ended (its receiver gone) or hold enough batches.
        let _ = emptied.try_send(batch);
    }
    None
}

/// The simulation's end of the queue to the log writer: the batch being filled and the
/// emptied ones coming back.
struct LogQueue {
    batches: SyncSender<Batch>,
    emptied: Receiver<Batch>,
    filling: Batch,
}

impl LogQueue {
    /// Adds an item; hands the batch to the writer once it is full. False once the writer
    /// has stopped (on an error, which it has said through `log_failed`; the run stops at
    /// the next period).
    fn push(&mut self, item: LogItem) -> bool {
        self.filling.push(item);
        self.filling.len() < LOG_BATCH || self.flush()
    }

    /// Hands the batch being filled to the writer; false once the writer has stopped.
    fn flush(&mut self) -> bool {
        if self.filling.is_empty() {
            return true;
        }
        let next = self.emptied.try_recv().unwrap_or_else(|_| Vec::with_capacity(LOG_BATCH));
        self.batches.send(std::mem::replace(&mut self.filling, next)).is_ok()
    }
}

impl Drop for LogQueue {
    /// Sends what is left; dropping the sender then closes the queue, and the writer drains
    /// it and ends.
    fn drop(&mut self) {
        let _ = self.flush();
    }
}

/// The two ends of a new queue: the simulation's, and the writer's (batches in, emptied
/// batches back).
fn log_queue() -> (LogQueue, Receiver<Batch>, SyncSender<Batch>) {
    let (batches, rx) = sync_channel(LOG_QUEUE);
    let (back, emptied) = sync_channel(LOG_QUEUE + 2);
    (LogQueue { batches, emptied, filling: Vec::with_capacity(LOG_BATCH) }, rx, back)
}

/// The observer of a run: hands samples and events to the log writer, draws the progress
/// bar, stops on SIGINT or a write error.
struct RunObserver<'a> {
    log: Option<LogQueue>,
    log_failed: &'a AtomicBool,
    progress: Option<Progress>,
    interrupt: &'a AtomicBool,
    /// PWM periods started (`keep_going` calls).
    periods: u64,
    /// The next sample is the one at the start of a period (not at an edge).
    boundary_pending: bool,
    /// With `--pwm-detail`: the state topics are written every this many periods.
    state_every: Option<u64>,
    duration_s: f64,
    f_pwm_hz: f64,
}

impl RunObserver<'_> {
    /// Queues an item for the writer.
    fn send(&mut self, item: LogItem) {
        if let Some(q) = &mut self.log {
            let _ = q.push(item);
        }
    }
}

impl Observer for RunObserver<'_> {
    fn sample(&mut self, s: &Sample) {
        let boundary = std::mem::take(&mut self.boundary_pending);
        if self.log.is_none() || self.log_failed.load(Ordering::Relaxed) {
            return;
        }
        let state = match self.state_every {
            None => true,
            // The sample at the start of period k (k = periods - 1), or the final one.
            Some(every) => {
                (boundary && (self.periods - 1).is_multiple_of(every)) || s.time_s >= self.duration_s
            }
        };
        self.send(LogItem::Sample { sample: *s, state });
    }

    fn event(&mut self, time_s: f64, message: &str) {
        self.send(LogItem::Event { time_ns: ns(time_s), message: message.to_owned() });
    }

    fn keep_going(&mut self) -> bool {
        if let Some(p) = &mut self.progress {
            p.update(self.periods as f64 / self.f_pwm_hz);
        }
        self.periods += 1;
        self.boundary_pending = true;
        !self.interrupt.load(Ordering::SeqCst) && !self.log_failed.load(Ordering::Relaxed)
    }
}

fn say(quiet: bool, text: &str) {
    if !quiet {
        print_stderr(text);
    }
}

/// Writes to stdout; a closed pipe (`vlm run | head`) is not an error.
pub fn print_stdout(text: &str) {
    let mut out = io::stdout().lock();
    let _ = out.write_all(text.as_bytes()).and_then(|()| out.flush());
}

/// Writes one line to stderr, ignoring a closed stderr (`eprintln!` would panic).
pub fn print_stderr(line: &str) {
    let _ = writeln!(io::stderr().lock(), "{line}");
}

fn register_sigint(flag: &Arc<AtomicBool>) {
    use signal_hook::consts::SIGINT;
    // A second Ctrl-C while the log is being finished exits at once (the shutdown action
    // must be registered first: it sees the flag the first Ctrl-C set).
    let _ = signal_hook::flag::register_conditional_shutdown(
        SIGINT,
        i32::from(crate::error::EXIT_INTERRUPTED),
        Arc::clone(flag),
    );
    let _ = signal_hook::flag::register(SIGINT, Arc::clone(flag));
}

/// A run ready to start: the scenario with the CLI's settings, the simulation at t = 0.
struct Prepared {
    scenario: Scenario,
    source: String,
    sim: Simulation,
    /// The state topics are written every this many PWM periods.
    state_every: u64,
    state_rate_hz: f64,
    /// Shown before the run and logged on `/log`: the log rate's rounding to whole PWM
    /// periods, and the scenario's own warnings ([`CheckedScenario::warnings`]).
    warnings: Vec<String>,
}

/// Loads the scenario, applies `--log-rate` and `--pwm-detail`, validates, sets up the
/// simulation.
fn prepare(opts: &RunOptions) -> Result<Prepared, CliError> {
    let loaded = input::load(opts.file.as_deref())?;
    let source = loaded.source;
    let mut scenario = loaded.scenario;
    let f_pwm_hz = scenario.valve.pwm_frequency_hz;
    if let Some(r) = opts.log_rate_hz {
        RecorderParams::check_requested_rate("--log-rate", r, f_pwm_hz).map_err(|e| InputError::Flag {
            flag: "--log-rate",
            value: e.value,
            allowed: e.allowed,
        })?;
    }
    let requested_hz = opts.log_rate_hz.unwrap_or(scenario.recorder.rate_hz);
    let Decimation { every_periods: state_every, rate_hz: state_rate_hz } =
        RecorderParams { rate_hz: requested_hz, ..scenario.recorder }.decimation(f_pwm_hz);
    if opts.pwm_detail {
        scenario.recorder.rate_hz = f_pwm_hz;
        scenario.recorder.pwm_edges = true;
    } else {
        scenario.recorder.rate_hz = requested_hz;
    }
    if opts.fast {
        scenario.integrator.stepping = vlm_core::scenario::Stepping::Fast;
    }
    // The one check on the way to the run (Simulation::new takes the checked scenario).
    let checked = CheckedScenario::new(scenario).map_err(|error| InputError::scenario(&source, error))?;
    let sim = Simulation::new(&checked).map_err(|e| match e {
        SimulationError::Scenario(error) => CliError::from(InputError::scenario(&source, error)),
        other => CliError::Simulation { message: other.to_string() },
    })?;
    let rounding_note = ((state_rate_hz - requested_hz).abs() > 1e-9 * requested_hz).then(|| {
        format!(
            "log rate {requested_hz} Hz rounded to {state_rate_hz} Hz (every {state_every} PWM periods of {} ms)",
            1e3 / f_pwm_hz
        )
    });
    let warnings =
        rounding_note.into_iter().chain(checked.warnings().iter().map(ToString::to_string)).collect();
    Ok(Prepared { scenario: checked.into_scenario(), source, sim, state_every, state_rate_hz, warnings })
}

/// The summary and the outcome of a finished (or stopped) run.
fn conclude(
    result: Result<RunSummary, SimulationError>,
    log_error: Option<String>,
    sim: &Simulation,
    wall_s: f64,
) -> (RunSummary, Outcome) {
    if let Some(reason) = log_error {
        return (sim.summary(wall_s), Outcome::LogFailed(reason));
    }
    match result {
        Ok(s) => (s, Outcome::Completed),
        Err(SimulationError::Interrupted { time_s }) => {
            (sim.summary(wall_s), Outcome::Interrupted { time_s })
        }
        Err(e @ SimulationError::Integration { time_s, .. }) => {
            (sim.summary(wall_s), Outcome::Failed { time_s, message: e.to_string() })
        }
        Err(e) => (sim.summary(wall_s), Outcome::Failed { time_s: sim.time_s(), message: e.to_string() }),
    }
}

/// Runs `vlm run`.
///
/// # Errors
///
/// Bad input (before any simulation work), a numerical failure, Ctrl-C, a log write error.
pub fn run(opts: &RunOptions) -> Result<(), CliError> {
    // From here on Ctrl-C stops the run (at its first PWM period if it comes this early).
    let interrupt = Arc::new(AtomicBool::new(false));
    register_sigint(&interrupt);
    let mut p = prepare(opts)?;
    // The output path is checked (and the temporary file created) before simulating.
    let mut log = if opts.no_log {
        None
    } else {
        let (path, create_parent) = match &opts.output {
            Some(o) => (o.clone(), false),
            None => (input::default_output(&p.scenario.name), true),
        };
        let settings = LogSettings {
            source: &p.source,
            state_rate_hz: p.state_rate_hz,
            valve_detail: opts.pwm_detail,
            warnings: &p.warnings,
            encoding: run_log::encoding(opts.log_json, opts.log_precision, &p.scenario),
        };
        Some(RunLog::start(&path, create_parent, &p.scenario, &settings)?)
    };
    for note in &p.warnings {
        say(opts.quiet, &format!("warning: {note}"));
    }

    let show_progress = !opts.quiet && io::stderr().is_terminal();
    let wall = Instant::now();
    let log_failed = AtomicBool::new(false);
    let (result, log_error) = std::thread::scope(|scope| {
        let (tx, writer) = match log.as_mut() {
            Some(l) => {
                let (queue, rx, back) = log_queue();
                let failed = &log_failed;
                let mcap = l.mcap();
                (Some(queue), Some(scope.spawn(move || write_log_items(mcap, &rx, &back, failed))))
            }
            None => (None, None),
        };
        let mut observer = RunObserver {
            log: tx,
            log_failed: &log_failed,
            progress: show_progress.then(|| Progress::new(p.scenario.duration_s)),
            interrupt: &interrupt,
            periods: 0,
            boundary_pending: false,
            state_every: opts.pwm_detail.then_some(p.state_every),
            duration_s: p.scenario.duration_s,
            f_pwm_hz: p.scenario.valve.pwm_frequency_hz,
        };
        let result = p.sim.run(&mut observer);
        if let Some(bar) = &mut observer.progress {
            bar.clear();
        }
        // Closes the queue: the writer drains it and ends.
        drop(observer);
        let log_error = writer.and_then(|w| match w.join() {
            Ok(e) => e.map(|e| mcap_log::describe(&e)),
            Err(_) => Some("the log writer thread panicked".to_owned()),
        });
        (result, log_error)
    });
    let wall_s = wall.elapsed().as_secs_f64();
    let (summary, outcome) = conclude(result, log_error, &p.sim, wall_s);
    if let Some(w) = summary.fast.as_ref().and_then(|f| f.contract_warning(summary.total_impulse_n_s)) {
        say(opts.quiet, &format!("warning: {w}"));
    }

    // Finish the log: a closing event, the summary metadata, the summary section.
    let log_result = log.map(|l| l.finish(&summary, &outcome));
    if opts.json {
        print_stdout(&format!("{}\n", serde_json::to_string(&summary).unwrap_or_else(|_| "{}".to_owned())));
    } else {
        print_stdout(&report::table(&summary, outcome.status()));
    }
    match log_result {
        Some(Ok(note)) => say(opts.quiet, &note),
        Some(Err(e)) => return Err(e),
        None => {}
    }
    match outcome {
        Outcome::Completed => Ok(()),
        Outcome::Failed { message, .. } => Err(CliError::Simulation { message }),
        Outcome::Interrupted { time_s } | Outcome::Stopped { time_s } => {
            Err(CliError::Interrupted { time_s })
        }
        Outcome::LogFailed(reason) => Err(CliError::Log { path: PathBuf::from("(log)"), reason }),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mcap_log::LogStart;
    use std::collections::BTreeMap;

    /// A seekable writer that fails once `room` bytes have been written (a disk filling up).
    struct FillsUp {
        inner: io::Cursor<Vec<u8>>,
        room: u64,
    }

    impl Write for FillsUp {
        fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
            if self.inner.position() + buf.len() as u64 > self.room {
                return Err(io::Error::new(io::ErrorKind::StorageFull, "no space left (test)"));
            }
            self.inner.write(buf)
        }

        fn flush(&mut self) -> io::Result<()> {
            Ok(())
        }
    }

    impl io::Seek for FillsUp {
        fn seek(&mut self, pos: io::SeekFrom) -> io::Result<u64> {
            self.inner.seek(pos)
        }
    }

    /// A log that can no longer be written stops the writer thread at its first failing
    /// write, raises the flag the simulation polls, and reports the error; the simulation
    /// side's sends then fail instead of blocking.
    #[test]
    fn a_write_error_stops_the_log_writer_and_is_reported() {
        let start = LogStart {
            metadata: BTreeMap::new(),
            scenario_json: "{}",
            start_unix_ns: 0,
            source: "test",
            thrusters: vec![([0.0; 3], [1.0, 0.0, 0.0]); 4],
            encoding: mcap_log::Encoding::Protobuf(crate::messages::protobuf::Precision::Single),
            valve_detail: false,
        };
        let out = FillsUp { inner: io::Cursor::new(Vec::new()), room: 200_000 };
        let mut log = McapLog::with_writer(out, &start).expect("the header fits");
        let failed = AtomicBool::new(false);
        let (mut queue, rx, back) = log_queue();
        let (error, sent) = std::thread::scope(|scope| {
            let (l, f) = (&mut log, &failed);
            let writer = scope.spawn(move || write_log_items(l, &rx, &back, f));
            let mut sent = 0_u64;
            while sent < 2_000_000 {
                let mut sample = Sample::default();
                sample.time_ns = sent * 5_000_000;
                sample.time_s = sample.time_ns as f64 * 1e-9;
                sample.tank.pressure_pa = 5e5 - sent as f64;
                if !queue.push(LogItem::Sample { sample, state: true }) {
                    break;
                }
                sent += 1;
            }
            drop(queue);
            (writer.join().expect("writer"), sent)
        });
        let error = error.expect("a write error");
        assert!(
            mcap_log::describe(&error).contains("no space left (test)"),
            "{}",
            mcap_log::describe(&error)
        );
        assert!(failed.load(Ordering::SeqCst));
        assert!(sent < 2_000_000, "the sends stopped once the writer had gone");
    }
}

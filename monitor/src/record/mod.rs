//! The run's recording, written while the run goes on (docs/run-folder.md, "Recording").
//!
//! The watch hands every kept sample and command, and every event, to a writer thread; the
//! writer streams `samples.csv`, `commands.csv` and `run.mcap` and flushes them every second,
//! so a monitor killed mid-run leaves files readable up to their last flush, and the watch
//! never waits on a disk. A lockstep run without a live view encodes after its loop instead
//! ([`spool`]): the writer spools the samples and commands as they are while the loop runs. `run.mcap` is chunked and zstd-compressed, with its summary and
//! index written at the end; the official readers recover its complete chunks without them.
//!
//! **Time.** A message's log time is its simulated time on the run's epoch: `epoch_unix_ns +
//! t`, the epoch being the wall clock when the run started (metadata record `eps_hil.run`).
//! Foxglove and PlotJuggler then show the run's date, and time since the start is simulated
//! time, in lockstep as in real time. Wall-clock (CLOCK_MONOTONIC) stamps are fields.
//!
//! **Channels** (protobuf, schema in each channel): `/plant/sample` (samples.csv's columns),
//! `/ctrl/command` (commands.csv's), `/monitor/figures` (running counts and latency
//! percentiles, [`FIGURES`]) and `/rig/events` (`foxglove.Log`). `--live` serves the same
//! channels over the Foxglove WebSocket protocol while the run goes on, to clients that name
//! it `foxglove.sdk.v1` as the SDK does or `foxglove.websocket.v1` as older ones do ([`front`]).

pub mod events;
pub mod front;
pub mod parquet;
pub mod proto;
pub mod spool;

use crate::tally::Tally;
use events::{Event, Level};
use foxglove::messages::{Log, Timestamp};
use foxglove::{Channel, Context, McapWriteOptions, PartialMetadata, RawChannel, Schema};
use proto::Kind;
use rig_vocab::RigError;
use shm_schema::columns::{command_columns, CommandColumn, SampleColumn, SampleColumns, Value};
use shm_schema::{CtrlCommand, PlantSample, Signals};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::sync::Arc;
use std::time::{Duration, Instant};

pub const SAMPLES_TOPIC: &str = "/plant/sample";
pub const COMMANDS_TOPIC: &str = "/ctrl/command";
pub const FIGURES_TOPIC: &str = "/monitor/figures";
pub const EVENTS_TOPIC: &str = "/rig/events";

/// The running figures on `/monitor/figures`, as the summary names them (nanoseconds for
/// latencies): counts so far and the percentiles of every sample so far.
pub const FIGURES: [&str; 14] = [
    "samples",
    "commands",
    "sample_gaps",
    "overruns",
    "watchdog_events",
    "held_periods",
    "round_trip_p50_ns",
    "round_trip_p99_ns",
    "round_trip_p99_9_ns",
    "round_trip_max_ns",
    "wake_latency_p99_ns",
    "period_jitter_p99_ns",
    "measurement_hop_p99_ns",
    "command_hop_p99_ns",
];

/// How often the writer flushes its files, and the watch publishes running figures.
const FLUSH_EVERY: Duration = Duration::from_secs(1);
pub const FIGURES_EVERY: Duration = Duration::from_millis(200);

/// What the watch hands the writer. Samples dominate its traffic, so they go by value: a box
/// would add an allocation per sample for the rarer, smaller variants' sake.
#[allow(clippy::large_enum_variant)]
enum Record {
    Sample(PlantSample),
    Command(CtrlCommand),
    Event(Event),
    Figures(f64, [u64; FIGURES.len()]),
    Metadata(String, BTreeMap<String, String>),
    /// A block of spooled samples and commands ([`spool`]).
    Block(Vec<u8>),
}

/// How a run records: its files' format, and whether it encodes them after the loop.
#[derive(Debug, Clone, Copy, Default)]
pub struct Recording {
    pub format: Format,
    pub after_loop: bool,
}

/// The recording of one run: its writer thread and, with `--live`, its WebSocket server.
pub struct Recorder {
    tx: mpsc::SyncSender<Record>,
    /// Times the writer was [`QUEUE`] records behind and the watch waited for it.
    stalls: std::cell::Cell<u64>,
    writer: std::thread::JoinHandle<Result<Option<f64>, RigError>>,
    /// Encoding after the loop: the block the watch fills ([`spool`]).
    spool: Option<std::cell::RefCell<spool::Filler>>,
    /// The SDK's server (on the loopback, at a port of its own) and the front at the
    /// address the user gave.
    live: Option<(foxglove::WebSocketServerHandle, front::Front)>,
    epoch_unix_ns: u64,
    figures_at: Instant,
    /// A test's hold on the writer: it starts only once the watch has waited for it.
    #[cfg(test)]
    gate: Option<mpsc::Sender<()>>,
}

/// Records the writer may be behind by (about 40 MB of samples): beyond it the watch waits
/// for the writer rather than the memory growing with the run. In lockstep the plant then
/// waits for the watch (the record stays whole); in real time the samples wait in the
/// monitor's subscriber queue. Each wait is counted (summary.json `recording_stalls`).
pub const QUEUE: usize = 1 << 17;

/// When and how fast the run goes: what turns a sample number into simulated time and that
/// into log time.
#[derive(Debug, Clone, Copy)]
pub struct Clock {
    /// The run's epoch: the wall clock at its start (ns since the Unix epoch).
    pub epoch_unix_ns: u64,
    /// The control period (s).
    pub period_s: f64,
}

/// A column's protobuf type, from the kind of value it holds.
fn kind_of(v: Value) -> Kind {
    match v {
        Value::Float(_) => Kind::Double,
        Value::Int(_) => Kind::Int64,
        Value::UInt(_) => Kind::UInt64,
        Value::Name(_) => Kind::Text,
    }
}

fn put(w: &mut proto::Writer, v: Value) {
    match v {
        Value::Float(x) => w.double(x),
        Value::Int(x) => w.int(x),
        Value::UInt(x) => w.uint(x),
        Value::Name(n) => w.text(&shm_schema::name_of(&n)),
    };
}

/// The sample channel's fields: samples.csv's columns, with their protobuf types.
pub fn sample_fields(sig: &Signals) -> Vec<(String, Kind)> {
    let s = PlantSample::default();
    let cols = SampleColumns::new(sig);
    cols.columns.iter().zip(cols.names).map(|(c, n)| (n, kind_of(c.get(&s)))).collect()
}

/// The sample columns' (name, unit, example value): a Parquet file's schema.
fn sample_table(sig: &Signals) -> Vec<(String, String, Value)> {
    let s = PlantSample::default();
    let cols = SampleColumns::new(sig);
    cols.columns.iter().zip(cols.names).map(|(c, n)| (n, c.unit(sig), c.get(&s))).collect()
}

/// The command columns' (name, unit, example value).
fn command_table(sig: &Signals) -> Vec<(String, String, Value)> {
    let c = CtrlCommand::default();
    command_columns(sig).iter().map(|k| (k.name(sig), k.unit(sig), k.get(&c))).collect()
}

/// Which files hold the samples and commands (`record.format` of a scenario); run.mcap is
/// always written.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Format {
    /// samples.csv and commands.csv.
    #[default]
    Csv,
    /// samples.parquet and commands.parquet instead.
    Parquet,
    /// Both.
    CsvAndParquet,
}

impl Format {
    fn csv(self) -> bool {
        self != Self::Parquet
    }

    fn parquet(self) -> bool {
        self != Self::Csv
    }
}

/// The command channel's fields: commands.csv's columns.
pub fn command_fields(sig: &Signals) -> Vec<(String, Kind)> {
    let c = CtrlCommand::default();
    command_columns(sig).iter().map(|k| (k.name(sig), kind_of(k.get(&c)))).collect()
}

/// A protobuf channel of `message` with `fields`.
fn channel(
    ctx: &Arc<Context>,
    topic: &str,
    message: &str,
    fields: &[(String, Kind)],
) -> Result<Arc<RawChannel>, RigError> {
    let schema = Schema::new(
        format!("eps_hil.{message}"),
        "protobuf",
        proto::schema("eps_hil", message, fields),
    );
    ctx.channel_builder(topic)
        .message_encoding("protobuf")
        .schema(schema)
        .build_raw()
        .map_err(|e| RigError::run(format!("recording: channel {topic}: {e}")))
}

impl Recorder {
    /// Opens the run folder's recording files in `out` (which must not hold them), their
    /// columns those of the run's `signals`, and, with `live`, binds the WebSocket server (a
    /// bind error is a usage error naming `--live`).
    pub fn start(
        out: &Path,
        clock: Clock,
        signals: &Signals,
        opts: (Option<SocketAddr>, Recording),
    ) -> Result<Self, RigError> {
        Self::start_queued(out, clock, signals, opts, QUEUE)
    }

    /// [`Self::start`] with the writer at most `queue` records behind.
    fn start_queued(
        out: &Path,
        clock: Clock,
        signals: &Signals,
        (live, recording): (Option<SocketAddr>, Recording),
        queue: usize,
    ) -> Result<Self, RigError> {
        let ctx = Context::new();
        let live = live
            .map(|addr| {
                let usage =
                    |e: &dyn std::fmt::Display| RigError::usage(format!("--live {addr}: {e}"));
                // The user's address first: a bind error there is the one to name.
                let listener = std::net::TcpListener::bind(addr).map_err(|e| usage(&e))?;
                let h = ctx
                    .websocket_server()
                    .name("eps-hil monitor")
                    .bind("127.0.0.1", 0)
                    .capabilities([foxglove::websocket::Capability::Time])
                    .start_blocking()
                    .map_err(|e| usage(&e))?;
                let backend = SocketAddr::from(([127, 0, 0, 1], h.port()));
                let front = front::Front::serve(listener, backend).map_err(|e| usage(&e))?;
                Ok::<_, RigError>((h, front))
            })
            .transpose()?;
        let epoch_unix_ns = clock.epoch_unix_ns;
        let mut files = Files::open(out, &ctx, clock, (signals, recording.format))?;
        let (tx, rx) = mpsc::sync_channel(queue);
        // Encoding after the loop: a live view needs the messages as they come.
        let spool = match recording.after_loop && live.is_none() {
            true => {
                let (give, free) = mpsc::channel();
                files.spool_to(&out.join(spool::FILE), give)?;
                Some(std::cell::RefCell::new(spool::Filler::new(free)))
            }
            false => None,
        };
        #[cfg(test)]
        let (gate, held) = {
            let (g, h) = mpsc::channel::<()>();
            (Some(g), h)
        };
        let writer = std::thread::Builder::new()
            .name("recording".into())
            .spawn(move || {
                #[cfg(test)]
                let _ = held.recv();
                files.write_all(rx)
            })
            .map_err(|e| RigError::run(format!("recording: cannot start its thread: {e}")))?;
        let stalls = std::cell::Cell::new(0);
        Ok(Self {
            tx,
            stalls,
            writer,
            spool,
            live,
            epoch_unix_ns,
            figures_at: Instant::now(),
            #[cfg(test)]
            gate,
        })
    }

    /// Hands `r` to the writer, waiting (and counting the wait) when it is [`QUEUE`] behind; a
    /// writer that has stopped reports its error at `finish`.
    fn send(&self, r: Record) {
        if let Err(mpsc::TrySendError::Full(r)) = self.tx.try_send(r) {
            self.stalls.set(self.stalls.get() + 1);
            #[cfg(test)]
            if let Some(g) = &self.gate {
                let _ = g.send(());
            }
            let _ = self.tx.send(r);
        }
    }

    /// How many times the watch waited for the writer.
    pub fn stalls(&self) -> u64 {
        self.stalls.get()
    }

    /// Where the live view listens, if it does.
    pub fn live_addr(&self) -> Option<SocketAddr> {
        self.live.as_ref().map(|(_, f)| f.addr())
    }

    pub fn sample(&self, s: &PlantSample) {
        match &self.spool {
            Some(f) => {
                let full = f.borrow_mut().sample(s, &self.stalls);
                full.into_iter().for_each(|b| self.send(Record::Block(b)));
            }
            None => self.send(Record::Sample(*s)),
        }
    }

    pub fn command(&self, c: &CtrlCommand) {
        match &self.spool {
            Some(f) => {
                let full = f.borrow_mut().command(c, &self.stalls);
                full.into_iter().for_each(|b| self.send(Record::Block(b)));
            }
            None => self.send(Record::Command(*c)),
        }
    }

    pub fn event(&self, e: Event) {
        self.send(Record::Event(e));
    }

    pub fn metadata(&self, name: &str, m: BTreeMap<String, String>) {
        self.send(Record::Metadata(name.into(), m));
    }

    /// The running figures at simulated time `t`, at most every [`FIGURES_EVERY`] of wall
    /// time (a percentile walks the whole histogram) unless `now`; the live view's clock
    /// follows.
    pub fn figures(&mut self, t: f64, tally: &Tally, now: bool) {
        if !now && self.figures_at.elapsed() < FIGURES_EVERY {
            return;
        }
        self.figures_at = Instant::now();
        let (rtt, last) = (tally.rtt.percentiles(), tally.last.as_ref());
        let values = [
            tally.samples,
            tally.commands,
            tally.sample_gaps,
            last.map_or(0, |s| s.overruns),
            last.map_or(0, |s| s.watchdog_events),
            tally.held_periods,
            rtt.p50,
            rtt.p99,
            rtt.p99_9,
            rtt.max,
            tally.wake.percentiles().p99,
            tally.jitter.percentiles().p99,
            tally.hops.measurement.percentiles().p99,
            tally.hops.command.percentiles().p99,
        ];
        self.send(Record::Figures(t, values));
        if let Some((h, _)) = &self.live {
            h.broadcast_time(log_time(self.epoch_unix_ns, t));
        }
    }

    /// Writes what is queued (encoding a spool: the seconds that took, after the loop),
    /// closes the files (run.mcap gets its summary and index) and stops the live view. An
    /// error names the file.
    pub fn finish(self) -> Result<Option<f64>, RigError> {
        if let Some(f) = &self.spool {
            let rest = f.borrow_mut().rest();
            self.send(Record::Block(rest));
        }
        drop(self.tx);
        #[cfg(test)]
        drop(self.gate);
        let written = self
            .writer
            .join()
            .unwrap_or_else(|_| Err(RigError::run("recording: its writer thread panicked")));
        if let Some((h, _)) = self.live {
            h.stop().detach_all();
        }
        written
    }
}

/// Simulated time `t` (s) on the run's epoch (ns since the Unix epoch).
pub fn log_time(epoch_unix_ns: u64, t: f64) -> u64 {
    epoch_unix_ns.saturating_add((t.max(0.0) * 1e9).round() as u64)
}

/// The writer thread's files and channels.
struct Files {
    /// Kept alive for the channels' sinks.
    _ctx: Arc<Context>,
    mcap: foxglove::McapWriterHandle<BufWriter<File>>,
    mcap_path: PathBuf,
    samples_csv: Option<(csv::Writer<File>, PathBuf)>,
    commands_csv: Option<(csv::Writer<File>, PathBuf)>,
    samples_parquet: Option<parquet::Table>,
    commands_parquet: Option<parquet::Table>,
    samples: Arc<RawChannel>,
    commands: Arc<RawChannel>,
    sample_columns: Vec<SampleColumn>,
    command_columns: Vec<CommandColumn>,
    figures: Arc<RawChannel>,
    events: Channel<Log>,
    msg: proto::Writer,
    field: String,
    epoch_unix_ns: u64,
    period_s: f64,
    /// Encoding after the loop: the spool file, its path, and where its blocks go back.
    spool: Option<(File, PathBuf, mpsc::Sender<Vec<u8>>)>,
}

fn csv_file(
    path: PathBuf,
    header: impl IntoIterator<Item = String>,
) -> Result<(csv::Writer<File>, PathBuf), RigError> {
    let io = |e: &dyn std::fmt::Display| RigError::run(format!("{}: {e}", path.display()));
    let mut w = csv::Writer::from_path(&path).map_err(|e| io(&e))?;
    w.write_record(header).map_err(|e| io(&e))?;
    Ok((w, path))
}

impl Files {
    fn open(
        out: &Path,
        ctx: &Arc<Context>,
        clock: Clock,
        (sig, format): (&Signals, Format),
    ) -> Result<Self, RigError> {
        let mcap_path = out.join("run.mcap");
        // Chunks of 256 KiB at most, and one per second at least (the flush): what a kill
        // loses is the chunk being filled.
        let options = McapWriteOptions::new()
            .compression(Some(foxglove::McapCompression::Zstd))
            // Level 1: the writer shares two cores with a lockstep loop, and zstd at level
            // 3 was 9 % of all CPU in one (perf); level 1 makes the demo's 8 s run 13 %
            // larger (1.49 -> 1.68 MB).
            .compression_level(1)
            // One thread: zstd's workers (one per core by default) only contend with the loop
            // on a small machine, and cost more CPU in all than compressing here.
            .compression_threads(0)
            .chunk_size(Some(256 * 1024));
        let mcap = ctx
            .mcap_writer_with_options(options)
            .create_new_buffered_file(&mcap_path)
            .map_err(|e| RigError::run(format!("{}: {e}", mcap_path.display())))?;
        let units = out.join("columns.csv");
        let (mut w, _) = csv_file(units.clone(), ["file", "column", "unit"].map(String::from))?;
        shm_schema::columns::units_table(sig)
            .iter()
            .try_for_each(|r| w.write_record(r))
            .and_then(|()| w.flush().map_err(csv::Error::from))
            .map_err(|e| RigError::run(format!("{}: {e}", units.display())))?;
        let figure_fields: Vec<(String, Kind)> =
            FIGURES.iter().map(|n| (n.to_string(), Kind::UInt64)).collect();
        Ok(Self {
            samples: channel(ctx, SAMPLES_TOPIC, "PlantSample", &sample_fields(sig))?,
            commands: channel(ctx, COMMANDS_TOPIC, "CtrlCommand", &command_fields(sig))?,
            sample_columns: SampleColumns::new(sig).columns,
            command_columns: command_columns(sig),
            figures: channel(ctx, FIGURES_TOPIC, "RunningFigures", &figure_fields)?,
            events: ctx.channel_builder(EVENTS_TOPIC).build::<Log>(),
            _ctx: ctx.clone(),
            mcap,
            mcap_path,
            samples_csv: format
                .csv()
                .then(|| {
                    csv_file(out.join("samples.csv"), sample_fields(sig).into_iter().map(|f| f.0))
                })
                .transpose()?,
            commands_csv: format
                .csv()
                .then(|| {
                    csv_file(out.join("commands.csv"), command_fields(sig).into_iter().map(|f| f.0))
                })
                .transpose()?,
            samples_parquet: format
                .parquet()
                .then(|| parquet::Table::create(&out.join("samples.parquet"), &sample_table(sig)))
                .transpose()?,
            commands_parquet: format
                .parquet()
                .then(|| parquet::Table::create(&out.join("commands.parquet"), &command_table(sig)))
                .transpose()?,
            msg: proto::Writer::default(),
            field: String::new(),
            epoch_unix_ns: clock.epoch_unix_ns,
            period_s: clock.period_s,
            spool: None,
        })
    }

    /// Samples and commands go to a spool at `path`, each block handed back on `give`.
    fn spool_to(&mut self, path: &Path, give: mpsc::Sender<Vec<u8>>) -> Result<(), RigError> {
        let file = File::create_new(path)
            .map_err(|e| RigError::run(format!("{}: {e}", path.display())))?;
        self.spool = Some((file, path.to_path_buf(), give));
        Ok(())
    }

    /// Encodes the spool's samples and commands into the files, then removes it.
    fn encode_spool(&mut self) -> Result<Option<f64>, RigError> {
        let Some((file, path, _)) = self.spool.take() else { return Ok(None) };
        let t0 = Instant::now();
        let io = |e: &dyn std::fmt::Display| RigError::run(format!("{}: {e}", path.display()));
        drop(file);
        let r =
            std::io::BufReader::with_capacity(spool::BLOCK, File::open(&path).map_err(|e| io(&e))?);
        let mut failed = None;
        spool::read(r, |rec| {
            let r = match rec {
                spool::Spooled::Sample(s) => self.write(Record::Sample(s)),
                spool::Spooled::Command(c) => self.write(Record::Command(c)),
            };
            r.map_err(|e| {
                let text = e.to_string();
                failed = Some(e);
                text
            })
        })
        .map_err(|e| failed.take().unwrap_or_else(|| io(&e)))?;
        std::fs::remove_file(&path).map_err(|e| io(&e))?;
        Ok(Some(t0.elapsed().as_secs_f64()))
    }

    /// The writer thread: everything the watch hands over, until the watch is done.
    fn write_all(mut self, rx: mpsc::Receiver<Record>) -> Result<Option<f64>, RigError> {
        let mut flushed = Instant::now();
        loop {
            match rx.recv_timeout(FLUSH_EVERY) {
                Ok(r) => self.write(r)?,
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => break,
            }
            if flushed.elapsed() >= FLUSH_EVERY {
                self.flush()?;
                flushed = Instant::now();
            }
        }
        let encoded = self.encode_spool()?;
        self.flush()?;
        for t in [self.samples_parquet.take(), self.commands_parquet.take()].into_iter().flatten() {
            t.close()?;
        }
        let path = self.mcap_path.clone();
        let closed =
            self.mcap.close().map_err(|e| RigError::run(format!("{}: {e}", path.display())));
        closed.map(|_| encoded)
    }

    fn at(&self, t: f64) -> PartialMetadata {
        PartialMetadata { log_time: Some(log_time(self.epoch_unix_ns, t)) }
    }

    fn write(&mut self, r: Record) -> Result<(), RigError> {
        match r {
            Record::Sample(s) => {
                let w = self.msg.begin();
                self.sample_columns.iter().for_each(|c| put(w, c.get(&s)));
                self.samples.log_with_meta(self.msg.bytes(), self.at(s.t));
                if let Some(t) = &mut self.samples_parquet {
                    t.push(self.sample_columns.iter().map(|c| c.get(&s)))?;
                }
                let values = self.sample_columns.iter().map(|c| c.get(&s));
                row(self.samples_csv.as_mut(), &mut self.field, values)
            }
            Record::Command(c) => {
                let w = self.msg.begin();
                self.command_columns.iter().for_each(|k| put(w, k.get(&c)));
                // A command's simulated time is its sample's: the plant's period number.
                let t = self.sample_time(c.answers_seq);
                self.commands.log_with_meta(self.msg.bytes(), self.at(t));
                if let Some(t) = &mut self.commands_parquet {
                    t.push(self.command_columns.iter().map(|k| k.get(&c)))?;
                }
                let values = self.command_columns.iter().map(|k| k.get(&c));
                row(self.commands_csv.as_mut(), &mut self.field, values)
            }
            Record::Figures(t, values) => {
                let w = self.msg.begin();
                for v in values {
                    w.uint(v);
                }
                self.figures.log_with_meta(self.msg.bytes(), self.at(t));
                Ok(())
            }
            Record::Event(e) => {
                let ns = log_time(self.epoch_unix_ns, e.t);
                let log = Log {
                    timestamp: Some(Timestamp::new(
                        (ns / 1_000_000_000) as u32,
                        (ns % 1_000_000_000) as u32,
                    )),
                    level: match e.level {
                        Level::Info => foxglove::messages::log::Level::Info,
                        Level::Warning => foxglove::messages::log::Level::Warning,
                        Level::Error => foxglove::messages::log::Level::Error,
                    } as i32,
                    message: e.text,
                    name: e.source.into(),
                    file: String::new(),
                    line: 0,
                };
                self.events.log_with_meta(&log, PartialMetadata { log_time: Some(ns) });
                Ok(())
            }
            Record::Metadata(name, m) => self
                .mcap
                .write_metadata(&name, m)
                .map_err(|e| RigError::run(format!("{}: {e}", self.mcap_path.display()))),
            Record::Block(mut b) => {
                let Some((file, path, give)) = &mut self.spool else { return Ok(()) };
                use std::io::Write as _;
                file.write_all(&b)
                    .map_err(|e| RigError::run(format!("{}: {e}", path.display())))?;
                b.clear();
                let _ = give.send(b);
                Ok(())
            }
        }
    }

    /// Sample `seq`'s simulated time, from the period the samples carry.
    fn sample_time(&self, seq: u64) -> f64 {
        seq as f64 * self.period_s
    }

    fn flush(&mut self) -> Result<(), RigError> {
        for (w, path) in [&mut self.samples_csv, &mut self.commands_csv].into_iter().flatten() {
            w.flush().map_err(|e| RigError::run(format!("{}: {e}", path.display())))?;
        }
        self.mcap.flush().map_err(|e| RigError::run(format!("{}: {e}", self.mcap_path.display())))
    }
}

/// One CSV row of `values`, its field buffer reused; none when the run records no CSV. A
/// float is written as the shortest decimal that reads back to the same f64 (ryu, faster
/// than core's `{}`: docs/performance.md, "Recording against the loop"; with an exponent for
/// very large or small magnitudes), so a reader gets every bit.
fn row(
    csv: Option<&mut (csv::Writer<File>, PathBuf)>,
    field: &mut String,
    values: impl Iterator<Item = Value>,
) -> Result<(), RigError> {
    let Some((w, path)) = csv else { return Ok(()) };
    use std::fmt::Write as _;
    let io = |e: csv::Error| RigError::run(format!("{}: {e}", path.display()));
    let mut floats = ryu::Buffer::new();
    for v in values {
        let text = match v {
            Value::Float(x) => floats.format(x),
            v => {
                field.clear();
                let _ = write!(field, "{v}");
                field.as_str()
            }
        };
        w.write_field(text).map_err(io)?;
    }
    w.write_record(None::<&[u8]>).map_err(io)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every path the shipped Foxglove layout plots names a channel and a field the recording
    /// has: a renamed column fails here, not in a user's empty plot.
    #[test]
    fn the_shipped_layout_names_only_fields_the_recording_has() {
        let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/foxglove/eps-hil-layout.json");
        let layout: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
        let sig = Signals::eps();
        let fields = |topic: &str| -> Vec<String> {
            match topic {
                SAMPLES_TOPIC => sample_fields(&sig).into_iter().map(|f| f.0).collect(),
                COMMANDS_TOPIC => command_fields(&sig).into_iter().map(|f| f.0).collect(),
                FIGURES_TOPIC => FIGURES.iter().map(|s| s.to_string()).collect(),
                t => panic!("the layout names topic {t}, which the recording does not have"),
            }
        };
        let mut n = 0;
        for (id, cfg) in layout["configById"].as_object().unwrap() {
            for path in cfg["paths"].as_array().into_iter().flatten() {
                let v = path["value"].as_str().unwrap();
                let (topic, field) = v.split_once('.').unwrap();
                assert!(fields(topic).iter().any(|f| f == field), "{id}: {v}");
                n += 1;
            }
            if let Some(t) = cfg["topicPath"].as_str().or(cfg["topicToRender"].as_str()) {
                assert!([FIGURES_TOPIC, EVENTS_TOPIC].contains(&t), "{id}: {t}");
            }
        }
        assert!(n >= 8, "{n} plotted paths");
    }

    /// A writer held until the watch has waited for it, behind a queue of 16 records: 1000
    /// samples handed over are counted as stalls (at least the one that let the writer go)
    /// and every one of them is in samples.csv, in order: the queue bounds the memory, the
    /// back-pressure is counted, and nothing is lost.
    #[test]
    fn a_writer_behind_its_queue_stalls_the_watch_and_loses_nothing() {
        let out = std::env::temp_dir().join(format!("rig-record-stall-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        std::fs::create_dir_all(&out).unwrap();
        let clock = Clock { epoch_unix_ns: 0, period_s: 1e-3 };
        let rec =
            Recorder::start_queued(&out, clock, &Signals::eps(), (None, Recording::default()), 16)
                .unwrap();
        for k in 0..1000u64 {
            rec.sample(&PlantSample { seq: k, t: k as f64 * 1e-3, ..Default::default() });
        }
        let stalls = rec.stalls();
        rec.finish().unwrap();
        assert!(stalls >= 1, "the watch waited for its writer {stalls} times");
        let mut r = csv::Reader::from_path(out.join("samples.csv")).unwrap();
        let at = r.headers().unwrap().iter().position(|c| c == "seq").unwrap();
        let seqs: Vec<u64> = r.records().map(|row| row.unwrap()[at].parse().unwrap()).collect();
        assert_eq!(seqs, (0..1000).collect::<Vec<_>>());
        std::fs::remove_dir_all(&out).unwrap();
    }

    /// The same samples and commands recorded streaming and encoded after the loop give the
    /// same CSVs and Parquet files, byte for byte, across several spool blocks; the spool is
    /// gone afterwards and the encoding's time is reported (none when streaming).
    #[test]
    fn a_recording_encoded_after_the_loop_is_the_streamed_one() {
        let base = std::env::temp_dir().join(format!("rig-record-spool-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&base);
        let clock = Clock { epoch_unix_ns: 0, period_s: 1e-4 };
        let n = 3 * spool::BLOCK / std::mem::size_of::<PlantSample>();
        let mut after = Vec::new();
        for after_loop in [false, true] {
            let out = base.join(after_loop.to_string());
            std::fs::create_dir_all(&out).unwrap();
            let recording = Recording { format: Format::CsvAndParquet, after_loop };
            let rec = Recorder::start(&out, clock, &Signals::eps(), (None, recording)).unwrap();
            for k in 0..n as u64 {
                let mut s =
                    PlantSample { seq: k, t: k as f64 * 1e-4, n_y: 8, ..Default::default() };
                s.y[1] = (k as f64 * 0.37).sin();
                rec.sample(&s);
                let mut c = CtrlCommand { answers_seq: k, n_u: 1, ..Default::default() };
                c.u[0] = k as f64 / 7.0;
                rec.command(&c);
            }
            rec.event(Event::new(0.5, Level::Info, "monitor", "an event"));
            after.push(rec.finish().unwrap());
            assert!(!out.join(spool::FILE).exists(), "the spool is removed");
        }
        assert!(after[0].is_none() && after[1].is_some(), "{after:?}");
        for f in ["samples.csv", "commands.csv", "samples.parquet", "commands.parquet"] {
            let read = |d: &str| std::fs::read(base.join(d).join(f)).unwrap();
            assert!(read("false") == read("true"), "{f} differs");
        }
        let rows = std::fs::read_to_string(base.join("true/samples.csv")).unwrap();
        assert_eq!(rows.lines().count(), n + 1);
        std::fs::remove_dir_all(&base).unwrap();
    }
}

//! `rig-bridge`: a controller on another host (docs/protocol.md, "A controller on another
//! host"). Exit codes: 0 ok, 1 run failed, 2 usage or configuration error; `local` exits as
//! the remote controller did.

use clap::{Args, Parser, Subcommand};
use rig_bridge::{link, local, pingpong, remote};
use rig_vocab::RigError;
use std::process::ExitCode;
use std::time::Duration;

#[derive(Parser)]
#[command(
    name = "rig-bridge",
    version,
    about = "Carries the rig's loop to a controller on another host, over Zenoh"
)]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// On the plant's host, in the controller's place (the monitor starts it when the
    /// scenario's controller has `host`): start ARGV on the agent's host and carry the loop.
    Local(LocalArgs),
    /// On the controller's host: start the controllers the plant's hosts ask for.
    Serve(ServeArgs),
    /// Bare Zenoh round trips of the loop's payloads to a `pong` (percentiles in ns, JSON).
    Ping(PingArgs),
    /// Answers `ping`.
    Pong(PongArgs),
    #[command(flatten)]
    Doc(rig_cli::DocCmd),
}

#[derive(Args)]
struct LocalArgs {
    /// The agent: HOST:PORT or tcp/HOST:PORT.
    #[arg(long, value_parser = link::endpoint)]
    connect: String,
    #[arg(long, env = "EPS_HIL_INSTANCE", default_value = "default")]
    instance: String,
    /// Seconds for the agent to answer and the controller to be ready.
    #[arg(long, default_value_t = 10.0, value_parser = seconds)]
    ready_timeout: f64,
    /// The controller's command line on the agent's host (`{bin}`: its rig binaries).
    #[arg(last = true, required = true)]
    argv: Vec<String>,
}

#[derive(Args)]
struct ServeArgs {
    /// Where to listen: HOST:PORT or tcp/HOST:PORT.
    #[arg(long, value_parser = link::endpoint, default_value = "tcp/0.0.0.0:7447")]
    listen: Vec<String>,
    /// A program besides the rig's own binaries that a launch may start (repeatable).
    #[arg(long)]
    allow: Vec<String>,
    /// Seconds for a started controller to be on its services.
    #[arg(long, default_value_t = 10.0, value_parser = seconds)]
    ready_timeout: f64,
}

#[derive(Args)]
struct PingArgs {
    #[arg(long, value_parser = link::endpoint)]
    connect: String,
    #[arg(long, default_value_t = 10_000)]
    count: u64,
    #[arg(long, default_value_t = 500)]
    warmup: u64,
}

#[derive(Args)]
struct PongArgs {
    #[arg(long, value_parser = link::endpoint)]
    listen: String,
}

fn seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("`{s}`: expected a positive number of seconds")),
    }
}

fn main() -> ExitCode {
    let cli: Cli = rig_cli::parse_flags("rig-bridge");
    match run(cli.cmd) {
        Ok(code) => ExitCode::from(code),
        Err(e) => e.report("rig-bridge"),
    }
}

fn run(cmd: Cmd) -> Result<u8, RigError> {
    const CONNECT: Duration = Duration::from_secs(10);
    match cmd {
        Cmd::Doc(d) => {
            shm_schema::os::end_quietly_on_closed_stdout();
            d.print::<Cli>().map(|_| 0)
        }
        Cmd::Local(a) => {
            shm_schema::services::check_instance(&a.instance)
                .map_err(|e| RigError::usage(e.to_string()))?;
            let cfg = local::LocalConfig {
                instance: a.instance,
                connect: vec![a.connect],
                argv: a.argv,
                ready_timeout: Duration::from_secs_f64(a.ready_timeout),
            };
            Ok(local::run(&cfg)?.code())
        }
        Cmd::Serve(a) => {
            let bin = std::env::current_exe()
                .ok()
                .and_then(|p| p.parent().map(|p| p.to_path_buf()))
                .ok_or_else(|| RigError::run("cannot tell this program's folder"))?;
            let cfg = remote::ServeConfig {
                listen: a.listen,
                connect: vec![],
                allow: a.allow,
                bin,
                ready_timeout: Duration::from_secs_f64(a.ready_timeout),
            };
            remote::serve(&cfg).map(|()| 0)
        }
        Cmd::Ping(a) => {
            let z = link::open(&[a.connect], &[], CONNECT)?;
            let h = pingpong::ping(&z, a.count, a.warmup, CONNECT)?;
            let q = |p: f64| h.value_at_quantile(p);
            println!(
                "{{\"count\": {}, \"p50_ns\": {}, \"p90_ns\": {}, \"p99_ns\": {}, \"p999_ns\": {}, \"max_ns\": {}}}",
                h.len(), q(0.5), q(0.9), q(0.99), q(0.999), h.max()
            );
            Ok(0)
        }
        Cmd::Pong(a) => {
            let z = link::open(&[], &[a.listen], CONNECT)?;
            pingpong::pong(&z).map(|()| 0)
        }
    }
}

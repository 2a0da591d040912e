//! The monitor's own messages on stderr, through `tracing`: `monitor: TEXT` at info,
//! `monitor: warning: TEXT` and so on at the other levels. `-q` keeps warnings and errors,
//! `-v` adds debug detail (`-vv` trace); without either, `RUST_LOG` names the level
//! (error, warn, info, debug, trace; default info). Results go to stdout and errors that end
//! the command are printed whatever the level. Libraries' own messages (the Foxglove SDK's
//! server) show from warnings up only, unless at trace.

use tracing::{Event, Level, Subscriber};
use tracing_subscriber::fmt::{format::Writer, FmtContext, FormatEvent, FormatFields};
use tracing_subscriber::layer::SubscriberExt as _;
use tracing_subscriber::registry::LookupSpan;
use tracing_subscriber::Layer as _;

/// The level for `verbose` `-v`s and `quiet` `-q`s, else from `rust_log`.
pub fn level(verbose: u8, quiet: bool, rust_log: Option<&str>) -> Level {
    match (quiet, verbose) {
        (true, _) => Level::WARN,
        (false, 1) => Level::DEBUG,
        (false, 2..) => Level::TRACE,
        (false, 0) => match rust_log.map(str::to_ascii_lowercase).as_deref() {
            Some("error") => Level::ERROR,
            Some("warn") | Some("warning") => Level::WARN,
            Some("debug") => Level::DEBUG,
            Some("trace") => Level::TRACE,
            _ => Level::INFO,
        },
    }
}

struct Plain;

impl<S, N> FormatEvent<S, N> for Plain
where
    S: Subscriber + for<'a> LookupSpan<'a>,
    N: for<'a> FormatFields<'a> + 'static,
{
    fn format_event(
        &self,
        ctx: &FmtContext<'_, S, N>,
        mut w: Writer<'_>,
        e: &Event<'_>,
    ) -> std::fmt::Result {
        let level = shown_level(e.metadata().target(), *e.metadata().level());
        write!(w, "monitor: ")?;
        if level != Level::INFO {
            write!(w, "{}: ", level.as_str().to_ascii_lowercase().replace("warn", "warning"))?;
        }
        ctx.field_format().format_fields(w.by_ref(), e)?;
        writeln!(w)
    }
}

/// The level a message is shown at: the monitor's own as they are; a library's error (the
/// Foxglove SDK's when a viewer disconnects) as a warning, since only the monitor decides
/// what fails a run, and an "error:" beside a passing run misleads.
pub fn shown_level(target: &str, level: Level) -> Level {
    if target.starts_with("monitor") || level != Level::ERROR {
        level
    } else {
        Level::WARN
    }
}

/// Installs the stderr logger at `level`.
pub fn init(level: Level) {
    let ours = |m: &tracing::Metadata<'_>| m.target().starts_with("monitor");
    let layer = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .event_format(Plain)
        .with_filter(tracing_subscriber::filter::filter_fn(move |m| {
            let floor = if ours(m) || level == Level::TRACE { level } else { Level::WARN };
            *m.level() <= floor
        }));
    let _ = tracing::subscriber::set_global_default(tracing_subscriber::registry().with(layer));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_librarys_error_is_shown_as_a_warning_and_the_monitors_as_an_error() {
        assert_eq!(shown_level("foxglove::websocket", Level::ERROR), Level::WARN);
        assert_eq!(shown_level("monitor::run", Level::ERROR), Level::ERROR);
        assert_eq!(shown_level("foxglove::websocket", Level::INFO), Level::INFO);
    }

    #[test]
    fn flags_win_over_rust_log() {
        assert_eq!(level(0, false, None), Level::INFO);
        assert_eq!(level(0, false, Some("DEBUG")), Level::DEBUG);
        assert_eq!(level(0, false, Some("nonsense")), Level::INFO);
        assert_eq!(level(0, true, Some("debug")), Level::WARN);
        assert_eq!(level(1, false, Some("error")), Level::DEBUG);
        assert_eq!(level(3, false, None), Level::TRACE);
    }
}

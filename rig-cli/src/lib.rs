//! What every rig binary's command line shares (ripgrep's split: the libraries never see a
//! flag; the four thin binaries parse theirs with clap and use these): usage errors on one
//! line with exit 2, and shell completions and man pages made from the clap definitions.

use rig_vocab::RigError;

/// The flags of `T`, or the process ends: help and version as clap prints them (exit 0); a
/// usage error on one line, `PROGRAM: error: ...` naming the flag and its value, with exit 2,
/// as every other bad input of the rig's tools is reported.
pub fn parse_flags<T: clap::Parser>(program: &str) -> T {
    T::try_parse().unwrap_or_else(|e| {
        use clap::error::ErrorKind::{DisplayHelp, DisplayVersion};
        if matches!(e.kind(), DisplayHelp | DisplayVersion) || !e.use_stderr() {
            e.exit()
        }
        eprintln!("{program}: error: {}", one_line(&e.to_string()));
        std::process::exit(2)
    })
}

/// A clap error's text on one line: its lines up to the usage, joined.
fn one_line(text: &str) -> String {
    text.lines()
        .map(str::trim)
        .take_while(|l| !l.starts_with("Usage:") && !l.starts_with("For more information"))
        .filter(|l| !l.is_empty())
        .collect::<Vec<_>>()
        .join(" ")
        .trim_start_matches("error: ")
        .to_string()
}

/// What `completions SHELL` and `man` of every rig binary print.
#[derive(clap::Subcommand, Debug, Clone)]
pub enum DocCmd {
    /// Print the shell completion script (bash, elvish, fish, powershell, zsh) on stdout, e.g.
    /// `monitor completions bash > ~/.local/share/bash-completion/completions/monitor`.
    Completions {
        #[arg(value_enum)]
        shell: clap_complete::Shell,
    },
    /// Print the man page (roff) on stdout, e.g. `monitor man | man -l -`.
    Man,
}

impl DocCmd {
    /// Prints what was asked of the binary whose flags are `C`.
    pub fn print<C: clap::CommandFactory>(&self) -> Result<(), RigError> {
        let mut cmd = C::command();
        let name = cmd.get_name().to_string();
        let mut out = std::io::stdout().lock();
        match self {
            Self::Completions { shell } => {
                clap_complete::generate(*shell, &mut cmd, name, &mut out);
                Ok(())
            }
            Self::Man => clap_mangen::Man::new(cmd)
                .render(&mut out)
                .map_err(|e| RigError::run(format!("stdout: {e}"))),
        }
    }
}

#[cfg(test)]
mod tests {
    /// A clap error of several lines keeps what names the flag on its one line.
    #[test]
    fn a_usage_error_is_one_line() {
        let text = "error: the following required arguments were not provided:\n  --td <TD>\n\n\
                    Usage: plant-proc run --td <TD>\n\nFor more information, try '--help'.\n";
        assert_eq!(
            super::one_line(text),
            "the following required arguments were not provided: --td <TD>"
        );
        let text = "error: unexpected argument '--bogus' found\n\n  tip: a similar argument \
                    exists: '--road'\n\nUsage: x\n";
        assert_eq!(
            super::one_line(text),
            "unexpected argument '--bogus' found tip: a similar argument exists: '--road'"
        );
    }
}

//! `revctl`: the command-line client. Thin: parses arguments and calls the
//! engine; errors become one line on stderr and exit code 2.

mod cli;
mod command;
mod live_view;
mod motion;
mod names;
mod plot;
mod simulation;

use std::process::ExitCode;

use clap::Parser;
use revctl::usage;

fn main() -> ExitCode {
    let args = match cli::Cli::try_parse() {
        Ok(a) => a,
        Err(e) => return usage::error(&e, "revctl"),
    };
    match command::run(args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // A closed pipe (`revctl … | head`) is not an error.
            if e.chain().any(|c| {
                c.downcast_ref::<std::io::Error>()
                    .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            }) {
                return ExitCode::SUCCESS;
            }
            // Publishing to nobody: said, exit code 1 (as `revctl status`
            // with no daemon).
            if let Some(n) = e.downcast_ref::<command::NoSubscriber>() {
                eprintln!("revctl: {n}");
                return ExitCode::from(1);
            }
            eprintln!(
                "revctl: error: {}",
                revctl::text::one_line(&format!("{e:#}"))
            );
            ExitCode::from(2)
        }
    }
}

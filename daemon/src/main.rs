//! `revctld`: the live recognition daemon. Subscribes to the controller's
//! joint states over iceoryx2, runs the streaming recogniser, publishes a
//! hypothesis every hop and answers status requests. Thin: arguments,
//! configuration and logging here; the loop in `serve.rs`.

mod ingest;
mod serve;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use revctl::config::LogLevel;
use revctl::{ipc, load, usage};

/// revctld: live task recognition over iceoryx2 (stop with Ctrl-C or SIGTERM).
#[derive(Debug, Parser)]
#[command(name = "revctld", version)]
struct Args {
    /// Configuration TOML (default: REVCTL_CONFIG, else the built-in config/daemon.toml).
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Print the coordinate order and layout hash a controller must send
    /// (and the pool's tasks), then exit.
    #[arg(long)]
    print_layout: bool,
}

fn main() -> ExitCode {
    let args = match Args::try_parse() {
        Ok(a) => a,
        Err(e) => return usage::error(&e, "revctld"),
    };
    ipc::init_iceoryx_log();
    let (cfg, origin) = match ipc::load_config(args.config.as_deref()) {
        Ok(c) => c,
        Err(e) => return fail(&e),
    };
    let config_file = ipc::config_file(args.config.as_deref());
    let served = match load::served(&cfg, config_file.as_deref()) {
        Ok(s) => s,
        Err(e) => return fail(&e),
    };
    if args.print_layout {
        print!("{}", served.description.layout_text());
        return ExitCode::SUCCESS;
    }
    let level = match cfg.log_level {
        LogLevel::Error => tracing::Level::ERROR,
        LogLevel::Warn => tracing::Level::WARN,
        LogLevel::Info => tracing::Level::INFO,
        LogLevel::Debug => tracing::Level::DEBUG,
        LogLevel::Trace => tracing::Level::TRACE,
    };
    tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_max_level(level)
        .with_target(false)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .init();
    match serve::run(cfg, &origin, served) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => fail(&e),
    }
}

fn fail(e: &anyhow::Error) -> ExitCode {
    eprintln!(
        "revctld: error: {}",
        revctl::text::one_line(&format!("{e:#}"))
    );
    ExitCode::from(2)
}

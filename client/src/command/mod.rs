//! One file per verb.

mod analyze;
mod demo;
mod evaluate;
mod evaluate_live;
mod live;
mod model;
mod publish;
mod record;
mod replay;
mod simulate;
mod status;
mod watch;

use anyhow::Result;
pub use publish::NoSubscriber;

use crate::cli::{Cli, Command};

/// Runs the parsed command.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Model(args) => model::run(args),
        Command::Analyze(args) => analyze::run(args),
        Command::Simulate(args) if args.publish => publish::simulate_and_publish(&args),
        Command::Simulate(args) => simulate::run(args),
        Command::Evaluate(args) => evaluate::run(args),
        Command::Watch(args) => watch::run(args),
        Command::Status(args) => status::run(args),
        Command::Replay(args) => replay::run(args),
        Command::Record(args) => record::run(args),
        Command::Demo(args) => demo::run(args),
        Command::Inject(args) => publish::inject(args),
    }
}

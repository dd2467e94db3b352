//! Command-line arguments.

use std::path::PathBuf;

use clap::{Parser, Subcommand};

/// revctl: tell, from a joint trajectory, which tasks a robot is executing.
#[derive(Debug, Parser)]
#[command(name = "revctl", version, about)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print a robot model's sizes, coordinates, mass, and at a configuration
    /// the frame placements and Jacobians, CoM and CoM Jacobian.
    Model(ModelArgs),
}

#[derive(Debug, clap::Args)]
pub struct ModelArgs {
    /// Robot: a URDF (free-flyer root added) or a robot TOML; default: the shipped humanoid.
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// With a URDF: no free-flyer, the root link is fixed to the world.
    #[arg(long)]
    pub fixed_base: bool,
    /// Configuration: a JSON array of nq numbers, from FILE or `-` for stdin
    /// (default: the neutral configuration).
    #[arg(long, value_name = "FILE|-")]
    pub q: Option<String>,
    /// Named posture of the robot TOML instead of --q (e.g. half_sitting).
    #[arg(long, conflicts_with = "q")]
    pub posture: Option<String>,
    /// Frames to report, comma-separated (default: every link).
    #[arg(long, value_delimiter = ',')]
    pub frames: Option<Vec<String>>,
    /// Print JSON (layout in README.md) instead of text.
    #[arg(long)]
    pub json: bool,
}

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
    /// Run a scenario's stack of tasks and write the joint trajectory (recording format).
    Simulate(SimulateArgs),
    /// Reverse control on a recorded motion: which tasks of the pool are active.
    Analyze(AnalyzeArgs),
}

#[derive(Debug, clap::Args)]
pub struct AnalyzeArgs {
    /// Recording (CSV, recording format).
    pub file: PathBuf,
    /// Task pool TOML (default: the shipped humanoid pool).
    #[arg(long)]
    pub pool: Option<PathBuf>,
    /// Robot: a URDF or robot TOML (default: the shipped humanoid).
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Absolute stop threshold on ∫|Pq̇|²dt (default: relative, raised by the estimated noise).
    #[arg(long)]
    pub epsilon: Option<f64>,
    /// Savitzky-Golay smoothing window in seconds (default: from the estimated noise; 0: central differences).
    #[arg(long)]
    pub smooth: Option<f64>,
    /// Ignore the recording's velocity columns: differentiate positions.
    #[arg(long)]
    pub no_velocities: bool,
    /// One JSON object (layout in README.md).
    #[arg(long)]
    pub json: bool,
    /// Write SVG figures into DIR.
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
pub struct SimulateArgs {
    /// Scenario TOML (config/scenarios/).
    #[arg(long)]
    pub scenario: PathBuf,
    /// Output CSV (default: stdout).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Duration in seconds (default: the scenario's).
    #[arg(long)]
    pub duration: Option<f64>,
    /// Gaussian noise of SIGMA rad added to the joint angles (emulated motion capture).
    #[arg(long, value_name = "SIGMA")]
    pub noise: Option<f64>,
    /// Seed of the noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Also write the commanded joint velocities as `v.JOINT` columns.
    #[arg(long)]
    pub velocities: bool,
    /// No summary on stderr.
    #[arg(long, short)]
    pub quiet: bool,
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

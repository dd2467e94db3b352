//! Command-line arguments. Every number is checked by its value parser
//! against the engine's range for it (`revctl::limits`): a refused value is
//! a usage error naming the flag and the range.

use std::path::PathBuf;

use clap::builder::TypedValueParser;
use clap::{Parser, Subcommand};
use revctl::config::Smoothing;
use revctl::limits::{self, Count, Limit};

/// A real flag value checked against a [`Limit`].
#[derive(Debug, Clone, Copy)]
pub struct Within(pub Limit);

impl TypedValueParser for Within {
    type Value = f64;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &std::ffi::OsStr,
    ) -> Result<f64, clap::Error> {
        let limit = self.0;
        clap::builder::StringValueParser::new()
            .try_map(move |s| {
                let x: f64 = s
                    .trim()
                    .parse()
                    .map_err(|_| format!("'{s}' is not a number ({limit})"))?;
                limit.check(x).map_err(|e| e.to_string())
            })
            .parse_ref(cmd, arg, value)
    }
}

/// An integer flag value checked against a [`Count`].
#[derive(Debug, Clone, Copy)]
pub struct CountIn(pub Count);

impl TypedValueParser for CountIn {
    type Value = u64;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &std::ffi::OsStr,
    ) -> Result<u64, clap::Error> {
        let count = self.0;
        clap::value_parser!(u64)
            .try_map(move |x| count.check(x))
            .parse_ref(cmd, arg, value)
    }
}

/// A smoothing flag value: `auto` or a width in seconds checked against
/// [`limits::SMOOTH`].
#[derive(Debug, Clone, Copy)]
pub struct SmoothIn;

impl TypedValueParser for SmoothIn {
    type Value = Smoothing;

    fn parse_ref(
        &self,
        cmd: &clap::Command,
        arg: Option<&clap::Arg>,
        value: &std::ffi::OsStr,
    ) -> Result<Smoothing, clap::Error> {
        clap::builder::StringValueParser::new()
            .try_map(|s| s.parse::<Smoothing>())
            .parse_ref(cmd, arg, value)
    }
}

/// revctl: tell, from a joint trajectory, which tasks a robot is executing.
#[derive(Debug, Parser)]
#[command(name = "revctl", version)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print a robot model's sizes, coordinates, mass, and at a configuration
    /// the frame placements and Jacobians, CoM and CoM Jacobian.
    Model(ModelArgs),
    /// Run a scenario's stack of tasks and write the joint trajectory
    /// (recording format, or a ROS 2 bag for an `.mcap` file).
    Simulate(SimulateArgs),
    /// Reverse control on a recorded motion: which tasks of the pool are active.
    Analyze(AnalyzeArgs),
    /// Simulate a set of scenarios (or random stacks), add noise, recognise,
    /// and print exact-match rates per scenario and noise level.
    Evaluate(EvaluateArgs),
    /// Live: print the daemon's hypotheses (a terminal view, or JSON lines).
    Watch(WatchArgs),
    /// Live: ask the daemon for its state (exit code 1 if none answers within 1 s).
    Status(StatusArgs),
    /// Live: publish a recorded motion (CSV or ROS 2 bag) into the daemon at
    /// its recorded timing, as a controller would (coordinates matched by name).
    Replay(ReplayArgs),
    /// Live: record what the daemon sees and says into a ROS 2 bag (MCAP):
    /// the joint states it receives, its hypotheses, its robot and pool.
    Record(RecordArgs),
    /// Live: start revctld and the example controller over the shipped
    /// scenarios (1a..5b, cycling), and show the live view.
    Demo(DemoArgs),
    /// Publish faulty joint states (tests).
    #[command(hide = true)]
    Inject(InjectArgs),
}

#[derive(Debug, clap::Args)]
pub struct WatchArgs {
    /// One JSON object per hypothesis per line instead of the terminal view.
    #[arg(long)]
    pub json: bool,
    /// Stop after N hypotheses.
    #[arg(long, value_name = "N")]
    pub count: Option<u64>,
    /// Daemon configuration (service names; default: REVCTL_CONFIG, else the built-in one).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
pub struct StatusArgs {
    /// One JSON object.
    #[arg(long)]
    pub json: bool,
    /// Daemon configuration (service names; default: REVCTL_CONFIG, else the built-in one).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

/// Where a ROS 2 bag's motion is (docs/mcap.md).
#[derive(Debug, Clone, Default, clap::Args)]
pub struct BagArgs {
    /// Bag (.mcap): the sensor_msgs/msg/JointState topic [default: /joint_states].
    #[arg(long, value_name = "TOPIC")]
    pub topic: Option<String>,
    /// Bag (.mcap): the free-flyer's pose topic (geometry_msgs/msg/PoseStamped
    /// or nav_msgs/msg/Odometry); without it the free-flyer is placed so
    /// that the pool's first contact stays where it is in the robot's posture.
    #[arg(long, value_name = "TOPIC")]
    pub base_topic: Option<String>,
}

#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// Recording (CSV, recording format) or ROS 2 bag (.mcap): every
    /// coordinate of the daemon's robot must be a column (a joint of the
    /// bag's joint states); other columns are not sent.
    pub file: PathBuf,
    #[command(flatten)]
    pub bag: BagArgs,
    /// Bag without --base-topic: the daemon's robot, to place the free-flyer
    /// (a URDF or robot TOML; default: the shipped humanoid).
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Bag without --base-topic: the pool whose first contact holds the free-flyer.
    #[arg(long)]
    pub pool: Option<PathBuf>,
    /// Playback speed: 2 plays twice as fast (the stamps are the real send times).
    #[arg(long, value_name = "X", default_value_t = 1.0)]
    pub speed: f64,
    /// Repeat forever (the sequence number continues; 0.5 s pause between runs).
    #[arg(long = "loop")]
    pub repeat: bool,
    /// No summary on stderr.
    #[arg(long, short)]
    pub quiet: bool,
    /// Daemon configuration (service names; default: REVCTL_CONFIG, else the built-in one).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
pub struct RecordArgs {
    /// The bag to write (.mcap; replaced if it exists).
    pub file: PathBuf,
    /// Stop after S seconds (default: at Ctrl-C / SIGTERM).
    #[arg(long, value_name = "S", value_parser = Within(limits::RECORD_DURATION))]
    pub duration: Option<f64>,
    /// No summary on stderr.
    #[arg(long, short)]
    pub quiet: bool,
    /// Daemon configuration (service names; default: REVCTL_CONFIG, else the built-in one).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// JSON lines instead of the terminal view.
    #[arg(long)]
    pub json: bool,
    /// Stop after N hypotheses.
    #[arg(long, value_name = "N")]
    pub count: Option<u64>,
    /// Scenario directory (default: config/scenarios here, else in the source tree).
    #[arg(long, value_name = "DIR")]
    pub scenarios: Option<PathBuf>,
    /// Daemon configuration, passed on to revctld.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Fault {
    /// Good samples only.
    None,
    /// A NaN coordinate.
    Nan,
    /// One coordinate too few.
    Nq,
    /// Another robot's layout hash.
    Layout,
    /// A stamp before the previous one.
    Backwards,
    /// A non-unit free-flyer quaternion.
    Quaternion,
    /// A late sample: stamped three periods after the one before (a
    /// controller's overrun), the sequence continuous; the stream fills the
    /// two free slots.
    Late,
}

#[derive(Debug, clap::Args)]
pub struct InjectArgs {
    /// The faulty sample, sent between good ones from one publisher.
    #[arg(long, value_enum)]
    pub fault: Fault,
    /// Good samples before and after the faulty one.
    #[arg(long, default_value_t = 10, value_parser = CountIn(limits::INJECT_SAMPLES))]
    pub good: u64,
    /// Daemon configuration (service names).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("randomness").args(["random", "random_sequences"]).multiple(true)))]
pub struct EvaluateArgs {
    /// Directory of scenario TOMLs (every `*.toml` whose name has no `seq`;
    /// with --live, every `seq*.toml`).
    #[arg(long, value_name = "DIR", default_value = "config/scenarios")]
    pub scenarios: PathBuf,
    /// Joint-angle noise levels σ (rad), one column each.
    #[arg(long, value_name = "SIGMA", num_args = 1.., default_values_t = [0.0], value_parser = Within(limits::NOISE))]
    pub noise: Vec<f64>,
    /// Noise seeds per level σ > 0 (seeds 1..=N; σ = 0 runs once).
    #[arg(long, value_name = "N", default_value_t = 20, value_parser = CountIn(limits::SEEDS))]
    pub seeds: u64,
    /// Instead of the scenario files: N random compatible stacks of the shipped pool.
    #[arg(long, value_name = "N", value_parser = CountIn(limits::RANDOM_CASES), conflicts_with = "live")]
    pub random: Option<u64>,
    /// Seed of the random stacks (or sequences).
    #[arg(long, value_name = "S", default_value_t = 1, requires = "randomness")]
    pub seed: u64,
    /// Stream sequences (stacks that change over time) through the live
    /// recogniser as revctld would, and score its hypothesis timeline.
    #[arg(long)]
    pub live: bool,
    /// With --live: also N random sequences of the shipped pool (phases
    /// that add and release tasks).
    #[arg(long, value_name = "N", value_parser = CountIn(limits::RANDOM_CASES), requires = "live")]
    pub random_sequences: Option<u64>,
    /// With --live: encoder resolutions (bits per turn), one condition each (noise-free).
    #[arg(long, value_name = "BITS", num_args = 1.., value_parser = CountIn(limits::QUANTIZE_BITS), requires = "live")]
    pub quantize: Vec<u64>,
    /// With --live: stamp jitters (fractions of the period, uniform), one condition each
    /// (noise-free, --seeds seeds).
    #[arg(long, value_name = "F", num_args = 1.., value_parser = Within(limits::JITTER), requires = "live")]
    pub jitter: Vec<f64>,
    /// With --live: measured joint velocities (rad/s of noise on the commanded ones), one
    /// condition per level and --noise level, the samples carrying them as FLAG_VELOCITIES.
    #[arg(long, value_name = "SIGMA_V", num_args = 1.., value_parser = Within(limits::VELOCITY_NOISE), requires = "live")]
    pub velocity_noise: Vec<f64>,
    /// With --live: control period of the sequences, instead of theirs (1 kHz: 0.001).
    #[arg(long, value_name = "S", value_parser = Within(limits::DT), requires = "live")]
    pub dt: Option<f64>,
    /// With --live: also recognise with the pool's gaze scene points removed (estimated by the recogniser).
    #[arg(long, requires = "live")]
    pub gaze_unknown: bool,
    /// With --live: the daemon configuration whose [window] to use (default: the built-in one).
    #[arg(long, value_name = "FILE", requires = "live")]
    pub config: Option<PathBuf>,
    /// One JSON object instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Absolute stop threshold on ∫|Pq̇|²dt (default: relative, raised by the estimated noise).
    #[arg(long, value_name = "E", value_parser = Within(limits::EPSILON))]
    pub epsilon: Option<f64>,
    /// Savitzky-Golay smoothing window in seconds, or auto (default: from the estimated noise).
    #[arg(long, value_name = "S", value_parser = SmoothIn)]
    pub smooth: Option<Smoothing>,
    /// Worker threads (default: the available cores).
    #[arg(long, value_name = "N", value_parser = CountIn(limits::JOBS))]
    pub jobs: Option<u64>,
    /// Write every failing run as a recording DIR/<case>-sigma<σ>-seed<s>.csv.
    #[arg(long, value_name = "DIR", hide = true, conflicts_with = "live")]
    pub dump_failures: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
pub struct AnalyzeArgs {
    /// Recording (CSV, recording format) or ROS 2 bag (.mcap, docs/mcap.md).
    pub file: PathBuf,
    #[command(flatten)]
    pub bag: BagArgs,
    /// Task pool TOML (default: the shipped humanoid pool).
    #[arg(long)]
    pub pool: Option<PathBuf>,
    /// Robot: a URDF or robot TOML (default: the shipped humanoid).
    #[arg(long)]
    pub robot: Option<PathBuf>,
    /// Absolute stop threshold on ∫|Pq̇|²dt (default: relative, raised by the estimated noise).
    #[arg(long, value_name = "E", value_parser = Within(limits::EPSILON))]
    pub epsilon: Option<f64>,
    /// Savitzky-Golay smoothing window in seconds, or auto (default: from the estimated noise, with --live the configuration's; 0: central differences).
    #[arg(long, value_name = "S", value_parser = SmoothIn)]
    pub smooth: Option<Smoothing>,
    /// Ignore the recording's velocity columns: differentiate positions.
    #[arg(long)]
    pub no_velocities: bool,
    /// One JSON object (layout in docs/commands.md); with --live, one per hypothesis per line.
    #[arg(long)]
    pub json: bool,
    /// Write SVG figures into DIR.
    #[arg(long, value_name = "DIR", conflicts_with = "live")]
    pub plot: Option<PathBuf>,
    /// Run the streaming recogniser over the recording as revctld would
    /// (its [window] settings), printing the hypothesis timeline.
    #[arg(long)]
    pub live: bool,
    /// With --live: the daemon configuration whose [window] (and [robot],
    /// unless --robot or --pool) to use (default: the built-in one).
    #[arg(long, value_name = "FILE", requires = "live")]
    pub config: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
pub struct SimulateArgs {
    /// Scenario TOML (config/scenarios/); with --publish, several run one after the other.
    #[arg(long, required = true)]
    pub scenario: Vec<PathBuf>,
    /// Output file: CSV, or a ROS 2 bag if it ends in `.mcap` (default: CSV on stdout).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Duration in seconds (default: the scenario's).
    #[arg(long, value_name = "S", value_parser = Within(limits::DURATION))]
    pub duration: Option<f64>,
    /// Control period in seconds, instead of the scenario's (or sequence's) dt (1 kHz: 0.001).
    #[arg(long, value_name = "S", value_parser = Within(limits::DT))]
    pub dt: Option<f64>,
    /// Gaussian noise of SIGMA rad added to the joint angles (emulated motion capture).
    #[arg(long, value_name = "SIGMA", value_parser = Within(limits::NOISE))]
    pub noise: Option<f64>,
    /// Seed of the noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Round each joint angle to an encoder of BITS bits per turn (step 2π/2^BITS), after the noise.
    #[arg(long, value_name = "BITS", value_parser = CountIn(limits::QUANTIZE_BITS))]
    pub quantize: Option<u64>,
    /// Stamps off the sampling instants by up to F of the period, uniformly (a controller
    /// stamping at send time; seeded by --seed); the angles stay the true instants'.
    #[arg(long, value_name = "F", value_parser = Within(limits::JITTER), conflicts_with = "publish")]
    pub jitter: Option<f64>,
    /// Write the motion even if a joint leaves its limits or a held task drifts.
    #[arg(long)]
    pub allow_unphysical: bool,
    /// Also write the commanded joint velocities as `v.JOINT` columns; with
    /// --publish, send them in each JointState (FLAG_VELOCITIES; the
    /// free-flyer's: the difference to the next sample).
    #[arg(long)]
    pub velocities: bool,
    /// Gaussian noise of SIGMA rad/s added to the velocities of --velocities.
    #[arg(long, value_name = "SIGMA", requires = "velocities", value_parser = Within(limits::VELOCITY_NOISE))]
    pub velocity_noise: Option<f64>,
    /// No summary on stderr.
    #[arg(long, short)]
    pub quiet: bool,
    /// Be the example controller: publish each sample as a JointState over
    /// iceoryx2 (stamp: CLOCK_MONOTONIC) instead of writing the trajectory.
    #[arg(long, conflicts_with = "out")]
    pub publish: bool,
    /// Samples per second (default: the scenario's 1/dt; 0: as fast as possible).
    #[arg(long, value_name = "HZ", requires = "publish", value_parser = Within(limits::RATE))]
    pub rate: Option<f64>,
    /// Repeat forever (the sequence number continues; 0.5 s pause between runs).
    #[arg(long = "loop", requires = "publish")]
    pub repeat: bool,
    /// Daemon configuration (service names; default: REVCTL_CONFIG, else the built-in one).
    #[arg(long, value_name = "FILE", requires = "publish")]
    pub config: Option<PathBuf>,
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
    /// Print JSON (layout in docs/commands.md) instead of text.
    #[arg(long)]
    pub json: bool,
    /// Only the coordinate order and layout hash a controller must send
    /// (as `revctld --print-layout`); with --json, one object.
    #[arg(long, conflicts_with_all = ["q", "posture", "frames"])]
    pub layout: bool,
}

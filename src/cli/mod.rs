//! The command line: a thin shell that parses arguments and calls the library.

use std::fs::File;
use std::io::{self, BufWriter, Read, Write};
use std::num::NonZeroUsize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};

use crate::geometry::{FopOptions, Method};

#[cfg(native_net)]
pub mod bridge;
pub mod experiment;
pub mod jsonl;
#[cfg(native_net)]
pub mod master_sim;
#[cfg(native_net)]
pub mod node_args;
#[cfg(all(feature = "recordings", feature = "ws-client"))]
pub mod record;
#[cfg(feature = "recordings")]
pub mod replay;
pub mod robot;
#[cfg(native_net)]
pub mod serve;

/// iom-viz: Incomplete Orientation Mapping visualiser, tools and mapping node.
#[derive(Debug, Parser)]
#[command(name = "iom-viz", version, about)]
pub struct Cli {
    /// What to run.
    #[command(subcommand)]
    pub command: Option<Command>,
    /// The app (no subcommand): a URDF arm to load into robot mode at start.
    #[arg(long)]
    pub urdf: Option<std::path::PathBuf>,
    /// The app (no subcommand): a folder `package://NAME/…` mesh URIs are resolved
    /// against (repeatable; the URDF's own folder and its parents are always tried).
    #[arg(long = "package-path")]
    pub package_paths: Vec<std::path::PathBuf>,
    /// The app (no subcommand): a lesson file in the format of `assets/lesson.toml`,
    /// instead of the built-in lesson (docs/teaching.md).
    #[arg(long)]
    pub lesson: Option<std::path::PathBuf>,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Map JSON Lines cases (one per line) with a mapping method, streaming.
    Map(MapArgs),
    /// Reproduce the paper's Section VI experiments headless (CSV, PNG/SVG, summary).
    Experiment(experiment::ExperimentArgs),
    /// A URDF arm's five-joint chain: print it, or stream tip poses and κ for joint vectors.
    Robot(robot::RobotArgs),
    /// Record master poses (and joint states) from a rosbridge server to an MCAP file.
    #[cfg(all(feature = "recordings", feature = "ws-client"))]
    Record(record::RecordArgs),
    /// Replay a recording or ROS 2 bag through one or more methods (to MCAP, JSONL, CSV).
    #[cfg(feature = "recordings")]
    Replay(replay::ReplayArgs),
    /// Run the headless rosbridge-v2 mapping node (websocket, default 127.0.0.1:9090).
    #[cfg(native_net)]
    Serve(Box<serve::ServeArgs>),
    /// Publish an operator motion as master poses to a rosbridge server.
    #[cfg(native_net)]
    MasterSim(master_sim::MasterSimArgs),
    /// Run the mapping node as a client of an existing rosbridge server (the robot's).
    #[cfg(native_net)]
    Bridge(Box<bridge::BridgeArgs>),
}

/// Arguments of `iom-viz map`.
#[derive(Debug, clap::Args)]
pub struct MapArgs {
    /// Mapping method: iom, iom-paper, dmm, epdm-x, epdm-y, epdm-z.
    #[arg(long, value_parser = parse_method)]
    pub method: Method,
    /// Input file, or - for standard input.
    #[arg(long, default_value = "-")]
    pub input: PathBuf,
    /// Output file, or - for standard output.
    #[arg(long, default_value = "-")]
    pub output: PathBuf,
    /// Worker threads that map lines (default: the available processors). The output is
    /// the same, in input order, for any count; 1 maps on the main thread.
    #[arg(long)]
    pub threads: Option<NonZeroUsize>,
}

/// clap value parser for [`Method`].
pub fn parse_method(name: &str) -> Result<Method, String> {
    name.parse::<Method>().map_err(|e| e.to_string())
}

/// clap value parser for a rate in Hz: a positive finite number.
pub fn parse_hz(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(hz) if hz.is_finite() && hz > 0.0 => Ok(hz),
        Ok(hz) => Err(format!("a rate must be a positive number of Hz, not {hz}")),
        Err(e) => Err(format!("{text:?}: {e}")),
    }
}

/// The rate of a recording's output topics: `Some` Hz, or `None` for every step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OutputsRate(pub Option<f64>);

/// The recorder's own rate ([`crate::formats::mcap_native::OUTPUTS_HZ`]).
#[cfg(feature = "recordings")]
impl Default for OutputsRate {
    fn default() -> Self {
        OutputsRate(Some(crate::formats::mcap_native::OUTPUTS_HZ))
    }
}

/// As [`parse_outputs_rate`] reads it (clap shows the default so).
impl std::fmt::Display for OutputsRate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.0 {
            Some(hz) => write!(f, "{hz}"),
            None => f.write_str("all"),
        }
    }
}

/// clap value parser for [`OutputsRate`]: a positive finite number of Hz, or `all` for
/// every step.
pub fn parse_outputs_rate(text: &str) -> Result<OutputsRate, String> {
    if text.trim().eq_ignore_ascii_case("all") {
        Ok(OutputsRate(None))
    } else {
        parse_hz(text)
            .map(|hz| OutputsRate(Some(hz)))
            .map_err(|e| format!("{e} (or `all` for every step)"))
    }
}

/// A κ from "x,y,z" (normalised; a zero or non-finite one refused).
pub fn parse_kappa(text: &str) -> anyhow::Result<crate::geometry::Axis> {
    let v: Vec<f64> = text
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|e| anyhow::anyhow!("--kappa {text:?}: {e}"))?;
    let a: [f64; 3] = v
        .try_into()
        .map_err(|_| anyhow::anyhow!("--kappa needs three numbers x,y,z"))?;
    Ok(crate::geometry::so3::axis_from("kappa", a)?)
}

/// A slave controller by its name (`pseudo_inverse`, `hierarchical_qp`).
pub fn parse_controller(name: &str) -> anyhow::Result<crate::robot::ControllerKind> {
    crate::robot::ControllerKind::from_name(name).ok_or_else(|| {
        anyhow::anyhow!(
            "unknown controller {name:?} (one of: {})",
            crate::robot::ControllerKind::ALL
                .map(|k| k.name())
                .join(", ")
        )
    })
}

fn is_dash(path: &Path) -> bool {
    path.as_os_str() == "-"
}

/// Run `iom-viz map`.
pub fn run_map(args: &MapArgs) -> anyhow::Result<ExitCode> {
    // Unbuffered here: the pipeline reads in chunks of its own.
    let input: Box<dyn Read + Send> = if is_dash(&args.input) {
        Box::new(io::stdin())
    } else {
        Box::new(
            File::open(&args.input)
                .map_err(|e| anyhow::anyhow!("cannot open input {}: {e}", args.input.display()))?,
        )
    };
    let output: Box<dyn Write> = if is_dash(&args.output) {
        Box::new(BufWriter::new(io::stdout().lock()))
    } else {
        Box::new(BufWriter::new(File::create(&args.output).map_err(|e| {
            anyhow::anyhow!("cannot create output {}: {e}", args.output.display())
        })?))
    };
    let pipeline = match args.threads {
        Some(n) => jsonl::Pipeline::with_threads(n),
        None => jsonl::Pipeline::default(),
    };
    let s = jsonl::map_parallel(
        args.method,
        &FopOptions::default(),
        input,
        output,
        &pipeline,
    )?;
    if s.failed > 0 {
        eprintln!(
            "iom-viz map: {} of {} lines failed (see their error lines)",
            s.failed, s.lines
        );
        Ok(ExitCode::FAILURE)
    } else {
        Ok(ExitCode::SUCCESS)
    }
}

/// Entry point of the binary.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    if cli.command.is_some()
        && (cli.urdf.is_some() || !cli.package_paths.is_empty() || cli.lesson.is_some())
    {
        eprintln!(
            "iom-viz: --urdf, --package-path and --lesson are for the app (no subcommand); \
             `serve` and `replay` take --robot"
        );
        return ExitCode::from(2);
    }
    let result = match cli.command {
        Some(Command::Map(a)) => run_map(&a),
        Some(Command::Experiment(a)) => experiment::run_experiment(&a),
        Some(Command::Robot(a)) => robot::run_robot(&a),
        #[cfg(all(feature = "recordings", feature = "ws-client"))]
        Some(Command::Record(a)) => record::run_record(&a),
        #[cfg(feature = "recordings")]
        Some(Command::Replay(a)) => replay::run_replay(&a),
        #[cfg(native_net)]
        Some(Command::Serve(a)) => serve::run_serve(&a),
        #[cfg(native_net)]
        Some(Command::MasterSim(a)) => master_sim::run_master_sim(&a),
        #[cfg(native_net)]
        Some(Command::Bridge(a)) => bridge::run_bridge(&a),
        // No subcommand opens the visualiser.
        #[cfg(feature = "app")]
        None => crate::app::run_native_with(crate::app::NativeStart {
            urdf: cli.urdf.as_ref().map(|p| p.display().to_string()),
            lesson: cli.lesson.as_ref().map(|p| p.display().to_string()),
            package_paths: cli
                .package_paths
                .iter()
                .map(|p| p.display().to_string())
                .collect(),
        })
        .map(|()| ExitCode::SUCCESS)
        .map_err(|e| anyhow::anyhow!("cannot open the app: {e}")),
        #[cfg(not(feature = "app"))]
        None => {
            eprintln!("iom-viz: no subcommand given; try `iom-viz --help`");
            Ok(ExitCode::from(2))
        }
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("iom-viz: {e:#}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outputs_rates_are_hz_or_all() {
        assert_eq!(parse_outputs_rate("100"), Ok(OutputsRate(Some(100.0))));
        assert_eq!(parse_outputs_rate(" 12.5 "), Ok(OutputsRate(Some(12.5))));
        assert_eq!(parse_outputs_rate("all"), Ok(OutputsRate(None)));
        assert_eq!(parse_outputs_rate("ALL"), Ok(OutputsRate(None)));
        for rate in [OutputsRate(Some(12.5)), OutputsRate(None)] {
            assert_eq!(parse_outputs_rate(&rate.to_string()), Ok(rate));
        }
        for bad in ["0", "-3", "inf", "NaN", "every", ""] {
            let e = parse_outputs_rate(bad).unwrap_err();
            assert!(e.contains("`all`"), "{bad}: {e}");
        }
    }
}

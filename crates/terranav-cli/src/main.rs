//! `terranav`: the command-line tool. Parses arguments, calls the library,
//! prints, and maps errors to a non-zero exit code (each cause of an error
//! once, [`out::chain`]); a closed standard output (`terranav … | head -1`)
//! ends it quietly with status 0 ([`out::is_closed_stdout`]).

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd;
mod config;
mod limits;
mod out;

/// Terrain-referenced visual navigation for multicopters without GNSS.
///
/// A downward camera frame is turned into a one-dimensional structural signal
/// (preprocess → geometric correction → grayscale → working area → scale →
/// linearise) and compared with reference signals by six recognition methods:
/// amplitude (AM), derivative (DM), DTW, DDTW, Fourier (FT) and wavelet (WT).
#[derive(Parser)]
#[command(name = "terranav", version, about, long_about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    #[command(flatten)]
    limits: limits::LimitArgs,
}

#[derive(Subcommand)]
enum Command {
    Signal(cmd::signal::Args),
    Compare(cmd::compare::Args),
    Config(cmd::config::Args),
    Base(cmd::base::Args),
    Locate(cmd::locate::Args),
    Eval(cmd::eval::Args),
    Adequacy(cmd::adequacy::Args),
    Paper(cmd::paper::Args),
    Identify(cmd::identify::Args),
    Demo(cmd::demo::Args),
    Simulate(cmd::simulate::Args),
    Run(cmd::run::Args),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    cli.limits.apply();
    let result = match cli.command {
        Command::Signal(args) => cmd::signal::run(args),
        Command::Compare(args) => cmd::compare::run(args),
        Command::Config(args) => cmd::config::run(args),
        Command::Base(args) => cmd::base::run(args),
        Command::Locate(args) => cmd::locate::run(args),
        Command::Eval(args) => cmd::eval::run(args),
        Command::Adequacy(args) => cmd::adequacy::run(args),
        Command::Paper(args) => cmd::paper::run(args),
        Command::Identify(args) => cmd::identify::run(args),
        Command::Demo(args) => cmd::demo::run(args),
        Command::Simulate(args) => cmd::simulate::run(args),
        Command::Run(args) => cmd::run::run(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) if out::is_closed_stdout(&err) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("terranav: error: {}", out::chain(&err));
            ExitCode::FAILURE
        }
    }
}

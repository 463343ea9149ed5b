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
    keep_freed_heap();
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

/// Keeps the heap that a frame frees for the next frame. glibc's malloc
/// gives the top of the heap back to the system as soon as 128 kB of it are
/// free, so the few megabytes of windows and features a frame allocates and
/// frees were page-faulted in anew for every frame: 13 `brk` calls a frame
/// and about a fifth of a small frame's time (2.5 → 2.0 ms on 73 px frames,
/// docs/speed.md, "A coarse map: small frames"). Freed memory is kept up to 64 MiB, and blocks of
/// up to 32 MiB come from the heap rather than from a fresh `mmap` each
/// time (fixing one parameter turns off glibc's adaptive thresholds, so
/// both are set). The peak memory is unchanged: what is kept was in use.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
fn keep_freed_heap() {
    // SAFETY: `mallopt` only sets two of glibc's allocator parameters; it
    // is called once, first thing in `main`, before any other thread runs.
    #[allow(unsafe_code)]
    unsafe {
        libc::mallopt(libc::M_TRIM_THRESHOLD, 64 << 20);
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
    }
}

/// Other allocators keep their own policy.
#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn keep_freed_heap() {}

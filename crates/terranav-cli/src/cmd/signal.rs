//! `terranav signal`.

/// Arguments of `terranav signal`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `terranav signal`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let Args {} = args;
    Ok(())
}

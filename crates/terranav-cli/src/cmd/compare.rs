//! `terranav compare`.

/// Arguments of `terranav compare`.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `terranav compare`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let Args {} = args;
    Ok(())
}

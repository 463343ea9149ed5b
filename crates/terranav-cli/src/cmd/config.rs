//! `terranav config`: prints the default pipeline configuration.

use crate::config::PipelineConfig;
use crate::out::out;

/// Print the default pipeline configuration as TOML.
///
/// The output is a complete, commented configuration file: save it, edit the
/// keys you want to change, and pass it with `--config FILE`. Unknown keys in
/// a configuration file are errors.
#[derive(clap::Args)]
pub struct Args {}

/// Runs `terranav config`.
pub fn run(_args: Args) -> anyhow::Result<()> {
    out!("{}", PipelineConfig::default().to_toml()?)?;
    Ok(())
}

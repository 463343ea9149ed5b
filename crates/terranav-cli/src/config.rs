//! The pipeline configuration file (TOML): `[signal]` is the library's
//! `SignalConfig` (every step of §3.2 and each method's linearisation),
//! `[methods]` its `MethodConfig`. Every key is optional; unknown keys are
//! errors that name the key and line.

use std::path::Path;

use anyhow::Context;
use serde::{Deserialize, Serialize};
use terranav::{MethodConfig, SignalConfig};

/// Everything that decides how signals are made and compared.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PipelineConfig {
    /// How frames become structural signals.
    pub signal: SignalConfig,
    /// Parameters of the recognition methods.
    pub methods: MethodConfig,
}

impl PipelineConfig {
    /// Reads `path`, or the defaults when `None`; validates either.
    pub fn load(path: Option<&Path>) -> anyhow::Result<Self> {
        let config = match path {
            None => PipelineConfig::default(),
            Some(path) => {
                let text = terranav::io::limits::read_toml_text(path)
                    .with_context(|| format!("cannot read config file {}", path.display()))?;
                toml::from_str(&text)
                    .map_err(|e| anyhow::anyhow!("config file {}: {e}", path.display()))?
            }
        };
        config.validate(path)?;
        Ok(config)
    }

    /// Checks both sections.
    pub fn validate(&self, path: Option<&Path>) -> anyhow::Result<()> {
        let origin = path.map_or("default configuration".to_string(), |p| {
            format!("config file {}", p.display())
        });
        self.signal
            .validate()
            .with_context(|| format!("{origin}, [signal]"))?;
        self.methods
            .validate()
            .with_context(|| format!("{origin}, [methods]"))?;
        Ok(())
    }

    /// The configuration as TOML text, with a header comment.
    pub fn to_toml(&self) -> anyhow::Result<String> {
        let body = toml::to_string_pretty(self).context("cannot serialise the configuration")?;
        Ok(format!(
            "# terranav pipeline configuration (defaults). Every key is optional.\n\
             # Use with --config FILE on signal, compare, adequacy.\n\n{body}"
        ))
    }
}

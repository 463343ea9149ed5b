//! One module per subcommand: its `Args` (clap) and its `run`.

pub mod adequacy;
pub mod compare;
pub mod identify;
pub mod paper;
pub mod signal;

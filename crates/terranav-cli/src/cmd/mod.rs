//! One module per subcommand: its `Args` (clap) and its `run`.

pub mod compare;
pub mod signal;

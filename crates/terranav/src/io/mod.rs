//! Files: image frames, plots.

pub mod frame;
pub mod plot;

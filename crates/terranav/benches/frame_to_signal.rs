//! Frame-to-signal benchmark (placeholder until the imagery bench lands).
fn main() {}

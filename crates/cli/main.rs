//! The `scoutflow` command line.
fn main() {}

//! The `alpha` command.
fn main() {}

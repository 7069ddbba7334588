//! The `dodger` command.
fn main() {}

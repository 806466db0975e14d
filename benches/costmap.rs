//! Bench of the cost-map pipeline (filled in with vern-costmap).
fn main() {}

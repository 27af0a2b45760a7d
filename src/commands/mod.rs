//! The work of each `glimpse` command, one module per command, and what several share
//! ([`common`], the progress bar in [`progress`]); `src/main.rs` only parses the command line,
//! installs logging and calls these.

pub mod bench;
pub mod chart;
pub mod common;
pub mod compare;
pub mod estimate;
pub mod info;
pub mod progress;
pub mod reference;
pub mod render;
pub mod report;
pub mod segment;

//! One module per subcommand area; each owns its clap arguments and its `run` function.

pub mod grid;
pub mod networks;
pub mod policies;
pub mod run;
pub mod sumo;

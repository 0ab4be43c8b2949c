//! One module per subcommand; each parses its flags and calls a library's `run`.

pub mod clean;
pub mod learn;
pub mod map;
pub mod nodes;
pub mod pool;
pub mod radio;
pub mod run;
pub mod sweep;

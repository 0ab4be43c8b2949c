//! `robowire map`: floor inspection.

use anyhow::Result;
use clap::{Args, Subcommand};
use robowire_world::map::Grid;
use std::path::PathBuf;
use std::process::ExitCode;

/// `robowire map ...`
#[derive(Args, Debug)]
pub struct MapCmd {
    #[command(subcommand)]
    what: MapWhat,
}

#[derive(Subcommand, Debug)]
enum MapWhat {
    /// Width, height, free and obstacle cells, connected free components
    Stats {
        /// A MovingAI .map file [default: the embedded default floor]
        file: Option<PathBuf>,
    },
    /// Print the embedded default floor in MovingAI format
    Default,
}

impl MapCmd {
    /// Runs the subcommand.
    pub fn execute(self) -> Result<ExitCode> {
        match self.what {
            MapWhat::Stats { file } => {
                let (name, grid) = match &file {
                    Some(f) => (f.display().to_string(), Grid::load(f)?),
                    None => ("embedded default floor".to_string(), Grid::default_floor()),
                };
                println!("map {name}\n{}", grid.stats());
            }
            MapWhat::Default => print!("{}", robowire_world::map::DEFAULT_FLOOR),
        }
        Ok(ExitCode::SUCCESS)
    }
}

//! `robowire map`: floor inspection.

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use robowire_proto::map::Grid;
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
    /// Write the generated map corpus (every family, small and large) as MovingAI files
    Corpus {
        /// Output folder
        #[arg(long, value_name = "DIR", default_value = "maps/corpus")]
        out: PathBuf,
    },
    /// Write the floors for runs of hundreds of robots (256 x 256) as MovingAI files
    Scale {
        /// Output folder
        #[arg(long, value_name = "DIR", default_value = "maps/scale")]
        out: PathBuf,
    },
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
            MapWhat::Default => print!("{}", robowire_proto::map::DEFAULT_FLOOR),
            MapWhat::Corpus { out } => write_specs(robowire_world::corpus::CORPUS, &out)?,
            MapWhat::Scale { out } => write_specs(robowire_world::corpus::SCALE, &out)?,
        }
        Ok(ExitCode::SUCCESS)
    }
}

/// Writes the generated floors of `specs` into `out`, one `NAME.map` each.
fn write_specs(specs: &[robowire_world::corpus::Spec], out: &std::path::Path) -> Result<()> {
    use robowire_world::corpus::generate;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    for spec in specs {
        let grid = generate(spec);
        let path = out.join(format!("{}.map", spec.name()));
        robowire_proto::files::write_atomic(&path, grid.to_movingai())
            .with_context(|| format!("cannot write {}", path.display()))?;
        let s = grid.stats();
        println!(
            "{}  {} x {}, {} free",
            path.display(),
            s.width,
            s.height,
            s.free
        );
    }
    Ok(())
}

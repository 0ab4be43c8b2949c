//! `robowire report RUN [RUN...]`: a self-contained HTML page (`report/index.html`) of what the
//! robots did: the floor with every path and a visit heat map, coverage over ticks with the
//! lower bound, the time-use split, the link matrix, the alignment timeline, the learning
//! rounds, and every figure of `summary.json` explained; several runs also side by side.
//! Everything is inline (no network): the file can be mailed or archived as it is.

mod beliefs;
mod data;
mod explain;
mod page;
mod plots;
pub mod svg;

use anyhow::{Context, Result};
use clap::Args;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// `robowire report`
#[derive(Args, Debug)]
pub struct ReportCmd {
    /// Run folders (written by `robowire run`)
    #[arg(required = true, value_name = "RUN")]
    runs: Vec<PathBuf>,
    /// Folder to write index.html into [default: RUN/report for one run, ./report for several]
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
}

impl ReportCmd {
    /// Writes the report and prints its path.
    pub fn execute(self) -> Result<ExitCode> {
        let out = self
            .out
            .clone()
            .unwrap_or_else(|| match self.runs.as_slice() {
                [one] => one.join("report"),
                _ => PathBuf::from("report"),
            });
        let path = write(&self.runs, &out)?;
        println!("report      {}", path.display());
        Ok(ExitCode::SUCCESS)
    }
}

/// Writes the report of the run folders `runs` into `out/index.html`; returns its path.
pub fn write(runs: &[PathBuf], out: &Path) -> Result<PathBuf> {
    let data = runs
        .iter()
        .map(|r| data::RunData::read(r))
        .collect::<Result<Vec<_>>>()?;
    let title = match data.as_slice() {
        [one] => format!("robowire run {}", one.name),
        many => format!("robowire: {} runs", many.len()),
    };
    let html = page::page(&title, &data);
    std::fs::create_dir_all(out)
        .with_context(|| format!("--out {}: cannot create the folder", out.display()))?;
    let path = out.join("index.html");
    robowire_proto::files::write_atomic(&path, html)
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(path)
}

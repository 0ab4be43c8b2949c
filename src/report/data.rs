//! Reading a run folder for the report: `summary.json`, `scenario.toml` and its floor, and the
//! CSV files both engines write. A file that is missing (a run of an older version, a broker
//! that was killed) is `None` and the report says so; a file that is there but broken is an
//! error naming the file and line.

use super::plots::{Found, LinkCell};
use crate::scenario_args::ScenarioArgs;
use crate::summary::Summary;
use anyhow::{bail, Context, Result};
use robowire_proto::map::Grid;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Each robot's cells in tick order.
pub type PathMap = BTreeMap<u16, Vec<(i32, i32)>>;

/// Each link's counts: `(from, to)`, `None` for the center.
pub type LinkMap = BTreeMap<(Option<u16>, Option<u16>), LinkCell>;

/// One tick of `timeseries.csv`, the columns the report draws.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Tick {
    /// The tick.
    pub tick: u64,
    /// Clean over free cells after it.
    pub coverage: f64,
    /// Offsets the robots knew.
    pub offsets_known: u64,
}

/// What the report reads from one run folder.
#[derive(Debug)]
pub struct RunData {
    /// Its name, to label the run.
    pub name: String,
    /// `summary.json`, typed.
    pub summary: Summary,
    /// `summary.json` as written, for the table of every figure.
    pub json: serde_json::Value,
    /// The floor.
    pub grid: Grid,
    /// `timeseries.csv`.
    pub series: Option<Vec<Tick>>,
    /// `paths.csv`: each robot's cells in tick order.
    pub paths: Option<PathMap>,
    /// `links.csv`: `(from, to)` → counts; `None` for the center, queue drops left out.
    pub links: Option<LinkMap>,
    /// `offsets.csv`.
    pub offsets: Option<Vec<Found>>,
    /// Each robot's last believed map, from `run.mcap`.
    pub beliefs: Option<Vec<super::beliefs::Believed>>,
}

/// A CSV file's rows as maps from column name to cell, with the file and line for errors.
struct Csv {
    path: PathBuf,
    header: Vec<String>,
    rows: Vec<(usize, Vec<String>)>,
}

impl Csv {
    fn read(path: &Path) -> Result<Option<Csv>> {
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
        };
        let mut lines = text.lines().enumerate();
        let Some((_, head)) = lines.next() else {
            bail!("{}: empty, not even a header", path.display());
        };
        let header: Vec<String> = head.split(',').map(str::to_string).collect();
        let mut rows = Vec::new();
        for (n, line) in lines {
            let cells: Vec<String> = line.split(',').map(str::to_string).collect();
            if cells.len() != header.len() {
                bail!(
                    "{}:{}: {} cells, the header has {}",
                    path.display(),
                    n + 1,
                    cells.len(),
                    header.len()
                );
            }
            rows.push((n + 1, cells));
        }
        Ok(Some(Csv {
            path: path.to_path_buf(),
            header,
            rows,
        }))
    }

    fn column(&self, name: &str) -> Result<usize> {
        self.header
            .iter()
            .position(|h| h == name)
            .with_context(|| format!("{}: no column `{name}`", self.path.display()))
    }

    /// Cell `name` of every row, parsed.
    fn parse<T: std::str::FromStr>(&self, name: &str) -> Result<Vec<T>> {
        let k = self.column(name)?;
        self.rows
            .iter()
            .map(|(n, r)| {
                r[k].parse::<T>().map_err(|_| {
                    anyhow::anyhow!(
                        "{}:{n}: column `{name}`: `{}` is not a number",
                        self.path.display(),
                        r[k]
                    )
                })
            })
            .collect()
    }

    fn strings(&self, name: &str) -> Result<Vec<String>> {
        let k = self.column(name)?;
        Ok(self.rows.iter().map(|(_, r)| r[k].clone()).collect())
    }
}

fn series(dir: &Path) -> Result<Option<Vec<Tick>>> {
    let Some(csv) = Csv::read(&dir.join("timeseries.csv"))? else {
        return Ok(None);
    };
    let (t, c, o) = (
        csv.parse::<u64>("tick")?,
        csv.parse::<f64>("coverage")?,
        csv.parse::<u64>("offsets_known")?,
    );
    Ok(Some(
        (0..t.len())
            .map(|i| Tick {
                tick: t[i],
                coverage: c[i],
                offsets_known: o[i],
            })
            .collect(),
    ))
}

fn paths(dir: &Path) -> Result<Option<PathMap>> {
    let Some(csv) = Csv::read(&dir.join("paths.csv"))? else {
        return Ok(None);
    };
    let (r, x, y) = (
        csv.parse::<u16>("robot")?,
        csv.parse::<i32>("x")?,
        csv.parse::<i32>("y")?,
    );
    let mut out: BTreeMap<u16, Vec<(i32, i32)>> = BTreeMap::new();
    for i in 0..r.len() {
        out.entry(r[i]).or_default().push((x[i], y[i]));
    }
    Ok(Some(out))
}

fn links(dir: &Path) -> Result<Option<LinkMap>> {
    let path = dir.join("links.csv");
    let Some(csv) = Csv::read(&path)? else {
        return Ok(None);
    };
    let (from, to) = (csv.strings("from")?, csv.strings("to")?);
    let delivered = csv.parse::<u64>("delivered")?;
    let reasons = ["loss", "range", "malformed"];
    let counts: Vec<Vec<u64>> = reasons
        .iter()
        .map(|r| csv.parse::<u64>(r))
        .collect::<Result<_>>()?;
    let who = |s: &str, n: usize| -> Result<Option<u16>> {
        match s {
            "center" => Ok(None),
            _ => s.parse().map(Some).with_context(|| {
                format!(
                    "{}:{n}: `{s}` is neither a robot nor `center`",
                    path.display()
                )
            }),
        }
    };
    let mut out = BTreeMap::new();
    for (i, (n, _)) in csv.rows.iter().enumerate() {
        if to[i].is_empty() {
            continue; // the sender's queue drops: in summary.json, not on a link
        }
        let cell = LinkCell {
            delivered: delivered[i],
            dropped: reasons
                .iter()
                .zip(&counts)
                .map(|(r, c)| (*r, c[i]))
                .collect(),
        };
        out.insert((who(&from[i], *n)?, who(&to[i], *n)?), cell);
    }
    Ok(Some(out))
}

fn offsets(dir: &Path) -> Result<Option<Vec<Found>>> {
    let Some(csv) = Csv::read(&dir.join("offsets.csv"))? else {
        return Ok(None);
    };
    let (t, r, p) = (
        csv.parse::<u64>("tick")?,
        csv.parse::<u16>("robot")?,
        csv.parse::<u16>("peer")?,
    );
    let (m, ok) = (csv.strings("method")?, csv.parse::<bool>("right")?);
    Ok(Some(
        (0..t.len())
            .map(|i| Found {
                tick: t[i],
                robot: r[i],
                peer: p[i],
                method: m[i].clone(),
                right: ok[i],
            })
            .collect(),
    ))
}

impl RunData {
    /// Reads the run folder `dir`.
    pub fn read(dir: &Path) -> Result<RunData> {
        let path = dir.join("summary.json");
        let text = std::fs::read_to_string(&path).with_context(|| {
            format!(
                "{}: cannot read it (is {} a run folder?)",
                path.display(),
                dir.display()
            )
        })?;
        let json: serde_json::Value =
            serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
        let summary: Summary = serde_json::from_value(json.clone())
            .with_context(|| format!("{}: not a robowire summary", path.display()))?;
        let (_, grid) = ScenarioArgs {
            scenario: Some(dir.join("scenario.toml")),
            ..ScenarioArgs::default()
        }
        .resolve()
        .with_context(|| format!("{}: the run's scenario and floor", dir.display()))?;
        let name = dir
            .canonicalize()
            .unwrap_or_else(|_| dir.to_path_buf())
            .file_name()
            .map_or_else(
                || dir.display().to_string(),
                |n| n.to_string_lossy().into_owned(),
            );
        Ok(RunData {
            name,
            summary,
            json,
            series: series(dir)?,
            paths: paths(dir)?,
            links: links(dir)?,
            offsets: offsets(dir)?,
            beliefs: super::beliefs::read(dir, grid.height())?,
            grid,
        })
    }

    /// Robot-ticks per cell, from the paths.
    pub fn visits(&self) -> BTreeMap<(i32, i32), u64> {
        let mut v = BTreeMap::new();
        for cells in self.paths.iter().flat_map(|p| p.values()) {
            for c in cells {
                *v.entry(*c).or_default() += 1;
            }
        }
        v
    }
}

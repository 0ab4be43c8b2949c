//! `robowire fuzz`: a mutational fuzzer for every decoder of foreign input (see [`targets`]).
//! Each target starts from its seed corpus (committed under `fuzz/corpus/<target>/`, or made
//! from a short real run when the folder is missing), mutates it ([`mutate`]) and feeds the
//! inputs one by one under `catch_unwind`; a panic or a round trip that does not come back is
//! a finding, saved with the input that caused it, and a watchdog saves the input and fails
//! the process when one input takes longer than [`HANG`]. Prints a table, writes `fuzz.csv`.

pub mod mutate;
pub mod targets;

use anyhow::{Context, Result};
use clap::Args;
use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};
use targets::{Harness, Target, Verdict};

/// One input longer than this is a hang.
pub const HANG: Duration = Duration::from_secs(10);

/// `robowire fuzz`
#[derive(Args, Debug)]
pub struct FuzzCmd {
    /// Targets, comma-separated: envelope, frame, hearing, scenario, map, key [default: all]
    #[arg(long, value_delimiter = ',', value_parser = Target::parse)]
    targets: Vec<Target>,
    /// Inputs per target
    #[arg(long, default_value_t = 100_000, value_parser = clap::value_parser!(u64).range(1..))]
    inputs: u64,
    /// Seed of the mutations
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// The seed corpus: one folder per target [default: fuzz/corpus, made from a short run
    /// where a target's folder is missing]
    #[arg(long, value_name = "DIR", default_value = "fuzz/corpus")]
    corpus: PathBuf,
    /// Write the seed inputs into the corpus folder (made afresh from a short run) and stop
    #[arg(long)]
    write_corpus: bool,
    /// Targets fuzzed at once, one per thread [default: every core]
    #[arg(long, value_parser = crate::cmd::pool::parse_jobs)]
    jobs: Option<usize>,
    /// Where findings and fuzz.csv go
    #[arg(long, value_name = "DIR", default_value = "fuzz-findings")]
    out: PathBuf,
}

/// One target's tally.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Tally {
    /// Inputs fed.
    pub inputs: u64,
    /// Inputs the decoder accepted.
    pub accepted: u64,
    /// Inputs that panicked.
    pub panics: u64,
    /// The slowest input, in microseconds.
    pub slowest_us: u64,
    /// Wall time of the whole target.
    pub seconds: f64,
    /// The first finding's message.
    pub first_panic: Option<String>,
}

impl FuzzCmd {
    /// Runs the fuzzer.
    pub fn execute(self) -> Result<ExitCode> {
        let targets = if self.targets.is_empty() {
            Target::ALL.to_vec()
        } else {
            self.targets.clone()
        };
        if self.write_corpus {
            for t in &targets {
                let n = write_corpus(&self.corpus, *t)?;
                println!("{}: {n} seed inputs in {}", t.name(), self.corpus.display());
            }
            return Ok(ExitCode::SUCCESS);
        }
        let corpora: Vec<_> = targets
            .iter()
            .map(|t| load_corpus(&self.corpus, *t))
            .collect::<Result<_>>()?;
        std::fs::create_dir_all(&self.out)
            .with_context(|| format!("--out {}: cannot create it", self.out.display()))?;
        quiet_panics();
        // Each target runs on a worker of its own, watched by its own watchdog; the tallies do
        // not depend on the worker count (each target's mutations come from its own seed).
        let work: Vec<_> = targets.into_iter().zip(corpora).collect();
        let jobs = crate::cmd::pool::jobs(self.jobs).min(work.len());
        let tallies = crate::cmd::pool::map(&work, jobs, "fuzz", |_, (t, corpus)| {
            let watch = Watchdog::start(self.out.clone());
            fuzz(*t, corpus, self.inputs, self.seed, &self.out, &watch)
        })?;
        let rows: Vec<(Target, Tally)> = work.iter().map(|(t, _)| *t).zip(tallies).collect();
        for (i, (t, tally)) in rows.iter().enumerate() {
            print_row(*t, tally, i == 0);
        }
        let csv = to_csv(&rows);
        robowire_proto::files::write_atomic(self.out.join("fuzz.csv"), csv)?;
        let found: u64 = rows.iter().map(|(_, t)| t.panics).sum();
        if found > 0 {
            eprintln!("{found} findings; the inputs are in {}", self.out.display());
            return Ok(ExitCode::from(1));
        }
        Ok(ExitCode::SUCCESS)
    }
}

/// Feeds `inputs` mutations of `corpus` to `target`.
pub fn fuzz(
    target: Target,
    corpus: &[Vec<u8>],
    inputs: u64,
    seed: u64,
    out: &Path,
    watch: &Watchdog,
) -> Result<Tally> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed ^ target as u64);
    let mut harness = Harness::new(target);
    let mut tally = Tally::default();
    let started = Instant::now();
    for i in 0..inputs {
        let base = &corpus[rng.gen_range(0..corpus.len())];
        let other = &corpus[rng.gen_range(0..corpus.len())];
        // Every 64th input is a seed itself, so the decoders' accepting paths stay exercised.
        let input = if i % 64 == 0 {
            base.clone()
        } else {
            mutate::mutate(&mut rng, base, other, target.text())
        };
        watch.begin(target, &input);
        let t0 = Instant::now();
        let verdict =
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| harness.feed(&input)));
        tally.slowest_us = tally.slowest_us.max(t0.elapsed().as_micros() as u64);
        watch.end();
        tally.inputs += 1;
        match verdict {
            Ok(Verdict::Accepted) => tally.accepted += 1,
            Ok(Verdict::Refused) => {}
            Err(_) => {
                tally.panics += 1;
                let path = out.join(format!("{}-panic-{}.bin", target.name(), tally.panics));
                robowire_proto::files::write_atomic(&path, &input)?;
                tally.first_panic.get_or_insert_with(last_panic);
                harness.reset();
            }
        }
    }
    tally.seconds = started.elapsed().as_secs_f64();
    Ok(tally)
}

fn print_row(t: Target, tally: &Tally, first: bool) {
    if first {
        println!(
            "{:<10} {:>10} {:>10} {:>7} {:>11} {:>12}",
            "target", "inputs", "accepted", "panics", "slowest µs", "inputs/s"
        );
    }
    println!(
        "{:<10} {:>10} {:>10} {:>7} {:>11} {:>12.0}",
        t.name(),
        tally.inputs,
        tally.accepted,
        tally.panics,
        tally.slowest_us,
        tally.inputs as f64 / tally.seconds.max(1e-9)
    );
    if let Some(m) = &tally.first_panic {
        println!("  first panic: {m}");
    }
}

fn to_csv(rows: &[(Target, Tally)]) -> String {
    let mut s = String::from("target,inputs,accepted,panics,slowest_us,seconds\n");
    for (t, r) in rows {
        s.push_str(&format!(
            "{},{},{},{},{},{:.3}\n",
            t.name(),
            r.inputs,
            r.accepted,
            r.panics,
            r.slowest_us,
            r.seconds
        ));
    }
    s
}

/// The corpus of `target` under `dir`, or seeds made now when its folder is missing.
pub fn load_corpus(dir: &Path, target: Target) -> Result<Vec<Vec<u8>>> {
    let folder = dir.join(target.name());
    if !folder.is_dir() {
        let seeds = targets::seeds(target);
        anyhow::ensure!(
            !seeds.is_empty(),
            "{}: a short run gave no seeds",
            target.name()
        );
        return Ok(seeds);
    }
    let mut files: Vec<PathBuf> = std::fs::read_dir(&folder)
        .with_context(|| format!("--corpus {}: cannot list it", folder.display()))?
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    let corpus: Vec<Vec<u8>> = files
        .iter()
        .map(|p| std::fs::read(p).with_context(|| format!("cannot read {}", p.display())))
        .collect::<Result<_>>()?;
    if corpus.is_empty() {
        anyhow::bail!("--corpus {}: no seed inputs in it", folder.display());
    }
    Ok(corpus)
}

/// Writes `target`'s seeds into `dir/<target>/seed-NNN`, replacing the folder's seeds.
pub fn write_corpus(dir: &Path, target: Target) -> Result<usize> {
    let folder = dir.join(target.name());
    if folder.is_dir() {
        std::fs::remove_dir_all(&folder)
            .with_context(|| format!("cannot replace {}", folder.display()))?;
    }
    std::fs::create_dir_all(&folder)
        .with_context(|| format!("cannot create {}", folder.display()))?;
    let seeds = targets::seeds(target);
    for (i, s) in seeds.iter().enumerate() {
        robowire_proto::files::write_atomic(folder.join(format!("seed-{i:03}")), s)?;
    }
    Ok(seeds.len())
}

thread_local! {
    static LAST_PANIC: std::cell::RefCell<String> = const { std::cell::RefCell::new(String::new()) };
}

/// Panics are findings, counted and saved: their messages are kept for the table instead of
/// printed one by one.
fn quiet_panics() {
    std::panic::set_hook(Box::new(|info| {
        let at = info
            .location()
            .map(|l| format!(" at {}:{}", l.file(), l.line()))
            .unwrap_or_default();
        let msg = info
            .payload()
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| info.payload().downcast_ref::<String>().cloned())
            .unwrap_or_default();
        LAST_PANIC.with(|p| *p.borrow_mut() = format!("{msg}{at}"));
    }));
}

fn last_panic() -> String {
    LAST_PANIC.with(|p| p.borrow().clone())
}

/// Watches the input being fed: one that takes longer than [`HANG`] is saved and the process
/// fails, naming it (an endless loop cannot be unwound).
pub struct Watchdog {
    started_ms: Arc<AtomicU64>,
    current: Arc<Mutex<(Target, Vec<u8>)>>,
    epoch: Instant,
}

impl Watchdog {
    /// Starts the watching thread; findings go to `out`.
    pub fn start(out: PathBuf) -> Watchdog {
        let w = Watchdog {
            started_ms: Arc::new(AtomicU64::new(0)),
            current: Arc::new(Mutex::new((Target::Key, Vec::new()))),
            epoch: Instant::now(),
        };
        let (started, current, epoch) = (w.started_ms.clone(), w.current.clone(), w.epoch);
        std::thread::spawn(move || loop {
            std::thread::sleep(Duration::from_millis(500));
            let s = started.load(Ordering::Relaxed);
            let now = epoch.elapsed().as_millis() as u64;
            if s > 0 && now.saturating_sub(s) > HANG.as_millis() as u64 {
                let (t, input) = match current.lock() {
                    Ok(g) => g.clone(),
                    Err(_) => (Target::Key, Vec::new()),
                };
                let path = out.join(format!("{}-hang.bin", t.name()));
                let _ = robowire_proto::files::write_atomic(&path, &input);
                eprintln!(
                    "{}: an input took longer than {HANG:?}: {}",
                    t.name(),
                    path.display()
                );
                std::process::exit(1);
            }
        });
        w
    }

    fn begin(&self, t: Target, input: &[u8]) {
        if let Ok(mut g) = self.current.lock() {
            g.0 = t;
            g.1.clear();
            g.1.extend_from_slice(input);
        }
        let ms = self.epoch.elapsed().as_millis() as u64;
        self.started_ms.store(ms.max(1), Ordering::Relaxed);
    }

    fn end(&self) {
        self.started_ms.store(0, Ordering::Relaxed);
    }
}

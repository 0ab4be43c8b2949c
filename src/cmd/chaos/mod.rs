//! `robowire chaos --trials N`: runs the embedded default floor again and again as processes,
//! each trial under a seeded random fault script ([`script`]): exact kills and pauses past the
//! deadline (`--kill`, `--pause`), SIGSTOP / SIGCONT and SIGKILL of random children at random
//! moments, the launcher itself killed (SIGKILL, SIGTERM, SIGHUP), restarts on or off. A
//! watchdog stops a trial that hangs. After each trial it counts the domain's leftover shared
//! memory and lock files and the processes still alive, then removes them so the next trial
//! starts clean. Prints a table and writes `chaos.csv`; exits 1 unless every trial was sane.

pub mod script;

use anyhow::{Context, Result};
use clap::Args;
use rand::SeedableRng;
use robowire_proto::transport::Domain;
use script::{Fault, Observed, Script, Verdict, Who};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitCode, Stdio};
use std::time::{Duration, Instant};

/// `robowire chaos`
#[derive(Args, Debug)]
pub struct ChaosCmd {
    /// Trials
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u32).range(1..))]
    trials: u32,
    /// Seed of the fault scripts
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Robots per run
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u16).range(2..=32))]
    agents: u16,
    /// Output folder: one run folder per trial, chaos.csv
    #[arg(long, value_name = "DIR", default_value = "chaos")]
    out: PathBuf,
    /// Seconds after which a trial counts as hung and is stopped
    #[arg(long, default_value_t = 180, value_parser = clap::value_parser!(u64).range(10..))]
    limit_s: u64,
}

/// One trial's line of the table.
#[derive(Clone, Debug)]
pub struct Row {
    trial: u32,
    script: Script,
    observed: Observed,
    verdict: Verdict,
    leftovers: usize,
    orphans: usize,
    seconds: f64,
}

impl ChaosCmd {
    /// Runs the trials.
    pub fn execute(self) -> Result<ExitCode> {
        std::fs::create_dir_all(&self.out)
            .with_context(|| format!("--out {}: cannot create it", self.out.display()))?;
        let exe = std::env::current_exe().context("cannot find this executable")?;
        let mut rows = Vec::new();
        for i in 0..self.trials {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(robowire_proto::hash::mix(
                self.seed ^ (u64::from(i) << 32),
            ));
            let script = Script::draw(&mut rng, self.agents, 2_000);
            let row = self.trial(&exe, i, script)?;
            println!(
                "trial {:>3}  {:<30} {:>5.1} s  {}{}",
                row.trial,
                row.verdict.label(),
                row.seconds,
                row.script.label(),
                if row.leftovers + row.orphans > 0 {
                    format!(
                        "  LEFT {} entries, {} processes",
                        row.leftovers, row.orphans
                    )
                } else {
                    String::new()
                }
            );
            rows.push(row);
        }
        robowire_proto::files::write_atomic(self.out.join("chaos.csv"), to_csv(&rows))?;
        let ok = print_table(&rows);
        Ok(if ok {
            ExitCode::SUCCESS
        } else {
            ExitCode::from(1)
        })
    }

    fn trial(&self, exe: &Path, i: u32, script: Script) -> Result<Row> {
        let domain = Domain::new(&Domain::unique_name("chao"))?;
        let dir = self.out.join(format!("trial-{i:03}"));
        let budget = 3 * robowire_proto::map::Grid::default_floor().free_cells();
        let mut args: Vec<String> = [
            "run",
            "-q",
            "--no-record",
            "--tick-deadline-ms",
            "200",
            "--agents",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect();
        args.extend([
            self.agents.to_string(),
            "--max-ticks".into(),
            budget.to_string(),
        ]);
        args.extend(["--domain".into(), domain.name().to_string()]);
        args.extend(["--out".into(), dir.display().to_string()]);
        args.extend(script.run_flags());
        let log = std::fs::File::create(self.out.join(format!("trial-{i:03}.out")))?;
        let started = Instant::now();
        let mut child = Command::new(exe)
            .args(&args)
            .stdin(Stdio::null())
            .stdout(log.try_clone()?)
            .stderr(log)
            .spawn()
            .context("cannot start a trial's run")?;
        let limit = Duration::from_secs(self.limit_s);
        let (status, hung) = drive(&mut child, &domain, &script, limit)?;
        let seconds = started.elapsed().as_secs_f64();
        let (leftovers, orphans) = settle(&domain);
        let mut observed = read_summary(&dir);
        observed.hung = hung;
        use std::os::unix::process::ExitStatusExt;
        observed.exit = status.code();
        observed.signal = status.signal();
        let verdict = script::judge(&script, &observed);
        Ok(Row {
            trial: i,
            script,
            observed,
            verdict,
            leftovers,
            orphans,
            seconds,
        })
    }
}

/// The external faults as a timeline: `(ms after launch, what, to whom)`.
fn timeline(script: &Script) -> Vec<(u64, i32, Option<Who>)> {
    let mut events = Vec::new();
    for f in &script.faults {
        match f {
            Fault::Stop(w, at, ms) => {
                events.push((*at, libc::SIGSTOP, Some(w.clone())));
                events.push((at + ms, libc::SIGCONT, Some(w.clone())));
            }
            Fault::Signal(w, at) => events.push((*at, libc::SIGKILL, Some(w.clone()))),
            Fault::Launcher(sig, at) => events.push((*at, *sig, None)),
            Fault::Kill(..) | Fault::Pause(..) => {}
        }
    }
    events.sort_by_key(|e| e.0);
    events
}

/// Plays the external faults on the running trial until it exits, or stops it past `limit`.
fn drive(
    child: &mut Child,
    domain: &Domain,
    script: &Script,
    limit: Duration,
) -> Result<(std::process::ExitStatus, bool)> {
    let started = Instant::now();
    let mut events = timeline(script).into_iter().peekable();
    loop {
        if let Some(status) = child.try_wait()? {
            return Ok((status, false));
        }
        let now = started.elapsed().as_millis() as u64;
        while let Some((_, sig, who)) = events.next_if(|e| e.0 <= now) {
            let pid = match &who {
                None => Some(child.id() as i32),
                Some(w) => domain_pids(domain.name())
                    .into_iter()
                    .find(|(_, role)| *role == w.name())
                    .map(|(p, _)| p),
            };
            if let Some(pid) = pid {
                // SAFETY: kill(2) on a pid just read; the worst case is ESRCH.
                unsafe { libc::kill(pid, sig) };
            }
        }
        if started.elapsed() > limit {
            let _ = child.kill();
            return Ok((child.wait()?, true));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// After a trial: continues any stopped process of the domain, waits up to 6 s for them all to
/// be gone, then counts what is left (leftover entries, live processes) and removes it.
fn settle(domain: &Domain) -> (usize, usize) {
    let until = Instant::now() + Duration::from_secs(6);
    loop {
        let pids = domain_pids(domain.name());
        for (p, _) in &pids {
            // SAFETY: kill(2) on a pid just read.
            unsafe { libc::kill(*p, libc::SIGCONT) };
        }
        if pids.is_empty() || Instant::now() > until {
            break;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    let orphans = domain_pids(domain.name());
    for (p, _) in &orphans {
        // SAFETY: as above.
        unsafe { libc::kill(*p, libc::SIGKILL) };
    }
    let left = domain.leftovers().len() + domain.lock_files().len();
    if !orphans.is_empty() {
        std::thread::sleep(Duration::from_millis(200));
    }
    let _ = domain.remove_leftovers();
    (left, orphans.len())
}

/// Every live process whose command line names `--domain NAME`, with its role (`world`,
/// `broker`, `agent-K`, or `run` for the launcher).
fn domain_pids(name: &str) -> Vec<(i32, String)> {
    let mut found = Vec::new();
    for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        let Ok(pid) = e.file_name().to_string_lossy().parse::<i32>() else {
            continue;
        };
        let Ok(raw) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        let args: Vec<String> = raw
            .split(|b| *b == 0)
            .map(|a| String::from_utf8_lossy(a).to_string())
            .collect();
        if !args.windows(2).any(|w| w[0] == "--domain" && w[1] == name) {
            continue;
        }
        let role = match args.get(1).map(String::as_str) {
            Some("agent") => {
                let id = args
                    .windows(2)
                    .find(|w| w[0] == "--id")
                    .map(|w| w[1].clone());
                format!("agent-{}", id.unwrap_or_default())
            }
            Some(r) => r.to_string(),
            None => continue,
        };
        // A zombie is gone already, only not yet reaped.
        let state = std::fs::read_to_string(e.path().join("stat")).unwrap_or_default();
        if state
            .rsplit(')')
            .next()
            .is_some_and(|s| s.trim_start().starts_with('Z'))
        {
            continue;
        }
        if role != "run" {
            found.push((pid, role));
        }
    }
    found
}

/// The run's `summary.json`, as far as the verdict needs it (defaults when there is none).
fn read_summary(dir: &Path) -> Observed {
    let Ok(text) = std::fs::read_to_string(dir.join("summary.json")) else {
        return Observed::default();
    };
    let Ok(v) = serde_json::from_str::<serde_json::Value>(&text) else {
        return Observed::default();
    };
    Observed {
        end: v["end"].as_str().map(str::to_string),
        coverage: v["coverage"].as_f64().unwrap_or(0.0),
        target: v["target_coverage"].as_f64().unwrap_or(1.0),
        offsets_wrong: v["offsets_wrong"].as_u64().unwrap_or(0),
        ..Observed::default()
    }
}

fn to_csv(rows: &[Row]) -> String {
    let mut s = String::from(
        "trial,faults,restart,exit,signal,end,coverage,offsets_wrong,verdict,leftovers,orphans,seconds\n",
    );
    for r in rows {
        let o = &r.observed;
        s.push_str(&format!(
            "{},\"{}\",{},{},{},{},{:.4},{},\"{}\",{},{},{:.1}\n",
            r.trial,
            r.script.label(),
            r.script.restart,
            o.exit.map_or(String::new(), |c| c.to_string()),
            o.signal.map_or(String::new(), crate::launcher::signal_name),
            o.end.clone().unwrap_or_default(),
            o.coverage,
            o.offsets_wrong,
            r.verdict.label(),
            r.leftovers,
            r.orphans,
            r.seconds
        ));
    }
    s
}

/// Prints the totals; true when every trial was sane and left nothing.
fn print_table(rows: &[Row]) -> bool {
    let count = |f: &dyn Fn(&Row) -> bool| rows.iter().filter(|r| f(r)).count();
    let sane = count(&|r| matches!(r.verdict, Verdict::Sane(_)));
    let wrong = count(&|r| matches!(r.verdict, Verdict::Wrong(_)));
    let insane = count(&|r| matches!(r.verdict, Verdict::Insane(_)));
    let hangs = count(&|r| r.verdict == Verdict::Hang);
    let covered = count(&|r| r.verdict == Verdict::Sane("covered"));
    let left: usize = rows.iter().map(|r| r.leftovers).sum();
    let orphans: usize = rows.iter().map(|r| r.orphans).sum();
    println!(
        "\n| trials | sane exit | covered | wrong results | insane exits | hangs | leftover entries | orphans |\n\
         | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |\n\
         | {} | {sane} | {covered} | {wrong} | {insane} | {hangs} | {left} | {orphans} |",
        rows.len()
    );
    sane == rows.len() && left == 0 && orphans == 0
}

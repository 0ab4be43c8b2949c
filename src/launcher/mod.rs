//! `robowire run` without `--in-process`: spawns the world, the broker and N agents as child
//! processes of this binary in a fresh iceoryx2 domain, shows progress, forwards Ctrl-C, and
//! cleans the domain's shared memory whatever happens.

mod args;
mod remote;
mod run_dir;
use args::{agent_args, common_args, world_args};
pub use remote::{Remote, RemoteArgs};
pub use run_dir::{clear_run_files, default_run_dir};

use anyhow::{bail, Context, Result};
use robowire_proto::transport::Domain;
use std::io::{BufRead, BufReader};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// A progress report from the world.
#[derive(Clone, Copy, Debug, Default)]
pub struct Progress {
    /// The last tick played.
    pub tick: u64,
    /// Coverage after it.
    pub coverage: f64,
    /// Live agents.
    pub live: u64,
}

/// What the launcher needs.
pub struct Launch<'a> {
    /// The run folder (holds `scenario.toml`; logs go here).
    pub run_dir: &'a Path,
    /// The domain.
    pub domain: Domain,
    /// Agents.
    pub agents: u16,
    /// `(process, tick)`: that process SIGKILLs itself on reaching that tick, before its part of
    /// it (fault injection, exact: the same faults give the same run).
    pub kill: Vec<(String, u64)>,
    /// `(agent, (tick, ms))`: that agent stands still for `ms` on reaching the tick.
    pub pause: Vec<(String, (u64, u64))>,
    /// Set by SIGINT/SIGTERM handlers.
    pub stop: Arc<AtomicBool>,
    /// How long the world waits for everyone to join.
    pub startup_timeout_s: u64,
    /// Each process records its part of `run.mcap` ([`part_file`]), grids every this many
    /// ticks; `None`: no recording.
    pub record_every: Option<u64>,
    /// `--restart on-failure:N`: an agent or the broker that dies during the run is started
    /// again, at most N times each, after a backoff; agents resume from their checkpoints.
    pub restart: Option<u32>,
    /// `--remote-agents`: the last agents run on another host, behind a gateway.
    pub remote: Option<Remote>,
    /// The world's `RUST_LOG` filter, if not the default (the bench reads its per-tick lines).
    pub world_log: Option<&'a str>,
    /// `--spin-us` of the world and the broker.
    pub spin_us: u64,
}

/// The part of `run.mcap` process `name` (`world`, `broker`, `agent-<i>`) records.
pub fn part_file(run_dir: &Path, name: &str) -> PathBuf {
    run_dir.join(format!("{name}.mcap.part"))
}

struct Proc {
    name: String,
    child: Child,
    status: Option<ExitStatus>,
    /// How it was started, to start it again.
    args: Vec<String>,
    stderr: PathBuf,
    /// Times it was started again, and when the next start is due.
    restarts: u32,
    due: Option<Instant>,
}

/// One child process as `processes.json` records it.
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct ProcessRecord {
    /// `world`, `broker` or `agent-<id>`.
    pub name: String,
    /// Its pid.
    pub pid: u32,
    /// Exit code, if it exited.
    pub exit_code: Option<i32>,
    /// The signal that ended it, if any.
    pub signal: Option<i32>,
    /// Its name (`SIGKILL`).
    pub signal_name: Option<String>,
    /// Peak resident set size (`VmHWM`), KiB, as the process logged it on its way out
    /// (`process_done`); null when it did not (killed, crashed).
    pub peak_rss_kib: Option<u64>,
    /// Resident anonymous pages (its heap and stacks), KiB, as it logged them on its way out.
    #[serde(default)]
    pub rss_anon_kib: Option<u64>,
    /// Resident file-backed pages (mostly the executable's, shared by every robowire process
    /// but counted in each one's RSS), KiB, as it logged them on its way out.
    #[serde(default)]
    pub rss_file_kib: Option<u64>,
    /// Times it was restarted (`run --restart`); the pid and status are the last process's.
    #[serde(default)]
    pub restarts: u32,
}

impl Proc {
    /// Reaps the child if it exited.
    fn poll(&mut self) -> Option<ExitStatus> {
        if self.status.is_none() {
            self.status = self.child.try_wait().ok().flatten();
        }
        self.status
    }

    fn record(&self, run_dir: &Path) -> ProcessRecord {
        use std::os::unix::process::ExitStatusExt;
        let log = run_dir.join(format!("{}.jsonl", self.name));
        ProcessRecord {
            name: self.name.clone(),
            pid: self.child.id(),
            exit_code: self.status.and_then(|s| s.code()),
            signal: self.status.and_then(|s| s.signal()),
            signal_name: self.status.and_then(|s| s.signal()).map(signal_name),
            peak_rss_kib: logged(&log, "peak_rss_kib"),
            rss_anon_kib: logged(&log, "rss_anon_kib"),
            rss_file_kib: logged(&log, "rss_file_kib"),
            restarts: self.restarts,
        }
    }

    fn signal(&mut self, sig: i32) {
        if self.poll().is_none() {
            // SAFETY: kill(2) on our own child's pid; the worst case is ESRCH.
            unsafe {
                libc::kill(self.child.id() as i32, sig);
            }
        }
    }
}

fn spawn(
    exe: &Path,
    name: &str,
    args: &[String],
    stdout: Stdio,
    stderr_file: &Path,
) -> Result<Proc> {
    spawn_logging(exe, name, args, (stdout, stderr_file), None)
}

/// [`spawn`] with the child's `RUST_LOG` set to `log_filter`, if given.
fn spawn_logging(
    exe: &Path,
    name: &str,
    args: &[String],
    (stdout, stderr_file): (Stdio, &Path),
    log_filter: Option<&str>,
) -> Result<Proc> {
    let stderr = robowire_proto::files::create_nofollow(stderr_file)
        .with_context(|| format!("cannot create {}", stderr_file.display()))?;
    let child = start(exe, name, args, (stdout, stderr), log_filter)?;
    Ok(Proc {
        name: name.to_string(),
        child,
        status: None,
        args: args.to_vec(),
        stderr: stderr_file.to_path_buf(),
        restarts: 0,
        due: None,
    })
}

/// Starts the process again (its stderr appended to), as it was started first but without
/// its injected faults: they were the first process's.
fn respawn(exe: &Path, p: &mut Proc) -> Result<()> {
    let stderr = robowire_proto::files::append_nofollow(&p.stderr)
        .with_context(|| format!("cannot open {}", p.stderr.display()))?;
    p.args = without_faults(&p.args);
    p.child = start(exe, &p.name, &p.args, (Stdio::null(), stderr), None)?;
    p.status = None;
    p.restarts += 1;
    p.due = None;
    Ok(())
}

/// `args` without the fault-injection flags and their values.
fn without_faults(args: &[String]) -> Vec<String> {
    let faults = ["--sigkill-at-tick", "--crash-at-tick", "--pause-at-tick"];
    let mut out = Vec::with_capacity(args.len());
    let mut skip = false;
    for a in args {
        if std::mem::take(&mut skip) {
            continue;
        }
        if faults.contains(&a.as_str()) {
            skip = true;
            continue;
        }
        out.push(a.clone());
    }
    out
}

/// With `--restart on-failure:N`: an agent or the broker found dead during the run (the world
/// still runs) is started again after a backoff of 100 ms · 2^k (k its restarts so far, at most
/// 3.2 s), at most N times.
fn restart_dead(l: &Launch<'_>, exe: &Path, procs: &mut [Proc]) -> Result<()> {
    let Some(max) = l.restart else {
        return Ok(());
    };
    for p in procs[1..].iter_mut() {
        match (p.poll(), p.due) {
            (Some(status), None) if !status.success() && p.restarts < max => {
                let backoff = Duration::from_millis(100 << p.restarts.min(5));
                p.due = Some(Instant::now() + backoff);
                tracing::warn!(
                    process = %p.name,
                    status = %status,
                    backoff_ms = backoff.as_millis() as u64,
                    "process_died_restarting"
                );
            }
            (Some(_), Some(due)) if Instant::now() >= due => {
                respawn(exe, p)?;
                tracing::info!(
                    process = %p.name,
                    pid = p.child.id(),
                    restarts = p.restarts,
                    "process_restarted"
                );
            }
            _ => {}
        }
    }
    Ok(())
}

fn start(
    exe: &Path,
    name: &str,
    args: &[String],
    (stdout, stderr): (Stdio, std::fs::File),
    log_filter: Option<&str>,
) -> Result<Child> {
    let mut cmd = Command::new(exe);
    cmd.args(args)
        .stdin(Stdio::null())
        .stdout(stdout)
        .stderr(stderr);
    if let Some(f) = log_filter {
        cmd.env("RUST_LOG", f);
    }
    // SAFETY: prctl in the forked child before exec; async-signal-safe.
    unsafe {
        cmd.pre_exec(|| {
            // If the launcher dies, the children are told to stop (and clean up after themselves).
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
            Ok(())
        });
    }
    cmd.spawn()
        .with_context(|| format!("cannot start the {name} process ({})", exe.display()))
}

/// The outcome of the processes.
pub struct Finished {
    /// The world's exit status.
    pub world_ok: bool,
    /// Leftover entries of the domain removed after the run.
    pub leftovers_removed: usize,
    /// Interrupted by SIGINT/SIGTERM.
    pub interrupted: bool,
}

/// Removes what earlier runs killed by SIGKILL left behind: domains untouched for 10 s that no
/// process holds and none of whose nodes lives.
fn sweep_abandoned() {
    for d in Domain::abandoned(Duration::from_secs(10)) {
        match d.remove_leftovers() {
            Ok(r) => tracing::info!(domain = d.name(), removed = %r, "abandoned_domain_cleaned"),
            Err(e) => tracing::warn!(domain = d.name(), error = %e, "abandoned_domain_not_cleaned"),
        }
    }
}

/// Spawns and supervises the processes; `on_progress` sees each progress line of the world.
pub fn launch(l: &Launch<'_>, on_progress: impl FnMut(Progress)) -> Result<Finished> {
    // Held until the run is over: no second launcher can take this domain meanwhile.
    let _lock = l.domain.lock()?;
    let busy = l.domain.live_nodes();
    if !busy.is_empty() {
        bail!(
            "--domain {}: already in use by live processes ({}); pick another domain",
            l.domain.name(),
            busy.join(", ")
        );
    }
    l.domain
        .remove_leftovers()
        .with_context(|| format!("cannot clean stale files of domain {}", l.domain.name()))?;
    sweep_abandoned();
    let exe = std::env::current_exe().context("cannot find this executable")?;
    let (key_file, center) = crate::fl::write_run_keys(l.run_dir, l.agents)?;
    let mut procs: Vec<Proc> = Vec::new();
    let result = spawn_all(l, &exe, (&key_file, &center), &mut procs)
        .and_then(|stdout| supervise(l, &exe, &mut procs, stdout, on_progress));
    // Whatever happened: no child outlives the launcher, and the domain leaves nothing behind.
    let removed = reap(l, &mut procs);
    let mut finished = result?;
    finished.leftovers_removed = removed;
    if !finished.world_ok && !finished.interrupted {
        let err = std::fs::read_to_string(l.run_dir.join("world.stderr")).unwrap_or_default();
        bail!(
            "the world process failed{}",
            if err.trim().is_empty() {
                String::new()
            } else {
                format!(":\n{}", err.trim())
            }
        );
    }
    Ok(finished)
}

/// Starts the world, the broker and every agent (each pushed on `procs` as it starts, so a
/// failure half-way still reaps the others); returns the world's progress stream.
fn spawn_all(
    l: &Launch<'_>,
    exe: &Path,
    (key_file, center): (&Path, &str),
    procs: &mut Vec<Proc>,
) -> Result<std::process::ChildStdout> {
    let common = |log: &str| common_args(l, log);
    // The agents and the broker wait longer than the world, whose error names who is missing.
    let wait = (l.startup_timeout_s + 10).to_string();
    let key_args = vec![
        "--fl-key".to_string(),
        key_file.display().to_string(),
        "--startup-timeout-s".into(),
        wait.clone(),
    ];
    let mut world_args = world_args(l);
    // The other host's gateway first: the world's deadline waits for its round trips.
    let (local, latency) = match &l.remote {
        Some(r) => (r.first(l.agents), r.start(l, exe, center, procs)?),
        None => (l.agents, None),
    };
    if let Some(ms) = latency {
        world_args.extend(["--net-latency-ms".into(), ms.to_string()]);
    }
    let stderr = |name: &str| l.run_dir.join(format!("{name}.stderr"));
    let world_err = stderr("world");
    let world_out = (Stdio::piped(), world_err.as_path());
    let mut world = spawn_logging(exe, "world", &world_args, world_out, l.world_log)?;
    let stdout = world.child.stdout.take().expect("piped");
    procs.push(world);
    let mut broker_args = vec!["broker".to_string()];
    broker_args.extend(common("broker.jsonl"));
    broker_args.extend(key_args.clone());
    broker_args.extend([
        "--links".into(),
        l.run_dir.join("links.csv").display().to_string(),
    ]);
    if l.restart.is_some() {
        let cp = l.run_dir.join("checkpoint-broker.bin");
        broker_args.extend(["--checkpoint".into(), cp.display().to_string()]);
    }
    procs.push(spawn(
        exe,
        "broker",
        &broker_args,
        Stdio::null(),
        &stderr("broker"),
    )?);
    for i in 0..local {
        let name = format!("agent-{i}");
        let args = agent_args(l, i, center, &wait);
        procs.push(spawn(exe, &name, &args, Stdio::null(), &stderr(&name))?);
    }
    tracing::info!(
        run_dir = %l.run_dir.display(),
        domain = l.domain.name(),
        agents = l.agents,
        pids = %procs
            .iter()
            .map(|p| format!("{}={}", p.name, p.child.id()))
            .collect::<Vec<_>>()
            .join(" "),
        "processes_started"
    );
    Ok(stdout)
}

/// The world's progress lines, parsed on a reader thread.
fn progress_lines(
    stdout: std::process::ChildStdout,
) -> (mpsc::Receiver<Progress>, std::thread::JoinHandle<()>) {
    let (tx, rx) = mpsc::channel::<Progress>();
    let reader = std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            if let Ok(v) = serde_json::from_str::<serde_json::Value>(&line) {
                let p = Progress {
                    tick: v["tick"].as_u64().unwrap_or(0),
                    coverage: v["coverage"].as_f64().unwrap_or(0.0),
                    live: v["live"].as_u64().unwrap_or(0),
                };
                if tx.send(p).is_err() {
                    return;
                }
            }
        }
    });
    (rx, reader)
}

/// Follows the world's progress until it exits, passes Ctrl-C on as SIGTERM, then lets the
/// others shut down (SIGTERM after 5 s). The `--kill` faults strike inside their processes
/// (`--sigkill-at-tick`), at exactly their tick.
fn supervise(
    l: &Launch<'_>,
    exe: &Path,
    procs: &mut [Proc],
    stdout: std::process::ChildStdout,
    mut on_progress: impl FnMut(Progress),
) -> Result<Finished> {
    let (rx, reader) = progress_lines(stdout);
    let mut interrupted = false;
    // Until the world's first line (tick 0: everyone joined), a child that exits fails the run.
    let mut started = false;
    loop {
        if !started {
            started = exited_in_start_up(procs, &rx, &mut on_progress)?;
        }
        match rx.recv_timeout(Duration::from_millis(50)) {
            Ok(p) => {
                started = true;
                on_progress(p)
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => {
                std::thread::sleep(Duration::from_millis(20));
            }
        }
        if l.stop.load(Ordering::Relaxed) && !interrupted {
            interrupted = true;
            for p in procs.iter_mut() {
                p.signal(libc::SIGTERM);
            }
        }
        if procs[0].poll().is_some() {
            break;
        }
        if started && !interrupted {
            restart_dead(l, exe, procs)?;
        }
    }
    let _ = reader.join();
    let world_ok = procs[0].status.is_some_and(|s| s.success());
    // The world told everyone to shut down; give them a moment, then insist.
    wait_all(procs, Duration::from_secs(5));
    for p in procs.iter_mut() {
        p.signal(libc::SIGTERM);
    }
    wait_all(procs, Duration::from_secs(2));
    Ok(Finished {
        world_ok,
        leftovers_removed: 0,
        interrupted,
    })
}

/// During start-up: fails with the first child other than the world that has exited
/// ("agent-1 exited during start-up (signal SIGKILL)"), unless the world's first progress
/// line turns up meanwhile: it is handed to `on_progress` and the result is `true` (start-up
/// was over). `false`: nobody exited.
fn exited_in_start_up(
    procs: &mut [Proc],
    rx: &mpsc::Receiver<Progress>,
    on_progress: &mut impl FnMut(Progress),
) -> Result<bool> {
    let Some(dead) = procs[1..].iter_mut().find_map(|p| {
        let name = p.name.clone();
        p.poll().map(|s| (name, s))
    }) else {
        return Ok(false);
    };
    // The world's line may still be on its way while a child died just after start-up.
    if let Ok(p) = rx.recv_timeout(Duration::from_millis(300)) {
        on_progress(p);
        return Ok(true);
    }
    let how = match (
        dead.1.code(),
        std::os::unix::process::ExitStatusExt::signal(&dead.1),
    ) {
        (Some(c), _) => format!("exit code {c}"),
        (None, Some(s)) => format!("signal {}", signal_name(s)),
        (None, None) => "unknown status".into(),
    };
    tracing::error!(process = %dead.0, status = %how, "exited_during_start_up");
    bail!(
        "{} exited during start-up ({how}); see its .stderr and .jsonl in the run folder",
        dead.0
    )
}

/// Waits up to `grace` for every process to exit.
fn wait_all(procs: &mut [Proc], grace: Duration) {
    let until = Instant::now() + grace;
    while Instant::now() < until && procs.iter_mut().any(|p| p.poll().is_none()) {
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Kills what is left, writes `processes.json` and removes the domain's leftovers; returns how
/// many it removed.
fn reap(l: &Launch<'_>, procs: &mut [Proc]) -> usize {
    for p in procs.iter_mut() {
        p.signal(libc::SIGKILL);
        while p.poll().is_none() {
            std::thread::sleep(Duration::from_millis(5));
        }
    }
    let records: Vec<ProcessRecord> = procs.iter().map(|p| p.record(l.run_dir)).collect();
    let _ = robowire_proto::files::write_atomic(
        l.run_dir.join("processes.json"),
        serde_json::to_string_pretty(&records).unwrap_or_default() + "\n",
    );
    let removed = l.domain.remove_leftovers().map(|r| r.total()).unwrap_or(0);
    for r in &records {
        let signal = r.signal.map(signal_name);
        tracing::info!(
            process = %r.name,
            pid = r.pid,
            exit_code = r.exit_code,
            signal = signal.as_deref(),
            "process_exited"
        );
    }
    tracing::info!(domain = l.domain.name(), removed, "domain_cleaned");
    removed
}

/// A figure (`peak_rss_kib`, `rss_anon_kib`) a process logged last (`process_done`) in its
/// log `path`.
fn logged(path: &Path, field: &str) -> Option<u64> {
    let log = std::fs::read_to_string(path).ok()?;
    log.lines()
        .rev()
        .filter(|l| l.contains("\"process_done\""))
        .find_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())?["fields"][field]
        .as_u64()
}

/// A signal's name, as `kill -l` spells it (`SIGKILL`), or `SIG<n>` for others.
pub fn signal_name(sig: i32) -> String {
    let name = match sig {
        libc::SIGHUP => "SIGHUP",
        libc::SIGINT => "SIGINT",
        libc::SIGQUIT => "SIGQUIT",
        libc::SIGILL => "SIGILL",
        libc::SIGABRT => "SIGABRT",
        libc::SIGBUS => "SIGBUS",
        libc::SIGFPE => "SIGFPE",
        libc::SIGKILL => "SIGKILL",
        libc::SIGSEGV => "SIGSEGV",
        libc::SIGPIPE => "SIGPIPE",
        libc::SIGTERM => "SIGTERM",
        _ => return format!("SIG{sig}"),
    };
    name.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signals_are_named_as_kill_spells_them() {
        assert_eq!(signal_name(libc::SIGKILL), "SIGKILL");
        assert_eq!(signal_name(libc::SIGTERM), "SIGTERM");
        assert_eq!(signal_name(64), "SIG64");
    }
}

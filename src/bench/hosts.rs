//! The bench row across hosts: the embedded default scenario with 8 agents, run on one host
//! and with half of its agents behind a gateway over loopback TCP (two domains joined only by
//! two gateways, as `robowire run --remote-agents 4` and its `remote.sh` do it), alternately in
//! one bench run: the tick rate of each, and the gateways' added latency per tick, the median
//! and p99 of the world's per-tick wall time (from its `tick_done` lines) minus the one-host
//! figures.

use super::runtime::median;
use crate::launcher::RemoteArgs;
use anyhow::{bail, Context, Result};
use robowire_gateway::probe::RttReport;
use robowire_proto::scenario::Scenario;
use robowire_proto::transport::Domain;
use serde::Serialize;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::time::{Duration, Instant};

/// Robots of the row; half of them run behind the gateway.
pub const AGENTS: u16 = 8;

/// The figures of the row (medians over the repetitions).
#[derive(Clone, Debug, Serialize)]
pub struct HostsRow {
    /// Robots, and how many of them ran behind the gateway.
    pub agents: u16,
    /// Robots behind the gateway.
    pub remote: u16,
    /// Ticks each run played.
    pub ticks: u64,
    /// Ticks per second on one host.
    pub one_host_ticks_per_s: f64,
    /// Ticks per second with half the robots behind the gateway.
    pub across_ticks_per_s: f64,
    /// One host: median and p99 wall time of a tick, µs.
    pub one_host_tick_us: (f64, f64),
    /// Across the gateway: median and p99 wall time of a tick, µs.
    pub across_tick_us: (f64, f64),
    /// The round trip between the gateways the hub measured at start-up (median and p99 of
    /// its 20 queries, µs; medians over the repetitions), and the deadline's allowance for
    /// it, ms.
    pub gateway_rtt_us: (f64, f64),
    /// What the tick deadline added for the network (the largest of the repetitions).
    pub net_latency_ms: u32,
}

/// Seconds since midnight of an RFC 3339 UTC timestamp (`…T18:58:53.030313Z`).
fn seconds_of_day(ts: &str) -> Option<f64> {
    let time = ts.split_once('T')?.1.trim_end_matches('Z');
    let mut it = time.split(':');
    let (h, m, s) = (it.next()?, it.next()?, it.next()?);
    Some(h.parse::<f64>().ok()? * 3600.0 + m.parse::<f64>().ok()? * 60.0 + s.parse::<f64>().ok()?)
}

/// The wall time of each tick (µs), from consecutive `tick_done` lines of the world's log.
pub fn tick_times(world_log: &str) -> Vec<f64> {
    let stamps: Vec<f64> = world_log
        .lines()
        .filter(|l| l.contains("\"tick_done\""))
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter_map(|v| seconds_of_day(v["timestamp"].as_str()?))
        .collect();
    stamps
        .windows(2)
        .map(|w| (w[1] - w[0]) * 1e6)
        .filter(|d| *d >= 0.0) // a run across midnight loses one tick
        .collect()
}

/// The median and p99 of `v`.
fn median_p99(mut v: Vec<f64>) -> (f64, f64) {
    if v.is_empty() {
        return (0.0, 0.0);
    }
    v.sort_by(f64::total_cmp);
    let p99 = v[((v.len() as f64 * 0.99) as usize).min(v.len() - 1)];
    (v[v.len() / 2], p99)
}

/// Starts the other host's part (`remote.sh`, with its own domain) once the hub wrote it;
/// the returned thread waits for it and kills its process group if it outlives `limit`.
fn other_host(dir: &Path, limit: Duration) -> std::thread::JoinHandle<Result<()>> {
    let script = dir.join("remote.sh");
    std::thread::spawn(move || {
        let start = Instant::now();
        while !script.exists() {
            if start.elapsed() > limit {
                bail!("the hub wrote no remote.sh");
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let mut child = std::process::Command::new("sh")
            .arg(&script)
            .env("ROBOWIRE", std::env::current_exe()?)
            .env("DOMAIN", Domain::unique_name("bsp"))
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::null())
            .process_group(0)
            .spawn()
            .context("cannot start sh remote.sh")?;
        while child.try_wait()?.is_none() {
            if start.elapsed() > limit {
                // SAFETY: kill(2) on the process group created for the script.
                unsafe { libc::kill(-(child.id() as i32), libc::SIGKILL) };
                let _ = child.wait();
                bail!("the other host's part did not end");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        Ok(())
    })
}

/// One run of `s` as processes, with the last `remote` agents behind a gateway when
/// `remote > 0`: its tick rate, ticks and per-tick wall times.
fn one_run(s: &Scenario, remote: u16) -> Result<(f64, u64, Vec<f64>, Option<RttReport>)> {
    let (dir, name) = super::runtime::bench_dir(s, "bhs")?;
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let args = RemoteArgs {
        remote_agents: remote,
        listen: (remote > 0)
            .then(|| format!("tcp/127.0.0.1:{port}"))
            .into_iter()
            .collect(),
        gateway_mode: "peer".into(),
        ..RemoteArgs::default()
    };
    let other = (remote > 0).then(|| other_host(&dir, Duration::from_secs(300)));
    let log = Some("info,robowire_world::node=debug");
    let spin = robowire_proto::services::SPIN_US;
    let r = super::runtime::launched(s, (&dir, &name), args.check(s.agents, &name)?, log, spin);
    if let Some(t) = other {
        t.join()
            .map_err(|_| anyhow::anyhow!("the other host's thread panicked"))??;
    }
    let r = r?;
    let times = tick_times(&std::fs::read_to_string(dir.join("world.jsonl"))?);
    let rtt = std::fs::read_to_string(dir.join("gateway.rtt.json"))
        .ok()
        .and_then(|t| serde_json::from_str::<RttReport>(&t).ok());
    if remote > 0 && rtt.is_none() {
        bail!("the hub's gateway measured no round trip");
    }
    let _ = std::fs::remove_dir_all(&dir);
    let rate = r.outcome.ticks as f64 / r.wall_seconds.max(1e-9);
    Ok((rate, r.outcome.ticks, times, rtt))
}

/// The row: one host and across, alternately, `repeat` times each.
pub fn row(repeat: usize) -> Result<HostsRow> {
    let mut s = Scenario::from_toml(crate::scenario_args::DEFAULT_SCENARIO, "embedded")?;
    s.agents = AGENTS;
    let (mut one, mut across) = (Vec::new(), Vec::new());
    let (mut one_t, mut across_t) = (Vec::new(), Vec::new());
    let mut ticks = 0;
    let (mut rtt, mut p99, mut allowance) = (Vec::new(), Vec::new(), 0);
    for _ in 0..repeat {
        let (r, t, times, _) = one_run(&s, 0)?;
        ticks = t;
        one.push(r);
        one_t.extend(times);
        let (r, _, times, measured) = one_run(&s, AGENTS / 2)?;
        across.push(r);
        across_t.extend(times);
        if let Some(m) = measured {
            rtt.push(m.median_us as f64);
            p99.push(m.p99_us as f64);
            allowance = allowance.max(m.allowance_ms);
        }
    }
    Ok(HostsRow {
        agents: AGENTS,
        remote: AGENTS / 2,
        ticks,
        one_host_ticks_per_s: median(one),
        across_ticks_per_s: median(across),
        one_host_tick_us: median_p99(one_t),
        across_tick_us: median_p99(across_t),
        gateway_rtt_us: if rtt.is_empty() {
            (0.0, 0.0)
        } else {
            (median(rtt), median(p99))
        },
        net_latency_ms: allowance,
    })
}

/// The row as Markdown.
pub fn render(r: &HostsRow) -> String {
    format!(
        "\nAcross hosts: the default scenario, {} agents, {} of them behind a gateway over loopback TCP ({} ticks): \
         {:.0} ticks/s vs {:.0} on one host ({:.0} %); a tick takes {:.0} µs (p99 {:.0}) vs {:.0} µs (p99 {:.0}): \
         the gateways add {:.0} µs per tick at the median, {:.0} µs at p99; their round trip \
         measured at start-up {:.0} µs (p99 {:.0}), so the deadline waited {} ms more.\n",
        r.agents,
        r.remote,
        r.ticks,
        r.across_ticks_per_s,
        r.one_host_ticks_per_s,
        100.0 * r.across_ticks_per_s / r.one_host_ticks_per_s.max(1e-9),
        r.across_tick_us.0,
        r.across_tick_us.1,
        r.one_host_tick_us.0,
        r.one_host_tick_us.1,
        r.across_tick_us.0 - r.one_host_tick_us.0,
        r.across_tick_us.1 - r.one_host_tick_us.1,
        r.gateway_rtt_us.0,
        r.gateway_rtt_us.1,
        r.net_latency_ms,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_times_are_the_gaps_between_tick_lines() {
        let log = [
            r#"{"timestamp":"2026-12-18T18:58:53.000100Z","fields":{"message":"tick_done"}}"#,
            r#"{"timestamp":"2026-12-18T18:58:53.000600Z","fields":{"message":"progress"}}"#,
            r#"{"timestamp":"2026-12-18T18:58:53.001100Z","fields":{"message":"tick_done"}}"#,
            r#"{"timestamp":"2026-12-18T18:58:53.003100Z","fields":{"message":"tick_done"}}"#,
        ]
        .join("\n");
        let t = tick_times(&log);
        assert_eq!(t.len(), 2);
        assert!(
            (t[0] - 1000.0).abs() < 1e-3 && (t[1] - 2000.0).abs() < 1e-3,
            "{t:?}"
        );
        assert_eq!(median_p99(vec![5.0, 1.0, 3.0]), (3.0, 5.0));
        assert_eq!(seconds_of_day("x"), None);
    }
}

//! iceoryx2 event ping-pong between two processes: side A rings `ping` and sleeps until `pong`,
//! side B answers each ping. The round trip is the price of two wake-ups.

use anyhow::{bail, Result};
use robowire_proto::transport::{Domain, Endpoint, Wake};
use std::time::{Duration, Instant};

const PING: &str = "bench/ping";
const PONG: &str = "bench/pong";

/// Pins this process to one CPU.
pub fn pin(cpu: usize) -> Result<()> {
    // SAFETY: a zeroed cpu_set_t is the empty set; CPU_SET and sched_setaffinity get valid pointers.
    unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        if libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set) != 0 {
            bail!(
                "cannot pin to cpu {cpu}: {}",
                std::io::Error::last_os_error()
            );
        }
    }
    Ok(())
}

/// Side A: returns the median and the 99th percentile round trip, in microseconds.
pub fn side_a(domain: &Domain, iters: usize) -> Result<(f64, f64)> {
    let ep = Endpoint::create(domain, "ping-a")?;
    let ping = ep.ringer(PING, 4)?;
    let bell = ep.bell(PONG, 4)?;
    bell.with_sleeper(|sleeper| -> Result<(f64, f64)> {
        // Wait until B answers.
        let deadline = Instant::now() + Duration::from_secs(30);
        loop {
            ping.ring()?;
            if sleeper.sleep(Duration::from_millis(10))? == Wake::Notified {
                break;
            }
            if Instant::now() > deadline {
                bail!("ping-pong partner never answered");
            }
        }
        std::thread::sleep(Duration::from_millis(50));
        let _ = sleeper.sleep(Duration::from_millis(1))?;
        let mut rtts = Vec::with_capacity(iters);
        let deadline = Instant::now() + Duration::from_secs(120);
        for _ in 0..iters {
            if Instant::now() > deadline {
                bail!("ping-pong took over two minutes");
            }
            let t0 = Instant::now();
            ping.ring()?;
            loop {
                match sleeper.sleep(Duration::from_millis(20))? {
                    Wake::Notified => break,
                    Wake::Timeout => ping.ring()?, // a lost wake-up: ask again
                    Wake::Terminate => bail!("terminated"),
                }
            }
            rtts.push(t0.elapsed().as_secs_f64() * 1e6);
        }
        rtts.sort_by(f64::total_cmp);
        Ok((rtts[rtts.len() / 2], rtts[rtts.len() * 99 / 100]))
    })?
}

/// Side B: answers pings until `stop_after` passes without one.
pub fn side_b(domain: &Domain, stop_after: Duration) -> Result<()> {
    let ep = Endpoint::create(domain, "ping-b")?;
    let pong = ep.ringer(PONG, 4)?;
    let bell = ep.bell(PING, 4)?;
    bell.with_sleeper(|sleeper| -> Result<()> {
        let mut last_ping = Instant::now();
        loop {
            match sleeper.sleep(stop_after)? {
                Wake::Notified => {
                    last_ping = Instant::now();
                    pong.ring()?
                }
                Wake::Timeout if last_ping.elapsed() < stop_after => {}
                _ => return Ok(()),
            }
        }
    })?
}

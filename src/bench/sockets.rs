//! The same bare barrier over Unix datagram sockets, for comparison: one socket per process,
//! the same messages (encoded the same way) and the same flow. A datagram is its own wake-up,
//! so an agent wakes for its inbox and again for its observation.

use super::barrier::dummy_observation;
use anyhow::{bail, Context, Result};
use robowire_proto::agent_to_broker::AgentStep;
use robowire_proto::broker_to_agent::Inbox;
use robowire_proto::codec::{self, Envelope, Message, Origin};
use robowire_proto::geom::{Action, Pos};
use robowire_proto::ids::{AgentId, Tick};
use robowire_proto::world_to_broker::TickStart;
use std::os::unix::net::UnixDatagram;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn path(dir: &Path, name: &str) -> PathBuf {
    dir.join(format!("{name}.sock"))
}

fn bind(dir: &Path, name: &str) -> Result<UnixDatagram> {
    let p = path(dir, name);
    let _ = std::fs::remove_file(&p);
    UnixDatagram::bind(&p).with_context(|| format!("bind {}", p.display()))
}

fn send(
    sock: &UnixDatagram,
    buf: &mut Vec<u8>,
    to: &Path,
    from: Origin,
    t: u64,
    body: Message,
) -> Result<()> {
    codec::encode(&super::barrier::env(from, t, body), buf);
    // The receiver may not be bound yet during start-up: retry briefly.
    for _ in 0..2000 {
        if sock.send_to(buf, to).is_ok() {
            return Ok(());
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    bail!("cannot reach {}", to.display())
}

fn recv(sock: &UnixDatagram, buf: &mut [u8]) -> Result<Envelope> {
    let n = sock.recv(buf)?;
    codec::decode(&buf[..n]).map_err(|e| anyhow::anyhow!("{e}"))
}

/// The world side; returns the tick rate.
pub fn world(dir: &Path, agents: usize, ticks: u64) -> Result<f64> {
    let sock = bind(dir, "world")?;
    let (mut out, mut inb) = (Vec::new(), vec![0u8; 65536]);
    let mut hellos = 0;
    while hellos < agents + 1 {
        if let Message::Hello(_) = recv(&sock, &mut inb)?.body {
            hellos += 1;
        }
    }
    let broker = path(dir, "broker");
    let agent_paths: Vec<PathBuf> = (0..agents)
        .map(|i| path(dir, &format!("agent-{i}")))
        .collect();
    let live: Vec<AgentId> = (0..agents as u16).map(AgentId).collect();
    let started = Instant::now();
    for t in 1..=ticks {
        let start = TickStart {
            tick: Tick(t),
            live: live.clone(),
            poses: vec![Pos::new(0, 0); agents],
            deadline_ms: 2000,
        };
        send(
            &sock,
            &mut out,
            &broker,
            Origin::World,
            t,
            Message::TickStart(start),
        )?;
        for p in &agent_paths {
            send(
                &sock,
                &mut out,
                p,
                Origin::World,
                t,
                Message::Observation(dummy_observation(t)),
            )?;
        }
        loop {
            if let Message::MediumDone(d) = recv(&sock, &mut inb)?.body {
                if d.tick == Tick(t) {
                    break;
                }
            }
        }
    }
    let rate = ticks as f64 / started.elapsed().as_secs_f64();
    let bye = Message::Shutdown {
        reason: "bench over".into(),
    };
    for p in agent_paths.iter().chain([&broker]) {
        send(&sock, &mut out, p, Origin::World, 0, bye.clone())?;
    }
    Ok(rate)
}

/// The broker side.
pub fn broker(dir: &Path, agents: usize) -> Result<()> {
    let sock = bind(dir, "broker")?;
    let (mut out, mut inb) = (Vec::new(), vec![0u8; 65536]);
    let world = path(dir, "world");
    send(
        &sock,
        &mut out,
        &world,
        Origin::Broker,
        0,
        Message::Hello(robowire_proto::agent_to_broker::Hello {
            scenario: String::new(),
        }),
    )?;
    let agent_paths: Vec<PathBuf> = (0..agents)
        .map(|i| path(dir, &format!("agent-{i}")))
        .collect();
    let (mut current, mut got) = (0u64, 0usize);
    loop {
        match recv(&sock, &mut inb)?.body {
            Message::TickStart(s) => current = s.tick.0,
            Message::Step(s) if s.tick.0 == current => got += 1,
            Message::Shutdown { .. } => return Ok(()),
            _ => {}
        }
        if current > 0 && got == agents {
            for p in &agent_paths {
                send(
                    &sock,
                    &mut out,
                    p,
                    Origin::Broker,
                    current,
                    Message::Inbox(Inbox {
                        tick: Tick(current + 1),
                        frames: Vec::new(),
                    }),
                )?;
            }
            let done = super::barrier::empty_done(current);
            send(
                &sock,
                &mut out,
                &world,
                Origin::Broker,
                current,
                Message::MediumDone(done),
            )?;
            got = 0;
        }
    }
}

/// One agent side.
pub fn agent(dir: &Path, id: AgentId) -> Result<()> {
    // Scheduled as a real agent process is.
    robowire_proto::transport::run_as_batch()?;
    let sock = bind(dir, &format!("agent-{id}"))?;
    let (mut out, mut inb) = (Vec::new(), vec![0u8; 65536]);
    let me = Origin::Agent(id);
    send(
        &sock,
        &mut out,
        &path(dir, "world"),
        me,
        0,
        Message::Hello(robowire_proto::agent_to_broker::Hello {
            scenario: String::new(),
        }),
    )?;
    let broker = path(dir, "broker");
    loop {
        match recv(&sock, &mut inb)?.body {
            Message::Observation(o) => {
                let step = AgentStep {
                    tick: o.tick,
                    action: Action::Stay,
                    frames: Vec::new(),
                    mode: None,
                    offsets_known: 0,
                };
                send(&sock, &mut out, &broker, me, o.tick.0, Message::Step(step))?;
            }
            Message::Shutdown { .. } => return Ok(()),
            _ => {}
        }
    }
}

//! What every process that follows the world's ticks (the broker, each agent) does besides its
//! own work: number its envelopes, say hello until the world takes it in, and, when the world
//! has been silent for [`WORLD_CHECK_EVERY`], check that it is still there.

use super::*;
use crate::agent_to_broker::Hello;
use crate::codec::{Message, Origin};
use crate::ids::Tick;
use crate::services::{self, HELLO_EVERY, WORLD_CHECK_EVERY};
use std::time::{Duration, Instant};

/// Why a process that follows the world's ticks (an agent or the broker) failed.
#[derive(Debug, Error)]
pub enum FollowerError {
    /// iceoryx2 failed.
    #[error(transparent)]
    Transport(#[from] TransportError),
    /// The world process is gone.
    #[error("the world process is gone (last tick seen: {0})")]
    WorldGone(u64),
    /// SIGINT or SIGTERM.
    #[error("stopped by a termination signal")]
    Terminated,
    /// A checkpoint to resume from could not be used.
    #[error("checkpoint {0}")]
    Checkpoint(String),
    /// No world took it into a run within its start-up timeout.
    #[error(
        "no world took this process into a run within {0:?}: is `robowire world` running with \
         the same --domain (the world's log names a refused process and the keys that differ)?"
    )]
    NotTaken(Duration),
}

/// A follower's part of the join protocol and its envelope numbering.
#[derive(Debug)]
pub struct Follower {
    origin: Origin,
    /// The resolved scenario as TOML, said with every hello.
    scenario: String,
    pid: u32,
    /// This process's space token ([`Domain::host`]).
    host: u64,
    seq: u32,
    joined: bool,
    last_hello: Instant,
    last_world_check: Instant,
    /// When the world was last heard from, and its process as first seen.
    last_heard: Instant,
    world: Option<ProcessMark>,
    /// When it started, and how long it waits to be taken in.
    started: Instant,
    startup_timeout: Duration,
}

impl Follower {
    /// A follower of `scenario` (its resolved TOML) in `domain` that has not joined yet, says
    /// hello at once and gives up when no world has taken it in after `startup_timeout`.
    pub fn new(
        origin: Origin,
        scenario: String,
        startup_timeout: Duration,
        domain: &Domain,
    ) -> Follower {
        Follower {
            origin,
            scenario,
            pid: std::process::id(),
            host: domain.host(),
            seq: 0,
            joined: false,
            last_hello: Instant::now() - HELLO_EVERY,
            last_world_check: Instant::now(),
            last_heard: Instant::now(),
            world: None,
            started: Instant::now(),
            startup_timeout,
        }
    }

    /// The next envelope from this follower.
    pub fn envelope(&mut self, tick: Tick, body: Message) -> Envelope {
        self.seq = self.seq.wrapping_add(1);
        Envelope {
            from: self.origin,
            tick,
            seq: self.seq,
            pid: self.pid,
            host: self.host,
            body,
        }
    }

    /// Notes a message from the world: it is alive now, and its pid (marked the first time,
    /// or when another process took the world's place) lets later checks read `/proc` alone.
    /// A world on another host (its token differs) has a pid that means nothing here: later
    /// checks list the domain's nodes, where a gateway keeps the world's proxy.
    pub fn heard(&mut self, env: &Envelope) {
        if env.from != Origin::World {
            return;
        }
        self.last_heard = Instant::now();
        if env.host != self.host {
            self.world = None;
        } else if self.world.is_none_or(|m| m.pid() != env.pid) {
            self.world = ProcessMark::of(env.pid);
        }
    }

    /// Whether the world has taken it in (it has seen a tick meant for it).
    pub fn joined(&self) -> bool {
        self.joined
    }

    /// The world has taken it in: no more hellos.
    pub fn join(&mut self) {
        self.joined = true;
    }

    /// Until it has joined, says hello on `to` and wakes the world, every [`HELLO_EVERY`].
    /// A hello that cannot be sent (the world is not there yet) is tried again later.
    pub fn hello(&mut self, to: &mut Outlet, world_wake: &Ringer) {
        if self.joined || self.last_hello.elapsed() < HELLO_EVERY {
            return;
        }
        self.last_hello = Instant::now();
        let hello = Hello {
            scenario: self.scenario.clone(),
        };
        let env = self.envelope(Tick(0), Message::Hello(hello));
        if let Err(e) = to.send(&env) {
            tracing::debug!(error = %e, "hello_not_sent");
        }
        let _ = world_wake.ring();
    }

    /// Sleeps for at most `timeout`. A termination signal ends the process's loop, and so does a
    /// sleep that times out before the world took it in and after the start-up timeout; a sleep that
    /// times out checks, once joined, when the world has been silent for [`WORLD_CHECK_EVERY`]
    /// and at most that often, that the world still runs (`last_tick` goes into the error when
    /// it does not): by its pid, or by listing the domain's nodes when its pid is not known. A
    /// world that ticks is never checked, so a slow tick costs no listing.
    pub fn sleep(
        &mut self,
        ep: &Endpoint,
        sleeper: &Sleeper<'_>,
        timeout: Duration,
        last_tick: u64,
    ) -> Result<(), FollowerError> {
        let wake = sleeper.sleep(timeout)?;
        self.woke(ep, wake, last_tick)
    }

    /// What [`Follower::sleep`] does once its wait ended with `wake`, for a process that waits
    /// on something other than a bell (an agent on its host's [`super::Gate`]).
    pub fn woke(&mut self, ep: &Endpoint, wake: Wake, last_tick: u64) -> Result<(), FollowerError> {
        match wake {
            Wake::Terminate => Err(FollowerError::Terminated),
            Wake::Notified => Ok(()),
            Wake::Timeout => {
                if !self.joined && self.started.elapsed() >= self.startup_timeout {
                    return Err(FollowerError::NotTaken(self.startup_timeout));
                }
                let due = self.joined
                    && self.last_heard.elapsed() >= WORLD_CHECK_EVERY
                    && self.last_world_check.elapsed() >= WORLD_CHECK_EVERY;
                if due {
                    self.last_world_check = Instant::now();
                    // A node missing from one listing (caught while its records were read,
                    // or a gateway's proxy) is confirmed by a second one.
                    let listed = || ep.peer(services::WORLD_NODE).map(|s| s == PeerState::Alive);
                    let alive = match &self.world {
                        Some(mark) => mark.alive(),
                        None => listed()? || listed()?,
                    };
                    if !alive {
                        return Err(FollowerError::WorldGone(last_tick));
                    }
                }
                Ok(())
            }
        }
    }
}

//! What every process that follows the world's ticks (the broker, each agent) does besides its
//! own work: number its envelopes, say hello until the world takes it in, and, whenever a sleep
//! ends without a wake-up, check (at most every [`WORLD_CHECK_EVERY`]) that the world is still
//! there.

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
}

/// A follower's part of the join protocol and its envelope numbering.
#[derive(Debug)]
pub struct Follower {
    origin: Origin,
    seq: u32,
    joined: bool,
    last_hello: Instant,
    last_world_check: Instant,
}

impl Follower {
    /// A follower that has not joined yet and says hello at once.
    pub fn new(origin: Origin) -> Follower {
        Follower {
            origin,
            seq: 0,
            joined: false,
            last_hello: Instant::now() - HELLO_EVERY,
            last_world_check: Instant::now(),
        }
    }

    /// The next envelope from this follower.
    pub fn envelope(&mut self, tick: Tick, body: Message) -> Envelope {
        self.seq = self.seq.wrapping_add(1);
        Envelope {
            from: self.origin,
            tick,
            seq: self.seq,
            body,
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
        let pid = std::process::id();
        let env = self.envelope(Tick(0), Message::Hello(Hello { pid }));
        if let Err(e) = to.send(&env) {
            tracing::debug!(error = %e, "hello_not_sent");
        }
        let _ = world_wake.ring();
    }

    /// Sleeps for at most `timeout`. A termination signal ends the process's loop; a sleep that
    /// times out checks, once joined and at most every [`WORLD_CHECK_EVERY`], that the world's
    /// node is alive (`last_tick` goes into the error when it is not).
    pub fn sleep(
        &mut self,
        ep: &Endpoint,
        sleeper: &Sleeper<'_>,
        timeout: Duration,
        last_tick: u64,
    ) -> Result<(), FollowerError> {
        match sleeper.sleep(timeout)? {
            Wake::Terminate => Err(FollowerError::Terminated),
            Wake::Notified => Ok(()),
            Wake::Timeout => {
                if self.last_world_check.elapsed() >= WORLD_CHECK_EVERY {
                    self.last_world_check = Instant::now();
                    if self.joined && ep.peer(services::WORLD_NODE)? != PeerState::Alive {
                        return Err(FollowerError::WorldGone(last_tick));
                    }
                }
                Ok(())
            }
        }
    }
}

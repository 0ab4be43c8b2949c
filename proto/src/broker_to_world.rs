//! What the medium tells the world when it has closed a tick.

use crate::geom::Action;
use crate::ids::{AgentId, Tick};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// The action of one agent whose step the broker received in time.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Taken {
    /// The agent.
    pub agent: AgentId,
    /// Its action.
    pub action: Action,
    /// Its cleaning mode.
    pub mode: Option<u8>,
}

/// Why a frame was not delivered to one receiver.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum DropReason {
    /// Lost by the channel model.
    Loss,
    /// The receiver was out of range.
    Range,
    /// The sender's airtime queue was full.
    Queue,
    /// The frame could not be decoded (truncated, foreign magic or version, unknown sender).
    Malformed,
}

/// `MediumDone(t)`: all `Inbox(t+1)` are published. Carries the actions of the agents whose
/// steps arrived in time, so the world applies exactly the steps whose frames the medium
/// carried: the two can never disagree about who took part.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MediumDone {
    /// The tick closed.
    pub tick: Tick,
    /// The steps taken in time, ascending by agent.
    pub taken: Vec<Taken>,
    /// Frames sent in this tick.
    pub frames_sent: u32,
    /// Frame deliveries (one per receiver) made for this tick.
    pub frames_delivered: u32,
    /// Frame deliveries dropped, by reason.
    pub frames_dropped: Vec<(DropReason, u32)>,
    /// Bytes of frames sent in this tick.
    pub bytes_sent: u64,
    /// Federated learning at the fusion center in this tick.
    pub fl: FlTick,
}

/// What the fusion center did in one tick.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FlTick {
    /// Updates sent by agents (aired).
    pub updates_sent: u32,
    /// Updates the center received (delivered by the medium).
    pub updates_received: u32,
    /// Updates rejected, by reason.
    pub rejected: Vec<(String, u32)>,
    /// A round closed: `(round, updates aggregated, test accuracy, test loss)`.
    pub round: Option<(u32, u32, f64, f64)>,
    /// Bytes of learning frames (updates and global models) aired.
    pub bytes: u64,
    /// Frames aired this tick by kind (`beacon`, `map`, `update`, `global`, `malformed`):
    /// `(kind, count, bytes, largest frame)` — what the medium carried, to check that no
    /// sample ever leaves a robot.
    pub kinds: Vec<(String, u32, u64, u64)>,
}

/// Federated-learning counts summed over a run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FlTotals {
    /// Updates sent.
    pub updates_sent: u64,
    /// Updates received by the center.
    pub updates_received: u64,
    /// Updates aggregated.
    pub updates_aggregated: u64,
    /// Updates rejected, by reason.
    pub rejected: BTreeMap<String, u64>,
    /// Every closed round: `(round, aggregated, accuracy, loss)`.
    pub rounds: Vec<(u32, u32, f64, f64)>,
    /// Bytes of learning frames aired.
    pub bytes: u64,
    /// Frames aired by kind: `(count, bytes, largest frame in bytes)`.
    pub kinds: BTreeMap<String, (u64, u64, u64)>,
}

/// Frame counts summed over a run.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct MediumTotals {
    /// Frames sent.
    pub frames_sent: u64,
    /// Deliveries made (one per receiver).
    pub frames_delivered: u64,
    /// Deliveries dropped, by reason.
    pub frames_dropped: BTreeMap<DropReason, u64>,
    /// Bytes of frames sent.
    pub bytes_sent: u64,
    /// Federated learning.
    pub fl: FlTotals,
}

impl MediumTotals {
    /// Adds one closed tick's counts.
    pub fn add(&mut self, done: &MediumDone) {
        self.frames_sent += done.frames_sent as u64;
        self.frames_delivered += done.frames_delivered as u64;
        self.bytes_sent += done.bytes_sent;
        let f = &done.fl;
        self.fl.updates_sent += f.updates_sent as u64;
        self.fl.updates_received += f.updates_received as u64;
        self.fl.bytes += f.bytes;
        for (r, n) in &f.rejected {
            *self.fl.rejected.entry(r.clone()).or_default() += *n as u64;
        }
        for (k, n, b, max) in &f.kinds {
            let e = self.fl.kinds.entry(k.clone()).or_default();
            e.0 += *n as u64;
            e.1 += b;
            e.2 = e.2.max(*max);
        }
        if let Some(r) = f.round {
            self.fl.updates_aggregated += r.1 as u64;
            self.fl.rounds.push(r);
        }
        for (r, n) in &done.frames_dropped {
            *self.frames_dropped.entry(*r).or_default() += *n as u64;
        }
    }
}

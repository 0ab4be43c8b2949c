//! What an agent sends: one `AgentStep` per tick (read by the broker, and by the world when
//! there is no broker), and `Hello` while it waits to join.

use crate::geom::Action;
use crate::ids::Tick;
use serde::{Deserialize, Serialize};

/// `AgentStep(t)`: the agent's action for tick `t` and its outgoing radio frames.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AgentStep {
    /// The tick this step answers.
    pub tick: Tick,
    /// The chosen action (Eq. 8.16).
    pub action: Action,
    /// Encoded [`crate::frame::RadioFrame`]s, each with its own versioned header, so the
    /// medium can judge and drop each one on its own.
    pub frames: Vec<Vec<u8>>,
    /// With typed dirt: the cleaning mode (dirt kind) for the cell it stands on this tick.
    pub mode: Option<u8>,
    /// How many peers' frames it knows its offset to, after this tick's hearing: for the
    /// run's time series only (nobody acts on it).
    pub offsets_known: u16,
}

/// A process announcing itself; resent until it is taken into the run. Its pid is the
/// envelope's.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Hello {
    /// The sender's resolved scenario as TOML: the world refuses a process whose scenario
    /// differs from its own, naming the keys (`scenario::differing_keys`).
    pub scenario: String,
}

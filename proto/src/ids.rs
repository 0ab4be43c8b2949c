//! Identifiers: agents and ticks are newtypes so they cannot be mixed up with counts.

use serde::{Deserialize, Serialize};
use std::fmt;

/// The id of one robot (agent process), `0..agents`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct AgentId(pub u16);

/// The fusion center's id as a frame sender (the broker, at the access point's cell).
pub const CENTER: AgentId = AgentId(u16::MAX);

impl AgentId {
    /// The id as an index into per-agent tables.
    pub fn index(self) -> usize {
        self.0 as usize
    }
}

impl fmt::Display for AgentId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

/// A discrete time step of the world, as in the book (t = 1, 2, ...). Tick 1 is the tick in
/// which the robots clean their start cells.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize,
)]
pub struct Tick(pub u64);

impl Tick {
    /// The tick a run begins at (the world's first).
    pub const FIRST: Tick = Tick(1);

    /// The tick after this one.
    pub fn next(self) -> Tick {
        Tick(self.0 + 1)
    }
}

impl fmt::Display for Tick {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.0)
    }
}

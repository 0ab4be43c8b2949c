//! What the world tells the medium: which agents take part in a tick, and where they truly are.

use crate::geom::Pos;
use crate::ids::{AgentId, Tick};
use serde::{Deserialize, Serialize};

/// `TickStart(t)`: the world's word on who takes part in tick `t`. The broker never decides
/// liveness itself: it waits for exactly these agents. The world sends it again for the same
/// tick with a smaller `live` set when it finds an agent dead during the tick.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TickStart {
    /// The tick.
    pub tick: Tick,
    /// The agents taking part, ascending.
    pub live: Vec<AgentId>,
    /// Their true poses (same order as `live`), for the channel model only.
    pub poses: Vec<crate::geom::Pos>,
    /// How long the broker waits for the live agents' steps before closing the tick.
    pub deadline_ms: u32,
}

impl TickStart {
    /// The true pose of `agent`, if it takes part.
    pub fn pose_of(&self, agent: AgentId) -> Option<Pos> {
        self.live
            .iter()
            .position(|a| *a == agent)
            .map(|i| self.poses[i])
    }
}

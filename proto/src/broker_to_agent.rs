//! What the medium hands an agent: the frames that reached it.

use crate::ids::{AgentId, Tick};
use serde::{Deserialize, Serialize};

/// One frame that reached its receiver.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Delivered {
    /// The agent that sent it.
    pub from: AgentId,
    /// The encoded [`crate::frame::RadioFrame`].
    pub bytes: Vec<u8>,
}

/// `Inbox(t)`: the frames an agent receives at the start of tick `t` (possibly none).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Inbox {
    /// The tick at which these frames are read.
    pub tick: Tick,
    /// The frames, in a deterministic order (by sender, then sequence).
    pub frames: Vec<Delivered>,
}

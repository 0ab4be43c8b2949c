//! Radio frames: what agents send each other through the medium. Each frame is encoded on
//! its own with a versioned header ([`FRAME_MAGIC`], [`crate::codec::VERSION`]), so the
//! medium can drop a malformed one without losing the others.

use crate::geom::Pos;
use crate::ids::{AgentId, Tick};
use serde::{Deserialize, Serialize};

/// The first four bytes of every encoded radio frame.
pub const FRAME_MAGIC: [u8; 4] = *b"RWFR";

/// The header of a radio frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct FrameHeader {
    /// The sending agent.
    pub sender: AgentId,
    /// The tick it was sent in.
    pub tick: Tick,
    /// The sender's frame sequence number (counts up from 0 per sender).
    pub seq: u32,
}

/// A beacon: where the sender is and where it is going, in its own private reference.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Beacon {
    /// The sender's position in its own frame.
    pub pos: Pos,
    /// The sender's current goal in its own frame, if it has one.
    pub goal: Option<Pos>,
}

/// What a frame carries.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum FrameBody {
    /// A position beacon.
    Beacon(Beacon),
}

/// A radio frame.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct RadioFrame {
    /// Sender, tick, sequence.
    pub header: FrameHeader,
    /// The payload.
    pub body: FrameBody,
}

//! What the world tells one agent at the start of a tick.

use crate::geom::Action;
use crate::ids::{AgentId, Tick};
use serde::{Deserialize, Serialize};

/// What an agent senses of one of its four neighbour cells.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Neighbour {
    /// The cell is an obstacle (or outside the map).
    pub blocked: bool,
    /// The robot standing there, if any.
    pub robot: Option<AgentId>,
    /// The dirt reading: `true` means "dirty". Wrong with probability `pe` (Eq. 8.18–8.19).
    /// Meaningless (always `false`) when `blocked`.
    pub dirty: bool,
}

/// Why a move did not happen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Blocker {
    /// The target cell is an obstacle.
    Obstacle,
    /// Another robot held or won the target cell (or the two would have swapped).
    Robot(AgentId),
    /// The agent's step missed the tick's deadline, so it stayed.
    Late,
}

/// The outcome of the agent's action in the previous tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Outcome {
    /// The action the world applied (`Stay` when the step was late).
    pub action: Action,
    /// The robot now stands one cell away in the direction of `action`.
    pub moved: bool,
    /// Why it did not move, when it asked to.
    pub blocker: Option<Blocker>,
    /// The cell it stood on during the previous tick was cleaned in that tick.
    pub cleaned: bool,
    /// With typed dirt: the cleaning mode it used was wrong for that cell's dirt, which is this
    /// kind (the robot learns the true label; the cell stays dirty).
    pub wrong_mode: Option<u8>,
}

/// `Observation(t)`: everything an agent senses at the start of tick `t`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// The tick this observation opens.
    pub tick: Tick,
    /// The dirt reading of the cell the robot stands on (wrong with probability `pe`).
    pub here_dirty: bool,
    /// The four neighbours, in [`Action::MOVES`] order (forward, back, left, right).
    pub neighbours: [Neighbour; 4],
    /// The outcome of the previous tick's action (`None` at the first tick after joining).
    pub last: Option<Outcome>,
    /// With `align = oracle` only (upper-bound experiments): `(peer, origin of the peer's frame
    /// in this agent's frame)` for every other agent, from the world's ground truth.
    pub oracle: Vec<(AgentId, crate::geom::Pos)>,
    /// Whether the medium (broker) takes part in this tick. When `false` the agent sends its
    /// step's wake-up to the world directly, and its radio frames go nowhere.
    pub broker_alive: bool,
    /// With typed dirt, when the robot's cell is dirty: the dirt sensor's feature vector.
    pub features: Option<Vec<f32>>,
    /// After the robot rejoined (its process restarted) or missed a deadline: where it stands
    /// in its own private frame, so it carries on in the frame its peers' offsets refer to (a
    /// restarted robot relocalises; here the world does it exactly), and a robot that caught
    /// up by skipping observations has not lost a move with them. Given until one of its steps
    /// arrives in time.
    pub pose: Option<crate::geom::Pos>,
}

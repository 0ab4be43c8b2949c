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

/// A [`TickStart`]'s live agents indexed by id: whether an agent takes part and its pose, each
/// in constant time (the start's lists are searched once, when the roster is made). For an
/// agent listed twice the first entry counts, as in [`TickStart::pose_of`].
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Roster {
    /// Agent index → its place in `live` (`u32::MAX`: not live).
    place: Vec<u32>,
    poses: Vec<Pos>,
}

impl Roster {
    /// The roster of `start`.
    pub fn of(start: &TickStart) -> Roster {
        let len = start.live.iter().map(|a| a.index() + 1).max().unwrap_or(0);
        let mut place = vec![u32::MAX; len];
        for (k, a) in start.live.iter().enumerate().rev() {
            place[a.index()] = k as u32;
        }
        Roster {
            place,
            poses: start.poses.clone(),
        }
    }

    /// True if `agent` takes part.
    pub fn is_live(&self, agent: AgentId) -> bool {
        self.place
            .get(agent.index())
            .is_some_and(|k| *k != u32::MAX)
    }

    /// The true pose of `agent`, if it takes part.
    pub fn pose_of(&self, agent: AgentId) -> Option<Pos> {
        let k = *self.place.get(agent.index()).filter(|k| **k != u32::MAX)?;
        self.poses.get(k as usize).copied()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_roster_answers_as_the_lists_do() {
        let start = TickStart {
            tick: Tick(3),
            live: vec![AgentId(4), AgentId(1), AgentId(4)],
            poses: vec![Pos::new(1, 2), Pos::new(3, 4), Pos::new(5, 6)],
            deadline_ms: 10,
        };
        let sut = Roster::of(&start);
        for a in 0..7 {
            let a = AgentId(a);
            assert_eq!(sut.is_live(a), start.live.contains(&a), "{a:?}");
            assert_eq!(sut.pose_of(a), start.pose_of(a), "{a:?}");
        }
        assert_eq!(
            sut.pose_of(AgentId(4)),
            Some(Pos::new(1, 2)),
            "the first entry counts"
        );
        assert!(!Roster::default().is_live(AgentId(0)));
    }
}

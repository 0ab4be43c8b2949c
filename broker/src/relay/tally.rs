//! What one tick put on the air, counted as the broker airs it.

use robowire_proto::agent_to_broker::AgentStep;
use robowire_proto::broker_to_world::{DropReason, FlTick, MediumDone, Taken};
use robowire_proto::ids::{AgentId, Tick};
use std::collections::BTreeMap;

/// What one tick put on the air, counted as it goes.
#[derive(Default)]
pub(super) struct Tally {
    pub(super) sent: u32,
    pub(super) delivered: u32,
    pub(super) bytes: u64,
    pub(super) dropped: BTreeMap<DropReason, u32>,
    pub(super) fl: FlTick,
}

impl Tally {
    /// The world's `MediumDone(t)`: the steps taken and the counts.
    pub(super) fn done(self, t: Tick, taken: &[(AgentId, &AgentStep)]) -> MediumDone {
        MediumDone {
            tick: t,
            taken: taken
                .iter()
                .map(|(a, s)| Taken {
                    agent: *a,
                    action: s.action,
                    mode: s.mode,
                    offsets_known: s.offsets_known,
                })
                .collect(),
            frames_sent: self.sent,
            frames_delivered: self.delivered,
            frames_dropped: self.dropped.into_iter().collect(),
            bytes_sent: self.bytes,
            fl: self.fl,
        }
    }
}

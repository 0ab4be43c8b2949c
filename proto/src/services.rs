//! Every iceoryx2 service and node name of a run, in one place.

use crate::ids::AgentId;
use std::time::Duration;

/// Notifier bound of the world's and broker's wake-up events for `agents` agents.
pub fn wake_peers(agents: usize) -> usize {
    2 * agents + 8
}

/// How often a waiting process re-checks its subscribers and (when a tick drags) its peers.
pub const POLL: Duration = Duration::from_millis(20);
/// The longest an agent waits on its host's gate. An agent's waits have no deadline of their
/// own (the world and the broker keep the tick's), so this only bounds what a lost wake-up
/// costs and paces its hellos; 20 ms in each of 128 agents woke them 6 400 times a second,
/// about one wake-up in six of a run at 250 ticks/s.
pub const AGENT_TIMER: Duration = Duration::from_millis(100);
/// The default spin budget, in µs, of the world and the broker ([`crate::transport::Spin`]):
/// after handing a tick's work on, each polls (yielding the CPU to whoever can run) this long
/// before it blocks. Blocking costs more than the wait it saves when the CPU the answer will
/// come from, or its own, goes idle meanwhile: the wake-up then has to bring an idle CPU back
/// (on a virtual machine, an exit to the hypervisor), tens of µs, as long as a whole step of
/// an 8-robot tick. Half a millisecond covers the waits of the ticks of up to 32 robots on 2
/// cores (see docs/tuning.md for the budgets measured); a longer wait blocks after it.
pub const SPIN_US: u64 = 500;
/// How often a process says hello while it waits to be taken into the run.
pub const HELLO_EVERY: Duration = Duration::from_millis(100);
/// How often an idle broker or agent checks that the world is still there.
pub const WORLD_CHECK_EVERY: Duration = Duration::from_millis(1000);

/// Agents → broker (and world): `AgentStep` and `Hello` (pub/sub).
pub const STEPS: &str = "robowire/steps";
/// World → broker: `TickStart` and `Shutdown` (pub/sub).
pub const WORLD_TO_BROKER: &str = "robowire/world-to-broker";
/// Broker → world: `MediumDone` and `Hello` (pub/sub).
pub const BROKER_TO_WORLD: &str = "robowire/broker-to-world";
/// Wakes the world (event).
pub const WORLD_WAKE: &str = "robowire/world/wake";
/// Wakes the broker (event).
pub const BROKER_WAKE: &str = "robowire/broker/wake";

/// World → agent: `Observation` and `Shutdown` (pub/sub).
pub fn observations(agent: AgentId) -> String {
    format!("robowire/agent/{agent}/observations")
}

/// Broker → agent: `Inbox` (pub/sub).
pub fn inbox(agent: AgentId) -> String {
    format!("robowire/agent/{agent}/inbox")
}

/// The node name of the world process.
pub const WORLD_NODE: &str = "world";
/// The node name of the broker process.
pub const BROKER_NODE: &str = "broker";

/// The node name of an agent process.
pub fn agent_node(agent: AgentId) -> String {
    format!("agent-{agent}")
}

/// The agent id of an agent node name, if it is one.
pub fn agent_of_node(name: &str) -> Option<AgentId> {
    name.strip_prefix("agent-")?.parse().ok().map(AgentId)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agent_node_names_round_trip() {
        assert_eq!(agent_of_node(&agent_node(AgentId(17))), Some(AgentId(17)));
        assert_eq!(agent_of_node("world"), None);
        assert_eq!(agent_of_node("agent-x"), None);
    }
}

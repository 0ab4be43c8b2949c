//! robowire-agent: the robot brain.
//!
//! A pure core — [`belief`] (the private reference map with its origin at the start cell and
//! dirt beliefs), [`plan`] (grassfire search, the unknown behind frontiers), [`policy`]
//! (decision rules), [`learn`] (Q-learning, the block size, and the robot's side of learning
//! the dirt sensor; the model is `robowire_learn`'s), [`comm`] (map sharing and the team:
//! alignment by rendezvous, grid matching, evidence by cleaning, the floor's repeats, merging
//! peers' maps) and [`brain`] (one agent's state machine: observation and inbox in, action and
//! frames out)
//! — and a thin process shell, [`node`], over iceoryx2. The agent knows no map and no absolute
//! position.
//!
//! ```
//! use robowire_agent::brain::{Agent, AgentConfig};
//! use robowire_proto::{ids::{AgentId, Tick}, scenario::{PolicyKind, Scenario}};
//! use robowire_proto::broker_to_agent::Inbox;
//! use robowire_proto::world_to_agent::{Neighbour, Observation};
//! let s = Scenario { policy: PolicyKind::Frontier, ..Scenario::default() };
//! let mut agent = Agent::new(AgentConfig::from_scenario(&s, AgentId(0)));
//! let free = Neighbour { blocked: false, robot: None, dirty: true };
//! let obs = Observation { tick: Tick(1), here_dirty: true, neighbours: [free; 4],
//!                         last: None, oracle: vec![], broker_alive: false, features: None,
//!                         pose: None };
//! let step = agent.step(&obs, &Inbox::default());
//! assert_ne!(step.action, robowire_proto::geom::Action::Stay);
//! ```

pub mod belief;
pub mod brain;
pub mod checkpoint;
pub mod comm;
pub mod learn;
pub mod node;
pub mod plan;
pub mod policy;

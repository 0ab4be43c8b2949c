//! robowire-agent: the robot brain.
//!
//! A pure core — [`belief`] (the private reference map with its origin at the start cell and
//! dirt beliefs), [`plan`] (grassfire search), [`policy`] (decision rules) and [`brain`] (one
//! agent's state machine: observation and inbox in, action and frames out) — and a thin
//! process shell, [`node`], over iceoryx2. The agent knows no map and no absolute position.
//!
//! ```
//! use robowire_agent::brain::{Agent, AgentConfig};
//! use robowire_proto::{ids::{AgentId, Tick}, scenario::PolicyKind};
//! use robowire_proto::broker_to_agent::Inbox;
//! use robowire_proto::world_to_agent::{Neighbour, Observation};
//! let mut agent = Agent::new(AgentConfig { id: AgentId(0), policy: PolicyKind::Frontier,
//!                                          seed: 1, pe: 0.0, beacon_period: 0,
//!                                          comm: robowire_proto::scenario::CommMode::None,
//!                                          keyframe_period: 50,
//!                                          align: robowire_proto::scenario::AlignMode::Rendezvous,
//!                                          params: Default::default() });
//! let free = Neighbour { blocked: false, robot: None, dirty: true };
//! let obs = Observation { tick: Tick(1), here_dirty: true, neighbours: [free; 4],
//!                         last: None, oracle: vec![], broker_alive: false };
//! let step = agent.step(&obs, &Inbox::default());
//! assert_ne!(step.action, robowire_proto::geom::Action::Stay);
//! ```

pub mod belief;
pub mod brain;
pub mod comm;
pub mod learn;
pub mod node;
pub mod plan;
pub mod policy;

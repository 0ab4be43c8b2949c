//! robowire-broker: the wireless medium between the robots, and the fusion center of federated
//! learning at the access point.
//!
//! A pure core — [`medium`] (channel models), [`relay`] (collecting a tick's frames, airing
//! them within the airtime budget and deciding each receiver's inbox) and [`fusion`] (checking
//! and aggregating model updates) — and a thin process shell, [`node`], over iceoryx2. The
//! broker never decides who takes part in a tick: it follows the world's `TickStart`.
//!
//! ```
//! use robowire_broker::{relay::Broker, medium::Ideal};
//! use robowire_proto::{geom::Pos, ids::{AgentId, Tick}, world_to_broker::TickStart};
//! let mut broker = Broker::new(Box::new(Ideal));
//! let start = TickStart { tick: Tick(1), live: vec![AgentId(0)], poses: vec![Pos::new(0, 0)],
//!                         deadline_ms: 100 };
//! let closed = broker.step(&start, &[]);
//! assert_eq!(closed.inboxes.len(), 1);
//! ```

pub mod checkpoint;
pub mod fusion;
pub mod links;
pub mod medium;
pub mod node;
pub mod relay;

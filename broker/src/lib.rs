//! robowire-broker: the wireless medium between the robots (and, later, the fusion center).
//!
//! A pure core — [`medium`] (channel models) and [`core`] (collecting a tick's frames and
//! deciding each receiver's inbox) — and a thin process shell, [`node`], over iceoryx2. The
//! broker never decides who takes part in a tick: it follows the world's `TickStart`.
//!
//! ```
//! use robowire_broker::{core::Broker, medium::Ideal};
//! use robowire_proto::{geom::Pos, ids::{AgentId, Tick}, world_to_broker::TickStart};
//! let mut broker = Broker::new(Box::new(Ideal));
//! let start = TickStart { tick: Tick(1), live: vec![AgentId(0)], poses: vec![Pos::new(0, 0)],
//!                         deadline_ms: 100 };
//! let closed = broker.step(&start, &[]);
//! assert_eq!(closed.inboxes.len(), 1);
//! ```

pub mod core;
pub mod fusion;
pub mod medium;
pub mod node;

//! robowire-world: the ground truth of a run.
//!
//! A pure core — [`corpus`] (seeded generators of floor families for tests and experiments),
//! [`sim`] (robot poses, move resolution, sensing with the book's error probability, the clock,
//! coverage), [`dirt`] (typed dirt and the dirt sensor), [`moves`], [`noise`] and
//! [`alignment_check`] (found offsets against the true frame origins) — and a thin process shell,
//! [`node`], that moves its values through iceoryx2. The world owns the clock and the set of
//! live agents.
//!
//! ```
//! use robowire_proto::map::Grid;
//! use robowire_world::sim::{World, WorldConfig};
//! use robowire_proto::{geom::{Action, Pos}, ids::AgentId};
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let grid = Grid::from_rows(&["..."])?;
//! let cfg = WorldConfig { agents: 1, seed: 1, pe: 0.0, starts: vec![Pos::new(0, 0)],
//!                         target_coverage: 1.0, max_ticks: 10, oracle: false, typed: None };
//! let mut world = World::new(grid, &cfg)?;
//! let obs = world.observe(AgentId(0), false);
//! assert!(obs.here_dirty);
//! let report = world.step(&[(AgentId(0), Some(Action::Right))]);
//! assert_eq!(report.clean, 1);
//! # Ok(())
//! # }
//! ```

pub mod alignment_check;
pub mod corpus;
pub mod dirt;
#[cfg(test)]
mod fixtures;
pub mod moves;
pub mod node;
pub mod noise;
pub mod paths;
pub mod render;
pub mod result;
pub mod sim;
pub mod timeseries;

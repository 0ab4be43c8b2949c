//! Planners over the agent's private map.

pub mod grassfire;
pub mod unknown;

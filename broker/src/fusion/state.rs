//! What the fusion center keeps across a restart of the broker's process: the versions it made
//! (the global model and the past ones updates may still be trained from), the updates it holds,
//! each robot's latest aggregated one and the acknowledgements. Without it a restarted center
//! began again at version 0 and refused every update trained from its earlier versions
//! (`unknown_version`), so learning stopped for the rest of the run.

use super::{Fusion, Held};
use robowire_proto::ids::AgentId;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// An update the center holds, as kept.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HeldState {
    /// Its weights, row-major.
    pub weights: Vec<f32>,
    /// The samples it was trained on.
    pub samples: u32,
    /// The global version it was trained from.
    pub base: u32,
    /// Its round.
    pub round: u32,
}

/// The fusion center's state after a tick.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FusionState {
    /// `sync`: the last round closed; `async`: the versions made.
    pub version: u32,
    /// The global model's weights.
    pub global: Vec<f32>,
    /// `async`: the weights of the versions an update may still be trained from.
    pub past: BTreeMap<u32, Vec<f32>>,
    /// Updates taken and not yet aggregated.
    pub held: BTreeMap<AgentId, HeldState>,
    /// `latest`: each robot's latest aggregated update.
    pub latest: BTreeMap<AgentId, HeldState>,
    /// The newest round taken from each robot (the acknowledgements).
    pub taken: BTreeMap<AgentId, u32>,
    /// The newest round aggregated from each robot.
    pub aggregated_rounds: BTreeMap<AgentId, u32>,
    /// When a global model last went out.
    pub last_out: Option<u64>,
}

fn kept(h: &Held) -> HeldState {
    HeldState {
        weights: h.weights.clone(),
        samples: h.samples,
        base: h.base,
        round: h.round,
    }
}

fn taken_back(h: &HeldState) -> Held {
    Held {
        weights: h.weights.clone(),
        samples: h.samples,
        base: h.base,
        round: h.round,
    }
}

impl Fusion {
    /// Its state now, to resume from ([`Fusion::resume`]).
    pub fn state(&self) -> FusionState {
        FusionState {
            version: self.version,
            global: self.full(),
            past: self.past.clone(),
            held: self.held.iter().map(|(a, h)| (*a, kept(h))).collect(),
            latest: self.latest.iter().map(|(a, h)| (*a, kept(h))).collect(),
            taken: self.taken.clone(),
            aggregated_rounds: self.aggregated_rounds.clone(),
            last_out: self.last_out,
        }
    }

    /// Takes up `s`: refused (and nothing changed) when a model in it has another shape than
    /// this center's, a robot in it is not one of the run's, or the version it was at is not
    /// among its past ones (`async`).
    pub fn resume(&mut self, s: &FusionState) -> Result<(), String> {
        let dim = self.dim();
        let models = || {
            std::iter::once(&s.global)
                .chain(s.past.values())
                .chain(s.held.values().map(|h| &h.weights))
                .chain(s.latest.values().map(|h| &h.weights))
        };
        if let Some(bad) = models().find(|w| w.len() != dim) {
            return Err(format!("a model of {} weights, not {dim}", bad.len()));
        }
        if models().flatten().any(|w| !w.is_finite()) {
            return Err("a model holds a weight that is not finite".into());
        }
        let robots = self.keys.len();
        let ids = s
            .held
            .keys()
            .chain(s.latest.keys())
            .chain(s.taken.keys())
            .chain(s.aggregated_rounds.keys());
        if let Some(a) = ids.into_iter().find(|a| a.0 as usize >= robots) {
            return Err(format!("agent {} of {robots} robots", a.0));
        }
        let asynchronous = self.cfg.schedule == robowire_proto::scenario::Schedule::Async;
        if asynchronous && !s.past.contains_key(&s.version) {
            return Err(format!("version {} is not among its past ones", s.version));
        }
        self.version = s.version;
        self.set_global(&s.global);
        self.past = s.past.clone();
        self.held = s.held.iter().map(|(a, h)| (*a, taken_back(h))).collect();
        self.latest = s.latest.iter().map(|(a, h)| (*a, taken_back(h))).collect();
        self.taken = s.taken.clone();
        self.aggregated_rounds = s.aggregated_rounds.clone();
        self.last_out = s.last_out;
        Ok(())
    }
}

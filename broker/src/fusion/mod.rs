//! The fusion center of federated learning (Sec. 9.4), behind the access points. Pure: it
//! takes the updates the medium delivered to it, checks each one, aggregates the accepted
//! ones, evaluates the global model on the held-out test set, and hands back the global model
//! to broadcast, with the acknowledgements of every update it took.
//!
//! Two schedules ([`Schedule`]), and two ways to average under `async` ([`Average`]):
//! - `sync` (FedAvg): round `r` opens at tick `r · fl.round`; the updates of round `r` that
//!   arrive within `fl.deadline` ticks are aggregated at the deadline with
//!   [`aggregate::aggregate`], later ones refused as of the wrong round.
//! - `async`: updates are taken whenever they arrive, if trained from a global version at most
//!   `fl.staleness` versions old; every `fl.buffer` of them (at most one per robot: a newer one
//!   replaces an older) make the next version, by [`aggregate::latest_step`] over every
//!   robot's latest model within the staleness bound (`fl.average = "latest"`) or by
//!   [`aggregate::fedbuff_step`] over the buffer alone (`"buffer"`, FedBuff).
//!   When an update arrives and no global model went out for `fl.retry` ticks, the current one
//!   goes out again, so a robot in reach hears its acknowledgement and the newest model.

pub mod aggregate;
mod state;
pub mod vertical;

use aggregate::Buffered;
use robowire_learn::softmax::Softmax;
use robowire_proto::broker_to_world::{Rejection, RoundReport};
use robowire_proto::ids::AgentId;
use robowire_proto::learning::{GlobalModel, ModelUpdate, Sample, Weights, KEY_LEN};
use robowire_proto::scenario::{Average, Correction, FlConfig, Schedule};
use std::collections::BTreeMap;

pub use aggregate::aggregate;
pub use state::{FusionState, HeldState};

/// An update taken and not yet aggregated.
#[derive(Clone, Debug)]
struct Held {
    weights: Vec<f32>,
    samples: u32,
    base: u32,
    round: u32,
}

/// Updates per aggregation for `fl.buffer` = `buffer` and `agents` robots: 0 asks for half the
/// robots, ⌈N/2⌉ — each global model then averages the calibration errors of half the team
/// (their spread shrinks as 1/√K) while never waiting for the slower half, which would make it
/// the synchronous round again; any other value is taken, at most N (a buffer holds at most one
/// update per robot). At least 1.
pub fn buffer_size(buffer: u32, agents: usize) -> usize {
    let k = if buffer == 0 {
        agents.div_ceil(2)
    } else {
        (buffer as usize).min(agents)
    };
    k.max(1)
}

/// What a closed round or an aggregation gives the broker.
#[derive(Clone, Debug, PartialEq)]
pub struct Outgoing {
    /// The model to broadcast.
    pub global: GlobalModel,
    /// The agents whose updates made it (empty for a repeat of the current model).
    pub aggregated_from: Vec<AgentId>,
}

/// How many version numbers a center started afresh leaves per tick before its start
/// ([`Fusion::start_afresh`]): any number above 2 keeps its versions above every earlier
/// incarnation's; 16 leaves room, and `max_ticks` (at most 10⁸) × 16 fits a `u32`.
pub const AFRESH_VERSIONS_PER_TICK: u32 = 16;

/// The fusion center's state.
pub struct Fusion {
    cfg: FlConfig,
    /// Each robot's MAC key, by robot (derived from the run's master key).
    keys: Vec<[u8; KEY_LEN]>,
    /// The center's signing key for global models.
    signer: robowire_proto::trust::SigningKey,
    classes: usize,
    features: usize,
    /// Updates per aggregation (`async`): `fl.buffer`, at most the number of robots.
    buffer_size: usize,
    test: Vec<Sample>,
    global: Softmax,
    /// `fl.correction = "scaffold"`: the center's control `c`, the robots' controls averaged
    /// as their weights are (it follows the weights in every update and global model).
    control: Option<Vec<f32>>,
    /// `sync`: the last round closed; `async`: the versions made.
    version: u32,
    /// `async`: the global weights of the versions an update may still be trained from.
    past: BTreeMap<u32, Vec<f32>>,
    held: BTreeMap<AgentId, Held>,
    /// `fl.average = "latest"`: each robot's latest aggregated update.
    latest: BTreeMap<AgentId, Held>,
    /// The newest round taken from each robot (the acknowledgements).
    taken: BTreeMap<AgentId, u32>,
    /// Whether an update arrived this tick, and when a global model last went out.
    heard: bool,
    last_out: Option<u64>,
    /// Updates delivered to the center.
    pub received: u64,
    /// Updates rejected, by reason.
    pub rejected: BTreeMap<Rejection, u64>,
    /// Updates aggregated over the run.
    pub aggregated: u64,
    /// Updates taken and then replaced by a newer one of the same robot before aggregation.
    pub superseded: u64,
    /// The newest round aggregated from each robot.
    pub aggregated_rounds: BTreeMap<AgentId, u32>,
    /// Every closed round (`sync`) or aggregation (`async`).
    pub history: Vec<RoundReport>,
}

/// Without the key.
impl std::fmt::Debug for Fusion {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Fusion")
            .field("version", &self.version)
            .field("received", &self.received)
            .field("aggregated", &self.aggregated)
            .finish_non_exhaustive()
    }
}

impl Fusion {
    /// A center for `classes` × `features` softmax models of `agents` robots, evaluating on
    /// `test`, holding the run's master key `key`.
    pub fn new(
        cfg: &FlConfig,
        key: [u8; KEY_LEN],
        (classes, features): (usize, usize),
        agents: usize,
        test: Vec<Sample>,
    ) -> Fusion {
        let global = Softmax::zeros(classes, features);
        let control =
            (cfg.correction == Correction::Scaffold).then(|| vec![0.0; classes * (features + 1)]);
        let zero = [global.weights(), control.clone().unwrap_or_default()].concat();
        Fusion {
            cfg: cfg.clone(),
            keys: robowire_proto::trust::robot_keys(&key, agents),
            signer: robowire_proto::trust::center_signing_key(&key),
            classes,
            features,
            buffer_size: buffer_size(cfg.buffer, agents),
            test,
            past: BTreeMap::from([(0, zero)]),
            global,
            control,
            version: 0,
            held: BTreeMap::new(),
            latest: BTreeMap::new(),
            taken: BTreeMap::new(),
            heard: false,
            last_out: None,
            received: 0,
            rejected: BTreeMap::new(),
            aggregated: 0,
            superseded: 0,
            aggregated_rounds: BTreeMap::new(),
            history: Vec::new(),
        }
    }

    /// Started without its state at `tick` (its process came back with no checkpoint to take
    /// up). `async`: the robots may hold versions an earlier incarnation of the center made,
    /// which this one never saw, and would take none of this one's of the same or a lower
    /// number as new, so every update of theirs would be refused as of an unknown version for
    /// the rest of the run. It numbers its versions on from `tick` ×
    /// [`AFRESH_VERSIONS_PER_TICK`] (16). A center makes at most one version a tick, so every
    /// version made by the end of tick t is at most 16 · t: the first center starts from 0 at
    /// tick 1 and has made at most t − 1 by then; one started afresh at T starts from 16 · T
    /// and has made at most 16 · T + (t − T) ≤ 16 · t (none in its first tick: updates
    /// trained from its model come later); one restored from a checkpoint of tick c goes on
    /// from at most 16 · c. So this center's versions lie above every version made before
    /// its start but the same-numbered prior of a center started afresh in the same tick,
    /// which holds the same weights. The robots take its model as new; an update trained from
    /// an earlier incarnation's version is refused as stale (it is not among this one's).
    /// `sync` names its versions by the round, which the tick gives: nothing to do.
    pub fn start_afresh(&mut self, tick: u64) {
        if self.cfg.schedule != Schedule::Async {
            return;
        }
        let v = tick.saturating_mul(AFRESH_VERSIONS_PER_TICK as u64);
        self.version = u32::try_from(v).unwrap_or(u32::MAX);
        self.past = BTreeMap::from([(self.version, self.full())]);
        tracing::info!(tick, version = self.version, "fusion_center_afresh");
    }

    /// The round open at `tick` (updates of round r are sent from tick r · round).
    fn round_of(&self, tick: u64) -> u32 {
        (tick / self.cfg.round as u64) as u32
    }

    /// Checks one delivered update from `from`; takes it or says why not.
    pub fn receive(&mut self, tick: u64, from: AgentId, u: &ModelUpdate) -> Result<(), Rejection> {
        self.received += 1;
        self.heard = true;
        match self.check(tick, from, u) {
            Ok(weights) => {
                let held = Held {
                    weights,
                    samples: u.samples,
                    base: u.base,
                    round: u.round,
                };
                if self.held.insert(from, held).is_some() {
                    self.superseded += 1;
                }
                self.taken.insert(from, u.round);
                Ok(())
            }
            Err(r) => {
                *self.rejected.entry(r).or_default() += 1;
                tracing::debug!(
                    tick,
                    from = from.0,
                    round = u.round,
                    reason = r.name(),
                    "fl_update_rejected"
                );
                Err(r)
            }
        }
    }

    fn check(&self, tick: u64, from: AgentId, u: &ModelUpdate) -> Result<Vec<f32>, Rejection> {
        let key = self.keys.get(from.0 as usize).ok_or(Rejection::BadMac)?;
        if !u.verify(key, from) {
            return Err(Rejection::BadMac);
        }
        match self.cfg.schedule {
            Schedule::Sync if u.round != self.round_of(tick) || u.round <= self.version => {
                return Err(Rejection::WrongRound)
            }
            Schedule::Async if u.base > self.version => return Err(Rejection::UnknownVersion),
            Schedule::Async if self.version - u.base > self.cfg.staleness => {
                return Err(Rejection::Stale)
            }
            // Within the bound but not a version this center made: one from before it started
            // afresh ([`Fusion::start_afresh`]).
            Schedule::Async if !self.past.contains_key(&u.base) => return Err(Rejection::Stale),
            _ => {}
        }
        if u.weights.len() != self.dim() {
            return Err(Rejection::WrongDimension);
        }
        let w = u.weights.values();
        if !w.iter().all(|v| v.is_finite()) {
            return Err(Rejection::NonFinite);
        }
        let norm = w.iter().map(|v| (*v as f64).powi(2)).sum::<f64>().sqrt();
        if norm > self.cfg.norm_bound {
            return Err(Rejection::Norm);
        }
        if self.taken.get(&from).is_some_and(|r| u.round <= *r) {
            return Err(Rejection::Duplicate);
        }
        Ok(w)
    }

    /// At each tick, after this tick's arrivals: `sync` closes a round at its deadline;
    /// `async` aggregates a full buffer, or repeats the current model to robots in reach.
    pub fn tick(&mut self, tick: u64) -> Option<Outgoing> {
        let heard = std::mem::take(&mut self.heard);
        let out = match self.cfg.schedule {
            Schedule::Sync => self.close_round(tick),
            Schedule::Async if self.held.len() >= self.buffer_size => Some(self.fold()),
            Schedule::Async => {
                let quiet = self
                    .last_out
                    .is_none_or(|t| tick >= t + self.cfg.retry.max(1) as u64);
                (heard && quiet).then(|| Outgoing {
                    global: self.global_model(),
                    aggregated_from: Vec::new(),
                })
            }
        };
        if out.is_some() {
            self.last_out = Some(tick);
        }
        out
    }

    /// `sync`: at the open round's deadline, aggregates what arrived.
    fn close_round(&mut self, tick: u64) -> Option<Outgoing> {
        let r = self.cfg.round as u64;
        if tick < r || tick % r != self.cfg.deadline as u64 {
            return None;
        }
        self.version = self.round_of(tick);
        let held = std::mem::take(&mut self.held);
        let from = self.aggregating(&held);
        let updates: Vec<(Vec<f32>, u32)> =
            held.into_values().map(|h| (h.weights, h.samples)).collect();
        if let Some(w) = aggregate(&updates, self.cfg.aggregator, self.cfg.trim) {
            self.set_global(&w);
        }
        Some(self.report(from))
    }

    /// `async`: the next version, from the held updates by the FedBuff step
    /// (`fl.average = "buffer"`) or from every robot's latest update within the staleness
    /// bound, the held ones replacing their senders' older ones (`"latest"`).
    fn fold(&mut self) -> Outgoing {
        let held = std::mem::take(&mut self.held);
        let from = self.aggregating(&held);
        let c = &self.cfg;
        let g = self.full();
        let w = match c.average {
            Average::Buffer => self.buffer_step(&g, held),
            Average::Latest => {
                self.latest.extend(held);
                let oldest = self.version.saturating_sub(c.staleness);
                self.latest.retain(|_, h| h.base >= oldest);
                let latest: Vec<(Vec<f32>, u32)> = (self.latest.values())
                    .map(|h| (h.weights.clone(), h.samples))
                    .collect();
                aggregate::latest_step(&g, &latest, c.aggregator, c.trim, c.server_lr)
            }
        };
        self.set_global(&w.expect("a full buffer"));
        self.version += 1;
        self.past.insert(self.version, self.full());
        let oldest = self.version.saturating_sub(self.cfg.staleness);
        self.past.retain(|v, _| *v >= oldest);
        self.report(from)
    }

    /// The FedBuff step over `held` from the global weights `g`.
    fn buffer_step(&self, g: &[f32], held: BTreeMap<AgentId, Held>) -> Option<Vec<f32>> {
        let buffer: Vec<Buffered> = held
            .into_values()
            .map(|h| Buffered {
                base: self.past[&h.base].clone(),
                tau: self.version - h.base,
                weights: h.weights,
                samples: h.samples,
            })
            .collect();
        let c = &self.cfg;
        aggregate::fedbuff_step(g, &buffer, c.aggregator, c.trim, c.server_lr)
    }

    /// Takes a vector of [`Fusion::dim`] values: the model's weights, then (SCAFFOLD) `c`.
    fn set_global(&mut self, w: &[f32]) {
        let (model, control) = w.split_at(self.classes * (self.features + 1));
        self.global =
            Softmax::from_weights(self.classes, self.features, model).expect("checked dimension");
        if let Some(c) = &mut self.control {
            *c = control.to_vec();
        }
    }

    /// The length of an update's and a global model's weights: the model's, twice with
    /// SCAFFOLD (its control follows).
    fn dim(&self) -> usize {
        self.classes * (self.features + 1) * if self.control.is_some() { 2 } else { 1 }
    }

    /// The global model's weights and (SCAFFOLD) the center's control after them.
    fn full(&self) -> Vec<f32> {
        let mut w = self.global.weights();
        w.extend(self.control.iter().flatten());
        w
    }

    /// Notes the rounds of `held`, which are being aggregated, and who sent them.
    fn aggregating(&mut self, held: &BTreeMap<AgentId, Held>) -> Vec<AgentId> {
        for (a, h) in held {
            self.aggregated_rounds.insert(*a, h.round);
        }
        held.keys().copied().collect()
    }

    /// Evaluates the new global model, notes the round and hands it out.
    fn report(&mut self, from: Vec<AgentId>) -> Outgoing {
        let n = from.len() as u32;
        self.aggregated += n as u64;
        let report = RoundReport {
            round: self.version,
            aggregated: n,
            accuracy: self.global.accuracy(&self.test),
            loss: self.global.loss(&self.test, 0.0),
        };
        tracing::info!(
            round = report.round,
            aggregated = n,
            accuracy = report.accuracy,
            loss = report.loss,
            "fl_round"
        );
        self.history.push(report);
        Outgoing {
            global: self.global_model(),
            aggregated_from: from,
        }
    }

    /// The current global model with every acknowledgement, as it goes on the air.
    fn global_model(&self) -> GlobalModel {
        let weights = Weights::with_quant(self.full(), self.cfg.quant);
        let mut g = GlobalModel {
            round: self.version,
            weights,
            acked: self.taken.iter().map(|(a, r)| (*a, *r)).collect(),
            sig: Vec::new(),
        };
        robowire_proto::trust::sign_global(&self.signer, &mut g);
        g
    }

    /// The current global model.
    pub fn global(&self) -> &Softmax {
        &self.global
    }

    /// `sync`: the last round closed; `async`: the versions made.
    pub fn version(&self) -> u32 {
        self.version
    }
}

#[cfg(test)]
mod tests;

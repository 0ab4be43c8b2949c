//! The robot's side of the dirt-sensing mission: pick the cleaning mode its model predicts,
//! keep every cleaned cell as a labelled sample (the samples never leave the robot), train
//! locally each round and, with `fedavg`, send the weights (signed, never samples) to the fusion
//! center and adopt the global model it broadcasts. Store-and-forward: the update stays in the
//! robot's outbox and goes out again every `fl.retry` ticks until a global model acknowledges
//! it, a newer update replaces it, or the center would no longer take it (past the round's
//! deadline with `sync`; trained from a version more than `fl.staleness` behind the newest the
//! robot heard of with `async`). Pure: no I/O.

use super::scaffold::{Controls, ControlsFile};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use robowire_learn::softmax::{Softmax, TrainParams};
use robowire_learn::tree::model::{Classifier, TreeParams};
use robowire_proto::geom::Pos;
use robowire_proto::ids::{AgentId, Tick};
use robowire_proto::learning::{
    masked, suite_of, GlobalModel, ModelUpdate, Sample, Weights, FEATURES, KINDS,
};
use robowire_proto::scenario::{Correction, FlConfig, FlMode, ModelKind, Schedule};
use robowire_proto::trust::{verify_global, RobotKeys};
use robowire_proto::world_to_agent::Outcome;
use std::collections::HashMap;

/// What a Byzantine robot multiplies its weights by.
pub const POISON: f32 = -10.0;

/// What a robot writes into the run folder when the run ends, for the evaluation of Eq. 9.15
/// only (never sent over the medium): its final model and its samples.
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ModelFile {
    /// The final weights, row-major.
    pub weights: Vec<f32>,
    /// The labelled samples.
    pub samples: Vec<Sample>,
    /// `fl.model = "tree"`: the final tree (then `weights` are the untrained softmax's).
    #[serde(default)]
    pub tree: Option<Classifier>,
    /// The sensor suite it carries when suites are split ([`robowire_proto::learning::SUITES`]).
    #[serde(default)]
    pub suite: Option<u8>,
    /// `vertical`: the cell of each sample, in the robot's own frame.
    #[serde(default)]
    pub cells: Vec<Pos>,
    /// `vertical`: the samples it had at each round's first tick.
    #[serde(default)]
    pub marks: Vec<u32>,
    /// `vertical`: the origin of agent 0's frame in this robot's frame, as far as the robot
    /// knows it at the end (agent 0 itself: the origin); the samples' IDs are their cells in
    /// agent 0's frame.
    #[serde(default)]
    pub frame0: Option<Pos>,
    /// Updates it gave up unacknowledged: replaced by a newer one, or too old for the center
    /// to take (some of those may have reached it, their acknowledgement lost).
    #[serde(default)]
    pub abandoned: u64,
    /// `fl.correction = "scaffold"`: its control, the center's and the model it contributes.
    #[serde(default)]
    pub controls: Option<ControlsFile>,
}

impl ModelFile {
    /// The share of `test` its model classifies right: the tree's when it has one.
    pub fn accuracy(&self, test: &[Sample]) -> Option<f64> {
        match &self.tree {
            Some(t) => Some(t.accuracy(test)),
            None => Softmax::from_weights(KINDS, FEATURES, &self.weights).map(|m| m.accuracy(test)),
        }
    }

    /// Its model's mean cross-entropy on `test`.
    pub fn loss(&self, test: &[Sample]) -> Option<f64> {
        match &self.tree {
            Some(t) => Some(t.loss(test)),
            None => {
                Softmax::from_weights(KINDS, FEATURES, &self.weights).map(|m| m.loss(test, 0.0))
            }
        }
    }
}

/// One robot's classifier, samples and round state.
#[derive(Clone, Debug)]
pub struct SensorLearner {
    cfg: FlConfig,
    id: AgentId,
    keys: RobotKeys,
    model: Softmax,
    /// `fl.model = "tree"`: the tree it classifies with instead of `model`.
    tree: Option<Classifier>,
    samples: Vec<Sample>,
    /// Split suites: the one it carries.
    suite: Option<u8>,
    /// `vertical`: each sample's cell, and the samples at each round's first tick.
    cells: Vec<Pos>,
    marks: Vec<u32>,
    /// The reading and mode of the cell it is cleaning this tick.
    pending: Option<(Pos, Vec<f32>, u8)>,
    /// Kinds learned from a wrong mode, for the second attempt.
    known: HashMap<Pos, u8>,
    rng: ChaCha8Rng,
    /// The newest global round adopted.
    adopted: Option<u32>,
    /// The update not yet acknowledged, and the tick it was made.
    outbox: Option<(ModelUpdate, u64)>,
    /// Updates resent.
    pub resent: u64,
    /// Updates acknowledged by the center.
    pub acked: u64,
    /// Updates given up: replaced unacknowledged, or too old for the center to take.
    pub abandoned: u64,
    /// Global models refused: their signature did not verify.
    pub globals_forged: u64,
    /// What it carries for others.
    pub relay: super::relay::RelayStore,
    /// `gossip`: the neighbours' models heard this round, and its own model to broadcast.
    neighbours: super::gossip::Neighbours,
    gossip_out: Option<robowire_proto::frame::Gossiped>,
    /// `vertical`: its part in the exchange.
    pub vfl: Option<super::vfl::VflParty>,
    /// `fl.correction = "scaffold"`: its control, the center's and the model it contributes.
    scaffold: Option<Controls>,
    /// Modes chosen, and how many were right.
    pub modes_chosen: u64,
    /// Modes that were wrong.
    pub modes_wrong: u64,
}

impl SensorLearner {
    /// A robot with the untrained prior (all weights zero).
    pub fn new(cfg: &FlConfig, id: AgentId, keys: RobotKeys) -> SensorLearner {
        SensorLearner {
            cfg: cfg.clone(),
            id,
            keys,
            globals_forged: 0,
            relay: super::relay::RelayStore::new(cfg, id),
            neighbours: Default::default(),
            gossip_out: None,
            model: Softmax::zeros(KINDS, FEATURES),
            tree: (cfg.model == ModelKind::Tree).then(|| Classifier::untrained(KINDS)),
            samples: Vec::new(),
            suite: cfg.split().then(|| suite_of(id.0) as u8),
            cells: Vec::new(),
            marks: Vec::new(),
            pending: None,
            known: HashMap::new(),
            rng: ChaCha8Rng::seed_from_u64(0x1ea7 ^ id.0 as u64),
            adopted: None,
            outbox: None,
            resent: 0,
            acked: 0,
            abandoned: 0,
            vfl: (cfg.mode == FlMode::Vertical)
                .then(|| super::vfl::VflParty::new(cfg, 1, id, keys)),
            scaffold: (cfg.mode == FlMode::Fedavg && cfg.correction == Correction::Scaffold)
                .then(Controls::new),
            modes_chosen: 0,
            modes_wrong: 0,
        }
    }

    /// With `vertical`, its exchange timed for a medium of `latency` ticks.
    pub fn with_latency(mut self, latency: u32) -> SensorLearner {
        if let Some(v) = &mut self.vfl {
            *v = super::vfl::VflParty::new(&self.cfg, latency, self.id, self.keys);
        }
        self
    }

    /// `vertical`: an exchange frame heard at `now` from `from` (the center or a robot).
    pub fn hear_vertical(
        &mut self,
        now: u64,
        from: AgentId,
        f: &robowire_proto::vertical::VflFrame,
    ) {
        if let Some(v) = &mut self.vfl {
            v.hear(now, from, f);
        }
    }

    /// `vertical`: what it sends at `now`, its partials when a step opens and its block
    /// gradient once the step's gradients came; `frame0` is where agent 0's frame lies in its
    /// own.
    pub fn vertical_due(
        &mut self,
        now: u64,
        frame0: Option<Pos>,
    ) -> Vec<robowire_proto::vertical::VflFrame> {
        use robowire_proto::vertical::VflFrame;
        let Some(v) = &mut self.vfl else {
            return Vec::new();
        };
        let mut out: Vec<VflFrame> = v.take_block(now).into_iter().map(VflFrame::Block).collect();
        out.extend(
            v.open(now, (&self.samples, &self.cells), frame0)
                .into_iter()
                .map(VflFrame::Partials),
        );
        out.extend(v.take_relays());
        out
    }

    /// The softmax model (untrained when it classifies with a tree).
    pub fn model(&self) -> &Softmax {
        &self.model
    }

    /// The share of `test` the model it uses now classifies right.
    pub fn accuracy(&self, test: &[Sample]) -> f64 {
        match &self.tree {
            Some(t) => t.accuracy(test),
            None => self.model.accuracy(test),
        }
    }

    /// Its labelled samples.
    pub fn samples(&self) -> &[Sample] {
        &self.samples
    }

    /// Its final model and samples, for the run folder.
    pub fn model_file(&self) -> ModelFile {
        ModelFile {
            weights: self.model.weights(),
            samples: self.samples.clone(),
            tree: self.tree.clone(),
            suite: self.suite,
            cells: self.cells.clone(),
            marks: self.marks.clone(),
            frame0: None,
            abandoned: self.abandoned,
            controls: self.scaffold.as_ref().map(Controls::file),
        }
    }

    /// Resumes from a checkpoint: the model and samples of `file` (weights of another shape
    /// are refused) and the newest global round it had adopted.
    pub fn restore(&mut self, file: &ModelFile, adopted: Option<u32>) -> Result<(), String> {
        let model = Softmax::from_weights(KINDS, FEATURES, &file.weights).ok_or_else(|| {
            format!(
                "the checkpoint's model has {} weights, not {}",
                file.weights.len(),
                KINDS * (FEATURES + 1)
            )
        })?;
        if let Some(bad) = file
            .samples
            .iter()
            .position(|s| s.x.len() != FEATURES || s.y as usize >= KINDS)
        {
            return Err(format!("the checkpoint's sample {bad} is not a reading of {FEATURES} features and a kind below {KINDS}"));
        }
        if self.tree.is_some() != file.tree.is_some() {
            return Err(format!(
                "the checkpoint's model is a {}, the scenario's a {}",
                if file.tree.is_some() {
                    "tree"
                } else {
                    "softmax"
                },
                self.cfg.model.name()
            ));
        }
        let controls = file
            .controls
            .as_ref()
            .map(Controls::from_file)
            .transpose()?;
        self.model = model;
        self.tree = file.tree.clone();
        self.samples = file.samples.clone();
        self.cells = file.cells.clone();
        self.marks = file.marks.clone();
        self.abandoned = file.abandoned;
        self.adopted = adopted;
        if let (Some(c), Some(back)) = (&mut self.scaffold, controls) {
            *c = back;
        }
        Ok(())
    }

    /// The newest global round it adopted.
    pub fn adopted(&self) -> Option<u32> {
        self.adopted
    }

    /// Its update not yet acknowledged, with the tick it was made.
    pub fn outbox(&self) -> Option<&(ModelUpdate, u64)> {
        self.outbox.as_ref()
    }

    /// Whether `outbox` may be taken up after a restart: empty, or its own update (its MAC
    /// verifies under its key).
    pub fn owns(&self, outbox: Option<&(ModelUpdate, u64)>) -> bool {
        outbox.is_none_or(|(u, _)| u.verify(&self.keys.mac, self.id))
    }

    /// Takes up an unacknowledged update after a restart ([`SensorLearner::owns`] first).
    pub fn set_outbox(&mut self, outbox: Option<&(ModelUpdate, u64)>) {
        self.outbox = outbox.cloned();
    }

    /// Takes in last tick's outcome on `cell`: a right mode or the true kind of a wrong one
    /// makes a labelled sample.
    pub fn outcome(&mut self, cell: Pos, o: &Outcome) {
        let Some((p, x, mode)) = self.pending.take() else {
            return;
        };
        debug_assert_eq!(p, cell);
        match o.wrong_mode {
            Some(kind) => {
                self.modes_wrong += 1;
                self.known.insert(cell, kind);
                self.keep(cell, Sample { x, y: kind });
            }
            None if o.cleaned => {
                self.known.remove(&cell);
                self.keep(cell, Sample { x, y: mode });
            }
            None => {}
        }
    }

    /// Keeps a sample of `cell` (and, with `vertical`, where it was read).
    fn keep(&mut self, cell: Pos, s: Sample) {
        self.samples.push(s);
        if self.cfg.mode == FlMode::Vertical {
            self.cells.push(cell);
        }
    }

    /// The cleaning mode for `cell` given its reading (`None` when the cell reads clean or dirt
    /// is untyped): the kind learned from a failed attempt, or the model's prediction.
    pub fn choose(&mut self, cell: Pos, features: Option<&[f32]>) -> Option<u8> {
        if !self.cfg.mode.typed() {
            return None;
        }
        let x = match self.suite {
            Some(k) => masked(features?, k as usize),
            None => features?.to_vec(),
        };
        let x = &x[..];
        let mode = self
            .known
            .get(&cell)
            .copied()
            .unwrap_or_else(|| match &self.tree {
                Some(t) => t.predict(x),
                None => self.model.predict(x),
            });
        self.modes_chosen += 1;
        self.pending = Some((cell, x.to_vec(), mode));
        Some(mode)
    }

    /// At a round's first tick: trains locally (`local`, `central`, `fedavg`) and, with
    /// `fedavg`, returns the update to send (weights and sample count, signed).
    pub fn round(&mut self, now: Tick) -> Option<ModelUpdate> {
        let r = self.cfg.round as u64;
        if !matches!(
            self.cfg.mode,
            FlMode::Local | FlMode::Central | FlMode::Fedavg | FlMode::Gossip | FlMode::Vertical
        ) || now.0 == 0
            || !now.0.is_multiple_of(r)
        {
            return None;
        }
        let round = (now.0 / r) as u32;
        if self.cfg.mode == FlMode::Vertical {
            self.marks.push(self.samples.len() as u32);
        }
        let p = TrainParams::from_config(&self.cfg);
        if self.cfg.mode == FlMode::Gossip {
            return self.gossip_round(round, &p);
        }
        if self.tree.is_some() {
            self.tree = Some(Classifier::fit(
                &self.samples,
                KINDS,
                &TreeParams::default(),
            ));
            return None;
        }
        if let Some(c) = &mut self.scaffold {
            c.train(&self.samples, &p, &mut self.rng);
        }
        self.model.train(&self.samples, &p, &mut self.rng);
        if self.cfg.mode != FlMode::Fedavg || self.outstanding(now.0) {
            return None;
        }
        let mut w = match &self.scaffold {
            Some(c) => c.update_weights(),
            None => self.model.weights(),
        };
        if self.id.0 < self.cfg.byzantine {
            w.iter_mut().for_each(|v| *v *= POISON);
        }
        let weights = Weights::with_quant(w, self.cfg.quant);
        let base = self.adopted.unwrap_or(0);
        let u = ModelUpdate::signed(
            &self.keys.mac,
            self.id,
            (round, base),
            self.samples.len() as u32,
            weights,
        );
        if self.outbox.replace((u.clone(), now.0)).is_some() {
            self.abandoned += 1;
        }
        Some(u)
    }

    /// `async` with store-and-forward: one update outstanding at a time. While the last one
    /// waits for its acknowledgement, a round trains but makes no new update (the waiting one
    /// is still taken, trained from a version the center keeps), unless the waiting one is
    /// `fl.staleness` rounds old: a robot that hears nothing for that long can no longer judge
    /// whether the center would take it, and replaces it.
    fn outstanding(&self, now: u64) -> bool {
        let Some((_, made)) = &self.outbox else {
            return false;
        };
        let patience = self.cfg.staleness.max(1) as u64 * self.cfg.round as u64;
        self.cfg.schedule == Schedule::Async && self.cfg.retry > 0 && now - made < patience
    }

    /// `gossip`: mixes with the neighbours heard, trains, and keeps the model to broadcast.
    fn gossip_round(&mut self, round: u32, p: &TrainParams) -> Option<ModelUpdate> {
        let mut w = self.model.weights();
        let degree = self.neighbours.mix(&mut w);
        self.model = Softmax::from_weights(KINDS, FEATURES, &w).expect("its own shape");
        self.model.train(&self.samples, p, &mut self.rng);
        let weights = Weights::F32(self.model.weights());
        let n = self.samples.len() as u32;
        let update = ModelUpdate::signed(&self.keys.mac, self.id, (round, 0), n, weights);
        self.gossip_out = Some(robowire_proto::frame::Gossiped { degree, update });
        None
    }

    /// `gossip`: a neighbour's model heard.
    pub fn hear_gossip(&mut self, from: AgentId, g: &robowire_proto::frame::Gossiped) {
        if self.cfg.mode == FlMode::Gossip {
            self.neighbours
                .hear(from, g.update.weights.values(), g.degree);
        }
    }

    /// `gossip`: the model to broadcast this tick: after a round's training, and between
    /// rounds every `fl.retry` ticks a mixing step (mix with the neighbours heard since the
    /// last step, no training), so that models spread over a sparse radio graph.
    pub fn take_gossip(&mut self, now: Tick) -> Option<robowire_proto::frame::Gossiped> {
        if let Some(g) = self.gossip_out.take() {
            return Some(g);
        }
        let retry = self.cfg.retry as u64;
        if self.cfg.mode != FlMode::Gossip || retry == 0 || now.0 < self.cfg.round as u64 {
            return None;
        }
        if !now.0.is_multiple_of(retry) {
            return None;
        }
        let mut w = self.model.weights();
        let degree = self.neighbours.mix(&mut w);
        self.model = Softmax::from_weights(KINDS, FEATURES, &w).expect("its own shape");
        let round = (now.0 / self.cfg.round as u64) as u32;
        let n = self.samples.len() as u32;
        let update = ModelUpdate::signed(&self.keys.mac, self.id, (round, 0), n, Weights::F32(w));
        Some(robowire_proto::frame::Gossiped { degree, update })
    }

    /// The unacknowledged update, when it is due again (every `fl.retry` ticks after it was
    /// made) and the center could still take it; one it could not is given up.
    pub fn resend(&mut self, now: Tick) -> Option<ModelUpdate> {
        let retry = self.cfg.retry as u64;
        let (u, made) = self.outbox.as_ref()?;
        let age = now.0.saturating_sub(*made);
        let expired = match self.cfg.schedule {
            Schedule::Sync => age >= self.cfg.deadline as u64,
            Schedule::Async => {
                self.adopted.unwrap_or(0).saturating_sub(u.base) > self.cfg.staleness
            }
        };
        if expired || retry == 0 {
            if expired {
                self.outbox = None;
                self.abandoned += 1;
            }
            return None;
        }
        if age == 0 || !age.is_multiple_of(retry) {
            return None;
        }
        self.resent += 1;
        Some(u.clone())
    }

    /// What it relays for others at `now`. A Byzantine robot alters the weights of the
    /// updates it relays (it cannot sign them again as their origin, so the center refuses
    /// them).
    pub fn relay_due(&mut self, now: Tick) -> Vec<robowire_proto::frame::Relayed> {
        let newest = self.adopted.unwrap_or(0);
        let mut out = self.relay.due(now.0, newest);
        if self.id.0 < self.cfg.byzantine {
            for r in &mut out {
                if let robowire_proto::frame::RelayItem::Update(u) = &mut r.item {
                    let w: Vec<f32> = u.weights.values().iter().map(|v| v * POISON).collect();
                    u.weights = Weights::F32(w);
                }
            }
        }
        out
    }

    /// Whether an update is waiting for its acknowledgement.
    pub fn pending_update(&self) -> bool {
        self.outbox.is_some()
    }

    /// Takes a global model's acknowledgements: the outbox is done once the center took its
    /// round or a newer one.
    fn take_acks(&mut self, g: &GlobalModel) {
        let Some((u, _)) = &self.outbox else {
            return;
        };
        if g.acked.iter().any(|(a, r)| *a == self.id && *r >= u.round) {
            self.outbox = None;
            self.acked += 1;
        }
    }

    /// Takes a global model heard at `now` after `hops` relays (0: from an access point): if
    /// the center signed it, its acknowledgements, the relay store's copy, and adopts it if
    /// newer than the last one; false if stale, forged or malformed.
    pub fn adopt(&mut self, now: Tick, hops: u8, g: &GlobalModel) -> bool {
        if let Some(v) = &mut self.vfl {
            if hops == 0 {
                v.heard_center(now.0);
            }
            self.relay.hear_global(now.0, hops, g);
            return v.hear_global(g, hops == 0);
        }
        if self.cfg.mode != FlMode::Fedavg {
            return false;
        }
        if !verify_global(&self.keys.center, g) {
            self.globals_forged += 1;
            return false;
        }
        self.take_acks(g);
        self.relay.hear_global(now.0, hops, g);
        // Version 0 is the untrained prior (an `async` center repeats it until its first
        // aggregation): never worth replacing what the robot learned.
        if g.round <= self.adopted.unwrap_or(0) {
            return false;
        }
        let values = g.weights.values();
        if !values.iter().all(|v| v.is_finite()) {
            return false;
        }
        let (weights, control) = match &self.scaffold {
            Some(_) => match Controls::split(&values) {
                Some((w, c)) => (w, Some(c)),
                None => return false,
            },
            None => (&values[..], None),
        };
        let Some(m) = Softmax::from_weights(KINDS, FEATURES, weights) else {
            return false;
        };
        if let (Some(c), Some(center)) = (&mut self.scaffold, control) {
            c.adopt(&m, center);
        }
        self.model = m;
        self.adopted = Some(g.round);
        true
    }
}

#[cfg(test)]
mod tests;

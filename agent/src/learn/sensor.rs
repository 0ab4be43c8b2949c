//! The robot's side of the dirt-sensing mission: pick the cleaning mode its model predicts,
//! keep every cleaned cell as a labelled sample (the samples never leave the robot), train
//! locally each round and, with `fedavg`, send the weights (signed, never samples) to the fusion
//! center and adopt the global model it broadcasts. Store-and-forward: the update stays in the
//! robot's outbox and goes out again every `fl.retry` ticks until a global model acknowledges
//! it, a newer update replaces it, or the center would no longer take it (past the round's
//! deadline with `sync`; trained from a version more than `fl.staleness` behind the newest the
//! robot heard of with `async`). Pure: no I/O.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use robowire_learn::softmax::{Softmax, TrainParams};
use robowire_proto::geom::Pos;
use robowire_proto::ids::{AgentId, Tick};
use robowire_proto::learning::{GlobalModel, ModelUpdate, Sample, Weights, FEATURES, KINDS};
use robowire_proto::scenario::{FlConfig, FlMode, Schedule};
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
}

/// One robot's classifier, samples and round state.
#[derive(Clone, Debug)]
pub struct SensorLearner {
    cfg: FlConfig,
    id: AgentId,
    keys: RobotKeys,
    model: Softmax,
    samples: Vec<Sample>,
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
            samples: Vec::new(),
            pending: None,
            known: HashMap::new(),
            rng: ChaCha8Rng::seed_from_u64(0x1ea7 ^ id.0 as u64),
            adopted: None,
            outbox: None,
            resent: 0,
            acked: 0,
            abandoned: 0,
            modes_chosen: 0,
            modes_wrong: 0,
        }
    }

    /// The model it uses now.
    pub fn model(&self) -> &Softmax {
        &self.model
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
        self.model = model;
        self.samples = file.samples.clone();
        self.adopted = adopted;
        Ok(())
    }

    /// The newest global round it adopted.
    pub fn adopted(&self) -> Option<u32> {
        self.adopted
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
                self.samples.push(Sample { x, y: kind });
            }
            None if o.cleaned => {
                self.known.remove(&cell);
                self.samples.push(Sample { x, y: mode });
            }
            None => {}
        }
    }

    /// The cleaning mode for `cell` given its reading (`None` when the cell reads clean or dirt
    /// is untyped): the kind learned from a failed attempt, or the model's prediction.
    pub fn choose(&mut self, cell: Pos, features: Option<&[f32]>) -> Option<u8> {
        if !self.cfg.mode.typed() {
            return None;
        }
        let x = features?;
        let mode = self
            .known
            .get(&cell)
            .copied()
            .unwrap_or_else(|| self.model.predict(x));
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
            FlMode::Local | FlMode::Central | FlMode::Fedavg | FlMode::Gossip
        ) || now.0 == 0
            || !now.0.is_multiple_of(r)
        {
            return None;
        }
        let round = (now.0 / r) as u32;
        let p = TrainParams::from_config(&self.cfg);
        if self.cfg.mode == FlMode::Gossip {
            return self.gossip_round(round, &p);
        }
        self.model.train(&self.samples, &p, &mut self.rng);
        if self.cfg.mode != FlMode::Fedavg || self.outstanding(now.0) {
            return None;
        }
        let mut w = self.model.weights();
        if self.id.0 < self.cfg.byzantine {
            w.iter_mut().for_each(|v| *v *= POISON);
        }
        let weights = if self.cfg.quant == 8 {
            Weights::quantise(&w)
        } else {
            Weights::F32(w)
        };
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
        match Softmax::from_weights(KINDS, FEATURES, &g.weights.values()) {
            Some(m) if g.weights.values().iter().all(|v| v.is_finite()) => {
                self.model = m;
                self.adopted = Some(g.round);
                true
            }
            _ => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use robowire_proto::geom::Action;

    fn outcome(cleaned: bool, wrong: Option<u8>) -> Outcome {
        Outcome {
            action: Action::Stay,
            moved: false,
            blocker: None,
            cleaned,
            wrong_mode: wrong,
        }
    }

    fn cfg(mode: FlMode) -> FlConfig {
        FlConfig {
            mode,
            round: 10,
            ..FlConfig::default()
        }
    }

    use robowire_proto::learning::KEY_LEN;

    const MASTER: [u8; KEY_LEN] = [4; KEY_LEN];

    fn keys(id: u16) -> RobotKeys {
        RobotKeys::of(&MASTER, AgentId(id))
    }

    #[test]
    fn a_wrong_mode_teaches_the_kind_and_the_second_attempt_uses_it() {
        let mut sut = SensorLearner::new(&cfg(FlMode::Local), AgentId(0), keys(0));
        let c = Pos::new(2, 3);
        let x = [0.1f32; FEATURES];
        // The untrained prior predicts kind 0 (all scores equal, lowest index).
        assert_eq!(sut.choose(c, Some(&x)), Some(0));
        sut.outcome(c, &outcome(false, Some(2)));
        assert_eq!(sut.choose(c, Some(&x)), Some(2), "the kind learned");
        sut.outcome(c, &outcome(true, None));
        assert_eq!(
            sut.samples().iter().map(|s| s.y).collect::<Vec<_>>(),
            vec![2, 2]
        );
        assert_eq!((sut.modes_chosen, sut.modes_wrong), (2, 1));
        assert_eq!(sut.choose(c, None), None, "a clean cell needs no mode");
    }

    #[test]
    fn only_fedavg_sends_updates_and_they_verify() {
        let key = keys(1);
        let mut local = SensorLearner::new(&cfg(FlMode::Local), AgentId(1), key);
        assert!(local.round(Tick(10)).is_none());
        let mut fed = SensorLearner::new(&cfg(FlMode::Fedavg), AgentId(1), key);
        assert!(fed.round(Tick(9)).is_none(), "not a round's first tick");
        let u = fed.round(Tick(20)).expect("an update");
        assert_eq!((u.round, u.samples), (2, 0));
        assert!(u.verify(&key.mac, AgentId(1)));
        assert!(
            !u.verify(&keys(2).mac, AgentId(1)),
            "its own key, no other robot's"
        );
        let mut off = SensorLearner::new(&cfg(FlMode::Off), AgentId(1), key);
        assert!(off.round(Tick(10)).is_none());
    }

    #[test]
    fn a_byzantine_robot_sends_scaled_sign_flipped_weights() {
        let mut c = cfg(FlMode::Fedavg);
        c.byzantine = 1;
        let mut sut = SensorLearner::new(&c, AgentId(0), keys(0));
        let x = [1.0f32, 0.0, 0.0, 0.0, 0.0, 0.0];
        sut.choose(Pos::new(0, 0), Some(&x));
        sut.outcome(Pos::new(0, 0), &outcome(true, None));
        let honest = {
            let mut h = SensorLearner::new(&cfg(FlMode::Fedavg), AgentId(0), keys(0));
            h.choose(Pos::new(0, 0), Some(&x));
            h.outcome(Pos::new(0, 0), &outcome(true, None));
            h.round(Tick(10)).unwrap().weights.values()
        };
        let poisoned = sut.round(Tick(10)).unwrap().weights.values();
        for (h, p) in honest.iter().zip(&poisoned) {
            assert!((p - POISON * h).abs() < 1e-6);
        }
    }

    fn global(round: u32, acked: Vec<(AgentId, u32)>) -> GlobalModel {
        let mut g = GlobalModel {
            round,
            weights: Weights::F32(vec![0.0; KINDS * (FEATURES + 1)]),
            acked,
            sig: vec![],
        };
        robowire_proto::trust::sign_global(
            &robowire_proto::trust::center_signing_key(&MASTER),
            &mut g,
        );
        g
    }

    #[test]
    fn an_update_is_resent_every_retry_ticks_until_acknowledged() {
        let mut c = cfg(FlMode::Fedavg);
        c.schedule = Schedule::Async;
        c.retry = 5;
        let mut sut = SensorLearner::new(&c, AgentId(2), keys(2));
        let u = sut.round(Tick(10)).expect("round 1");
        assert_eq!((u.round, u.base), (1, 0));
        assert!(sut.resend(Tick(10)).is_none(), "just sent");
        assert!(sut.resend(Tick(14)).is_none());
        assert_eq!(sut.resend(Tick(15)), Some(u.clone()));
        assert_eq!(sut.resend(Tick(20)), Some(u));
        // Another robot's acknowledgement, or an older round of its own, is not its own.
        sut.adopt(
            Tick(0),
            0,
            &global(0, vec![(AgentId(1), 1), (AgentId(2), 0)]),
        );
        assert!(sut.pending_update());
        // Acknowledged in a repeat of version 0, which is not adopted (the untrained prior).
        assert!(!sut.adopt(Tick(0), 0, &global(0, vec![(AgentId(2), 1)])));
        assert!(!sut.pending_update());
        assert!(sut.resend(Tick(25)).is_none());
        assert_eq!((sut.resent, sut.acked, sut.abandoned), (2, 1, 0));
        // The next update is trained from the newest version adopted.
        assert!(sut.adopt(Tick(0), 0, &global(3, vec![])));
        assert_eq!(sut.round(Tick(20)).unwrap().base, 3);
    }

    #[test]
    fn an_update_the_center_would_refuse_is_given_up() {
        // sync: past the deadline (5 ticks after the round's start).
        let mut c = cfg(FlMode::Fedavg);
        c.retry = 2;
        c.deadline = 5;
        let mut sut = SensorLearner::new(&c, AgentId(0), keys(0));
        sut.round(Tick(10)).unwrap();
        assert!(sut.resend(Tick(14)).is_some());
        assert!(sut.resend(Tick(15)).is_none(), "the deadline");
        assert_eq!((sut.abandoned, sut.pending_update()), (1, false));
        // async: trained from version 0, and version 5 heard with staleness 4.
        c.schedule = Schedule::Async;
        c.staleness = 4;
        let mut sut = SensorLearner::new(&c, AgentId(0), keys(0));
        sut.round(Tick(10)).unwrap();
        sut.adopt(Tick(0), 0, &global(4, vec![]));
        assert!(
            sut.resend(Tick(12)).is_some(),
            "4 versions behind is still taken"
        );
        sut.adopt(Tick(0), 0, &global(5, vec![]));
        assert!(sut.resend(Tick(14)).is_none());
        assert_eq!(sut.abandoned, 1);
        // One update outstanding at a time: the next round waits while it is younger than
        // fl.staleness rounds (4 · 10 ticks), then replaces it.
        sut.round(Tick(20)).unwrap();
        assert!(sut.round(Tick(30)).is_none(), "one outstanding");
        assert!(sut.round(Tick(50)).is_none());
        sut.round(Tick(60)).unwrap();
        assert_eq!(sut.abandoned, 2);
    }

    #[test]
    fn a_global_model_the_center_did_not_sign_is_refused() {
        let mut sut = SensorLearner::new(&cfg(FlMode::Fedavg), AgentId(1), keys(1));
        let mut forged = global(2, vec![]);
        forged.weights = Weights::F32(vec![9.0; KINDS * (FEATURES + 1)]);
        assert!(!sut.adopt(Tick(1), 1, &forged), "altered after signing");
        let mut other = forged.clone();
        robowire_proto::trust::sign_global(
            &robowire_proto::trust::center_signing_key(&[5; KEY_LEN]),
            &mut other,
        );
        assert!(
            !sut.adopt(Tick(1), 1, &other),
            "signed by another run's center"
        );
        assert_eq!((sut.globals_forged, sut.adopted()), (2, None));
        assert!(sut.adopt(Tick(1), 1, &global(2, vec![])));
    }

    #[test]
    fn a_byzantine_relay_alters_what_it_carries_and_the_mac_shows_it() {
        let mut c = cfg(FlMode::Fedavg);
        c.schedule = Schedule::Async;
        c.relay_hops = 3;
        c.retry = 5;
        c.byzantine = 1;
        let mut honest = SensorLearner::new(&c, AgentId(3), keys(3));
        let x = [1.0f32, 0.0, 0.0, 0.0, 0.0, 0.0];
        honest.choose(Pos::new(0, 0), Some(&x));
        honest.outcome(Pos::new(0, 0), &outcome(true, None));
        let u = honest.round(Tick(10)).unwrap();
        let mut byz = SensorLearner::new(&c, AgentId(0), keys(0));
        assert!(byz.relay.hear_update(10, AgentId(3), 0, &u));
        let out = byz.relay_due(Tick(11));
        let robowire_proto::frame::RelayItem::Update(carried) = &out[0].item else {
            panic!("an update");
        };
        assert_ne!(carried.weights, u.weights, "altered");
        assert!(u.verify(&keys(3).mac, AgentId(3)));
        assert!(
            !carried.verify(&keys(3).mac, AgentId(3)),
            "the center refuses it"
        );
    }

    #[test]
    fn gossip_mixes_every_retry_ticks_between_rounds_and_trains_at_rounds() {
        let mut c = cfg(FlMode::Gossip);
        c.retry = 5;
        let mut sut = SensorLearner::new(&c, AgentId(0), keys(0));
        let w = |v: f32| {
            let update = ModelUpdate::signed(
                &keys(1).mac,
                AgentId(1),
                (1, 0),
                1,
                Weights::F32(vec![v; KINDS * (FEATURES + 1)]),
            );
            robowire_proto::frame::Gossiped { degree: 1, update }
        };
        assert!(sut.take_gossip(Tick(5)).is_none(), "before the first round");
        assert!(
            sut.round(Tick(10)).is_none(),
            "gossip sends no update to a center"
        );
        let g = sut.take_gossip(Tick(10)).expect("the round's model");
        assert_eq!(g.degree, 0);
        assert!(
            sut.take_gossip(Tick(12)).is_none(),
            "not a multiple of retry"
        );
        // A neighbour of degree 1 heard: d_i = 1, W = 1/2, so the zero model meets 2.0 at 1.0.
        sut.hear_gossip(AgentId(1), &w(2.0));
        let g = sut.take_gossip(Tick(15)).expect("a mixing step");
        assert_eq!(g.degree, 1);
        assert!(g
            .update
            .weights
            .values()
            .iter()
            .all(|v| (*v - 1.0).abs() < 1e-6));
        assert!(sut
            .model()
            .weights()
            .iter()
            .all(|v| (*v - 1.0).abs() < 1e-6));
    }
}

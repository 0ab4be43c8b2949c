//! The robot's side of learning the dirt sensor: modes, updates and their resends, global
//! models, relaying by a Byzantine robot, gossip.

use super::*;
use crate::learn::scaffold::MODEL_LEN;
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
    robowire_proto::trust::sign_global(&robowire_proto::trust::center_signing_key(&MASTER), &mut g);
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

#[test]
fn a_tree_robot_grows_its_tree_each_round_and_classifies_with_it() {
    let c = FlConfig {
        model: ModelKind::Tree,
        ..cfg(FlMode::Local)
    };
    let mut sut = SensorLearner::new(&c, AgentId(0), keys(0));
    // Kind 2 where the first feature is high, else kind 1; the robot learns each from a wrong
    // mode (the untrained tree says 0).
    for i in 0..40 {
        let cell = Pos::new(i, 0);
        let mut x = [0.0f32; FEATURES];
        x[0] = i as f32 / 40.0;
        let kind = if x[0] > 0.5 { 2 } else { 1 };
        assert_eq!(sut.choose(cell, Some(&x)), Some(0));
        sut.outcome(cell, &outcome(false, Some(kind)));
    }
    assert!(sut.round(Tick(10)).is_none(), "a tree is never sent");
    let mut hi = [0.0f32; FEATURES];
    hi[0] = 0.9;
    assert_eq!(sut.choose(Pos::new(0, 5), Some(&hi)), Some(2));
    assert_eq!(sut.choose(Pos::new(1, 5), Some(&[0.1; FEATURES])), Some(1));
    // Its model file carries the tree, and a softmax scenario refuses it as a checkpoint.
    let file = sut.model_file();
    let acc = file.accuracy(&[Sample {
        x: hi.to_vec(),
        y: 2,
    }]);
    assert_eq!(acc, Some(1.0));
    let mut soft = SensorLearner::new(&cfg(FlMode::Local), AgentId(0), keys(0));
    assert!(soft.restore(&file, None).unwrap_err().contains("tree"));
}

#[test]
fn a_vertical_robot_reads_its_own_suite_and_keeps_cells_and_round_marks() {
    // Robot 1 carries the second suite (ultrasonic, moisture, roughness): the camera and
    // lidar features read 0 in what it keeps.
    let mut sut = SensorLearner::new(&cfg(FlMode::Vertical), AgentId(1), keys(1));
    let c = Pos::new(4, 2);
    let x = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
    sut.choose(c, Some(&x));
    sut.outcome(c, &outcome(false, Some(1)));
    assert_eq!(sut.samples()[0].x, vec![0.0, 0.0, 0.0, 4.0, 5.0, 6.0]);
    assert!(
        sut.round(Tick(10)).is_none(),
        "no update: the split model's exchange goes out through vertical_due"
    );
    let f = sut.model_file();
    assert_eq!(
        (f.suite, f.cells.clone(), f.marks.clone()),
        (Some(1), vec![c], vec![1])
    );
    // Robot 0 the first suite; all suites without vertical or split.
    let a = SensorLearner::new(&cfg(FlMode::Vertical), AgentId(0), keys(0));
    assert_eq!(a.model_file().suite, Some(0));
    let all = SensorLearner::new(&cfg(FlMode::Local), AgentId(1), keys(1));
    assert_eq!(all.model_file().suite, None);
}

#[test]
fn with_scaffold_an_update_carries_the_control_and_a_global_sets_the_centers() {
    let mut c = cfg(FlMode::Fedavg);
    c.correction = Correction::Scaffold;
    let mut sut = SensorLearner::new(&c, AgentId(0), keys(0));
    let x = [1.0f32, 0.0, 0.0, 0.0, 0.0, 0.0];
    sut.choose(Pos::new(0, 0), Some(&x));
    sut.outcome(Pos::new(0, 0), &outcome(true, None));
    let u = sut.round(Tick(10)).expect("an update");
    let w = u.weights.values();
    assert_eq!(w.len(), 2 * MODEL_LEN);
    // One sample, one step per epoch from zero weights with c = c_i = 0: the control is the
    // mean gradient, (x − y) / (K η) with K = epochs, which the contributed model moved by.
    let (model, control) = w.split_at(MODEL_LEN);
    let k_eta = c.epochs as f32 * c.lr as f32;
    for (m, k) in model.iter().zip(control) {
        assert!((m + k_eta * k).abs() < 1e-6, "{m} {k}");
    }
    assert!(control.iter().any(|v| *v != 0.0));
    // Uncorrected (c = c_i = 0) the contribution is the plain model it acts with.
    assert_eq!(model, &sut.model_file().weights[..]);
    // A plain global model is refused; one with a control after the weights is taken.
    assert!(!sut.adopt(Tick(11), 0, &global(1, vec![])));
    let mut g = GlobalModel {
        round: 1,
        weights: Weights::F32([vec![0.0; MODEL_LEN], vec![0.25; MODEL_LEN]].concat()),
        acked: vec![],
        sig: vec![],
    };
    robowire_proto::trust::sign_global(&robowire_proto::trust::center_signing_key(&MASTER), &mut g);
    assert!(sut.adopt(Tick(11), 0, &g));
    let file = sut.model_file();
    let controls = file.controls.clone().expect("kept");
    assert_eq!((controls.center[0], controls.contribution[0]), (0.25, 0.0));
    // Corrected from the global model: the next contribution differs from the model it acts
    // with, and its control moves on.
    sut.outcome(Pos::new(0, 0), &outcome(true, None));
    let next = sut.round(Tick(20)).expect("an update").weights.values();
    assert_ne!(&next[..MODEL_LEN], &sut.model_file().weights[..]);
    assert_ne!(&next[MODEL_LEN..], control);
    // A round with no global model adopted since trains plainly and keeps the control.
    let kept = sut.model_file().controls.unwrap().mine;
    sut.outbox = None;
    let after = sut.round(Tick(30)).expect("an update").weights.values();
    assert_eq!(&after[MODEL_LEN..], &kept[..]);
    // A checkpoint's controls come back; ones of another length are refused.
    let mut back = SensorLearner::new(&c, AgentId(0), keys(0));
    back.restore(&file, Some(1)).unwrap();
    assert_eq!(back.model_file().controls, file.controls);
    let mut bad = file.clone();
    bad.controls.as_mut().unwrap().mine = vec![0.0; 3];
    assert!(back
        .restore(&bad, Some(1))
        .unwrap_err()
        .contains("controls"));
}

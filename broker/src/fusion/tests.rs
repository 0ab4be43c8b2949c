//! The fusion center's checks and both schedules, worked by hand.

use super::*;
use robowire_proto::scenario::FlMode;

fn center() -> Fusion {
    let cfg = FlConfig {
        mode: FlMode::Fedavg,
        round: 10,
        deadline: 3,
        norm_bound: 10.0,
        ..FlConfig::default()
    };
    let test = vec![Sample {
        x: vec![1.0, 0.0],
        y: 1,
    }];
    Fusion::new(&cfg, [9; KEY_LEN], (2, 2), 8, test)
}

fn update(key: u8, from: u16, round: u32, w: Vec<f32>) -> ModelUpdate {
    ModelUpdate::signed(
        &robowire_proto::trust::robot_key(&[key; KEY_LEN], AgentId(from)),
        AgentId(from),
        (round, 0),
        4,
        Weights::F32(w),
    )
}

#[test]
fn every_rejection_reason() {
    let mut sut = center();
    let ok = vec![0.1; 6];
    assert_eq!(
        sut.receive(21, AgentId(0), &update(8, 0, 2, ok.clone())),
        Err(Rejection::BadMac)
    );
    assert_eq!(
        sut.receive(21, AgentId(1), &update(9, 0, 2, ok.clone())),
        Err(Rejection::BadMac),
        "signed by agent 0, claimed by agent 1"
    );
    assert_eq!(
        sut.receive(21, AgentId(0), &update(9, 0, 1, ok.clone())),
        Err(Rejection::WrongRound)
    );
    assert_eq!(
        sut.receive(21, AgentId(0), &update(9, 0, 2, vec![0.1; 5])),
        Err(Rejection::WrongDimension)
    );
    let mut nan = ok.clone();
    nan[3] = f32::NAN;
    assert_eq!(
        sut.receive(21, AgentId(0), &update(9, 0, 2, nan)),
        Err(Rejection::NonFinite)
    );
    // Norm of six 5.0s: √150 = 12.2 > 10.
    assert_eq!(
        sut.receive(21, AgentId(0), &update(9, 0, 2, vec![5.0; 6])),
        Err(Rejection::Norm)
    );
    assert_eq!(
        sut.receive(21, AgentId(0), &update(9, 0, 2, ok.clone())),
        Ok(())
    );
    assert_eq!(
        sut.receive(22, AgentId(0), &update(9, 0, 2, ok)),
        Err(Rejection::Duplicate)
    );
    assert_eq!(sut.rejected.values().sum::<u64>(), 7);
    assert_eq!(sut.received, 8);
}

#[test]
fn a_round_closes_at_its_deadline_with_what_arrived() {
    let mut sut = center();
    sut.receive(
        20,
        AgentId(0),
        &update(9, 0, 2, vec![1.0, 0.0, 0.0, -1.0, 0.0, 0.0]),
    )
    .unwrap();
    sut.receive(
        21,
        AgentId(1),
        &update(9, 1, 2, vec![3.0, 0.0, 0.0, -3.0, 0.0, 0.0]),
    )
    .unwrap();
    assert!(sut.tick(22).is_none(), "before the deadline");
    let out = sut.tick(23).expect("the deadline: 20 + 3");
    assert_eq!(out.aggregated_from, vec![AgentId(0), AgentId(1)]);
    let g = out.global;
    assert_eq!(g.acked, vec![(AgentId(0), 2), (AgentId(1), 2)]);
    assert_eq!(g.round, 2);
    // Equal sample counts: the mean (2, 0, 0, −2, 0, 0).
    assert_eq!(g.weights.values(), vec![2.0, 0.0, 0.0, -2.0, 0.0, 0.0]);
    // The test sample x = (1, 0), y = 1: scores (2, −2), so class 0 is predicted: wrong.
    assert_eq!(sut.history[0].accuracy, 0.0);
    assert_eq!(sut.history[0].aggregated, 2);
    // An update of round 2 arriving after the deadline is too late for round 2.
    assert_eq!(
        sut.receive(24, AgentId(2), &update(9, 2, 2, vec![0.0; 6])),
        Err(Rejection::WrongRound)
    );
}

/// An async center over 2-class, 1-feature models (2 × 2 = 4 weights), buffer 2, staleness 2,
/// averaging the buffer (FedBuff).
fn async_center() -> Fusion {
    async_center_averaging(Average::Buffer)
}

/// [`async_center`] with `fl.average` = `average`.
fn async_center_averaging(average: Average) -> Fusion {
    let cfg = FlConfig {
        mode: FlMode::Fedavg,
        schedule: Schedule::Async,
        average,
        buffer: 2,
        staleness: 2,
        retry: 5,
        norm_bound: 100.0,
        ..FlConfig::default()
    };
    let test = vec![Sample { x: vec![1.0], y: 0 }];
    Fusion::new(&cfg, [9; KEY_LEN], (2, 1), 8, test)
}

fn based(from: u16, round: u32, base: u32, samples: u32, w: [f32; 4]) -> ModelUpdate {
    ModelUpdate::signed(
        &robowire_proto::trust::robot_key(&[9; KEY_LEN], AgentId(from)),
        AgentId(from),
        (round, base),
        samples,
        Weights::F32(w.to_vec()),
    )
}

#[test]
fn async_folds_a_full_buffer_with_staleness_weights() {
    let mut sut = async_center();
    // Version 0 is the zero model. Two fresh updates, 10 and 30 samples: FedAvg of the
    // changes from zero: 0.25·(4, 0, 0, 0) + 0.75·(0, 4, 0, 0) = (1, 3, 0, 0).
    sut.receive(1, AgentId(0), &based(0, 1, 0, 10, [4.0, 0.0, 0.0, 0.0]))
        .unwrap();
    assert!(
        sut.tick(1).is_some_and(|o| o.aggregated_from.is_empty()),
        "a repeat of version 0"
    );
    sut.receive(2, AgentId(1), &based(1, 1, 0, 30, [0.0, 4.0, 0.0, 0.0]))
        .unwrap();
    let out = sut.tick(2).expect("a full buffer");
    assert_eq!(out.global.round, 1);
    assert_eq!(out.global.weights.values(), vec![1.0, 3.0, 0.0, 0.0]);
    assert_eq!(out.aggregated_from, vec![AgentId(0), AgentId(1)]);
    assert_eq!(out.global.acked, vec![(AgentId(0), 1), (AgentId(1), 1)]);
    // At version 1, G_1 = (1, 3, 0, 0): robot 2 trained from version 1 (τ = 0), robot 3 from
    // version 0 (τ = 1, weight 1/√2), equal samples. Robot 2's change w − G_1 =
    // (3, 3, 0, 0) − (1, 3, 0, 0) = (2, 0, 0, 0); robot 3's w − G_0 = (0, 0, 2√2, 0), scaled
    // by 1/√2, is (0, 0, 2, 0). Their mean (1, 0, 1, 0) gives G_2 = (2, 3, 1, 0).
    let r2 = 2.0f32 * std::f32::consts::SQRT_2;
    sut.receive(3, AgentId(2), &based(2, 1, 1, 5, [3.0, 3.0, 0.0, 0.0]))
        .unwrap();
    sut.receive(3, AgentId(3), &based(3, 1, 0, 5, [0.0, 0.0, r2, 0.0]))
        .unwrap();
    let g = sut.tick(3).expect("full again").global;
    assert_eq!(g.round, 2);
    for (a, b) in g.weights.values().iter().zip([2.0, 3.0, 1.0, 0.0]) {
        assert!((a - b).abs() < 1e-6, "{a} vs {b}");
    }
    assert_eq!((sut.aggregated, sut.history.len()), (4, 2));
}

#[test]
fn latest_averages_every_robots_latest_model_until_it_is_too_stale() {
    let mut sut = async_center_averaging(Average::Latest);
    let take = |sut: &mut Fusion, tick: u64, ups: [(u16, u32, u32, u32, [f32; 4]); 2]| {
        for (a, round, base, n, w) in ups {
            sut.receive(tick, AgentId(a), &based(a, round, base, n, w))
                .unwrap();
        }
        sut.tick(tick).expect("a full buffer").global
    };
    // Version 0 → 1: robots 0 (10 samples) and 1 (30), fresh: the same as FedAvg,
    // 0.25·(4, 0, 0, 0) + 0.75·(0, 4, 0, 0) = (1, 3, 0, 0).
    let (e0, e1, e2, e3) = (
        [4.0, 0.0, 0.0, 0.0],
        [0.0, 4.0, 0.0, 0.0],
        [0.0, 0.0, 4.0, 0.0],
        [0.0, 0.0, 0.0, 4.0],
    );
    let g = take(&mut sut, 1, [(0, 1, 0, 10, e0), (1, 1, 0, 30, e1)]);
    assert_eq!(g.weights.values(), vec![1.0, 3.0, 0.0, 0.0]);
    // 1 → 2: robots 2 and 0 (10 samples each) come in; robot 1's model of version 0 is still
    // within staleness 2, so it counts: (10·e3 + 30·e1 + 10·e2) / 50 = (0, 2.4, 0.8, 0.8).
    let g = take(&mut sut, 2, [(2, 1, 1, 10, e2), (0, 2, 1, 10, e3)]);
    let close = |g: &robowire_proto::learning::GlobalModel, want: [f32; 4]| {
        for (a, b) in g.weights.values().iter().zip(want) {
            assert!((a - b).abs() < 1e-6, "{a} vs {b}");
        }
    };
    close(&g, [0.0, 2.4, 0.8, 0.8]);
    // 2 → 3: the same again (robot 1's base 0 ≥ 2 − 2).
    let g = take(&mut sut, 3, [(2, 2, 2, 10, e2), (0, 3, 2, 10, e3)]);
    close(&g, [0.0, 2.4, 0.8, 0.8]);
    // 3 → 4: base 0 < 3 − 2: robot 1 drops out, robots 0 and 2 alone: (0, 0, 2, 2).
    let g = take(&mut sut, 4, [(2, 3, 3, 10, e2), (0, 4, 3, 10, e3)]);
    close(&g, [0.0, 0.0, 2.0, 2.0]);
    assert_eq!((g.round, sut.aggregated), (4, 8));
}

#[test]
fn async_refuses_stale_future_and_resent_updates() {
    let mut sut = async_center();
    let w = [0.5, 0.0, 0.0, 0.0];
    assert_eq!(
        sut.receive(1, AgentId(0), &based(0, 1, 1, 1, w)),
        Err(Rejection::UnknownVersion),
        "version 1 does not exist yet"
    );
    // Make versions 1, 2, 3 with pairs of fresh updates.
    for v in 0..3u32 {
        for a in [4u16, 5] {
            sut.receive(10, AgentId(a), &based(a, v + 1, v, 1, w))
                .unwrap();
        }
        assert_eq!(sut.tick(10 + v as u64).unwrap().global.round, v + 1);
    }
    // At version 3 with staleness 2: base 1 is taken (τ = 2), base 0 (τ = 3) is not.
    assert_eq!(
        sut.receive(20, AgentId(0), &based(0, 1, 0, 1, w)),
        Err(Rejection::Stale)
    );
    assert_eq!(sut.receive(20, AgentId(0), &based(0, 1, 1, 1, w)), Ok(()));
    assert_eq!(
        sut.receive(21, AgentId(0), &based(0, 1, 1, 1, w)),
        Err(Rejection::Duplicate),
        "a resend of a taken update"
    );
    // A newer update of the same robot replaces the held one before aggregation.
    assert_eq!(sut.receive(22, AgentId(0), &based(0, 2, 3, 1, w)), Ok(()));
    assert_eq!(sut.superseded, 1);
    assert_eq!(sut.rejected[&Rejection::Stale], 1);
    assert_eq!(sut.rejected[&Rejection::UnknownVersion], 1);
}

#[test]
fn async_repeats_the_model_to_a_robot_in_reach_at_most_every_retry_ticks() {
    let mut sut = async_center();
    let w = [0.5, 0.0, 0.0, 0.0];
    assert!(sut.tick(0).is_none(), "nothing heard");
    sut.receive(1, AgentId(0), &based(0, 1, 0, 1, w)).unwrap();
    assert!(sut.tick(1).is_some(), "heard, nothing sent yet");
    let _ = sut.receive(2, AgentId(0), &based(0, 1, 0, 1, w));
    assert!(sut.tick(2).is_none(), "sent 1 tick ago, retry 5");
    let _ = sut.receive(6, AgentId(0), &based(0, 1, 0, 1, w));
    let again = sut.tick(6).expect("5 ticks later");
    assert_eq!(
        (again.global.round, again.global.acked.clone()),
        (0, vec![(AgentId(0), 1)])
    );
}

#[test]
fn buffer_zero_is_half_the_robots_and_no_buffer_exceeds_them() {
    assert_eq!(
        [8, 4, 3, 2, 1, 0].map(|n| buffer_size(0, n)),
        [4, 2, 2, 1, 1, 1]
    );
    assert_eq!((buffer_size(5, 8), buffer_size(5, 3)), (5, 3));
}

#[test]
fn the_buffer_is_never_larger_than_the_robots() {
    let cfg = FlConfig {
        schedule: Schedule::Async,
        buffer: 6,
        ..FlConfig::default()
    };
    let mut sut = Fusion::new(&cfg, [9; KEY_LEN], (2, 1), 1, vec![]);
    sut.receive(1, AgentId(0), &based(0, 1, 0, 1, [0.0; 4]))
        .unwrap();
    assert_eq!(
        sut.tick(1).unwrap().global.round,
        1,
        "one robot fills a buffer of one"
    );
}

#[test]
fn with_scaffold_the_controls_follow_the_weights_and_are_averaged_alike() {
    let cfg = FlConfig {
        mode: FlMode::Fedavg,
        round: 10,
        deadline: 3,
        norm_bound: 10.0,
        correction: Correction::Scaffold,
        ..FlConfig::default()
    };
    let test = vec![Sample {
        x: vec![1.0, 0.0],
        y: 1,
    }];
    let mut sut = Fusion::new(&cfg, [9; KEY_LEN], (2, 2), 8, test);
    // 2 × 3 weights, then a control of 6: a model alone is the wrong dimension.
    assert_eq!(
        sut.receive(20, AgentId(0), &update(9, 0, 2, vec![0.1; 6])),
        Err(Rejection::WrongDimension)
    );
    let (a, b) = (
        [1.0, 0.0, 0.0, -1.0, 0.0, 0.0],
        [3.0, 0.0, 0.0, -3.0, 0.0, 0.0],
    );
    let (ca, cb) = (
        [0.5, 0.0, 0.0, 0.0, 0.0, -0.5],
        [0.5, 0.0, 0.0, 0.0, 0.0, 1.5],
    );
    sut.receive(20, AgentId(0), &update(9, 0, 2, [a, ca].concat()))
        .unwrap();
    sut.receive(21, AgentId(1), &update(9, 1, 2, [b, cb].concat()))
        .unwrap();
    let g = sut.tick(23).expect("the deadline").global;
    // The model (2, 0, 0, −2, 0, 0) as without SCAFFOLD, then c = the mean control.
    assert_eq!(
        g.weights.values(),
        vec![2.0, 0.0, 0.0, -2.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.5]
    );
    assert_eq!(sut.global().weights(), vec![2.0, 0.0, 0.0, -2.0, 0.0, 0.0]);
    assert_eq!(
        sut.history[0].accuracy, 0.0,
        "evaluated on the model's half"
    );
    // A restarted center takes its state up, controls included.
    let mut again = Fusion::new(&cfg, [9; KEY_LEN], (2, 2), 8, Vec::new());
    again.resume(&sut.state()).unwrap();
    assert_eq!(again.full(), sut.full());
}

/// A center that came back without its state at tick 50 numbers its versions from
/// 50 × 16 = 800, above the 3 the robots hold from the one before; their updates trained from
/// those are refused as stale (not unknown), its model goes out as new, and updates trained
/// from it are taken and folded (FedBuff, against its own version 800).
#[test]
fn a_center_started_afresh_numbers_its_versions_above_every_earlier_one() {
    let w = [0.5, 0.0, 0.0, 0.0];
    let mut before = async_center();
    for v in 0..3u32 {
        for a in [4u16, 5] {
            before
                .receive(10, AgentId(a), &based(a, v + 1, v, 1, w))
                .unwrap();
        }
        before.tick(10 + v as u64).unwrap();
    }
    assert_eq!(before.version(), 3);
    let mut sut = async_center();
    sut.start_afresh(50);
    assert_eq!(sut.version(), 800);
    for base in [2, 3] {
        assert_eq!(
            sut.receive(50, AgentId(0), &based(0, 5, base, 1, w)),
            Err(Rejection::Stale),
            "base {base}: a version of the center before"
        );
    }
    let out = sut.tick(50).expect("it heard robots: its model goes out");
    assert_eq!(out.global.round, 800);
    assert!(out.global.round > before.version());
    for a in [0u16, 1] {
        assert_eq!(sut.receive(52, AgentId(a), &based(a, 6, 800, 1, w)), Ok(()));
    }
    // FedBuff from the zero model of version 800: each update's change is (0.5, 0, 0, 0),
    // equal weights: the mean change, (0.5, 0, 0, 0).
    let g = sut.tick(52).expect("a full buffer").global;
    assert_eq!(g.round, 801);
    assert_eq!(g.weights.values(), vec![0.5, 0.0, 0.0, 0.0]);
    assert_eq!(sut.rejected.get(&Rejection::UnknownVersion), None);
}

/// `sync` names its versions by the round: starting afresh changes nothing.
#[test]
fn a_sync_center_started_afresh_keeps_its_rounds() {
    let mut sut = center();
    sut.start_afresh(50);
    assert_eq!(sut.version(), 0);
}

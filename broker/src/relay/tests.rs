use super::*;
use crate::medium::Ideal;
use robowire_proto::broker_to_world::Taken;
use robowire_proto::frame::{Beacon, FrameHeader, RadioFrame};
use robowire_proto::geom::Action;

const A0: AgentId = AgentId(0);
const A1: AgentId = AgentId(1);
const A2: AgentId = AgentId(2);

/// The encoded frame `body` from `from` at tick `t`.
fn frame(from: AgentId, t: u64, body: FrameBody) -> Vec<u8> {
    codec::encode_frame(&RadioFrame {
        header: FrameHeader {
            sender: from,
            tick: Tick(t),
            seq: 0,
        },
        body,
    })
}

fn beacon(from: AgentId, t: u64) -> Vec<u8> {
    let b = Beacon {
        pos: Pos::new(1, 1),
        goal: None,
        offsets: vec![],
        proposals: vec![],
    };
    frame(from, t, FrameBody::Beacon(b))
}

fn start(t: u64, live: &[AgentId]) -> TickStart {
    TickStart {
        tick: Tick(t),
        live: live.to_vec(),
        poses: live.iter().map(|a| Pos::new(a.0 as i32, 0)).collect(),
        deadline_ms: 100,
    }
}

fn step(t: u64, frames: Vec<Vec<u8>>) -> AgentStep {
    AgentStep {
        tick: Tick(t),
        action: Action::Right,
        frames,
        mode: None,
        offsets_known: 1,
    }
}

/// The run key of the learning tests.
const KEY: [u8; robowire_proto::learning::KEY_LEN] = [5; robowire_proto::learning::KEY_LEN];

/// A broker with a fusion center over the ideal medium on a one-row hall, the default
/// scenario with federated learning as `edit` sets it, and one test sample; in the run since
/// its first tick (the tests step it from later ticks on).
fn with_center(edit: impl FnOnce(&mut robowire_proto::scenario::Scenario)) -> Broker {
    use robowire_proto::scenario::{FlMode, MediumKind, Scenario};
    let grid = robowire_proto::map::Grid::from_rows(&["@@@@@@", "@....@", "@@@@@@"]).unwrap();
    let mut s = Scenario::default();
    s.medium.kind = MediumKind::Ideal;
    s.fl.mode = FlMode::Fedavg;
    edit(&mut s);
    let test = vec![robowire_proto::learning::Sample {
        x: vec![0.5; robowire_proto::learning::FEATURES],
        y: 1,
    }];
    let mut b = Broker::with_fusion(&s, &grid, KEY, test);
    b.mark_begun();
    b
}

#[test]
fn the_ideal_medium_delivers_every_frame_to_every_other_live_agent_next_tick() {
    let mut sut = Broker::new(Box::new(Ideal));
    let steps = vec![(A1, step(5, vec![beacon(A1, 5)])), (A0, step(5, vec![]))];
    let closed = sut.step(&start(5, &[A0, A1, A2]), &steps);
    assert_eq!(closed.inboxes.len(), 3);
    for (a, inbox) in &closed.inboxes {
        assert_eq!(inbox.tick, Tick(6));
        assert_eq!(inbox.frames.len(), usize::from(*a != A1), "agent {a}");
    }
    assert_eq!(
        closed.done.taken,
        vec![
            Taken {
                agent: A0,
                action: Action::Right,
                mode: None,
                offsets_known: 1,
            },
            Taken {
                agent: A1,
                action: Action::Right,
                mode: None,
                offsets_known: 1,
            },
        ]
    );
    assert_eq!(
        (closed.done.frames_sent, closed.done.frames_delivered),
        (1, 2)
    );
}

#[test]
fn malformed_frames_and_frames_claiming_another_sender_are_dropped_and_counted() {
    let mut sut = Broker::new(Box::new(Ideal));
    let mut truncated = beacon(A0, 1);
    truncated.truncate(5);
    let steps = vec![(
        A0,
        step(1, vec![truncated, beacon(A2, 1), b"junk!!!".to_vec()]),
    )];
    let closed = sut.step(&start(1, &[A0, A1]), &steps);
    assert_eq!(closed.done.frames_dropped, vec![(DropReason::Malformed, 3)]);
    assert!(closed.inboxes.iter().all(|(_, i)| i.frames.is_empty()));
    assert_eq!(sut.totals().frames_dropped[&DropReason::Malformed], 3);
}

#[test]
fn latency_holds_frames_back_for_that_many_ticks() {
    let timing = Timing {
        latency: 3,
        ..Timing::default()
    };
    let mut sut = Broker::with_timing(Box::new(Ideal), timing);
    let live = [A0, A1];
    let c = sut.step(&start(10, &live), &[(A0, step(10, vec![beacon(A0, 10)]))]);
    assert!(
        c.inboxes.iter().all(|(_, i)| i.frames.is_empty()),
        "not at 11"
    );
    let c = sut.step(&start(11, &live), &[]);
    assert!(
        c.inboxes.iter().all(|(_, i)| i.frames.is_empty()),
        "not at 12"
    );
    let c = sut.step(&start(12, &live), &[]);
    let inbox_a1 = &c.inboxes.iter().find(|(a, _)| *a == A1).unwrap().1;
    assert_eq!(
        (inbox_a1.tick, inbox_a1.frames.len()),
        (Tick(13), 1),
        "read at 10 + 3"
    );
}

#[test]
fn the_airtime_budget_queues_frames_and_a_full_queue_drops_the_oldest() {
    // Each beacon is 16 bytes; 40 bytes of airtime per tick air two, the queue holds 3.
    let f = beacon(A0, 1);
    let len = f.len() as u64;
    let timing = Timing {
        latency: 1,
        airtime: 2 * len + len / 2,
        queue: 3,
    };
    let mut sut = Broker::with_timing(Box::new(Ideal), timing);
    let live = [A0, A1];
    let five: Vec<Vec<u8>> = (0..5).map(|_| f.clone()).collect();
    let c = sut.step(&start(1, &live), &[(A0, step(1, five))]);
    // 5 submitted, queue of 3 keeps the newest 3 (2 dropped), 2 aired now, 1 waits.
    assert_eq!(c.done.frames_dropped, vec![(DropReason::Queue, 2)]);
    assert_eq!(c.done.frames_delivered, 2);
    let c = sut.step(&start(2, &live), &[]);
    assert_eq!(
        c.done.frames_delivered, 1,
        "the waiting frame goes next tick"
    );
    let c = sut.step(&start(3, &live), &[]);
    assert_eq!(c.done.frames_delivered, 0);
}

#[test]
fn a_frame_larger_than_the_whole_budget_goes_alone() {
    let f = beacon(A0, 1);
    let timing = Timing {
        latency: 1,
        airtime: 4,
        queue: 8,
    };
    let mut sut = Broker::with_timing(Box::new(Ideal), timing);
    let c = sut.step(&start(1, &[A0, A1]), &[(A0, step(1, vec![f.clone(), f]))]);
    assert_eq!(c.done.frames_delivered, 1);
}

#[test]
fn steps_of_other_ticks_or_agents_not_live_are_ignored() {
    let mut sut = Broker::new(Box::new(Ideal));
    let steps = vec![
        (A0, step(4, vec![])),
        (A2, step(5, vec![])),
        (A1, step(5, vec![])),
    ];
    let closed = sut.step(&start(5, &[A0, A1]), &steps);
    assert_eq!(closed.done.taken.len(), 1);
    assert_eq!(closed.done.taken[0].agent, A1);
}

#[test]
fn updates_go_to_the_center_only_a_forged_global_is_dropped_and_the_global_reaches_everyone() {
    use robowire_proto::learning::{GlobalModel, ModelUpdate, Weights};
    let mut sut = with_center(|s| {
        s.fl.round = 10;
        s.fl.deadline = 2;
    });
    let key = KEY;
    let w = Weights::F32(vec![0.1; 21]);
    let update = frame(
        A0,
        10,
        FrameBody::Update(ModelUpdate::signed(
            &robowire_proto::trust::robot_key(&key, A0),
            A0,
            (1, 0),
            7,
            w.clone(),
        )),
    );
    let forged = frame(
        A1,
        10,
        FrameBody::Global(GlobalModel {
            round: 1,
            weights: w,
            acked: vec![],
            sig: vec![],
        }),
    );
    let live = [A0, A1, A2];
    let poses = |t| TickStart {
        poses: vec![Pos::new(1, 1), Pos::new(2, 1), Pos::new(3, 1)],
        ..start(t, &live)
    };
    let c = sut.step(
        &poses(10),
        &[(A0, step(10, vec![update])), (A1, step(10, vec![forged]))],
    );
    assert!(
        c.inboxes.iter().all(|(_, i)| i.frames.is_empty()),
        "no peer hears either frame"
    );
    assert_eq!(
        c.done.frames_dropped,
        vec![(DropReason::Malformed, 2)],
        "forged, per receiver"
    );
    assert_eq!(c.done.fl.updates_sent, 1);
    let c = sut.step(&poses(11), &[]);
    assert_eq!(c.done.fl.updates_received, 1);
    let c = sut.step(&poses(12), &[]);
    let r = c.done.fl.round.expect("the deadline 10 + 2");
    assert_eq!((r.round, r.aggregated), (1, 1));
    for (a, inbox) in &c.inboxes {
        assert_eq!(inbox.frames.len(), 1, "agent {a} gets the global model");
        assert_eq!(inbox.frames[0].from(), CENTER);
        let f = codec::decode_frame(inbox.frames[0].bytes()).unwrap();
        assert!(matches!(
            f.body,
            FrameBody::Global(GlobalModel { round: 1, .. })
        ));
    }
}

#[test]
fn a_relayed_update_counts_for_its_origin_and_an_altered_one_is_refused() {
    use robowire_proto::frame::{RelayItem, Relayed};
    use robowire_proto::learning::{ModelUpdate, Weights};
    use robowire_proto::scenario::Schedule;
    use robowire_proto::trust::robot_key;
    let mut sut = with_center(|s| {
        s.fl.schedule = Schedule::Async;
        s.fl.buffer = 1;
        s.fl.relay_hops = 2;
    });
    let master = KEY;
    let u = ModelUpdate::signed(
        &robot_key(&master, A0),
        A0,
        (1, 0),
        7,
        Weights::F32(vec![0.1; 21]),
    );
    let relayed = |u: ModelUpdate| {
        let r = Relayed {
            origin: A0,
            hops: 1,
            item: RelayItem::Update(u),
        };
        frame(A1, 3, FrameBody::Relay(r))
    };
    let mut altered = u.clone();
    altered.weights = Weights::F32(vec![-1.0; 21]);
    let live = [A0, A1, A2];
    let c = sut.step(&start(3, &live), &[(A1, step(3, vec![relayed(u)]))]);
    assert_eq!(
        c.done.fl.updates_sent, 0,
        "a relay's airing is not its origin's"
    );
    assert!(c.done.fl.made_by.is_empty());
    let c = sut.step(&start(4, &live), &[(A1, step(4, vec![relayed(altered)]))]);
    assert_eq!(
        c.done.fl.aggregated_from,
        vec![A0],
        "taken for robot 0, buffer of one"
    );
    let c = sut.step(&start(5, &live), &[]);
    assert_eq!(
        c.done.fl.rejected,
        vec![(robowire_proto::broker_to_world::Rejection::BadMac, 1)]
    );
    // With relaying on, the other robots hear a relayed frame too.
    let heard: usize = c.inboxes.iter().map(|(_, i)| i.frames.len()).sum();
    assert!(heard >= 2, "{heard}");
}

#[test]
fn an_update_the_center_holds_and_replaces_by_a_newer_one_counts_as_superseded() {
    use robowire_proto::learning::{ModelUpdate, Weights};
    use robowire_proto::scenario::Schedule;
    let mut sut = with_center(|s| {
        s.fl.schedule = Schedule::Async;
        s.fl.buffer = 5; // more than arrive: nothing is aggregated
    });
    let key = KEY;
    let update = |round: u32, t: u64| {
        frame(
            A0,
            t,
            FrameBody::Update(ModelUpdate::signed(
                &robowire_proto::trust::robot_key(&key, A0),
                A0,
                (round, 0),
                7,
                Weights::F32(vec![0.1; 21]),
            )),
        )
    };
    let live = [A0, A1];
    let poses = |t| TickStart {
        poses: vec![Pos::new(1, 1), Pos::new(2, 1)],
        ..start(t, &live)
    };
    let c = sut.step(&poses(10), &[(A0, step(10, vec![update(1, 10)]))]);
    assert_eq!(c.done.fl.superseded, 0);
    let c = sut.step(&poses(11), &[(A0, step(11, vec![update(2, 11)]))]);
    assert_eq!(
        (c.done.fl.updates_received, c.done.fl.superseded),
        (1, 0),
        "the first is held"
    );
    let c = sut.step(&poses(12), &[]);
    assert_eq!(
        (c.done.fl.updates_received, c.done.fl.superseded),
        (1, 1),
        "the second replaces it"
    );
    assert!(c.done.fl.round.is_none(), "nothing averaged yet");
}

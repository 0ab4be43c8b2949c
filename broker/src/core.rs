//! The broker core: the wireless medium as a deterministic state machine. [`Broker::step`]
//! takes the world's `TickStart(t)` and the steps that arrived for tick `t`, and returns every
//! live agent's `Inbox(t + latency)` due now and the `MediumDone(t)` for the world.

use crate::medium::{Link, Medium};
use robowire_proto::agent_to_broker::AgentStep;
use robowire_proto::broker_to_agent::{Delivered, Inbox};
use robowire_proto::broker_to_world::{DropReason, FlTick, MediumDone, MediumTotals, Taken};
use robowire_proto::codec;
use robowire_proto::frame::{FrameBody, FrameHeader, RadioFrame};
use robowire_proto::geom::Pos;
use robowire_proto::ids::{AgentId, Tick, CENTER};
use robowire_proto::world_to_broker::TickStart;
use std::collections::{BTreeMap, VecDeque};

/// What the broker publishes when it closes a tick.
#[derive(Clone, Debug, PartialEq)]
pub struct Closed {
    /// One inbox per live agent, ascending by agent (possibly empty).
    pub inboxes: Vec<(AgentId, Inbox)>,
    /// For the world.
    pub done: MediumDone,
}

/// Latency, airtime and queueing: what every model shares.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Timing {
    /// Ticks from sending to reading (≥ 1).
    pub latency: u64,
    /// Bytes a sender may air per tick; 0 is unlimited.
    pub airtime: u64,
    /// Frames that may wait per sender when airtime is limited; the oldest is dropped (and
    /// counted) beyond it.
    pub queue: usize,
}

impl Default for Timing {
    fn default() -> Self {
        Timing {
            latency: 1,
            airtime: 0,
            queue: 64,
        }
    }
}

impl Timing {
    /// The timing of a scenario's `[medium]` table.
    pub fn from_config(m: &robowire_proto::scenario::MediumConfig) -> Timing {
        Timing {
            latency: m.latency.max(1) as u64,
            airtime: m.airtime as u64,
            queue: m.queue.max(1) as usize,
        }
    }
}

/// The medium between the agents.
pub struct Broker {
    medium: Box<dyn Medium>,
    timing: Timing,
    /// Frames waiting for airtime, per sender.
    queues: BTreeMap<AgentId, VecDeque<Vec<u8>>>,
    /// Frames in flight: the tick they are read at → (receiver → frames).
    pending: BTreeMap<Tick, BTreeMap<AgentId, Vec<Delivered>>>,
    totals: MediumTotals,
    /// The fusion center (`--fl fedavg`) and the access point's cell.
    fusion: Option<(crate::fusion::Fusion, Pos)>,
    /// Updates in flight to the center: the tick they arrive → (sender, update).
    to_center: BTreeMap<Tick, Vec<(AgentId, robowire_proto::learning::ModelUpdate)>>,
}

impl Broker {
    /// The broker a scenario describes, on the floor `grid` (walls for `multiwall`).
    pub fn from_scenario(
        s: &robowire_proto::scenario::Scenario,
        grid: &robowire_proto::map::Grid,
    ) -> Broker {
        let g = grid.clone();
        let medium =
            crate::medium::from_config(&s.medium, s.seed, Box::new(move |p| !g.is_free(p)));
        Broker::with_timing(medium, Timing::from_config(&s.medium))
    }

    /// [`Broker::from_scenario`] with the fusion center when the scenario asks for `fedavg`:
    /// at the access point's cell (the free cell nearest the floor's centre), evaluating global
    /// models on `test` (the world's held-out test set, which the caller brings), checking MACs
    /// under `key`.
    pub fn with_fusion(
        s: &robowire_proto::scenario::Scenario,
        grid: &robowire_proto::map::Grid,
        key: [u8; robowire_proto::learning::KEY_LEN],
        test: Vec<robowire_proto::learning::Sample>,
    ) -> Broker {
        let mut b = Broker::from_scenario(s, grid);
        if s.fl.mode == robowire_proto::scenario::FlMode::Fedavg {
            use robowire_proto::learning::{FEATURES, KINDS};
            let fusion = crate::fusion::Fusion::new(&s.fl, key, KINDS, FEATURES, test);
            b.fusion = Some((fusion, access_point(grid)));
        }
        b
    }

    /// The fusion center, if any.
    pub fn fusion(&self) -> Option<&crate::fusion::Fusion> {
        self.fusion.as_ref().map(|(f, _)| f)
    }

    /// A broker over `medium` with one tick of latency and unlimited airtime.
    pub fn new(medium: Box<dyn Medium>) -> Broker {
        Broker::with_timing(medium, Timing::default())
    }

    /// A broker over `medium` with the given latency, airtime and queue.
    pub fn with_timing(medium: Box<dyn Medium>, timing: Timing) -> Broker {
        Broker {
            medium,
            timing,
            queues: BTreeMap::new(),
            pending: BTreeMap::new(),
            totals: MediumTotals::default(),
            fusion: None,
            to_center: BTreeMap::new(),
        }
    }

    /// Totals so far.
    pub fn totals(&self) -> &MediumTotals {
        &self.totals
    }

    /// Closes tick `start.tick`. `steps` are the steps that arrived in time, in any order; only
    /// those of agents in `start.live` for this tick count. Frames are judged per receiver, in
    /// a fixed order (sender, frame, receiver), so the outcome does not depend on arrival order.
    pub fn step(&mut self, start: &TickStart, steps: &[(AgentId, AgentStep)]) -> Closed {
        let t = start.tick;
        let mut taken: Vec<(AgentId, &AgentStep)> = steps
            .iter()
            .filter(|(a, s)| s.tick == t && start.live.contains(a))
            .map(|(a, s)| (*a, s))
            .collect();
        taken.sort_by_key(|(a, _)| *a);
        taken.dedup_by_key(|(a, _)| *a);
        let mut sent = 0u32;
        let mut delivered = 0u32;
        let mut bytes = 0u64;
        let mut dropped: BTreeMap<DropReason, u32> = BTreeMap::new();
        let mut fl = FlTick::default();
        let due = t.0 + self.timing.latency;
        // Frames join their sender's queue; a full queue drops its oldest frame. With unlimited
        // airtime everything airs this tick, so nothing waits and the bound does not apply.
        for (from, step) in &taken {
            let q = self.queues.entry(*from).or_default();
            for frame in &step.frames {
                sent += 1;
                bytes += frame.len() as u64;
                q.push_back(frame.clone());
                if self.timing.airtime > 0 && q.len() > self.timing.queue {
                    q.pop_front();
                    tracing::debug!(tick = t.0, from = from.0, "frame_dropped_queue_full");
                    *dropped.entry(DropReason::Queue).or_default() += 1;
                }
            }
        }
        // Each live sender airs what its budget allows, oldest first (a frame larger than the
        // whole budget goes alone, so it is never stuck).
        let senders: Vec<AgentId> = self
            .queues
            .keys()
            .copied()
            .filter(|a| start.live.contains(a))
            .collect();
        for from in senders {
            let from_pos = start.pose_of(from).expect("live agents have poses");
            let q = self.queues.get_mut(&from).expect("listed");
            let mut aired: Vec<Vec<u8>> = Vec::new();
            let mut used = 0u64;
            while let Some(front) = q.front() {
                let len = front.len() as u64;
                let fits = self.timing.airtime == 0 || used + len <= self.timing.airtime;
                if !fits && !aired.is_empty() {
                    break;
                }
                if !fits && len <= self.timing.airtime {
                    break;
                }
                used += len;
                aired.push(q.pop_front().expect("front exists"));
            }
            for (nonce, frame) in aired.iter().enumerate() {
                let decoded = codec::decode_frame(frame)
                    .ok()
                    .filter(|f| f.header.sender == from);
                // Only the center sends global models; an agent's is malformed.
                let valid = decoded
                    .as_ref()
                    .is_some_and(|f| !matches!(f.body, FrameBody::Global(_)));
                let kind = match decoded.as_ref().map(|f| &f.body) {
                    _ if !valid => "malformed",
                    Some(FrameBody::Beacon(_)) => "beacon",
                    Some(FrameBody::Map(_)) => "map",
                    Some(FrameBody::Update(_)) => "update",
                    _ => "malformed",
                };
                count_kind(&mut fl.kinds, kind, frame.len());
                if let Some(RadioFrame {
                    body: FrameBody::Update(u),
                    ..
                }) = decoded
                {
                    // Updates go to the fusion center only, over the link to its cell.
                    fl.updates_sent += 1;
                    fl.bytes += frame.len() as u64;
                    if let Some((_, ap)) = &self.fusion {
                        let verdict = self.medium.judge(&Link {
                            from,
                            from_pos,
                            to: CENTER,
                            to_pos: *ap,
                            bytes: frame.len(),
                            tick: t.0,
                            nonce: nonce as u64,
                        });
                        match verdict {
                            Ok(()) => {
                                delivered += 1;
                                self.to_center.entry(Tick(due)).or_default().push((from, u));
                            }
                            Err(reason) => *dropped.entry(reason).or_default() += 1,
                        }
                    }
                    continue;
                }
                for (k, to) in start.live.iter().enumerate() {
                    if *to == from {
                        continue;
                    }
                    let verdict = if valid {
                        self.medium.judge(&Link {
                            from,
                            from_pos,
                            to: *to,
                            to_pos: start.poses[k],
                            bytes: frame.len(),
                            tick: t.0,
                            nonce: nonce as u64,
                        })
                    } else {
                        Err(DropReason::Malformed)
                    };
                    match verdict {
                        Ok(()) => {
                            delivered += 1;
                            queue_delivery(&mut self.pending, Tick(due), *to, from, frame);
                        }
                        Err(reason) => {
                            tracing::debug!(
                                tick = t.0,
                                from = from.0,
                                to = to.0,
                                ?reason,
                                "frame_dropped"
                            );
                            *dropped.entry(reason).or_default() += 1;
                        }
                    }
                }
            }
        }
        // The fusion center takes in the updates that reach it now, and closes a round at its
        // deadline: the global model goes out from the access point to every live agent.
        if let Some((fusion, ap)) = &mut self.fusion {
            while let Some(entry) = self.to_center.first_entry() {
                if *entry.key() > t {
                    break;
                }
                for (from, u) in entry.remove() {
                    fl.updates_received += 1;
                    if let Err(r) = fusion.receive(t.0, from, &u) {
                        match fl.rejected.iter_mut().find(|(k, _)| k == r.name()) {
                            Some((_, n)) => *n += 1,
                            None => fl.rejected.push((r.name().to_string(), 1)),
                        }
                    }
                }
            }
            if let Some(g) = fusion.tick(t.0) {
                let rep = fusion.history.last().expect("a round just closed");
                fl.round = Some((rep.round, rep.aggregated, rep.accuracy, rep.loss));
                let global = codec::encode_frame(&RadioFrame {
                    header: FrameHeader {
                        sender: CENTER,
                        tick: t,
                        seq: g.round,
                    },
                    body: FrameBody::Global(g),
                });
                sent += 1;
                fl.bytes += global.len() as u64;
                count_kind(&mut fl.kinds, "global", global.len());
                for (k, to) in start.live.iter().enumerate() {
                    let verdict = self.medium.judge(&Link {
                        from: CENTER,
                        from_pos: *ap,
                        to: *to,
                        to_pos: start.poses[k],
                        bytes: global.len(),
                        tick: t.0,
                        nonce: 0,
                    });
                    match verdict {
                        Ok(()) => {
                            delivered += 1;
                            queue_delivery(&mut self.pending, Tick(due), *to, CENTER, &global);
                        }
                        Err(reason) => *dropped.entry(reason).or_default() += 1,
                    }
                }
                bytes += global.len() as u64;
            }
        }
        let next = t.next();
        // Frames due at or before t + 1 are handed out now (later ticks wait); frames for a
        // receiver that is not live are dropped with its inbox.
        let mut due_now: BTreeMap<AgentId, Vec<Delivered>> = BTreeMap::new();
        while let Some(entry) = self.pending.first_entry() {
            if *entry.key() > next {
                break;
            }
            for (to, frames) in entry.remove() {
                due_now.entry(to).or_default().extend(frames);
            }
        }
        let inboxes = start
            .live
            .iter()
            .map(|a| {
                (
                    *a,
                    Inbox {
                        tick: next,
                        frames: due_now.remove(a).unwrap_or_default(),
                    },
                )
            })
            .collect();
        let done = MediumDone {
            tick: t,
            taken: taken
                .iter()
                .map(|(a, s)| Taken {
                    agent: *a,
                    action: s.action,
                    mode: s.mode,
                })
                .collect(),
            frames_sent: sent,
            frames_delivered: delivered,
            frames_dropped: dropped.into_iter().collect(),
            bytes_sent: bytes,
            fl,
        };
        self.totals.add(&done);
        Closed { inboxes, done }
    }
}

/// Puts a copy of `bytes` from `from` in `to`'s inbox of tick `due`.
fn queue_delivery(
    pending: &mut BTreeMap<Tick, BTreeMap<AgentId, Vec<Delivered>>>,
    due: Tick,
    to: AgentId,
    from: AgentId,
    bytes: &[u8],
) {
    pending
        .entry(due)
        .or_default()
        .entry(to)
        .or_default()
        .push(Delivered {
            from,
            bytes: bytes.to_vec(),
        });
}

/// Counts one aired frame of `kind`: `(kind, count, bytes, largest)`, one entry per kind.
fn count_kind(kinds: &mut Vec<(String, u32, u64, u64)>, kind: &str, bytes: usize) {
    let b = bytes as u64;
    match kinds.iter_mut().find(|e| e.0 == kind) {
        Some(e) => {
            e.1 += 1;
            e.2 += b;
            e.3 = e.3.max(b);
        }
        None => kinds.push((kind.to_string(), 1, b, b)),
    }
}

/// The access point's cell: the free cell nearest the floor's centre (ties: the first in row
/// order).
pub fn access_point(grid: &robowire_proto::map::Grid) -> Pos {
    let c = Pos::new(grid.width() as i32 / 2, grid.height() as i32 / 2);
    (0..grid.len())
        .map(|i| grid.pos(i))
        .filter(|p| grid.is_free(*p))
        .min_by_key(|p| p.manhattan(c))
        .expect("a floor has a free cell")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::medium::Ideal;
    use robowire_proto::frame::Beacon;
    use robowire_proto::geom::Action;

    const A0: AgentId = AgentId(0);
    const A1: AgentId = AgentId(1);
    const A2: AgentId = AgentId(2);

    fn beacon(from: AgentId, t: u64) -> Vec<u8> {
        codec::encode_frame(&RadioFrame {
            header: FrameHeader {
                sender: from,
                tick: Tick(t),
                seq: 0,
            },
            body: FrameBody::Beacon(Beacon {
                pos: Pos::new(1, 1),
                goal: None,
                offsets: vec![],
                proposals: vec![],
            }),
        })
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
        }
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
                },
                Taken {
                    agent: A1,
                    action: Action::Right,
                    mode: None,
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
        use robowire_proto::scenario::{FlMode, MediumKind, Scenario};
        let grid = robowire_proto::map::Grid::from_rows(&["@@@@@@", "@....@", "@@@@@@"]).unwrap();
        let mut s = Scenario::default();
        s.medium.kind = MediumKind::Ideal;
        s.fl.mode = FlMode::Fedavg;
        s.fl.round = 10;
        s.fl.deadline = 2;
        let key = [5; robowire_proto::learning::KEY_LEN];
        let test = vec![robowire_proto::learning::Sample {
            x: vec![0.5; robowire_proto::learning::FEATURES],
            y: 1,
        }];
        let mut sut = Broker::with_fusion(&s, &grid, key, test);
        let frame = |from: AgentId, t: u64, body: FrameBody| {
            codec::encode_frame(&RadioFrame {
                header: FrameHeader {
                    sender: from,
                    tick: Tick(t),
                    seq: 0,
                },
                body,
            })
        };
        let w = Weights::F32(vec![0.1; 21]);
        let update = frame(
            A0,
            10,
            FrameBody::Update(ModelUpdate::signed(&key, A0, 1, 7, w.clone())),
        );
        let forged = frame(
            A1,
            10,
            FrameBody::Global(GlobalModel {
                round: 1,
                weights: w,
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
        let (round, aggregated, _, _) = c.done.fl.round.expect("the deadline 10 + 2");
        assert_eq!((round, aggregated), (1, 1));
        for (a, inbox) in &c.inboxes {
            assert_eq!(inbox.frames.len(), 1, "agent {a} gets the global model");
            assert_eq!(inbox.frames[0].from, CENTER);
            let f = codec::decode_frame(&inbox.frames[0].bytes).unwrap();
            assert!(matches!(
                f.body,
                FrameBody::Global(GlobalModel { round: 1, .. })
            ));
        }
    }
}

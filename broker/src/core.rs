//! The broker core: the wireless medium as a deterministic state machine. [`Broker::step`]
//! takes the world's `TickStart(t)` and the steps that arrived for tick `t`, and returns every
//! live agent's `Inbox(t + latency)` due now and the `MediumDone(t)` for the world.

use crate::medium::{Link, Medium};
use robowire_proto::agent_to_broker::AgentStep;
use robowire_proto::broker_to_agent::{Delivered, Inbox};
use robowire_proto::broker_to_world::{DropReason, MediumDone, MediumTotals, Taken};
use robowire_proto::codec;
use robowire_proto::ids::{AgentId, Tick};
use robowire_proto::world_to_broker::TickStart;
use std::collections::BTreeMap;

/// What the broker publishes when it closes a tick.
#[derive(Clone, Debug, PartialEq)]
pub struct Closed {
    /// One inbox per live agent, ascending by agent (possibly empty).
    pub inboxes: Vec<(AgentId, Inbox)>,
    /// For the world.
    pub done: MediumDone,
}

/// The medium between the agents.
pub struct Broker {
    medium: Box<dyn Medium>,
    /// Frames in flight: the tick they are read at → (receiver → frames).
    pending: BTreeMap<Tick, BTreeMap<AgentId, Vec<Delivered>>>,
    totals: MediumTotals,
}

impl Broker {
    /// A broker over `medium`.
    pub fn new(medium: Box<dyn Medium>) -> Broker {
        Broker {
            medium,
            pending: BTreeMap::new(),
            totals: MediumTotals::default(),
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
        let due = t.0 + self.medium.latency();
        for (from, step) in &taken {
            let from_pos = start.pose_of(*from).expect("taken agents are live");
            for (nonce, frame) in step.frames.iter().enumerate() {
                sent += 1;
                bytes += frame.len() as u64;
                let valid = codec::decode_frame(frame).is_ok_and(|f| f.header.sender == *from);
                for (k, to) in start.live.iter().enumerate() {
                    if to == from {
                        continue;
                    }
                    let verdict = if valid {
                        self.medium.judge(&Link {
                            from: *from,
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
                            self.pending
                                .entry(Tick(due))
                                .or_default()
                                .entry(*to)
                                .or_default()
                                .push(Delivered {
                                    from: *from,
                                    bytes: frame.clone(),
                                });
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
        let next = t.next();
        // Frames due at or before t + 1 are handed out now (later ticks wait).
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
                })
                .collect(),
            frames_sent: sent,
            frames_delivered: delivered,
            frames_dropped: dropped.into_iter().collect(),
            bytes_sent: bytes,
        };
        self.totals.add(&done);
        Closed { inboxes, done }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::medium::Ideal;
    use robowire_proto::frame::{Beacon, FrameBody, FrameHeader, RadioFrame};
    use robowire_proto::geom::{Action, Pos};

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
                    action: Action::Right
                },
                Taken {
                    agent: A1,
                    action: Action::Right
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
}

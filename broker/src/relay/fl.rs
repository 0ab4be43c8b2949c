//! The learning traffic of the medium: an update goes up to the fusion center over the sender's
//! best link to an access point, and the center's global model comes down to each robot over
//! that robot's best link. All access points are wired to the one center.

use super::{count_kind, queue_delivery, Broker, Tally};
use crate::medium::Link;
use robowire_proto::broker_to_agent::Delivered;
use robowire_proto::broker_to_world::FrameKind;
use robowire_proto::codec;
use robowire_proto::frame::{FrameBody, FrameHeader, RadioFrame};
use robowire_proto::geom::Pos;
use robowire_proto::ids::{AgentId, Tick, CENTER};
use robowire_proto::learning::ModelUpdate;
use robowire_proto::world_to_broker::TickStart;

/// The access point of `aps` whose link with `link`'s robot end loses the fewest frames by
/// `loss` (ties: the first listed); `uplink` tells which end of the link is the robot's.
fn best_ap(aps: &[Pos], link: &Link, uplink: bool, mut loss: impl FnMut(&Link) -> f64) -> Pos {
    if aps.len() == 1 {
        return aps[0];
    }
    let mut best = (f64::INFINITY, aps[0]);
    for ap in aps {
        let mut l = *link;
        if uplink {
            l.to_pos = *ap;
        } else {
            l.from_pos = *ap;
        }
        let p = loss(&l);
        if p < best.0 {
            best = (p, *ap);
        }
    }
    best.1
}

impl Broker {
    /// One aired update of `origin` (the sender's own, or relayed): the sender's own is
    /// counted (new, or a resend of its newest round); judged on the sender's best link to an
    /// access point, it reaches the center at `due` if delivered.
    pub(super) fn air_update(
        &mut self,
        link: Link,
        origin: AgentId,
        u: ModelUpdate,
        due: Tick,
        tally: &mut Tally,
    ) {
        if origin == link.from {
            tally.fl.updates_sent += 1;
            tally.fl.bytes += link.bytes as u64;
            let newest = self.aired_rounds.entry(origin).or_insert(0);
            if u.round > *newest {
                *newest = u.round;
                tally.fl.made_by.push(origin);
            }
        }
        let Some((_, aps)) = &self.fusion else {
            return;
        };
        let aps = aps.clone();
        if self.judge_up(&aps, link, tally) {
            self.to_center.entry(due).or_default().push((origin, u));
        }
    }

    /// Judges `link` from a robot to the center on its best access point of `aps`, counting
    /// the verdict; whether the frame got through.
    pub(super) fn judge_up(&mut self, aps: &[Pos], link: Link, tally: &mut Tally) -> bool {
        let medium = &mut self.medium;
        let mut link = link;
        link.to_pos = best_ap(aps, &link, true, |l| medium.expected_loss(l));
        let verdict = medium.judge(&link);
        self.links.count(link.from, CENTER, verdict);
        match verdict {
            Ok(()) => tally.delivered += 1,
            Err(reason) => *tally.dropped.entry(reason).or_default() += 1,
        }
        verdict.is_ok()
    }

    /// The fusion center takes in the updates that reach it now and, when its schedule says
    /// so, sends a global model to every live agent, each over its best access point.
    pub(super) fn fuse(&mut self, start: &TickStart, due: Tick, tally: &mut Tally) {
        if self.vfl.is_some() {
            return self.fuse_vertical(start, due, tally);
        }
        let t = start.tick;
        let Some((fusion, _)) = &mut self.fusion else {
            return;
        };
        let superseded = fusion.superseded;
        while let Some(entry) = self.to_center.first_entry() {
            if *entry.key() > t {
                break;
            }
            for (from, u) in entry.remove() {
                tally.fl.updates_received += 1;
                if let Err(r) = fusion.receive(t.0, from, &u) {
                    match tally.fl.rejected.iter_mut().find(|(k, _)| *k == r) {
                        Some((_, n)) => *n += 1,
                        None => tally.fl.rejected.push((r, 1)),
                    }
                }
            }
        }
        tally.fl.superseded += (fusion.superseded - superseded) as u32;
        let rounds = fusion.history.len();
        let out = fusion.tick(t.0);
        let outstanding = self
            .aired_rounds
            .iter()
            .filter(|(a, r)| {
                a.0 >= self.byzantine && fusion.aggregated_rounds.get(a).is_none_or(|g| g < r)
            })
            .count() as u32;
        if outstanding != self.outstanding {
            self.outstanding = outstanding;
            tally.fl.outstanding = Some(outstanding);
        }
        let Some(out) = out else {
            return;
        };
        if fusion.history.len() > rounds {
            tally.fl.round = fusion.history.last().copied();
        }
        tally.fl.aggregated_from = out.aggregated_from;
        let global = codec::encode_frame(&RadioFrame {
            header: FrameHeader {
                sender: CENTER,
                tick: t,
                seq: out.global.round,
            },
            body: FrameBody::Global(out.global),
        });
        tally.sent += 1;
        tally.bytes += global.len() as u64;
        tally.fl.bytes += global.len() as u64;
        count_kind(&mut tally.fl.kinds, FrameKind::Global, global.len());
        let aps = self
            .fusion
            .as_ref()
            .map(|f| f.1.clone())
            .unwrap_or_default();
        self.send_down(start, &aps, &global, due, tally);
    }

    /// A frame of the center's to each live agent over its best access point of `aps`.
    pub(super) fn send_down(
        &mut self,
        start: &TickStart,
        aps: &[Pos],
        global: &[u8],
        due: Tick,
        tally: &mut Tally,
    ) {
        let shared = Delivered::new(CENTER, global);
        for (k, to) in start.live.iter().enumerate() {
            let mut link = Link {
                from: CENTER,
                from_pos: aps[0],
                to: *to,
                to_pos: start.poses[k],
                bytes: global.len(),
                tick: start.tick.0,
                nonce: 0,
            };
            let medium = &mut self.medium;
            link.from_pos = best_ap(aps, &link, false, |l| medium.expected_loss(l));
            let verdict = medium.judge(&link);
            self.links.count(CENTER, *to, verdict);
            match verdict {
                Ok(()) => {
                    tally.delivered += 1;
                    queue_delivery(&mut self.pending, due, *to, shared.clone());
                }
                Err(reason) => *tally.dropped.entry(reason).or_default() += 1,
            }
        }
    }
}

/// A frame only the fusion center may send: a global model, or vertical FL's gradients.
pub(super) fn only_center(body: &FrameBody) -> bool {
    matches!(
        body,
        FrameBody::Global(_)
            | FrameBody::Vertical(robowire_proto::vertical::VflFrame::Gradients(_))
    )
}

/// The kind a frame is counted as; an invalid one is malformed.
pub(super) fn kind_of(body: Option<&FrameBody>, valid: bool) -> FrameKind {
    match body {
        _ if !valid => FrameKind::Malformed,
        Some(FrameBody::Beacon(_) | FrameBody::Tracked(_) | FrameBody::Retracted(_)) => {
            FrameKind::Beacon
        }
        Some(FrameBody::Map(_)) => FrameKind::Map,
        Some(FrameBody::Update(_)) => FrameKind::Update,
        Some(FrameBody::Relay(_)) => FrameKind::Relay,
        Some(FrameBody::Gossip(_)) => FrameKind::Gossip,
        Some(FrameBody::Vertical(_)) => FrameKind::Vertical,
        _ => FrameKind::Malformed,
    }
}

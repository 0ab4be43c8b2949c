//! Aligning private references. Every agent's frame has its own origin (its start cell) and
//! all share one compass, so two frames differ by an offset: a cell `p` of agent B's frame is
//! `p + offset(B)` in mine.
//!
//! - **Rendezvous**: at tick t I see robot B on my neighbour cell q (my frame), and B's beacon
//!   of tick t says it stood at b (its frame): `offset(B) = q − b`, exactly.
//! - **Relayed**: B's beacon lists the offsets B knows; if B knows C at `o` (C's origin in B's
//!   frame), C's origin in mine is `o + offset(B)` — offsets compose transitively.
//! - **Mirrored**: B's beacon lists my origin in its frame at `o` (B found it, say by grid
//!   matching): B's origin in mine is `−o`.
//! - **Cleaning**: I proposed `o` for B from cleaning evidence alone
//!   ([`crate::comm::matching`]); B's beacon proposes `−o` for me from its own evidence. Two
//!   independent fits that agree: both take it. The second fit may also come from B's group:
//!   an agent C that knows B checks my proposal for B against its own evidence and proposes
//!   my offset in its frame; the two agree through C's offset of B (`Alignment::agreed`).

use robowire_proto::frame::Beacon;
use robowire_proto::geom::Pos;
use robowire_proto::ids::{AgentId, Tick};
use std::collections::{BTreeMap, VecDeque};

/// How an offset was found.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Method {
    /// Side by side, from the neighbour reading and the peer's beacon.
    Rendezvous,
    /// Composed from a peer's known offsets.
    Relayed,
    /// By matching a peer's map against one's own ([`crate::comm::matching`]).
    Matched,
    /// The peer's beacon lists my origin in its frame.
    Mirrored,
    /// Proposed by both from cleaning evidence, each from its own ([`crate::comm::matching`]).
    Cleaning,
    /// Told by the world (upper-bound experiments only).
    Oracle,
}

/// How many ticks of sightings are kept waiting for the matching beacon.
pub const SIGHTING_WINDOW: u64 = 32;

/// The offsets one agent knows.
#[derive(Clone, Debug, Default)]
pub struct Alignment {
    offsets: BTreeMap<AgentId, (Pos, Method)>,
    /// When each offset was found (the tick of the beacon or observation it came with).
    found_at: BTreeMap<AgentId, Tick>,
    sightings: VecDeque<(Tick, AgentId, Pos)>,
    /// Offsets found by cleaning evidence alone, waiting for the peer's mirror proposal.
    proposed: BTreeMap<AgentId, Pos>,
}

impl Method {
    /// The name used in logs and summaries.
    pub fn name(self) -> &'static str {
        match self {
            Method::Rendezvous => "rendezvous",
            Method::Relayed => "relayed",
            Method::Matched => "match",
            Method::Mirrored => "mirrored",
            Method::Cleaning => "cleaning",
            Method::Oracle => "oracle",
        }
    }
}

impl Alignment {
    /// Records that robot `who` stood on `cell` (my frame) at the start of tick `t`.
    pub fn saw(&mut self, t: Tick, who: AgentId, cell: Pos) {
        self.sightings.push_back((t, who, cell));
        while self
            .sightings
            .front()
            .is_some_and(|(s, _, _)| s.0 + SIGHTING_WINDOW < t.0)
        {
            self.sightings.pop_front();
        }
    }

    /// Takes in `from`'s beacon of tick `sent`; returns the agents whose offsets became known.
    pub fn heard(
        &mut self,
        me: AgentId,
        from: AgentId,
        sent: Tick,
        beacon: &Beacon,
    ) -> Vec<(AgentId, Method)> {
        let mut found = Vec::new();
        if !self.offsets.contains_key(&from) {
            if let Some((_, _, q)) = self
                .sightings
                .iter()
                .find(|(t, w, _)| *t == sent && *w == from)
            {
                self.offsets
                    .insert(from, (q.minus(beacon.pos), Method::Rendezvous));
                self.found_at.insert(from, sent);
                found.push((from, Method::Rendezvous));
            }
        }
        if !self.offsets.contains_key(&from) {
            let mine = |(a, o): &(AgentId, Pos)| (*a == me).then_some(Pos::new(-o.x, -o.y));
            if let Some(o) = beacon.offsets.iter().find_map(mine) {
                self.offsets.insert(from, (o, Method::Mirrored));
                self.found_at.insert(from, sent);
                found.push((from, Method::Mirrored));
            } else if let Some(o) = self.agreed(me, from, beacon) {
                self.offsets.insert(from, (o, Method::Cleaning));
                self.found_at.insert(from, sent);
                found.push((from, Method::Cleaning));
            }
        }
        if let Some((via, _)) = self.offsets.get(&from).copied() {
            for (c, o) in &beacon.offsets {
                if *c != me && !self.offsets.contains_key(c) {
                    self.offsets.insert(*c, (o.plus(via), Method::Relayed));
                    self.found_at.insert(*c, sent);
                    found.push((*c, Method::Relayed));
                }
            }
        }
        for (a, _) in &found {
            self.proposed.remove(a);
        }
        found
    }

    /// The offset of `from` (its origin in my frame) on which its beacon and my proposals
    /// agree, each side resting on its own cleaning evidence, if any:
    /// - I proposed `y` for `from`, and `from` proposes the origin of an agent X at `p` in its
    ///   frame, where I know X at `k` (`k` = 0 for X = me): my proposal puts X at `y + p`, so
    ///   the two agree when `y + p = k` (for X = me, `y = −p`: the two robots' mirror
    ///   proposals).
    /// - `from` proposes my origin at `x` in its frame, so its own origin is at `y = −x` in
    ///   mine, and lists X at `k` in its frame (X = `from` itself at 0): that puts X at
    ///   `k + y` in mine, so the two agree when my proposal for X is `k + y`.
    ///
    /// The second fit need not be the peer's own: an agent of its group, one that knows the
    /// agent proposed, may make it.
    fn agreed(&self, me: AgentId, from: AgentId, beacon: &Beacon) -> Option<Pos> {
        if let Some(y) = self.proposed.get(&from) {
            if self.implied_by(me, beacon).iter().any(|(o, _)| o == y) {
                return Some(*y);
            }
        }
        let x = beacon.proposals.iter().find(|(a, _)| *a == me)?.1;
        let y = Pos::new(-x.x, -x.y);
        let listed = std::iter::once((from, Pos::new(0, 0))).chain(beacon.offsets.iter().copied());
        listed
            .filter(|(c, _)| *c != me)
            .any(|(c, k)| self.proposed.get(&c) == Some(&k.plus(y)))
            .then_some(y)
    }

    /// Where the proposals in a peer's `beacon` put the peer's origin in my frame: a proposal
    /// of an agent X's origin at `p` in the peer's frame, where I know X at `k` (`k` = 0 for
    /// X = me), puts it at `k − p`. Each comes with whether it went through another agent (the
    /// peer's group) rather than me; the ones addressed to me come first.
    pub fn implied_by(&self, me: AgentId, beacon: &Beacon) -> Vec<(Pos, bool)> {
        let mut implied: Vec<(Pos, bool)> = beacon
            .proposals
            .iter()
            .filter_map(|(x, p)| {
                let k = if *x == me {
                    Pos::new(0, 0)
                } else {
                    self.offset(*x)?
                };
                Some((k.minus(*p), *x != me))
            })
            .collect();
        implied.sort_by_key(|(_, via_group)| *via_group);
        implied
    }

    /// Sets (or, with `None`, withdraws) this agent's proposal for `a`'s offset, found by
    /// cleaning evidence alone. Ignored once the offset is known.
    pub fn propose(&mut self, a: AgentId, offset: Option<Pos>) {
        match offset {
            Some(o) if !self.offsets.contains_key(&a) => {
                self.proposed.insert(a, o);
            }
            _ => {
                self.proposed.remove(&a);
            }
        }
    }

    /// This agent's proposal for `a`, if any.
    pub fn proposal(&self, a: AgentId) -> Option<Pos> {
        self.proposed.get(&a).copied()
    }

    /// The proposals, for my beacons.
    pub fn proposals(&self) -> Vec<(AgentId, Pos)> {
        self.proposed.iter().map(|(a, p)| (*a, *p)).collect()
    }

    /// Records the offset of `a` found by grid matching at tick `t`; false if already known.
    pub fn matched(&mut self, t: Tick, a: AgentId, offset: Pos) -> bool {
        if self.offsets.contains_key(&a) {
            return false;
        }
        self.proposed.remove(&a);
        self.offsets.insert(a, (offset, Method::Matched));
        self.found_at.insert(a, t);
        true
    }

    /// Takes the world's true offsets (`align = oracle`); returns how many were new.
    pub fn told(&mut self, t: Tick, offsets: &[(AgentId, Pos)]) -> Vec<(AgentId, Method)> {
        let mut new = Vec::new();
        for (a, p) in offsets {
            if self.offsets.insert(*a, (*p, Method::Oracle)).is_none() {
                self.found_at.insert(*a, t);
                new.push((*a, Method::Oracle));
            }
        }
        new
    }

    /// When the offset of `a` was found.
    pub fn found_at(&self, a: AgentId) -> Option<Tick> {
        self.found_at.get(&a).copied()
    }

    /// The origin of `a`'s frame in mine, if known.
    pub fn offset(&self, a: AgentId) -> Option<Pos> {
        self.offsets.get(&a).map(|(p, _)| *p)
    }

    /// How many peers' offsets are known.
    pub fn count(&self) -> usize {
        self.offsets.len()
    }

    /// Every known offset, for my beacons.
    pub fn known(&self) -> Vec<(AgentId, Pos)> {
        self.offsets.iter().map(|(a, (p, _))| (*a, *p)).collect()
    }

    /// Every known offset with how it was found.
    pub fn methods(&self) -> Vec<(AgentId, Pos, Method)> {
        self.offsets
            .iter()
            .map(|(a, (p, m))| (*a, *p, *m))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const A: AgentId = AgentId(0);
    const B: AgentId = AgentId(1);
    const C: AgentId = AgentId(2);

    fn beacon(pos: Pos, offsets: Vec<(AgentId, Pos)>) -> Beacon {
        Beacon {
            pos,
            goal: None,
            offsets,
            proposals: Vec::new(),
        }
    }

    #[test]
    fn rendezvous_gives_the_exact_offset() {
        // True starts: A at (10, 5), B at (4, 9). At tick 7 A stands at (3, 2) in its frame
        // (true (13, 7)) and sees B east of it, at A-frame (4, 2) = true (14, 7); B's beacon of
        // tick 7 says B is at (10, −2) in its frame (true (14, 7)). offset(B) = (4, 2) − (10, −2)
        // = (−6, 4) = B's start (4, 9) − A's start (10, 5).
        let mut sut = Alignment::default();
        sut.saw(Tick(7), B, Pos::new(4, 2));
        let found = sut.heard(A, B, Tick(7), &beacon(Pos::new(10, -2), vec![]));
        assert_eq!(found, vec![(B, Method::Rendezvous)]);
        assert_eq!(sut.offset(B), Some(Pos::new(-6, 4)));
        assert_eq!(sut.found_at(B), Some(Tick(7)));
    }

    #[test]
    fn a_beacon_of_another_tick_does_not_align() {
        let mut sut = Alignment::default();
        sut.saw(Tick(7), B, Pos::new(4, 2));
        assert!(sut
            .heard(A, B, Tick(8), &beacon(Pos::new(11, -2), vec![]))
            .is_empty());
        assert_eq!(sut.offset(B), None);
    }

    #[test]
    fn offsets_compose_transitively() {
        // A knows B at (−6, 4); B knows C at (2, 3) (C's origin in B's frame), so C's origin in
        // A's frame is (2, 3) + (−6, 4) = (−4, 7).
        let mut sut = Alignment::default();
        sut.saw(Tick(7), B, Pos::new(4, 2));
        sut.heard(A, B, Tick(7), &beacon(Pos::new(10, -2), vec![]));
        let found = sut.heard(
            A,
            B,
            Tick(9),
            &beacon(
                Pos::new(10, -1),
                vec![(C, Pos::new(2, 3)), (A, Pos::new(6, -4))],
            ),
        );
        assert_eq!(
            found,
            vec![(C, Method::Relayed)],
            "its own entry is skipped"
        );
        assert_eq!(sut.offset(C), Some(Pos::new(-4, 7)));
        assert_eq!(sut.offset(A), None);
    }

    #[test]
    fn a_peer_listing_my_origin_gives_its_offset() {
        // B's beacon says my (A's) origin is at (6, −4) in B's frame: B's origin is at
        // (−6, 4) in mine.
        let mut sut = Alignment::default();
        let found = sut.heard(
            A,
            B,
            Tick(3),
            &beacon(Pos::new(0, 0), vec![(A, Pos::new(6, -4))]),
        );
        assert_eq!(found, vec![(B, Method::Mirrored)]);
        assert_eq!(sut.offset(B), Some(Pos::new(-6, 4)));
    }

    #[test]
    fn proposals_are_taken_only_when_both_sides_agree() {
        let mut sut = Alignment::default();
        sut.propose(B, Some(Pos::new(-6, 4)));
        assert_eq!(sut.proposals(), vec![(B, Pos::new(-6, 4))]);
        let with = |p: Pos| Beacon {
            pos: Pos::new(0, 0),
            goal: None,
            offsets: vec![],
            proposals: vec![(A, p)],
        };
        // B proposes another offset for me: nothing is taken.
        assert!(sut.heard(A, B, Tick(4), &with(Pos::new(5, -4))).is_empty());
        assert_eq!(sut.offset(B), None);
        // B proposes the mirror of mine: both fits agree, it is taken and my proposal dropped.
        let found = sut.heard(A, B, Tick(5), &with(Pos::new(6, -4)));
        assert_eq!(found, vec![(B, Method::Cleaning)]);
        assert_eq!(sut.offset(B), Some(Pos::new(-6, 4)));
        assert!(sut.proposals().is_empty());
        // A withdrawn proposal is not taken.
        sut.propose(C, Some(Pos::new(1, 1)));
        sut.propose(C, None);
        let c = Beacon {
            proposals: vec![(A, Pos::new(-1, -1))],
            ..with(Pos::new(0, 0))
        };
        assert!(sut.heard(A, C, Tick(6), &c).is_empty());
    }

    /// A fourth agent, for the group tests (whose true origins are A at (3, 7), B at (10, 0)
    /// and C at (0, 0)).
    const D: AgentId = AgentId(3);

    #[test]
    fn a_peers_proposals_place_its_origin_here_directly_first() {
        // I am C at (0, 0) and know B at (10, 0). A's beacon proposes B at (7, −7), D (whom I
        // do not know) at (1, 1) and me at (−3, −7) in A's frame: A's origin is at
        // −(−3, −7) = (3, 7) by the proposal for me, and at (10, 0) − (7, −7) = (3, 7) through B.
        let mut sut = Alignment::default();
        sut.told(Tick(1), &[(B, Pos::new(10, 0))]);
        let from_a = Beacon {
            pos: Pos::new(0, 0),
            goal: None,
            offsets: vec![],
            proposals: vec![
                (B, Pos::new(7, -7)),
                (D, Pos::new(1, 1)),
                (C, Pos::new(-3, -7)),
            ],
        };
        assert_eq!(
            sut.implied_by(C, &from_a),
            vec![(Pos::new(3, 7), false), (Pos::new(3, 7), true)]
        );
    }

    #[test]
    fn an_agent_of_the_peers_group_can_confirm_a_proposal() {
        // I am C and know B's origin at k = (10, 0). A proposes B's origin in its frame at
        // p = (10, 0) − (3, 7) = (7, −7); my own evidence put A's origin at y = k − p = (3, 7)
        // in mine, and I proposed that. A's proposal and mine agree through B: I take A.
        let mut sut = Alignment::default();
        sut.told(Tick(1), &[(B, Pos::new(10, 0))]);
        sut.propose(A, Some(Pos::new(3, 7)));
        let from_a = |p: Pos| Beacon {
            pos: Pos::new(0, 0),
            goal: None,
            offsets: vec![],
            proposals: vec![(B, p)],
        };
        // A puts B one column off: the two fits disagree, nothing is taken.
        assert!(sut
            .heard(C, A, Tick(4), &from_a(Pos::new(8, -7)))
            .is_empty());
        assert_eq!(sut.offset(A), None);
        let found = sut.heard(C, A, Tick(5), &from_a(Pos::new(7, -7)));
        assert_eq!(found, vec![(A, Method::Cleaning)]);
        assert_eq!(sut.offset(A), Some(Pos::new(3, 7)));
        assert!(sut.proposals().is_empty());
    }

    #[test]
    fn a_proposal_confirmed_by_the_peers_group_places_the_whole_group() {
        // I am A and proposed B's origin at (7, −7) in my frame. C knows B at (10, 0) and,
        // from its own evidence, proposes my origin at (3, 7) in its frame: C's origin is at
        // (−3, −7) in mine, which puts B at (10, 0) + (−3, −7) = (7, −7), my proposal. I take
        // C, then B (relayed through C) and D (which C also knows, at (4, 4)).
        let from_c = |b_at: Pos| Beacon {
            pos: Pos::new(0, 0),
            goal: None,
            offsets: vec![(B, b_at), (D, Pos::new(4, 4))],
            proposals: vec![(A, Pos::new(3, 7))],
        };
        let mut sut = Alignment::default();
        sut.propose(B, Some(Pos::new(7, -7)));
        // C knows B elsewhere: the fits disagree.
        assert!(sut
            .heard(A, C, Tick(4), &from_c(Pos::new(11, 0)))
            .is_empty());
        let found = sut.heard(A, C, Tick(5), &from_c(Pos::new(10, 0)));
        assert_eq!(
            found,
            vec![
                (C, Method::Cleaning),
                (B, Method::Relayed),
                (D, Method::Relayed)
            ]
        );
        assert_eq!(sut.offset(C), Some(Pos::new(-3, -7)));
        assert_eq!(sut.offset(B), Some(Pos::new(7, -7)));
        assert_eq!(sut.offset(D), Some(Pos::new(1, -3)));
        assert!(
            sut.proposals().is_empty(),
            "B's proposal is dropped once B is known"
        );
    }
}

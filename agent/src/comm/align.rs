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
use std::collections::{BTreeMap, BTreeSet, VecDeque};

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
    /// Relayed offsets: the peer whose beacon they were composed from.
    via: BTreeMap<AgentId, AgentId>,
    /// Offsets taken back ([`Alignment::retract`]), never taken again but by rendezvous.
    refused: BTreeMap<AgentId, BTreeSet<Pos>>,
    /// Every offset taken back, oldest first.
    retracted: Vec<Retracted>,
}

/// An offset taken back.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Retracted {
    /// The peer it placed.
    pub peer: AgentId,
    /// The offset (the peer's origin in my frame).
    pub offset: Pos,
    /// How it had been found.
    pub method: Method,
    /// When it had been found.
    pub found: Tick,
    /// When it was taken back.
    pub at: Tick,
}

/// How many of the latest retractions each beacon tick repeats, so that a lost frame is not
/// the end of the news.
pub const RETRACTIONS_SENT: usize = robowire_proto::frame::MAX_RETRACTIONS;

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
            let mine = beacon.offsets.iter().find_map(mine);
            if let Some(o) = mine.filter(|o| !self.refuses(from, *o)) {
                self.offsets.insert(from, (o, Method::Mirrored));
                self.found_at.insert(from, sent);
                found.push((from, Method::Mirrored));
            } else if let Some(o) = self
                .agreed(me, from, beacon)
                .filter(|o| !self.refuses(from, *o))
            {
                self.offsets.insert(from, (o, Method::Cleaning));
                self.found_at.insert(from, sent);
                found.push((from, Method::Cleaning));
            }
        }
        if let Some((via, _)) = self.offsets.get(&from).copied() {
            for (c, o) in &beacon.offsets {
                if *c != me && !self.offsets.contains_key(c) && !self.refuses(*c, o.plus(via)) {
                    self.offsets.insert(*c, (o.plus(via), Method::Relayed));
                    self.via.insert(*c, from);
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
        if self.offsets.contains_key(&a) || self.refuses(a, offset) {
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

    /// `o` was taken back as `a`'s offset.
    pub fn refuses(&self, a: AgentId, o: Pos) -> bool {
        self.refused.get(&a).is_some_and(|r| r.contains(&o))
    }

    /// Takes back `a`'s offset at `now`, and every offset relayed through one taken back
    /// (they were composed from it); returns the peers whose offsets went, `a` first.
    pub fn retract(&mut self, a: AgentId, now: Tick) -> Vec<AgentId> {
        let mut gone = Vec::new();
        let mut todo = vec![a];
        while let Some(x) = todo.pop() {
            let Some((offset, method)) = self.offsets.remove(&x) else {
                continue;
            };
            let found = self.found_at.remove(&x).unwrap_or(now);
            self.via.remove(&x);
            self.refused.entry(x).or_default().insert(offset);
            self.retracted.push(Retracted {
                peer: x,
                offset,
                method,
                found,
                at: now,
            });
            gone.push(x);
            todo.extend(self.via.iter().filter(|(_, v)| **v == x).map(|(c, _)| *c));
        }
        gone
    }

    /// `from`'s beacon tick says it took back `list` (peers and offsets in its frame): a
    /// disagreement inside the group. An offset of mine that places the same peer where the
    /// one taken back did (composed through my offset of `from`; for my own origin taken back,
    /// `from`'s offset that mirrors it) goes too, however I found it — `from`'s contradiction
    /// refutes that placement — unless I found it exactly (rendezvous, oracle). Returns the
    /// peers whose offsets went.
    pub fn hear_retractions(
        &mut self,
        me: AgentId,
        from: AgentId,
        list: &[(AgentId, Pos)],
        now: Tick,
    ) -> Vec<AgentId> {
        let exact = |m: Method| matches!(m, Method::Rendezvous | Method::Oracle);
        let mut gone = Vec::new();
        for (x, o) in list {
            let Some((f, how)) = self.offsets.get(&from).copied() else {
                break;
            };
            let rests = if *x == me {
                !exact(how) && f == Pos::new(-o.x, -o.y)
            } else {
                self.offsets
                    .get(x)
                    .is_some_and(|(mine, m)| !exact(*m) && *mine == o.plus(f))
            };
            if rests {
                let who = if *x == me { from } else { *x };
                gone.extend(self.retract(who, now));
            }
        }
        gone
    }

    /// The latest retractions (at most [`RETRACTIONS_SENT`]), for my beacons' ticks.
    pub fn retractions(&self) -> Vec<(AgentId, Pos)> {
        let skip = self.retracted.len().saturating_sub(RETRACTIONS_SENT);
        self.retracted[skip..]
            .iter()
            .map(|r| (r.peer, r.offset))
            .collect()
    }

    /// Every offset taken back, oldest first.
    pub fn history(&self) -> &[Retracted] {
        &self.retracted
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
mod tests;

//! What a peer's cleaning says about a candidate offset, and the checks around a match: pure
//! functions of this agent's belief and the maps it has heard (the agent runs them in
//! `brain.rs`; `matching.rs` holds the search itself).
//!
//! - [`Evidence`] and [`evidence`]: refutations by time, support and unexplained found-clean
//!   cells.
//! - [`weigh_shared`]: one piece of evidence places one peer.
//! - [`group_agrees_with`]: a candidate also holds for the peer's aligned group.

use super::history::{own_span, DirtHistory};
use super::maps::PeerMap;
use super::matching::{score_at, BitGrid};
use crate::belief::Belief;
use robowire_proto::geom::Pos;
use robowire_proto::ids::AgentId;
use std::collections::{BTreeMap, BTreeSet};

/// What the facts beyond occupancy say about one offset (see [`super::matching`]'s module doc).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Evidence {
    /// Facts the offset cannot explain: a cell the peer had cleaned by tick t on a cell I
    /// read dirty at t or later. One refutes the offset.
    pub refutations: u32,
    /// Facts only a right offset explains: cells I found already clean (first reading clean,
    /// never stood on) on cells the peer had cleaned by then.
    pub support: u32,
    /// Facts a right offset leaves to a third robot: cells I found already clean on cells the
    /// peer knows but had not cleaned by then.
    pub unexplained: u32,
}

impl Evidence {
    /// The peer explains at least half of the found-clean cells it knows
    /// (`support ≥ unexplained`).
    pub fn explains_half(&self) -> bool {
        self.support >= self.unexplained
    }

    /// The peer explains at least two thirds of the found-clean cells it knows
    /// (`support ≥ 2 · unexplained`).
    pub fn explains_two_thirds(&self) -> bool {
        self.support >= 2 * self.unexplained
    }
}

/// What `map`'s cleaning says about offset `o` (see [`Evidence`]), against this agent's belief
/// and the dirt history of its aligned group (`history`, [`super::history`]): a cleaning of
/// the peer's that leaves one of my cells no tick for its dirt to have gone — read dirty at
/// or after the peer had it clean, scrubbed by the peer after I or my group knew it clean, or
/// scrubbed by both at different ticks — refutes the offset.
pub fn evidence(
    (belief, history): (&Belief, &DirtHistory),
    map: &PeerMap,
    found: &[(Pos, u64)],
    o: Pos,
) -> Evidence {
    let mut e = Evidence::default();
    for (p, t, scrubbed) in map.cleaned_scrubbed() {
        let q = p.plus(o);
        let span = history.span(q).and(own_span(belief, q, true));
        if !span.cleaned(t.0, scrubbed).holds() {
            e.refutations += 1;
        }
    }
    for (q, r) in found {
        let c = q.minus(o);
        if supports(map, c, *r) {
            e.support += 1;
        } else if map.scrubbed_at(c).is_some() {
            // I read it clean at r; the peer removed its dirt only after r.
            e.refutations += 1;
        } else if map.fact(c).is_some() {
            e.unexplained += 1;
        }
    }
    e
}

/// The found-clean cells of `found` that support offset `o` of `map`'s peer: cells the
/// peer had cleaned by the time this agent found them clean ([`evidence`]).
pub fn supporting(map: &PeerMap, found: &[(Pos, u64)], o: Pos) -> Vec<Pos> {
    found
        .iter()
        .filter(|(q, r)| supports(map, q.minus(o), *r))
        .map(|(q, _)| *q)
        .collect()
}

/// The peer had cleaned its cell `c` by tick `r`, when this agent found it clean.
pub fn supports(map: &PeerMap, c: Pos, r: u64) -> bool {
    map.cleaned_at(c).is_some_and(|t| t.0 <= r)
}

/// A proposal resting on the found-clean cells `support`, against `others` (each another
/// peer's proposal with its supporting cells): when one rests on the same cells (shared
/// cells at least half of the smaller support), one piece of evidence places two peers —
/// how two rooms alike, cleaned alike along their walls, fool matching by cleaning. The
/// one with at least twice the other's support stands; otherwise neither does. Returns
/// whether the proposal stands, and the others to withdraw.
pub fn weigh_shared(support: &[Pos], others: &[(AgentId, Vec<Pos>)]) -> (bool, Vec<AgentId>) {
    let mine: BTreeSet<Pos> = support.iter().copied().collect();
    let mut stands = true;
    let mut beaten = Vec::new();
    for (q, theirs) in others {
        let shared = theirs.iter().filter(|p| mine.contains(p)).count();
        if shared == 0 || 2 * shared < mine.len().min(theirs.len()) {
            continue;
        }
        if mine.len() >= 2 * theirs.len() {
            beaten.push(*q);
        } else if theirs.len() >= 2 * mine.len() {
            stands = false;
        } else {
            beaten.push(*q);
            stands = false;
        }
    }
    (stands, beaten)
}

/// Whether offset `o` of a peer that lists `listed` (its aligned agents' origins in its
/// frame) holds for them too: each offset it implies, composed as relaying would, must
/// equal the one this agent already knows (`known`), or else fit that agent's map as
/// heard (`maps`) with no conflict against `mine` and no refutation by time (`belief` and the
/// group's `history`). A wrong fit of one peer's map (two rooms alike) rarely carries its
/// whole group's maps along.
pub fn group_agrees_with(
    me: AgentId,
    listed: &[(AgentId, Pos)],
    o: Pos,
    known: impl Fn(AgentId) -> Option<Pos>,
    maps: &BTreeMap<AgentId, PeerMap>,
    (belief, history): (&Belief, &DirtHistory),
    mine: &BitGrid,
) -> bool {
    listed.iter().filter(|(c, _)| *c != me).all(|(c, via)| {
        let implied = via.plus(o);
        if let Some(k) = known(*c) {
            return k == implied;
        }
        maps.get(c).is_none_or(|map| {
            score_at(mine, &BitGrid::from_cells(&map.occupancy()), implied).conflicts == 0
                && evidence((belief, history), map, &[], implied).refutations == 0
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use robowire_proto::frame::{CellFact, MapDelta};
    use robowire_proto::ids::Tick;

    #[test]
    fn evidence_explains_half_or_two_thirds() {
        // 12 found-clean cells explained against 10 left to a third robot: 12 / 22 = 0.55,
        // more than half but less than two thirds; 20 against 10 is exactly two thirds.
        let e = |support, unexplained| Evidence {
            refutations: 0,
            support,
            unexplained,
        };
        assert!(e(12, 10).explains_half() && !e(12, 10).explains_two_thirds());
        assert!(e(20, 10).explains_two_thirds() && !e(19, 10).explains_two_thirds());
        assert!(!e(9, 10).explains_half());
        assert!(e(0, 0).explains_two_thirds(), "nothing to explain");
    }

    #[test]
    fn evidence_weighs_found_clean_cells_by_what_the_peer_knows_of_them() {
        // Offset o = (5, 0): the peer's cell p is my cell p + o. The peer cleaned its (-4, 0)
        // by tick 4, its (-3, 0) by tick 12 and its (0, 0) by tick 3, and knows (-2, 0) free.
        let o = Pos::new(5, 0);
        let mut map = PeerMap::default();
        let facts = vec![
            (Pos::new(-4, 0), CellFact::Cleaned(Tick(4))),
            (Pos::new(-3, 0), CellFact::Cleaned(Tick(12))),
            (Pos::new(0, 0), CellFact::Cleaned(Tick(3))),
            (Pos::new(-2, 0), CellFact::Free),
        ];
        map.apply(
            &MapDelta {
                seq: 0,
                cells: facts,
                keyframe: None,
            },
            Tick(12),
        );
        // I found (1, 0), (2, 0), (3, 0) and (9, 9) clean at tick 10.
        let found = [
            (Pos::new(1, 0), 10),
            (Pos::new(2, 0), 10),
            (Pos::new(3, 0), 10),
            (Pos::new(9, 9), 10),
        ];
        let mut belief = Belief::new(0.0);
        let e = evidence((&belief, &DirtHistory::default()), &map, &found, o);
        // (1, 0): cleaned by 4 ≤ 10, support. (2, 0): cleaned only at 12, after I found it
        // clean, and (3, 0): known free, never cleaned: both unexplained. (9, 9): the peer
        // knows nothing there, so it says nothing.
        assert_eq!((e.refutations, e.support, e.unexplained), (0, 1, 2));
        assert!(!e.explains_half());
        // I read (5, 0) dirty at tick 6 — after the peer had cleaned it (tick 3): refuted.
        let mut obs = crate::policy::test_observation();
        obs.tick = Tick(6);
        obs.here_dirty = true;
        belief.observe(Pos::new(5, 0), &obs);
        assert_eq!(
            evidence((&belief, &DirtHistory::default()), &map, &found, o).refutations,
            1
        );
    }

    #[test]
    fn a_peers_scrub_refutes_an_offset_that_dates_my_cells_dirt_otherwise() {
        // Offset o = (10, 0). The peer scrubbed its (0, 0) at tick 20 (dirty at 19, clean at
        // 20), walked over its (1, 0) already clean (clean from 30), and scrubbed its (2, 0)
        // at 40 and its (3, 0) at 8.
        let o = Pos::new(10, 0);
        let mut map = PeerMap::default();
        let facts = vec![
            (Pos::new(0, 0), CellFact::Scrubbed(Tick(20))),
            (Pos::new(1, 0), CellFact::Cleaned(Tick(30))),
            (Pos::new(2, 0), CellFact::Scrubbed(Tick(40))),
            (Pos::new(3, 0), CellFact::Scrubbed(Tick(8))),
        ];
        map.apply(
            &MapDelta {
                seq: 0,
                cells: facts,
                keyframe: None,
            },
            Tick(40),
        );
        // My group: a peer scrubbed my (10, 0) at 12, another walked over my (11, 0) at 24
        // (clean from 25).
        let mut history = DirtHistory::default();
        history.add(Pos::new(10, 0), 12, true);
        history.add(Pos::new(11, 0), 25, false);
        // I scrubbed my (13, 0) at tick 5 (clean from 6) and found my (12, 0) clean at 35.
        let mut belief = Belief::new(0.0);
        let mut obs = crate::policy::test_observation();
        obs.tick = Tick(5);
        belief.observe(Pos::new(13, 0), &obs);
        belief.mark_cleaned(Pos::new(13, 0), true);
        let found = [(Pos::new(12, 0), 35)];
        let e = evidence((&belief, &history), &map, &found, o);
        // (10, 0): scrubbed at 12 and at 20, f* = 12 = 20 cannot be. (11, 0): clean by 25,
        // clean from 30: holds. (12, 0): clean at 35, dirty until 39 by the peer's scrub.
        // (13, 0): scrubbed at 6 and at 8. Three refutations, and no support: the peer
        // cleaned (2, 0) only after I found it clean.
        assert_eq!((e.refutations, e.support, e.unexplained), (3, 0, 0));
        // Under (20, 0) none of it meets my facts.
        let e = evidence((&belief, &history), &map, &found, Pos::new(20, 0));
        assert_eq!((e.refutations, e.support, e.unexplained), (0, 0, 0));
        // A plain cleaning says only "clean from": the peer's walk over (1, 0) at 30 under
        // (9, 0) lands on my (10, 0), whose dirt went at 12: it holds.
        let walk = [(Pos::new(1, 0), CellFact::Cleaned(Tick(30)))];
        let mut only_walk = PeerMap::default();
        only_walk.apply(
            &MapDelta {
                seq: 0,
                cells: walk.to_vec(),
                keyframe: None,
            },
            Tick(30),
        );
        let e = evidence((&belief, &history), &only_walk, &[], Pos::new(9, 0));
        assert_eq!(e.refutations, 0);
    }

    #[test]
    fn a_candidate_must_hold_for_the_peers_group() {
        // I (agent 0) know a hallway y = 0, x = 0..=9, with walls at y = -1 and y = 1, and I
        // know agent 3's origin at (20, 0). Candidate: peer 1's origin at o = (4, 0). Peer 1
        // lists agent 2 at (1, 0) and agent 3 at (16, 0) (origins in its frame), so o implies
        // agent 2 at (5, 0) and agent 3 at (20, 0): the latter agrees with what I know.
        let me = AgentId(0);
        let mut belief = Belief::new(0.0);
        for x in 0..=9 {
            belief.read(Pos::new(x, 0), true);
            belief.mark_obstacle(Pos::new(x, -1));
            belief.mark_obstacle(Pos::new(x, 1));
        }
        let mine = BitGrid::from_cells(&belief.occupancy());
        let known = |c: AgentId| (c == AgentId(3)).then_some(Pos::new(20, 0));
        let listed = [(AgentId(2), Pos::new(1, 0)), (AgentId(3), Pos::new(16, 0))];
        let o = Pos::new(4, 0);
        let mut maps = BTreeMap::new();
        // No map of agent 2 heard: nothing to check it against.
        let agrees = |maps: &BTreeMap<AgentId, PeerMap>, listed: &[(AgentId, Pos)]| {
            group_agrees_with(
                me,
                listed,
                o,
                known,
                maps,
                (&belief, &DirtHistory::default()),
                &mine,
            )
        };
        assert!(agrees(&maps, &listed));
        // Agent 2 knows its (0, 0)..(2, 0) free: at (5, 0) they fall on my free hallway.
        let delta = |cells: Vec<(Pos, CellFact)>| MapDelta {
            seq: 0,
            cells,
            keyframe: None,
        };
        let mut two = PeerMap::default();
        two.apply(
            &delta((0..=2).map(|x| (Pos::new(x, 0), CellFact::Free)).collect()),
            Tick(1),
        );
        maps.insert(AgentId(2), two.clone());
        assert!(agrees(&maps, &listed));
        // A free cell at its (1, -1) lands on my wall (6, -1): a conflict refuses the candidate.
        two.apply(&delta(vec![(Pos::new(1, -1), CellFact::Free)]), Tick(2));
        maps.insert(AgentId(2), two);
        assert!(!agrees(&maps, &listed));
        // A listed offset that contradicts one I know refuses it, maps or not.
        let contradicting = [(AgentId(3), Pos::new(15, 0))];
        assert!(!agrees(&BTreeMap::new(), &contradicting));
        // Its own entry for me is not a group member.
        assert!(agrees(&BTreeMap::new(), &[(me, Pos::new(-4, 0))]));
    }

    #[test]
    fn one_piece_of_evidence_places_one_peer() {
        let cells = |xs: std::ops::Range<i32>| -> Vec<Pos> { xs.map(|x| Pos::new(x, 0)).collect() };
        let a = AgentId(1);
        // My proposal rests on 10 cells, x = 0..10. Peer 1's on 8 cells, x = 4..12, 6 of them
        // shared: 2 · 6 = 12 ≥ min(10, 8) = 8, and neither has twice the other's support
        // (10 < 16, 8 < 20): both are withdrawn.
        let mine = cells(0..10);
        assert_eq!(weigh_shared(&mine, &[(a, cells(4..12))]), (false, vec![a]));
        // 5 cells, all shared: 10 ≥ 2 · 5, mine stands and peer 1's is withdrawn.
        assert_eq!(weigh_shared(&mine, &[(a, cells(0..5))]), (true, vec![a]));
        // 30 cells of which 10 shared: 30 ≥ 2 · 10, theirs stands and mine is not made.
        assert_eq!(weigh_shared(&mine, &[(a, cells(-20..10))]), (false, vec![]));
        // 2 shared of 30: 2 · 2 = 4 < min(10, 30) = 10, other evidence: both stand.
        assert_eq!(weigh_shared(&mine, &[(a, cells(8..38))]), (true, vec![]));
    }
}

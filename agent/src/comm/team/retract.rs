//! Taking offsets back: a peer's facts that contradict this agent's own sensing
//! ([`Team::merge_into`]) or a peer's retraction heard in its beacon tick retract an offset,
//! every offset composed from it, and the facts they brought.

use super::Team;
use crate::belief::Belief;
use crate::brain::AgentStats;
use robowire_proto::geom::Pos;
use robowire_proto::ids::{AgentId, Tick};

impl Team {
    /// `from` took back `list` (its beacon tick's retractions): takes back what rests on
    /// them here ([`crate::comm::align::Alignment::hear_retractions`]) with its merged facts.
    pub fn hear_retractions(
        &mut self,
        from: AgentId,
        list: &[(AgentId, Pos)],
        now: Tick,
        belief: &mut Belief,
        stats: &mut AgentStats,
    ) {
        let gone = self.align.hear_retractions(self.me, from, list, now);
        self.forget(&gone, now, belief, stats);
    }

    /// The offsets of `gone` were just taken back: their peers' merged facts leave the map
    /// (the other peers' maps are merged again in full, as some of their facts may have met
    /// a cell taken back), and they may be matched again, never at the same offsets.
    pub(super) fn forget(
        &mut self,
        gone: &[AgentId],
        now: Tick,
        belief: &mut Belief,
        stats: &mut AgentStats,
    ) {
        for peer in gone {
            let cells = belief.forget_from(*peer);
            stats.offsets_retracted += 1;
            self.tried.remove(peer);
            let r = self.align.history().iter().rev().find(|r| r.peer == *peer);
            if let Some(r) = r {
                tracing::info!(
                    agent = self.me.0,
                    peer = peer.0,
                    x = r.offset.x,
                    y = r.offset.y,
                    found = r.found.0,
                    cells,
                    tick = now.0,
                    "offset_retracted"
                );
            }
        }
        if !gone.is_empty() {
            // Merged again in full, the remaining peers' facts fill the history again.
            self.merged.clear();
            self.history.clear();
        }
    }

    /// The retractions this agent's beacon ticks repeat (none: no frame).
    pub fn retractions(&self) -> Vec<(AgentId, Pos)> {
        self.align.retractions()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::belief::Known;
    use robowire_proto::frame::{Beacon, CellFact, MapDelta};

    const A: AgentId = AgentId(0);
    const B: AgentId = AgentId(1);
    const C: AgentId = AgentId(2);
    const D: AgentId = AgentId(3);

    fn delta(cells: Vec<(Pos, CellFact)>) -> MapDelta {
        MapDelta {
            seq: 0,
            cells,
            keyframe: None,
        }
    }

    fn beacon(offsets: Vec<(AgentId, Pos)>) -> Beacon {
        Beacon {
            pos: Pos::new(0, 0),
            goal: None,
            offsets,
            proposals: Vec::new(),
        }
    }

    /// A sensed a corridor: row y = 0 free for x = 0..=5, walls along y = −1. It holds a
    /// wrong offset of B, (0, 1) (the truth is (0, 0): B's map is A's corridor), and C at
    /// (3, 4) relayed through B; B's map and C's map have arrived.
    fn wrong_offset_with_a_relay() -> (Team, Belief) {
        let mut b = Belief::new(0.0);
        for x in 0..=5 {
            b.read(Pos::new(x, 0), false);
            b.mark_obstacle(Pos::new(x, -1));
        }
        let mut team = Team::new(A);
        assert!(team.align.matched(Tick(2), B, Pos::new(0, 1)));
        let mut stats = AgentStats::default();
        team.hear_beacon(
            B,
            Tick(3),
            &beacon(vec![(C, Pos::new(3, 3))]),
            Tick(3),
            true,
            &mut stats,
        );
        assert_eq!(team.align.offset(C), Some(Pos::new(3, 4)));
        let corridor = (0..=5).flat_map(|x| {
            [
                (Pos::new(x, 0), CellFact::Free),
                (Pos::new(x, -1), CellFact::Obstacle),
            ]
        });
        team.hear_map(B, &delta(corridor.collect()), Tick(3));
        let c_facts = vec![
            (Pos::new(0, 0), CellFact::Free),
            (Pos::new(1, 0), CellFact::Obstacle),
        ];
        team.hear_map(C, &delta(c_facts), Tick(3));
        (team, b)
    }

    #[test]
    fn a_hand_built_wrong_offset_is_retracted_with_its_relayed_offsets_and_merged_facts() {
        let (mut team, mut b) = wrong_offset_with_a_relay();
        let mut stats = AgentStats::default();
        team.merge_into(&mut b, Tick(4), &mut stats);
        // B's walls land on A's corridor, sensed free: 6 contradictions.
        assert_eq!(stats.facts_conflicting, 6);
        assert_eq!(team.align.offset(B), None);
        assert_eq!(team.align.offset(C), None, "composed from B's");
        assert_eq!(stats.offsets_retracted, 2);
        // What B and C brought is gone: B's free row at y = 1, C's cells at (3, 4), (4, 4).
        for p in [
            Pos::new(0, 1),
            Pos::new(5, 1),
            Pos::new(3, 4),
            Pos::new(4, 4),
        ] {
            assert_eq!(b.known(p), Known::Unknown, "{p:?}");
        }
        // A's own corridor is untouched.
        assert!((0..=5).all(|x| b.is_free(Pos::new(x, 0)) && b.source(Pos::new(x, 0)).is_none()));
        assert_eq!(b.known_cells(), 12, "the corridor and its walls");
        let mut sent = team.retractions();
        sent.sort();
        assert_eq!(sent, vec![(B, Pos::new(0, 1)), (C, Pos::new(3, 4))]);
        // The same wrong fit is not taken again; merging again finds nothing more.
        assert!(!team.align.matched(Tick(20), B, Pos::new(0, 1)));
        team.merge_into(&mut b, Tick(21), &mut stats);
        assert_eq!(stats.offsets_retracted, 2);
    }

    #[test]
    fn own_sensing_against_a_merged_wall_retracts_the_offset() {
        let mut b = Belief::new(0.0);
        let mut team = Team::new(A);
        assert!(team.align.matched(Tick(2), B, Pos::new(0, 0)));
        team.hear_map(
            B,
            &delta(vec![(Pos::new(0, 2), CellFact::Obstacle)]),
            Tick(2),
        );
        let mut stats = AgentStats::default();
        team.merge_into(&mut b, Tick(3), &mut stats);
        assert_eq!(
            b.known(Pos::new(0, 2)),
            Known::Obstacle,
            "taken: nothing against it yet"
        );
        assert_eq!(stats.offsets_retracted, 0);
        b.read(Pos::new(0, 2), false); // A finds the cell free
        team.merge_into(&mut b, Tick(4), &mut stats);
        assert_eq!(team.align.offset(B), None);
        assert_eq!(stats.offsets_retracted, 1);
        assert!(b.is_free(Pos::new(0, 2)), "A's own reading stays");
    }

    #[test]
    fn a_peers_scrub_that_my_own_cleaning_dates_otherwise_retracts_the_offset() {
        // A scrubbed its (0, 0) at tick 4 (clean from 5). B, aligned at (0, 0), says it
        // scrubbed its (0, 0) at 9: dirty at 8, when A had it clean. A cell loses its dirt
        // once, so B's offset is wrong (or B is).
        let mut b = Belief::new(0.0);
        let mut obs = crate::policy::test_observation();
        obs.tick = Tick(4);
        b.observe(Pos::new(0, 0), &obs);
        b.mark_cleaned(Pos::new(0, 0), true);
        let mut team = Team::new(A);
        assert!(team.align.matched(Tick(6), B, Pos::new(0, 0)));
        let mut stats = AgentStats::default();
        // B's walk over its (0, 0) at 9 (clean from 10) agrees with A's scrub at 5.
        let walk = vec![(Pos::new(0, 0), CellFact::Cleaned(Tick(10)))];
        team.hear_map(B, &delta(walk), Tick(10));
        team.merge_into(&mut b, Tick(10), &mut stats);
        assert_eq!(stats.offsets_retracted, 0);
        assert_eq!(team.history.span(Pos::new(0, 0)).hi, 10);
        let scrub = vec![(Pos::new(0, 0), CellFact::Scrubbed(Tick(9)))];
        team.hear_map(B, &delta(scrub), Tick(10));
        team.merge_into(&mut b, Tick(11), &mut stats);
        assert_eq!(team.align.offset(B), None);
        assert_eq!(stats.offsets_retracted, 1);
        assert!(team.history.is_empty(), "B's dirt history left with it");
    }

    #[test]
    fn facts_merged_before_a_restart_go_on_a_contradiction_without_an_offset_held() {
        // The belief came back from a checkpoint with B's facts; the offsets did not.
        let mut b = Belief::new(0.0);
        b.merge_obstacle(Pos::new(0, 2), B);
        b.merge_free(Pos::new(0, 3), B);
        let mut team = Team::new(A);
        b.read(Pos::new(0, 2), false);
        let mut stats = AgentStats::default();
        team.merge_into(&mut b, Tick(4), &mut stats);
        assert_eq!(
            b.known(Pos::new(0, 3)),
            Known::Unknown,
            "B's other fact went too"
        );
        assert!(b.is_free(Pos::new(0, 2)));
        assert_eq!(stats.offsets_retracted, 0, "no offset was held");
    }

    #[test]
    fn a_retraction_heard_in_a_beacon_tick_takes_what_rests_on_it_elsewhere() {
        let (mut team, mut b) = wrong_offset_with_a_relay();
        let mut stats = AgentStats::default();
        team.merge_into(&mut b, Tick(4), &mut stats);
        // D knows A at (10, 0) and took B and C relayed from A's beacon before A found out.
        let mut d = Team::new(D);
        let mut db = Belief::new(0.0);
        assert!(d.align.matched(Tick(1), A, Pos::new(10, 0)));
        let listed = vec![(B, Pos::new(0, 1)), (C, Pos::new(3, 4))];
        d.hear_beacon(A, Tick(3), &beacon(listed), Tick(3), true, &mut stats);
        d.hear_map(C, &delta(vec![(Pos::new(0, 0), CellFact::Free)]), Tick(3));
        let mut dstats = AgentStats::default();
        d.merge_into(&mut db, Tick(4), &mut dstats);
        assert_eq!(db.source(Pos::new(13, 4)), Some(C));
        d.hear_retractions(A, &team.retractions(), Tick(5), &mut db, &mut dstats);
        assert_eq!(dstats.offsets_retracted, 2);
        assert_eq!(
            d.align.offset(A),
            Some(Pos::new(10, 0)),
            "A itself is right"
        );
        assert_eq!(d.align.offset(B), None);
        assert_eq!(d.align.offset(C), None);
        assert_eq!(
            db.known(Pos::new(13, 4)),
            Known::Unknown,
            "C's fact left with it"
        );
    }
}

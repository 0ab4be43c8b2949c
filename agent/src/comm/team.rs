//! What one agent knows of its peers and how it coordinates with them: their last beacons,
//! their maps as received, the offsets between frames ([`Alignment`]), grid matching and the
//! checks of peers' proposals, and merging aligned peers' facts into the agent's own map. Pure:
//! values in, values out, the agent's belief and counters passed in.

use crate::belief::provenance::Merged;
use crate::belief::Belief;
use crate::brain::{AgentStats, PeerSeen};
use crate::comm::align::{Alignment, Method};
use crate::comm::evidence;
use crate::comm::history::{own_span, DirtHistory};
use crate::comm::maps::PeerMap;
use crate::comm::matching::{
    find_offset_remembering, score_at, BitGrid, Match, MatchParams, Memory, Refuted,
};
use crate::comm::predict::PeerModel;
use crate::comm::repeats::{unrefuted_rival_remembering, RepeatMemo};
use crate::comm::silence::Reception;
use crate::policy;
use robowire_proto::frame::{Beacon, CellFact, MapDelta};
use robowire_proto::geom::{Action, Pos};
use robowire_proto::ids::{AgentId, Tick};
use robowire_proto::scenario::PeerSilence;
use robowire_proto::world_to_agent::Observation;
use std::collections::{BTreeMap, BTreeSet};

mod retract;

/// Fewest ticks between two grid matches against one peer.
pub const MATCH_EVERY: u64 = 10;

/// A peer's proposal of this agent's offset (by cleaning evidence) is confirmed when this
/// agent's own evidence supports it with at least this many found-clean cells the peer had
/// cleaned by then (and nothing refutes it): checks of wrong offsets had no support at all on
/// the checking side, so 4 leaves a margin (`docs/tuning.md`).
pub const CHECK_SUPPORT: u32 = 4;

/// A match is tried again once this many more cells were found already clean.
pub const FOUND_CLEAN_RETRY: usize = 8;

/// Most unaligned peers whose matching memory is kept (`remember`): each holds a
/// bound per shift of the peer's grid (two bytes each: 180 kB for a 160 × 140 map).
pub const REMEMBERED_PEERS: usize = 8;

/// The matching memory of `peer` in `remembered`, used at `now`: made afresh if there was
/// none, after forgetting aligned peers and, past [`REMEMBERED_PEERS`], the least recently
/// used.
fn remember<'a>(
    remembered: &'a mut BTreeMap<AgentId, (Tick, Refuted, RepeatMemo)>,
    align: &Alignment,
    now: Tick,
    peer: AgentId,
) -> (&'a mut Refuted, &'a mut RepeatMemo) {
    remembered.retain(|a, _| align.offset(*a).is_none());
    if !remembered.contains_key(&peer) && remembered.len() >= REMEMBERED_PEERS {
        let oldest = remembered
            .iter()
            .min_by_key(|(a, m)| (m.0, **a))
            .map(|(a, _)| *a);
        oldest.map(|a| remembered.remove(&a));
    }
    let m = remembered.entry(peer).or_default();
    m.0 = now;
    (&mut m.1, &mut m.2)
}

/// What both maps held at the last grid match tried against a peer.
#[derive(Clone, Copy, Debug)]
struct Tried {
    tick: Tick,
    theirs: usize,
    mine: usize,
    found: usize,
}

/// One agent's knowledge of its peers.
#[derive(Debug)]
pub struct Team {
    me: AgentId,
    peers: BTreeMap<AgentId, PeerSeen>,
    align: Alignment,
    peer_maps: BTreeMap<AgentId, PeerMap>,
    merged: BTreeSet<AgentId>,
    /// Per unaligned peer: the tick of the last grid match tried and what both maps held then.
    tried: BTreeMap<AgentId, Tried>,
    /// Per peer: how often its beacons got through ([`Reception`]).
    reception: BTreeMap<AgentId, Reception>,
    /// What grid matching remembers of this agent's grid's self-search.
    my_repeats: RepeatMemo,
    /// For at most [`REMEMBERED_PEERS`] unaligned peers (the last matched): the tick it was
    /// last used, the offsets refuted, and the peer's grid's self-search.
    remembered: BTreeMap<AgentId, (Tick, Refuted, RepeatMemo)>,
    /// Unaligned peers' proposals (the peer and the offset they imply for it here) checked
    /// against this agent's evidence in the last [`MATCH_EVERY`] ticks, and when.
    checked: BTreeMap<(AgentId, Pos), Tick>,
    /// `predict`: how peers move, learned from their beacons (RL-DT).
    moves: PeerModel,
    /// When the dirt went from the cells the aligned peers cleaned, in this agent's frame
    /// (filled as their facts are merged, emptied with them when an offset is taken back).
    history: DirtHistory,
}

impl Team {
    /// Agent `me`, knowing no peer yet.
    pub fn new(me: AgentId) -> Team {
        Team {
            me,
            peers: BTreeMap::new(),
            align: Alignment::default(),
            peer_maps: BTreeMap::new(),
            merged: BTreeSet::new(),
            tried: BTreeMap::new(),
            my_repeats: RepeatMemo::new(),
            reception: BTreeMap::new(),
            remembered: BTreeMap::new(),
            checked: BTreeMap::new(),
            moves: PeerModel::default(),
            history: DirtHistory::default(),
        }
    }

    /// The last beacon heard from each peer.
    pub fn peers(&self) -> &BTreeMap<AgentId, PeerSeen> {
        &self.peers
    }

    /// What it knows of other agents' frames.
    pub fn alignment(&self) -> &Alignment {
        &self.align
    }

    /// What the agent senses of its peers this tick: offsets told by the oracle, and robots
    /// seen next to it (rendezvous, matched with their beacons as they arrive).
    pub fn sense(&mut self, obs: &Observation, pos: Pos, stats: &mut AgentStats) {
        if !obs.oracle.is_empty() {
            for (peer, how) in self.align.told(obs.tick, &obs.oracle) {
                self.log_found(peer, how, obs.tick, stats);
            }
        }
        for (k, a) in Action::MOVES.into_iter().enumerate() {
            if let Some(who) = obs.neighbours[k].robot {
                self.align.saw(obs.tick, who, pos.step(a));
            }
        }
    }

    /// A map frame from `from`, sent at `sent`; returns the frames missed before it.
    pub fn hear_map(&mut self, from: AgentId, m: &MapDelta, sent: Tick) -> u64 {
        self.peer_maps.entry(from).or_default().apply(m, sent)
    }

    /// A beacon from `from`, sent at `sent`, heard at `now`. With `share` off nothing is kept:
    /// without sharing no offset is ever known, and a beacon only tells where a peer is in
    /// its own frame, which nothing in this agent's could use (its place, goal and reception
    /// history count only for aligned peers).
    pub fn hear_beacon(
        &mut self,
        from: AgentId,
        sent: Tick,
        beacon: &Beacon,
        now: Tick,
        share: bool,
        stats: &mut AgentStats,
    ) {
        if !share {
            return;
        }
        for (peer, how) in self.align.heard(self.me, from, sent, beacon) {
            let at = self.align.found_at(peer).unwrap_or(now);
            self.log_found(peer, how, at, stats);
        }
        self.reception
            .entry(from)
            .and_modify(|r| r.heard(sent.0))
            .or_insert_with(|| Reception::first(sent.0));
        let moves = None;
        self.peers.insert(
            from,
            PeerSeen {
                tick: sent,
                beacon: beacon.clone(),
                moves,
            },
        );
    }

    /// `predict`: the heading and last move `from` told in its beacon sent at `sent`.
    pub fn hear_moves(&mut self, from: AgentId, sent: Tick, moves: (Action, Action)) {
        if let Some(seen) = self.peers.get_mut(&from).filter(|s| s.tick == sent) {
            seen.moves = Some(moves);
        }
    }

    /// The beacon this agent sends: where it is and goes, the offsets it knows and proposes.
    pub fn beacon(&self, pos: Pos, goal: Option<Pos>) -> Beacon {
        Beacon {
            pos,
            goal,
            offsets: self.align.known(),
            proposals: self.align.proposals(),
        }
    }

    /// Counts and logs (`offset_found`, structured fields) an offset just found.
    pub fn log_found(&self, peer: AgentId, how: Method, tick: Tick, stats: &mut AgentStats) {
        match how {
            Method::Rendezvous => stats.offsets_rendezvous += 1,
            Method::Relayed => stats.offsets_relayed += 1,
            Method::Matched => stats.offsets_matched += 1,
            Method::Mirrored => stats.offsets_mirrored += 1,
            Method::Cleaning => stats.offsets_cleaning += 1,
            Method::Oracle => {}
        }
        if let Some(o) = self.align.offset(peer) {
            tracing::info!(
                agent = self.me.0,
                peer = peer.0,
                x = o.x,
                y = o.y,
                method = how.name(),
                tick = tick.0,
                "offset_found"
            );
        }
    }

    /// `predict`: learns from the newest beacon of every aligned peer (in this agent's frame)
    /// how peers move.
    pub fn learn_moves(&mut self, belief: &Belief) {
        let cell = |p: Pos| belief.known(p);
        for (a, seen) in &self.peers {
            if let Some(off) = self.align.offset(*a) {
                let b = &seen.beacon;
                let heard = (seen.tick, b.pos.plus(off), b.goal.map(|g| g.plus(off)));
                self.moves.observe(*a, heard, seen.moves, &cell);
            }
        }
    }

    /// `predict`: where aligned peer `a` is predicted now (its place heard last tick, or rolled
    /// forward over its silence) and its goal, in this agent's frame.
    fn predicted(&self, a: AgentId, now: Tick, belief: &Belief) -> Option<(Pos, Option<Pos>)> {
        self.align.offset(a)?;
        self.moves.predict(a, now, &|p: Pos| belief.known(p))
    }

    /// This tick's goal claims (`claims`) and peer cells (`peer_positions`);
    /// with `predict`, every silent peer's roll forward is worked out once for both.
    pub fn claims_and_positions(
        &self,
        now: Tick,
        silence: PeerSilence,
        belief: &Belief,
    ) -> (Vec<policy::Claim>, Vec<Pos>) {
        let predicted: BTreeMap<AgentId, Pos> = if silence == PeerSilence::Predict {
            (self.peers.keys())
                .filter_map(|a| Some((*a, self.predicted(*a, now, belief)?.0)))
                .collect()
        } else {
            BTreeMap::new()
        };
        (
            self.claims(now, silence, &predicted),
            self.peer_positions(now, silence, &predicted),
        )
    }

    /// Aligned peers' goals from beacons of the last few ticks, in this agent's frame; with
    /// `predict`, for as long as a silent peer's place is predicted (`predicted`), from there.
    fn claims(
        &self,
        now: Tick,
        silence: PeerSilence,
        predicted: &BTreeMap<AgentId, Pos>,
    ) -> Vec<policy::Claim> {
        self.peers
            .iter()
            .filter_map(|(a, seen)| {
                let off = self.align.offset(*a)?;
                let heard = (seen.tick.0 + 4 >= now.0).then(|| seen.beacon.pos.plus(off));
                let at = match silence {
                    PeerSilence::Predict => predicted.get(a).copied().or(heard),
                    _ => heard,
                }?;
                let goal = seen.beacon.goal?.plus(off);
                Some(policy::Claim {
                    goal,
                    holder: *a,
                    holder_dist: at.manhattan(goal),
                })
            })
            .collect()
    }

    /// Aligned peers' cells in this agent's frame, from beacons sent last tick. A peer silent
    /// since counts with `drop` no more: on a lossy channel a robot that yields cells to where
    /// a peer was a few ticks ago leaves them to nobody. With `diagnose` its last place counts
    /// while the peer is more likely alive than stopped ([`Reception::presumed_alive`]); with
    /// `predict` its predicted place (`predicted`) counts while the prediction holds
    /// ([`PeerModel::predict`]).
    fn peer_positions(
        &self,
        now: Tick,
        silence: PeerSilence,
        predicted: &BTreeMap<AgentId, Pos>,
    ) -> Vec<Pos> {
        if silence == PeerSilence::Predict {
            return predicted.values().copied().collect();
        }
        self.peers
            .iter()
            .filter(|(a, seen)| {
                let silent = now.0.saturating_sub(seen.tick.0 + 1);
                silent == 0
                    || (silence == PeerSilence::Diagnose
                        && self
                            .reception
                            .get(*a)
                            .is_some_and(|r| r.presumed_alive(silent)))
            })
            .filter_map(|(a, seen)| Some(seen.beacon.pos.plus(self.align.offset(*a)?)))
            .collect()
    }

    /// Tries grid matching against at most one unaligned peer whose map, or this agent's own,
    /// grew by a quarter since the last try, or since which this agent found new cells already
    /// clean (and not sooner than [`MATCH_EVERY`] ticks).
    pub fn try_match(&mut self, now: Tick, belief: &Belief, stats: &mut AgentStats) {
        let mut params = MatchParams::default();
        if belief.noisy() {
            // A clean reading may be wrong: no evidence by cleaning.
            params.min_overlap_cleaning = 0;
        }
        let least = match params.min_overlap_cleaning {
            0 => params.min_overlap,
            c => c.min(params.min_overlap),
        } as usize;
        let mine_len = belief.known_cells();
        if mine_len < least {
            return;
        }
        let found = if params.min_overlap_cleaning > 0 {
            Team::unexplained_found_clean(belief)
        } else {
            Vec::new()
        };
        let grown = |now_len: usize, then: usize| now_len > then + then / 4;
        let due = self.peer_maps.iter().find(|(peer, map)| {
            self.align.offset(**peer).is_none()
                && map.len() >= least
                && self.tried.get(*peer).is_none_or(|was| {
                    was.tick.0 + MATCH_EVERY <= now.0
                        && (grown(map.len(), was.theirs)
                            || grown(mine_len, was.mine)
                            || found.len() >= was.found + FOUND_CLEAN_RETRY)
                })
        });
        let Some((&peer, map)) = due else {
            return;
        };
        let mut theirs = BitGrid::from_cells(&map.occupancy());
        self.tried.insert(
            peer,
            Tried {
                tick: now,
                theirs: map.len(),
                mine: mine_len,
                found: found.len(),
            },
        );
        let mut mine = BitGrid::from_cells(&belief.occupancy());
        if !found.is_empty() {
            mine.mark(found.iter().map(|(p, _)| *p));
            theirs.mark(map.cleaned().map(|(p, _)| p));
        }
        stats.matches_tried += 1;
        let evidence = |o: Pos| evidence::evidence((belief, &self.history), map, &found, o);
        let (refuted, their_repeats) = remember(&mut self.remembered, &self.align, now, peer);
        let memory = Memory {
            refuted,
            repeats: [&mut self.my_repeats, their_repeats],
        };
        match find_offset_remembering(&mine, &theirs, &params, evidence, memory) {
            Match::Found(s) if self.group_agrees(belief, peer, s.offset, &mine) => {
                if self.align.matched(now, peer, s.offset) {
                    self.log_found(peer, Method::Matched, now, stats);
                }
            }
            Match::Proposed(s) if self.group_agrees(belief, peer, s.offset, &mine) => {
                let support = evidence::supporting(map, &found, s.offset);
                let stands = self.against_other_proposals(stats, peer, &support, &found);
                self.align.propose(peer, stands.then_some(s.offset));
            }
            Match::Found(_) | Match::Proposed(_) => {
                self.align.propose(peer, None);
                stats.matches_refused += 1;
            }
            Match::Ambiguous(_) => {
                self.align.propose(peer, None);
                stats.matches_ambiguous += 1;
            }
            Match::NoMatch => {}
        }
    }

    /// Checks at most one unaligned peer's proposal against this agent's own evidence: a
    /// proposal of this agent's offset, or of the offset of an agent this one knows (then it
    /// implies the peer's offset here too). If it holds, proposes the peer's offset, so both
    /// take it ([`crate::comm::align`]). A proposal through the group must explain two thirds
    /// of the found-clean cells the peer knows, not half: it rests on one more offset, and at
    /// half it let a wrong offset through (`docs/tuning.md`).
    pub fn check_proposals(&mut self, now: Tick, belief: &Belief, stats: &mut AgentStats) {
        if belief.noisy() {
            return;
        }
        let me = self.me;
        let due = self.peers.iter().find_map(|(a, seen)| {
            if self.align.offset(*a).is_some() {
                return None;
            }
            let candidates = self.align.implied_by(me, &seen.beacon);
            candidates.into_iter().find_map(|(o, via_group)| {
                let fresh = self
                    .checked
                    .get(&(*a, o))
                    .is_none_or(|t| t.0 + MATCH_EVERY <= now.0);
                (self.align.proposal(*a) != Some(o) && fresh).then_some((*a, o, via_group))
            })
        });
        let Some((peer, o, via_group)) = due else {
            return;
        };
        // One memo per offset, so a peer whose beacon implies several offsets here does not
        // take every check from the other peers.
        self.checked.retain(|_, t| t.0 + MATCH_EVERY > now.0);
        self.checked.insert((peer, o), now);
        let Some(map) = self.peer_maps.get(&peer) else {
            return;
        };
        let found = Team::unexplained_found_clean(belief);
        let mine = BitGrid::from_cells(&belief.occupancy());
        let theirs = BitGrid::from_cells(&map.occupancy());
        let holds = |o: Pos| {
            let e = evidence::evidence((belief, &self.history), map, &found, o);
            e.refutations == 0
                && e.support >= CHECK_SUPPORT
                && if via_group {
                    e.explains_two_thirds()
                } else {
                    e.explains_half()
                }
        };
        if score_at(&mine, &theirs, o).conflicts == 0
            && holds(o)
            && self.group_agrees(belief, peer, o, &mine)
            && {
                let (_, theirs_memo) = remember(&mut self.remembered, &self.align, now, peer);
                let memos = [&mut self.my_repeats, theirs_memo];
                let p = MatchParams::default();
                unrefuted_rival_remembering((&mine, &theirs), &p, o, holds, memos).is_none()
            }
        {
            let support = evidence::supporting(map, &found, o);
            if self.against_other_proposals(stats, peer, &support, &found) {
                self.align.propose(peer, Some(o));
            }
        }
    }

    /// Weighs a proposal for `peer` resting on the found-clean cells `support` against this
    /// agent's other proposals (to unaligned peers, [`evidence::weigh_shared`]):
    /// withdraws the others it beats and returns whether the proposal for `peer` stands.
    fn against_other_proposals(
        &mut self,
        stats: &mut AgentStats,
        peer: AgentId,
        support: &[Pos],
        found: &[(Pos, u64)],
    ) -> bool {
        let others: Vec<(AgentId, Vec<Pos>)> = self
            .align
            .proposals()
            .into_iter()
            .filter(|(q, _)| *q != peer && self.align.offset(*q).is_none())
            .filter_map(|(q, oq)| {
                Some((q, evidence::supporting(self.peer_maps.get(&q)?, found, oq)))
            })
            .collect();
        let (stands, beaten) = evidence::weigh_shared(support, &others);
        stats.proposals_withdrawn += (beaten.len() + usize::from(!stands)) as u64;
        for q in beaten {
            self.align.propose(q, None);
        }
        stands
    }

    /// A candidate offset `o` of `peer` also holds for the agents `peer` is aligned with (as
    /// its last beacon lists them; see [`evidence::group_agrees_with`]).
    fn group_agrees(&self, belief: &Belief, peer: AgentId, o: Pos, mine: &BitGrid) -> bool {
        let Some(seen) = self.peers.get(&peer) else {
            return true;
        };
        evidence::group_agrees_with(
            self.me,
            &seen.beacon.offsets,
            o,
            |c| self.align.offset(c),
            &self.peer_maps,
            (belief, &self.history),
            mine,
        )
    }

    /// The cells this agent found already clean that no aligned peer said it cleaned: those
    /// are explained, and no evidence about anyone else.
    fn unexplained_found_clean(belief: &Belief) -> Vec<(Pos, u64)> {
        let b = belief;
        b.found_clean()
            .iter()
            .copied()
            .filter(|(p, _)| !b.peer_cleaned(*p))
            .collect()
    }

    /// Folds aligned peers' facts into the own map: cleaned cells become clean (R−), obstacles
    /// enter the grid unless this agent knows the cell free, free cells become known free but
    /// unsure ([`Belief::merge_free`]); each stays tagged with its peer. Then takes back
    /// ([`Alignment::retract`]) the offsets of the peers whose facts contradict this agent's own
    /// sensing, in this merge or in the observation just folded in: occupancy is sensed
    /// exactly, so one contradiction proves the offset (or the peer) wrong.
    pub fn merge_into(&mut self, belief: &mut Belief, now: Tick, stats: &mut AgentStats) {
        let keep = belief.changes_len();
        let mut against = belief.take_contradicted();
        for (peer, map) in self.peer_maps.iter_mut() {
            let Some(off) = self.align.offset(*peer) else {
                continue;
            };
            let facts = if self.merged.insert(*peer) {
                map.take_unmerged();
                map.all()
            } else {
                map.take_unmerged()
            };
            for (p, f) in facts {
                let q = p.plus(off);
                stats.facts_merged += 1;
                let mut merged = match f {
                    CellFact::Cleaned(_) | CellFact::Scrubbed(_) => belief.merge_cleaned(q, *peer),
                    CellFact::Free => belief.merge_free(q, *peer),
                    CellFact::Obstacle => belief.merge_obstacle(q, *peer),
                };
                if let Some(t) = map.cleaned_at(p) {
                    let scrubbed = map.scrubbed_at(p).is_some();
                    self.history.add(q, t.0, scrubbed);
                    // A cleaning time sensed exactly refutes a peer's as surely as a wall.
                    let own = own_span(belief, q, !belief.noisy());
                    if merged == Merged::Taken && !own.cleaned(t.0, scrubbed).holds() {
                        merged = Merged::ContradictsOwn;
                    }
                }
                match merged {
                    Merged::Taken => {}
                    Merged::ContradictsPeer => stats.facts_conflicting += 1,
                    Merged::ContradictsOwn => {
                        stats.facts_conflicting += 1;
                        against.push(*peer);
                    }
                }
            }
        }
        belief.truncate_changes(keep);
        for peer in against {
            let gone = self.align.retract(peer, now);
            if gone.is_empty() {
                // No offset held (the robot restarted since it merged them): the facts go.
                belief.forget_from(peer);
            }
            self.forget(&gone, now, belief, stats);
        }
    }
}

//! The agent core: one robot's brain as a deterministic state machine. [`Agent::step`] takes
//! the tick's observation and radio inbox and returns the tick's `AgentStep` (action and
//! outgoing frames). No clock, no I/O.

use crate::belief::{Belief, Known};
use crate::comm::align::Alignment;
use crate::comm::maps::{split, PeerMap};
use crate::policy::{self, Decision, Policy, View};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use robowire_proto::agent_to_broker::AgentStep;
use robowire_proto::broker_to_agent::Inbox;
use robowire_proto::codec;
use robowire_proto::frame::{Beacon, CellFact, FrameBody, FrameHeader, RadioFrame};
use robowire_proto::geom::Action;
use robowire_proto::geom::Pos;
use robowire_proto::ids::{AgentId, Tick};
use robowire_proto::scenario::PolicyKind;
use robowire_proto::scenario::{AlignMode, CommMode};
use robowire_proto::world_to_agent::Observation;
use std::collections::{BTreeMap, BTreeSet};

/// What an agent needs to know at start.
#[derive(Clone, Debug, PartialEq)]
pub struct AgentConfig {
    /// Its id.
    pub id: AgentId,
    /// Its policy.
    pub policy: PolicyKind,
    /// The run's seed (each agent derives its own stream from it and its id).
    pub seed: u64,
    /// The error probability of dirt readings (for its belief update).
    pub pe: f64,
    /// Send a beacon every this many ticks (0: never), with `comm = none`.
    pub beacon_period: u32,
    /// Sharing over the radio.
    pub comm: CommMode,
    /// With sharing, a keyframe every this many ticks.
    pub keyframe_period: u32,
    /// How offsets are found.
    pub align: AlignMode,
    /// The policy's parameters.
    pub params: policy::PolicyParams,
    /// The dirt-sensing mission and its learning.
    pub fl: robowire_proto::scenario::FlConfig,
    /// The run's key for signing model updates.
    pub key: [u8; robowire_proto::learning::KEY_LEN],
}

impl AgentConfig {
    /// Agent `id`'s part of a scenario.
    pub fn from_scenario(s: &robowire_proto::scenario::Scenario, id: AgentId) -> AgentConfig {
        AgentConfig {
            id,
            policy: s.policy,
            seed: s.seed,
            pe: s.pe,
            beacon_period: s.beacon_period,
            comm: s.comm,
            keyframe_period: s.keyframe_period,
            align: s.align,
            params: policy::PolicyParams::from_scenario(s),
            fl: s.fl.clone(),
            key: [0; robowire_proto::learning::KEY_LEN],
        }
    }
}

/// The last beacon heard from a peer (in the peer's own frame).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PeerSeen {
    /// When it was sent.
    pub tick: Tick,
    /// What it said.
    pub beacon: Beacon,
}

/// Counters of one agent.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct AgentStats {
    /// Frames sent.
    pub frames_sent: u64,
    /// Frames received and decoded.
    pub frames_received: u64,
    /// Frames received that did not decode (or claimed another sender than the medium says).
    pub frames_rejected: u64,
    /// Map frames missed (gaps in peers' sequence numbers).
    pub map_frames_missed: u64,
    /// Offsets found by rendezvous.
    pub offsets_rendezvous: u64,
    /// Offsets found by composing a peer's offsets.
    pub offsets_relayed: u64,
    /// Offsets found by grid matching (occupancy).
    pub offsets_matched: u64,
    /// Offsets taken from a peer's beacon listing this agent.
    pub offsets_mirrored: u64,
    /// Offsets proposed by both sides from cleaning evidence.
    pub offsets_cleaning: u64,
    /// Grid matches tried.
    pub matches_tried: u64,
    /// Grid matches refused as ambiguous.
    pub matches_ambiguous: u64,
    /// Grid matches (or proposals) refused because the peer's aligned group refutes them.
    pub matches_refused: u64,
    /// Proposals withdrawn or not made because their found-clean cells support a proposal to
    /// another peer.
    pub proposals_withdrawn: u64,
    /// Peer facts merged into the own map.
    pub facts_merged: u64,
    /// Peer obstacles that contradicted a cell this agent knows free (ignored).
    pub facts_conflicting: u64,
    /// Model updates sent to the fusion center.
    pub updates_sent: u64,
    /// Global models received and adopted.
    pub globals_adopted: u64,
}

/// One robot's brain.
pub struct Agent {
    cfg: AgentConfig,
    belief: Belief,
    pos: Pos,
    policy: Box<dyn Policy>,
    rng: ChaCha8Rng,
    seq: u32,
    last: Decision,
    peers: BTreeMap<AgentId, PeerSeen>,
    stats: AgentStats,
    align: Alignment,
    peer_maps: BTreeMap<AgentId, PeerMap>,
    merged: BTreeSet<AgentId>,
    map_seq: u32,
    /// Per unaligned peer: the tick of the last grid match tried and what both maps held then.
    tried: BTreeMap<AgentId, Tried>,
    /// Unaligned peers' proposals (the peer and the offset they imply for it here) checked
    /// against this agent's evidence in the last [`MATCH_EVERY`] ticks, and when.
    checked: BTreeMap<(AgentId, Pos), Tick>,
    learner: crate::learn::dirt::Learner,
}

/// Fewest ticks between two grid matches against one peer.
pub const MATCH_EVERY: u64 = 10;

/// A peer's proposal of this agent's offset (by cleaning evidence) is confirmed when this
/// agent's own evidence supports it with at least this many found-clean cells the peer had
/// cleaned by then (and nothing refutes it). Measured: of 8020 checks in 108 runs (`tidy`, 8
/// agents, 27 seeds × ideal, fixed 0.3, disk 10, multiwall), 191 were of a wrong offset, and
/// each of those had a support of 0 on the checking side; 4 leaves a margin.
pub const CHECK_SUPPORT: u32 = 4;

/// A match is tried again once this many more cells were found already clean.
pub const FOUND_CLEAN_RETRY: usize = 8;

/// What both maps held at the last grid match tried against a peer.
#[derive(Clone, Copy, Debug)]
struct Tried {
    tick: Tick,
    theirs: usize,
    mine: usize,
    found: usize,
}

/// The seed of agent `id`'s random stream in a run seeded `seed`.
pub fn agent_seed(seed: u64, id: AgentId) -> u64 {
    seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ (id.0 as u64 + 1).wrapping_mul(0xd1b5_4a32_d192_ed03)
}

impl Agent {
    /// A fresh agent at the origin of its private frame.
    pub fn new(cfg: AgentConfig) -> Agent {
        Agent {
            belief: Belief::new(cfg.pe),
            pos: Pos::new(0, 0),
            policy: policy::make(cfg.policy, &cfg.params),
            rng: ChaCha8Rng::seed_from_u64(agent_seed(cfg.seed, cfg.id)),
            seq: 0,
            last: Decision::IDLE,
            peers: BTreeMap::new(),
            stats: AgentStats::default(),
            align: Alignment::default(),
            peer_maps: BTreeMap::new(),
            merged: BTreeSet::new(),
            map_seq: 0,
            tried: BTreeMap::new(),
            checked: BTreeMap::new(),
            learner: crate::learn::dirt::Learner::new(&cfg.fl, cfg.id, cfg.key),
            cfg,
        }
    }

    /// Its id.
    pub fn id(&self) -> AgentId {
        self.cfg.id
    }

    /// Its cell in its private frame.
    pub fn pos(&self) -> Pos {
        self.pos
    }

    /// Its private map.
    pub fn belief(&self) -> &Belief {
        &self.belief
    }

    /// The last beacon heard from each peer.
    pub fn peers(&self) -> &BTreeMap<AgentId, PeerSeen> {
        &self.peers
    }

    /// Its counters.
    pub fn stats(&self) -> AgentStats {
        self.stats
    }

    /// Its dirt classifier and labelled samples.
    pub fn learner(&self) -> &crate::learn::dirt::Learner {
        &self.learner
    }

    /// Counts and logs (`offset_found`, structured fields) an offset just found.
    fn log_found(&mut self, peer: AgentId, how: crate::comm::align::Method, tick: Tick) {
        use crate::comm::align::Method;
        match how {
            Method::Rendezvous => self.stats.offsets_rendezvous += 1,
            Method::Relayed => self.stats.offsets_relayed += 1,
            Method::Matched => self.stats.offsets_matched += 1,
            Method::Mirrored => self.stats.offsets_mirrored += 1,
            Method::Cleaning => self.stats.offsets_cleaning += 1,
            Method::Oracle => {}
        }
        if let Some(o) = self.align.offset(peer) {
            tracing::info!(
                agent = self.cfg.id.0,
                peer = peer.0,
                x = o.x,
                y = o.y,
                method = how.name(),
                tick = tick.0,
                "offset_found"
            );
        }
    }

    /// What it knows of other agents' frames.
    pub fn alignment(&self) -> &Alignment {
        &self.align
    }

    fn frame(&mut self, tick: Tick, body: FrameBody) -> Vec<u8> {
        let bytes = codec::encode_frame(&RadioFrame {
            header: FrameHeader {
                sender: self.cfg.id,
                tick,
                seq: self.seq,
            },
            body,
        });
        self.seq += 1;
        self.stats.frames_sent += 1;
        bytes
    }

    /// Aligned peers' goals from beacons of the last few ticks, in this agent's frame.
    fn claims(&self, now: Tick) -> Vec<policy::Claim> {
        self.peers
            .iter()
            .filter(|(_, seen)| seen.tick.0 + 4 >= now.0)
            .filter_map(|(a, seen)| {
                let off = self.align.offset(*a)?;
                let goal = seen.beacon.goal?.plus(off);
                Some(policy::Claim {
                    goal,
                    holder: *a,
                    holder_dist: seen.beacon.pos.plus(off).manhattan(goal),
                })
            })
            .collect()
    }

    /// Aligned peers' cells from beacons sent last tick, in this agent's frame. Only fresh
    /// positions count: on a lossy channel a robot that yields cells to where a peer was a
    /// few ticks ago leaves them to nobody (at PER 0.9 a 4-tick window made sharing cost 6 %
    /// over `--comm none`, the last tick only 1.5 %; `robowire radio`, 27 seeds).
    fn peer_positions(&self, now: Tick) -> Vec<Pos> {
        self.peers
            .iter()
            .filter(|(_, seen)| seen.tick.0 + 1 >= now.0)
            .filter_map(|(a, seen)| Some(seen.beacon.pos.plus(self.align.offset(*a)?)))
            .collect()
    }

    /// Tries grid matching against at most one unaligned peer whose map, or this agent's own,
    /// grew by a quarter since the last try, or since which this agent found new cells already
    /// clean (and not sooner than [`MATCH_EVERY`] ticks).
    fn try_match(&mut self, now: Tick) {
        use crate::comm::matching::{find_offset, BitGrid, Match, MatchParams};
        let mut params = MatchParams::default();
        if self.belief.noisy() {
            // A clean reading may be wrong: no evidence by cleaning.
            params.min_overlap_cleaning = 0;
        }
        let least = match params.min_overlap_cleaning {
            0 => params.min_overlap,
            c => c.min(params.min_overlap),
        } as usize;
        let mine_len = self.belief.known_cells();
        if mine_len < least {
            return;
        }
        let found = if params.min_overlap_cleaning > 0 {
            self.unexplained_found_clean()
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
        let mut mine = BitGrid::from_cells(&self.belief.occupancy());
        if !found.is_empty() {
            mine.mark(found.iter().map(|(p, _)| *p));
            theirs.mark(map.cleaned().map(|(p, _)| p));
        }
        self.stats.matches_tried += 1;
        let belief = &self.belief;
        let evidence = |o: Pos| crate::comm::evidence::evidence(belief, map, &found, o);
        match find_offset(&mine, &theirs, &params, evidence) {
            Match::Found(s) if self.group_agrees(peer, s.offset, &mine) => {
                if self.align.matched(now, peer, s.offset) {
                    self.log_found(peer, crate::comm::align::Method::Matched, now);
                }
            }
            Match::Proposed(s) if self.group_agrees(peer, s.offset, &mine) => {
                let support = crate::comm::evidence::supporting(map, &found, s.offset);
                let stands = self.against_other_proposals(peer, &support, &found);
                self.align.propose(peer, stands.then_some(s.offset));
            }
            Match::Found(_) | Match::Proposed(_) => {
                self.align.propose(peer, None);
                self.stats.matches_refused += 1;
            }
            Match::Ambiguous(_) => {
                self.align.propose(peer, None);
                self.stats.matches_ambiguous += 1;
            }
            Match::NoMatch => {}
        }
    }

    /// Checks at most one unaligned peer's proposal against this agent's own evidence: a
    /// proposal of this agent's offset, or of the offset of an agent this one knows (then it
    /// implies the peer's offset here too). If it holds, proposes the peer's offset, so both
    /// take it ([`crate::comm::align`]). A proposal through the group must explain two thirds
    /// of the found-clean cells the peer knows, not half: at half, `robowire radio --agents 8
    /// --seeds 81 --fl none` accepted one wrong offset this way (fixed PER 0.9, seed 61: a
    /// check with support 12 against 10 unexplained, 22 columns off, composed to 24); at two
    /// thirds, none in its 810 runs.
    fn check_proposals(&mut self, now: Tick) {
        use crate::comm::matching::{score_at, BitGrid, MatchParams};
        use crate::comm::repeats::unrefuted_rival;
        if self.belief.noisy() {
            return;
        }
        let me = self.cfg.id;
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
        let found = self.unexplained_found_clean();
        let mine = BitGrid::from_cells(&self.belief.occupancy());
        let theirs = BitGrid::from_cells(&map.occupancy());
        let holds = |o: Pos| {
            let e = crate::comm::evidence::evidence(&self.belief, map, &found, o);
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
            && self.group_agrees(peer, o, &mine)
            && unrefuted_rival(&mine, &theirs, &MatchParams::default(), o, holds).is_none()
        {
            let support = crate::comm::evidence::supporting(map, &found, o);
            if self.against_other_proposals(peer, &support, &found) {
                self.align.propose(peer, Some(o));
            }
        }
    }

    /// Weighs a proposal for `peer` resting on the found-clean cells `support` against this
    /// agent's other proposals (to unaligned peers, [`crate::comm::evidence::weigh_shared`]):
    /// withdraws the others it beats and returns whether the proposal for `peer` stands.
    fn against_other_proposals(
        &mut self,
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
                Some((
                    q,
                    crate::comm::evidence::supporting(self.peer_maps.get(&q)?, found, oq),
                ))
            })
            .collect();
        let (stands, beaten) = crate::comm::evidence::weigh_shared(support, &others);
        self.stats.proposals_withdrawn += (beaten.len() + usize::from(!stands)) as u64;
        for q in beaten {
            self.align.propose(q, None);
        }
        stands
    }

    /// A candidate offset `o` of `peer` also holds for the agents `peer` is aligned with (as
    /// its last beacon lists them; see [`crate::comm::evidence::group_agrees_with`]).
    fn group_agrees(&self, peer: AgentId, o: Pos, mine: &crate::comm::matching::BitGrid) -> bool {
        let Some(seen) = self.peers.get(&peer) else {
            return true;
        };
        crate::comm::evidence::group_agrees_with(
            self.cfg.id,
            &seen.beacon.offsets,
            o,
            |c| self.align.offset(c),
            &self.peer_maps,
            &self.belief,
            mine,
        )
    }

    /// The cells this agent found already clean that no aligned peer said it cleaned: those
    /// are explained, and no evidence about anyone else.
    fn unexplained_found_clean(&self) -> Vec<(Pos, u64)> {
        let b = &self.belief;
        b.found_clean()
            .iter()
            .copied()
            .filter(|(p, _)| !b.peer_cleaned(*p))
            .collect()
    }

    /// Folds aligned peers' facts into the own map: cleaned cells become clean (R−), obstacles
    /// enter the grid unless this agent knows the cell free, free cells become known free but
    /// unsure ([`Belief::mark_free_unsure`]).
    fn merge_peers(&mut self) {
        let keep = self.belief.changes_len();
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
                self.stats.facts_merged += 1;
                match f {
                    CellFact::Cleaned(_) => self.belief.mark_cleaned_by_peer(q),
                    CellFact::Free => self.belief.mark_free_unsure(q),
                    CellFact::Obstacle if self.belief.known(q) == Known::Free => {
                        self.stats.facts_conflicting += 1;
                    }
                    CellFact::Obstacle => self.belief.mark_obstacle(q),
                }
            }
        }
        self.belief.truncate_changes(keep);
    }

    /// One tick: fold in the observation and the inbox, decide, and say what to send.
    pub fn step(&mut self, obs: &Observation, inbox: &Inbox) -> AgentStep {
        if let Some(o) = obs.last {
            // It stood on `pos` during the last tick and so cleaned it — unless, with typed
            // dirt, its cleaning mode was wrong: then the cell is still dirty and the outcome
            // names the true kind.
            self.learner.outcome(self.pos, &o);
            if o.wrong_mode.is_none() {
                self.belief.mark_cleaned(self.pos);
            }
            if o.moved {
                self.pos = self.pos.step(o.action);
            }
        }
        self.belief.observe(self.pos, obs);
        let share = self.cfg.comm == CommMode::Share;
        if share && !obs.oracle.is_empty() {
            for (peer, how) in self.align.told(obs.tick, &obs.oracle) {
                self.log_found(peer, how, obs.tick);
            }
        }
        if share {
            for (k, a) in Action::MOVES.into_iter().enumerate() {
                if let Some(who) = obs.neighbours[k].robot {
                    self.align.saw(obs.tick, who, self.pos.step(a));
                }
            }
        }
        for d in &inbox.frames {
            match codec::decode_frame(&d.bytes) {
                Ok(f) if f.header.sender == d.from => {
                    self.stats.frames_received += 1;
                    match f.body {
                        FrameBody::Map(m) => {
                            if share {
                                let missed = self
                                    .peer_maps
                                    .entry(d.from)
                                    .or_default()
                                    .apply(&m, f.header.tick);
                                self.stats.map_frames_missed += missed;
                            }
                        }
                        FrameBody::Global(g) => {
                            if self.learner.adopt(&g) {
                                self.stats.globals_adopted += 1;
                            }
                        }
                        FrameBody::Update(_) => {}
                        FrameBody::Beacon(beacon) => {
                            if share {
                                let found =
                                    self.align
                                        .heard(self.cfg.id, d.from, f.header.tick, &beacon);
                                for (peer, how) in found {
                                    let at = self.align.found_at(peer).unwrap_or(obs.tick);
                                    self.log_found(peer, how, at);
                                }
                            }
                            self.peers.insert(
                                d.from,
                                PeerSeen {
                                    tick: f.header.tick,
                                    beacon,
                                },
                            );
                        }
                    }
                }
                Ok(_) | Err(_) => self.stats.frames_rejected += 1,
            }
        }
        let mut claims = Vec::new();
        let mut peer_pos = Vec::new();
        if share && self.cfg.align == AlignMode::RendezvousMatch {
            self.try_match(obs.tick);
            self.check_proposals(obs.tick);
        }
        if share {
            self.merge_peers();
            claims = self.claims(obs.tick);
            peer_pos = self.peer_positions(obs.tick);
        }
        let view = View {
            tick: obs.tick,
            pos: self.pos,
            belief: &self.belief,
            obs,
            me: self.cfg.id,
            claims: &claims,
            peer_pos: &peer_pos,
        };
        self.last = self.policy.decide(&view, &mut self.rng);
        let mode = self.learner.choose(self.pos, obs.features.as_deref());
        let mut frames = Vec::new();
        if let Some(update) = self.learner.round(obs.tick) {
            frames.push(self.frame(obs.tick, FrameBody::Update(update)));
            self.stats.updates_sent += 1;
        }
        if share {
            let beacon = Beacon {
                pos: self.pos,
                goal: self.last.goal,
                offsets: self.align.known(),
                proposals: self.align.proposals(),
            };
            frames.push(self.frame(obs.tick, FrameBody::Beacon(beacon)));
            let changes = self.belief.take_changes();
            let mut bodies = split(&changes, &mut self.map_seq, false);
            if changes.is_empty() {
                bodies.clear();
            }
            if obs
                .tick
                .0
                .is_multiple_of(self.cfg.keyframe_period.max(1) as u64)
            {
                bodies.extend(split(&self.belief.all_facts(), &mut self.map_seq, true));
            }
            for m in bodies {
                frames.push(self.frame(obs.tick, FrameBody::Map(m)));
            }
        } else {
            self.belief.take_changes();
            if self.cfg.beacon_period > 0
                && obs.tick.0.is_multiple_of(self.cfg.beacon_period as u64)
            {
                let beacon = Beacon {
                    pos: self.pos,
                    goal: self.last.goal,
                    offsets: Vec::new(),
                    proposals: Vec::new(),
                };
                frames.push(self.frame(obs.tick, FrameBody::Beacon(beacon)));
            }
        }
        AgentStep {
            tick: obs.tick,
            action: self.last.action,
            frames,
            mode,
        }
    }
}

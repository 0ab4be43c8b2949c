//! Following a planned path, shared by the path-planning policies (`frontier`, `tidy`): the
//! path to the current goal, the grassfire search that makes it, and the rule that two robots
//! that keep blocking each other step aside at random.

use super::{Decision, View};
use crate::belief::{Belief, Stamp};
use crate::plan::grassfire::Grassfire;
use crate::plan::unknown::unknown_behind;
use rand::seq::SliceRandom;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use robowire_proto::geom::{Action, Pos};
use robowire_proto::world_to_agent::Blocker;
use std::cell::{Cell, RefCell};
use std::collections::VecDeque;

/// How much help one never-sensed cell behind a peer's frontier calls for, against 1 for a
/// known work cell: less than a known one, since unknown cells include walls and pillars not
/// yet seen (how it was measured: `docs/tuning.md`, "Where the constants come from").
pub const UNKNOWN_WORTH: f64 = 0.5;

/// The never-sensed cells behind each frontier cell ([`unknown_behind`]).
type Behind = Vec<(Pos, f64)>;

/// A goal and the path to it.
#[derive(Clone, Debug, Default)]
pub struct Route {
    /// The search that plans paths.
    pub fire: Grassfire,
    /// The cells still to walk, next first.
    pub path: VecDeque<Pos>,
    /// The cell it is heading for.
    pub goal: Option<Pos>,
    blocked_by_robot: u32,
    /// Its cell and known-cell count one tick ago and two ticks ago ([`Route::begin`]).
    trail: [Option<(Pos, usize)>; 2],
    /// The last tick cleaned the cell it stood on.
    cleaned_last: bool,
    /// The aligned peers' territories ([`Route::yields`]).
    peers: Territories,
    /// [`unknown_behind`] of the belief whose known cells had this name.
    behind: RefCell<Option<(Stamp, Behind)>>,
}

/// Who is nearest to each cell among the aligned peers: distances and owners from one
/// multi-source grassfire over the cells this agent knows free, begun at most once per tick,
/// only when a question needs it, and spread only as far as the questions reach (a path is
/// never shorter than the Manhattan distance, so a peer that far cannot be nearer).
#[derive(Clone, Debug, Default)]
struct Territories {
    field: RefCell<Grassfire>,
    /// `field` holds this tick's wavefront (spread as far as the questions so far needed).
    started: Cell<bool>,
    /// The tick and peer cells the territories are for.
    spread_for: Option<(u64, Vec<Pos>)>,
    /// Peers standing on cells this agent knows free: the wavefront's sources.
    on_map: Vec<Pos>,
    /// Peers standing on cells this agent does not know as free: judged by Manhattan distance.
    off_map: Vec<Pos>,
}

impl Territories {
    /// Takes the view's peers, unless done already this tick.
    fn update(&mut self, view: &View<'_>) {
        if self
            .spread_for
            .as_ref()
            .is_some_and(|(t, q)| *t == view.tick.0 && q.as_slice() == view.peer_pos)
        {
            return;
        }
        let b = view.belief;
        (self.on_map, self.off_map) = view.peer_pos.iter().partition(|q| b.is_free(**q));
        self.started.set(false);
        self.spread_for = Some((view.tick.0, view.peer_pos.to_vec()));
    }

    /// Spreads the peers' wavefront over `b` until it has numbered every cell within `depth`
    /// moves of a peer (begun once per update).
    fn spread(&self, b: &Belief, depth: u32) {
        let mut field = self.field.borrow_mut();
        if !self.started.get() {
            field.flood_start(b, &self.on_map);
            self.started.set(true);
        }
        field.flood_until(depth, |q| b.is_free(q));
    }

    /// Some peer is fewer than `dist` moves from `p` (after [`Territories::update`]).
    fn nearer(&self, b: &Belief, p: Pos, dist: u32) -> bool {
        if self.off_map.iter().any(|q| q.manhattan(p) < dist) {
            return true;
        }
        if self.on_map.iter().all(|q| q.manhattan(p) >= dist) {
            return false;
        }
        self.spread(b, dist - 1);
        self.field.borrow().distance(p).is_some_and(|d| d < dist)
    }

    /// The peer (index among those on known cells) nearest to `p`, if the wave reached it.
    fn owner(&self, b: &Belief, p: Pos) -> Option<usize> {
        self.spread(b, u32::MAX);
        self.field.borrow().owner(p)
    }

    /// Peers on cells this agent knows free (the flood's sources).
    fn on_map(&self) -> usize {
        self.on_map.len()
    }
}

impl Route {
    /// The start of a tick: drops the cell just reached and, when another robot blocked the
    /// last two moves, with probability 1/2 forgets the path and steps aside at random (two
    /// robots facing each other would otherwise wait forever).
    ///
    /// A robot back on the cell it stood on two ticks ago, having moved, cleaned nothing and
    /// learned no cell since, turned round only because robots next to it changed its plan:
    /// robots side by side in a corridor two cells wide each plan around the others through
    /// the free column, all step over at once, and plan back, for ever (8 `tidy` robots on
    /// `maze-w2-large` stalled at 79.6 % this way). It then waits this tick with probability
    /// 1/2, so the robots no longer move in lockstep.
    pub fn begin(&mut self, view: &View<'_>, rng: &mut ChaCha8Rng) -> Option<Decision> {
        if self.path.front() == Some(&view.pos) {
            self.path.pop_front();
        }
        if self.turned_round(view) && rng.gen_bool(0.5) {
            return Some(Decision {
                action: Action::Stay,
                goal: self.goal,
            });
        }
        match view.obs.last.and_then(|o| o.blocker) {
            Some(Blocker::Robot(_)) => self.blocked_by_robot += 1,
            _ => self.blocked_by_robot = 0,
        }
        if self.blocked_by_robot >= 2 && rng.gen_bool(0.5) {
            self.path.clear();
            if let Some(a) = view.open_moves().choose(rng).copied() {
                return Some(Decision {
                    action: a,
                    goal: self.goal,
                });
            }
        }
        None
    }

    /// Records this tick's cell and says whether the robot is back where it stood two ticks
    /// ago with nothing cleaned or learned in between (see [`Route::begin`]).
    fn turned_round(&mut self, view: &View<'_>) -> bool {
        let now = (view.pos, view.belief.known_cells());
        let last = view.obs.last;
        let cleaned = last.is_some_and(|o| o.cleaned);
        let moved = last.is_some_and(|o| o.moved);
        let back = moved && !cleaned && !self.cleaned_last && self.trail[0] == Some(now);
        self.trail = [self.trail[1], Some(now)];
        self.cleaned_last = cleaned;
        back
    }

    /// The path's next cell is a neighbour, known free, and no robot stands on it.
    pub fn next_is_open(&self, view: &View<'_>) -> bool {
        self.path.front().is_some_and(|n| {
            view.pos.manhattan(*n) == 1 && view.belief.is_free(*n) && !view.robot_at(*n)
        })
    }

    /// `p`, `dist` moves away from this agent, lies in a peer's territory: some aligned peer
    /// stands nearer to it than this agent by a path over the cells this agent knows free
    /// (from the peer's last beacon; a peer on a cell this agent does not know counts by
    /// Manhattan distance). Cells are split like a geodesic Voronoi partition, so robots
    /// spread out instead of racing for the same dirt, and a peer behind a wall does not take
    /// a room it would need a long detour to reach. The peers' wavefront is spread once per
    /// tick, on first use.
    pub fn yields(&mut self, view: &View<'_>, p: Pos, dist: u32) -> bool {
        if view.peer_pos.is_empty() {
            return false;
        }
        self.peers.update(view);
        self.peers.nearer(view.belief, p, dist)
    }

    /// The nearest cells believed dirty or, when none is reachable, the nearest frontier cells
    /// (all at the smallest distance, for the caller's tie break). Robots next to the agent
    /// block their cells for this search. With sharing, cells in a peer's territory
    /// ([`Route::yields`]) or near a goal a peer holds ([`View::claimed_by_other`]) are left to
    /// the peer: the order is its own dirty cells, its own frontier and unsure cells (known
    /// only from a peer's map), then help for the most loaded peer (`help`), then any
    /// dirty cell, then any frontier cell, and last any unsure cell: a robot with nothing else
    /// to do goes to read them, so no dirty cell is left that only a peer (perhaps a dead
    /// one) ever saw.
    pub fn nearest_dirty_or_frontier(&mut self, view: &View<'_>) -> Vec<Pos> {
        let b = view.belief;
        let here = view.pos;
        let shared = !view.peer_pos.is_empty() || !view.claims.is_empty();
        let fresh_peers = !view.peer_pos.is_empty();
        if fresh_peers {
            self.peers.update(view);
        }
        let kinds: [&dyn Fn(Pos) -> bool; 3] =
            [&|p| b.believed_dirty(p), &|p| b.is_frontier(p), &|p| {
                b.unsure(p)
            }];
        // (kind, only cells of its own territory)
        let plan: Vec<(usize, bool)> = if !shared {
            vec![(0, false), (1, false), (2, false)]
        } else {
            // Unsure cells come last of all: a robot with nothing else to do reads them, so a
            // dirty cell only a peer (perhaps a dead one) ever saw is not left for good.
            vec![(0, true), (1, true), (0, false), (1, false), (2, false)]
        };
        let peers = &self.peers;
        let mine =
            |p: Pos, d: u32| (!fresh_peers || !peers.nearer(b, p, d)) && !view.claimed_by_other(p);
        // Whether `p`, `d` moves away, is a goal of the plan's `i`-th search.
        let is_goal = |i: usize, p: Pos, d: u32| {
            let (k, only_mine) = plan[i];
            // Cells known only from a peer count as work with the peers' places fresh.
            let unsure = only_mine && fresh_peers && k == 1 && b.unsure(p);
            p != here && (kinds[k](p) || unsure) && (!only_mine || mine(p, d))
        };
        // A search for believed-dirty cells when there are none would number the whole
        // reachable area only to find nothing: the plan starts with its first search of
        // another kind, which finds the same goals as it would after such a search.
        let start = if b.believed_dirty_cells() == 0 {
            plan.iter()
                .position(|&(k, _)| k != 0)
                .expect("a plan has more than dirt")
        } else {
            0
        };
        // The plan's first search numbers the whole reachable area when it finds nothing; the
        // later ones, and `help`, read that wavefront instead of spreading their own.
        let first = self
            .fire
            .search_through(b, here, view.robots_around(), |p, d| is_goal(start, p, d));
        if !first.is_empty() {
            return first;
        }
        for (i, &(k, only_mine)) in plan.iter().enumerate().skip(start + 1) {
            if shared && !only_mine && k == 0 {
                let goals = self.help(view);
                if !goals.is_empty() {
                    return goals;
                }
            }
            let goals = self
                .fire
                .later_search(|p, d| is_goal(i, p, d))
                .unwrap_or_default();
            if !goals.is_empty() {
                return goals;
            }
        }
        Vec::new()
    }

    /// The nearest cells other than its own for which `is_goal` holds, through the cells it
    /// knows free without a robot on them (the wave of the last search, when it is the same).
    pub fn nearest(&mut self, view: &View<'_>, is_goal: impl Fn(Pos) -> bool) -> Vec<Pos> {
        let here = view.pos;
        self.fire
            .search_through(view.belief, here, view.robots_around(), |p, _| {
                p != here && is_goal(p)
            })
    }

    /// With nothing left in its own territory: the work cell (believed dirty, known only from
    /// a peer, or frontier) where help is worth most — in the territory of the peer with the
    /// largest backlog, less the moves to get there; empty when no help arrives before the
    /// peer would be done. A peer's backlog is its work cells plus [`UNKNOWN_WORTH`] of the
    /// never-sensed cells behind its frontier cells ([`unknown_behind`]): a peer next to a
    /// room nobody has entered has the room still to do.
    /// Called from [`Route::nearest_dirty_or_frontier`] only, which has taken this tick's
    /// peers into the territories already.
    fn help(&self, view: &View<'_>) -> Vec<Pos> {
        let b = view.belief;
        if view.peer_pos.is_empty() {
            return Vec::new();
        }
        let work = |p: Pos| b.believed_dirty(p) || b.unsure(p) || b.is_frontier(p);
        let mut backlog = vec![0.0; self.peers.on_map()];
        let mut cells = Vec::new();
        b.for_each_free(|p| {
            if work(p) {
                if let Some(o) = self.peers.owner(b, p) {
                    backlog[o] += 1.0;
                    cells.push((p, o));
                }
            }
        });
        let mut behind = self.behind.borrow_mut();
        if !behind.as_ref().is_some_and(|(s, _)| s.same(b.known_name())) {
            *behind = Some((b.known_name(), unknown_behind(b)));
        }
        for (p, unseen) in behind.iter().flat_map(|(_, v)| v) {
            if let Some(o) = self.peers.owner(b, *p) {
                backlog[o] += UNKNOWN_WORTH * unseen;
            }
        }
        // The wavefront of `nearest_dirty_or_frontier`, which found no work here, numbers the
        // whole area reachable from this agent.
        let here = view.pos;
        let best = cells
            .iter()
            .filter(|(p, _)| *p != here)
            .filter_map(|(p, o)| Some((backlog[*o] - f64::from(self.fire.distance(*p)?), *p)))
            .max_by(|(v, p), (w, q)| v.total_cmp(w).then(q.cmp(p)));
        match best {
            Some((v, p)) if v > 0.0 => vec![p],
            _ => Vec::new(),
        }
    }

    /// Heads for `goal` (or nowhere) along a path reconstructed from the last search.
    pub fn set(&mut self, goal: Option<Pos>, rng: &mut ChaCha8Rng) {
        self.goal = goal;
        self.path = goal
            .map(|g| self.fire.path_to(g, rng).into())
            .unwrap_or_default();
    }

    /// The step towards the path's next cell, or staying idle without a path.
    pub fn next(&self, view: &View<'_>) -> Decision {
        match self.path.front() {
            Some(next) => Decision {
                action: Action::between(view.pos, *next).expect("paths step to neighbours"),
                goal: self.goal,
            },
            None => Decision::IDLE,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use robowire_proto::ids::{AgentId, Tick};
    use robowire_proto::world_to_agent::Observation;

    fn obs() -> Observation {
        crate::policy::test_observation()
    }

    /// Agent 0's view at tick 1, standing at (0, 0).
    fn at_origin<'a>(
        belief: &'a Belief,
        obs: &'a Observation,
        claims: &'a [crate::policy::Claim],
        peer_pos: &'a [Pos],
    ) -> View<'a> {
        View {
            tick: Tick(1),
            pos: Pos::new(0, 0),
            belief,
            obs,
            me: AgentId(0),
            claims,
            peer_pos,
        }
    }

    /// A hallway two cells high, x = 0..=20, read clean, with dirty cells at `dirty`.
    fn hall(dirty: &[Pos]) -> Belief {
        let mut b = hall_open_east(dirty);
        b.mark_obstacle(Pos::new(21, 0));
        b.mark_obstacle(Pos::new(21, 1));
        b
    }

    /// [`hall`] with its east end, x = 21, never sensed.
    fn hall_open_east(dirty: &[Pos]) -> Belief {
        let mut b = Belief::new(0.0);
        for x in 0..=20 {
            for y in 0..=1 {
                let p = Pos::new(x, y);
                b.read(p, dirty.contains(&p));
            }
            b.mark_obstacle(Pos::new(x, -1));
            b.mark_obstacle(Pos::new(x, 2));
        }
        b.mark_obstacle(Pos::new(-1, 0));
        b.mark_obstacle(Pos::new(-1, 1));
        b
    }

    #[test]
    fn a_robot_back_where_it_stood_two_ticks_ago_with_nothing_new_has_turned_round() {
        // In the clean hallway: (0, 0) → (1, 0) → (0, 0), moving each tick, nothing cleaned,
        // no cell learned: turned round on the third tick. Cleaning on the way, or a cell
        // learned (the known count differs), or a step that did not move, is not.
        let b = hall(&[]);
        let mut o = obs();
        let moved = robowire_proto::world_to_agent::Outcome {
            action: Action::Right,
            moved: true,
            blocker: None,
            cleaned: false,
            wrong_mode: None,
        };
        o.last = Some(moved);
        let at = |x: i32| View {
            pos: Pos::new(x, 0),
            ..at_origin(&b, &o, &[], &[])
        };
        let mut sut = Route::default();
        assert!(!sut.turned_round(&at(0)));
        assert!(!sut.turned_round(&at(1)));
        assert!(sut.turned_round(&at(0)));
        assert!(sut.turned_round(&at(1)), "and again the next tick");
        let mut cleaned = o.clone();
        cleaned.last = Some(robowire_proto::world_to_agent::Outcome {
            cleaned: true,
            ..moved
        });
        let mut sut = Route::default();
        assert!(!sut.turned_round(&at(0)));
        assert!(!sut.turned_round(&View {
            obs: &cleaned,
            ..at(1)
        }));
        assert!(!sut.turned_round(&at(0)), "it cleaned (1, 0) on the way");
        let mut more = b.clone();
        more.mark_obstacle(Pos::new(0, 5));
        let mut sut = Route::default();
        assert!(!sut.turned_round(&at(0)));
        assert!(!sut.turned_round(&at(1)));
        assert!(
            !sut.turned_round(&View {
                belief: &more,
                ..at(0)
            }),
            "it learned a cell"
        );
        let mut stayed = o.clone();
        stayed.last = Some(robowire_proto::world_to_agent::Outcome {
            moved: false,
            ..moved
        });
        let mut sut = Route::default();
        assert!(!sut.turned_round(&at(0)));
        assert!(!sut.turned_round(&at(0)));
        assert!(!sut.turned_round(&View {
            obs: &stayed,
            ..at(0)
        }));
    }

    #[test]
    fn a_robot_with_nothing_of_its_own_helps_the_peer_with_the_largest_backlog() {
        // Me at (0, 0); peer P at (4, 0) has one dirty cell, (5, 0); peer Q at (8, 0) has the
        // 20 cells x = 9..=18 of both rows. Every dirty cell is nearer to a peer than to me.
        // Helping P: backlog 1 − 5 moves < 0; helping Q: 20 − 9 moves to (9, 0) = 11, the
        // best (any other cell of Q's is as much backlog and farther).
        let mut dirty = vec![Pos::new(5, 0)];
        for x in 9..=18 {
            dirty.push(Pos::new(x, 0));
            dirty.push(Pos::new(x, 1));
        }
        let b = hall(&dirty);
        let o = obs();
        let peers = [Pos::new(4, 0), Pos::new(8, 0)];
        let view = at_origin(&b, &o, &[], &peers);
        let mut sut = Route::default();
        assert!(sut.yields(&view, Pos::new(5, 0), 5), "P is 1 move from it");
        assert_eq!(sut.nearest_dirty_or_frontier(&view), vec![Pos::new(9, 0)]);
        // The path to it can be read off the search.
        let mut rng = <ChaCha8Rng as rand::SeedableRng>::seed_from_u64(1);
        sut.set(Some(Pos::new(9, 0)), &mut rng);
        assert_eq!(sut.path.len(), 9);
        // With Q's backlog gone, no help pays: the nearest dirty cell is taken as before.
        let b = hall(&[Pos::new(5, 0)]);
        let view = View { belief: &b, ..view };
        assert_eq!(sut.nearest_dirty_or_frontier(&view), vec![Pos::new(5, 0)]);
    }

    #[test]
    fn a_helper_counts_the_unknown_behind_a_peers_frontier() {
        // The hallway x = 0..=20 again, but its east end opens onto never-sensed cells: a wall
        // seen at (40, 0) stretches the known rectangle to x = 40, so the unknown piece is
        // x = 21..=39 by y = -1..=2 (76 cells) plus (40, -1), (40, 1), (40, 2): 79 cells,
        // shared by its two frontier cells (20, 0) and (20, 1).
        // Me at (0, 0); peer P at (6, 0) has the 8 dirty cells x = 7..=10; peer Q at (16, 0)
        // has the 4 dirty cells x = 17..=18 and the 2 frontier cells.
        // Helping P: backlog 8 - 7 moves to (7, 0) = 1. Helping Q: 6 + 79 / 2 = 45.5, less
        // 17 moves to (17, 0) = 28.5: Q. Counting known cells only, Q would be 6 - 17 < 0.
        let dirty: Vec<Pos> = [7, 8, 9, 10, 17, 18]
            .into_iter()
            .flat_map(|x| [Pos::new(x, 0), Pos::new(x, 1)])
            .collect();
        let mut b = hall_open_east(&dirty);
        b.mark_obstacle(Pos::new(40, 0));
        let behind: f64 = unknown_behind(&b).iter().map(|(_, v)| v).sum();
        assert_eq!(behind, 79.0);
        let o = obs();
        let peers = [Pos::new(6, 0), Pos::new(16, 0)];
        let view = at_origin(&b, &o, &[], &peers);
        let mut sut = Route::default();
        assert_eq!(sut.nearest_dirty_or_frontier(&view), vec![Pos::new(17, 0)]);
    }

    #[test]
    fn with_nothing_believed_dirty_the_search_stops_at_the_nearest_frontier() {
        // The hallway read clean with its east end never sensed: the frontier cells are
        // (20, 0), 20 moves away, and (20, 1), 21. No cell is believed dirty, so no wave
        // numbers the whole hallway to prove it: the search for frontier cells stops at its
        // goal layer (and so has no whole wave for later searches to read). One dirty cell,
        // even out of reach, brings the full wave back.
        let b = hall_open_east(&[]);
        assert_eq!(b.believed_dirty_cells(), 0);
        let o = obs();
        let view = at_origin(&b, &o, &[], &[]);
        let mut sut = Route::default();
        assert_eq!(sut.nearest_dirty_or_frontier(&view), vec![Pos::new(20, 0)]);
        assert_eq!(sut.fire.distance(Pos::new(20, 0)), Some(20));
        assert_eq!(sut.fire.later_search(|_, _| true), None);
        let mut b = hall_open_east(&[]);
        b.mark_obstacle(Pos::new(5, 5));
        b.mark_free(Pos::new(5, 6)); // believed dirty by the prior, but out of reach
        assert_eq!(b.believed_dirty_cells(), 1);
        let view = View { belief: &b, ..view };
        assert_eq!(sut.nearest_dirty_or_frontier(&view), vec![Pos::new(20, 0)]);
        assert_eq!(sut.fire.distance(Pos::new(20, 1)), Some(21));
        assert!(sut.fire.later_search(|_, _| true).is_some());
    }

    #[test]
    fn a_cell_known_only_from_a_peer_is_read_when_nothing_else_is_left() {
        // Everything read clean but (15, 1), which only a peer's map told of, and no fresh
        // peer: it is not believed dirty, yet it is the last work there is, so it is the goal.
        let p = Pos::new(15, 1);
        let mut b = Belief::new(0.0);
        b.merge_free(p, robowire_proto::ids::AgentId(1));
        let walls = hall(&[]);
        for y in -1..=2 {
            for x in -1..=21 {
                let q = Pos::new(x, y);
                match walls.known(q) {
                    crate::belief::Known::Obstacle => b.mark_obstacle(q),
                    _ if q != p => b.read(q, false),
                    _ => {}
                }
            }
        }
        assert!(b.unsure(p) && !b.believed_dirty(p));
        let o = obs();
        let claims = [crate::policy::Claim {
            goal: Pos::new(19, 0),
            holder: AgentId(1),
            holder_dist: 0,
        }];
        let view = at_origin(&b, &o, &claims, &[]);
        let mut sut = Route::default();
        assert_eq!(sut.nearest_dirty_or_frontier(&view), vec![p]);
        // Without sharing too.
        let view = View {
            claims: &[],
            ..view
        };
        assert_eq!(sut.nearest_dirty_or_frontier(&view), vec![p]);
    }
}

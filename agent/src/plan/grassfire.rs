//! The grassfire algorithm (the book's Fig. 8.10): a breadth-first wavefront from the robot's
//! cell over the known free cells of its private map, numbering each cell with its distance in
//! moves, until it reaches the nearest cells that satisfy a goal test; then the path is
//! reconstructed backwards from the chosen goal, always stepping to a neighbour whose number is
//! one smaller (ties at random), until the robot's cell.
//!
//! Scratch buffers are kept between searches and stamped per search, so a search costs only the
//! cells it touches.

use crate::belief::{Belief, Stamp};
use rand::seq::SliceRandom;
use rand::Rng;
use robowire_proto::geom::{Action, Pos};
use std::collections::VecDeque;

/// A reusable wavefront search.
#[derive(Clone, Debug, Default)]
pub struct Grassfire {
    min: Pos,
    width: usize,
    height: usize,
    dist: Vec<u32>,
    stamp: Vec<u32>,
    generation: u32,
    /// Cells to spread from, with their positions (saving a division per cell).
    queue: VecDeque<(usize, Pos)>,
    /// The cells the last search took from the queue, with their distances, in order.
    order: Vec<(Pos, u32)>,
    /// The last search found no goal (it numbered everything reachable).
    exhausted: bool,
    source: Pos,
    /// After a flood: the index of the nearest source of every numbered cell.
    owner: Vec<u16>,
    /// `order` and the numbers hold the whole wave from a search through these cells.
    whole: Option<Through>,
}

/// The cells a search of [`Grassfire::search_through`] may pass: those its belief knows free
/// (by their name), less the source's neighbours that robots stand on.
#[derive(Clone, Copy, Debug)]
struct Through {
    free: Stamp,
    source: Pos,
    /// Bit `k`: a robot stands on the source's neighbour towards `Action::MOVES[k]`.
    robots: u8,
}

impl Through {
    fn same(&self, o: &Through) -> bool {
        self.free.same(o.free) && self.source == o.source && self.robots == o.robots
    }
}

impl Grassfire {
    /// An empty search.
    pub fn new() -> Grassfire {
        Grassfire::default()
    }

    fn index(&self, p: Pos) -> Option<usize> {
        let x = p.x - self.min.x;
        let y = p.y - self.min.y;
        (x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height)
            .then(|| y as usize * self.width + x as usize)
    }

    fn reset(&mut self, belief: &Belief, source: Pos) {
        let (min, w, h) = belief.bounds();
        if (min, w, h) != (self.min, self.width, self.height) {
            self.min = min;
            self.width = w;
            self.height = h;
            self.dist = vec![0; w * h];
            self.stamp = vec![0; w * h];
            self.owner = vec![0; w * h];
            self.generation = 0;
        }
        self.generation = self.generation.wrapping_add(1);
        if self.generation == 0 {
            self.stamp.iter_mut().for_each(|s| *s = 0);
            self.generation = 1;
        }
        self.queue.clear();
        self.order.clear();
        self.exhausted = false;
        self.source = source;
        self.whole = None;
    }

    /// Distance of `p` from the source in the last search, if the wavefront reached it.
    pub fn distance(&self, p: Pos) -> Option<u32> {
        self.index(p)
            .filter(|i| self.stamp[*i] == self.generation)
            .map(|i| self.dist[i])
    }

    /// Spreads the wavefront from `source` through cells for which `passable` holds (the source
    /// itself always counts) and returns every cell at the smallest distance for which `is_goal`
    /// holds, in scan order; empty when no goal is reachable. The wave stops after that layer.
    /// With `is_goal` always false it numbers the whole reachable area.
    pub fn search(
        &mut self,
        belief: &Belief,
        source: Pos,
        passable: impl Fn(Pos) -> bool,
        is_goal: impl Fn(Pos) -> bool,
    ) -> Vec<Pos> {
        self.search_by_distance(belief, source, passable, |p, _| is_goal(p))
    }

    /// [`Grassfire::search`] with a goal test that also sees the cell's distance in moves.
    pub fn search_by_distance(
        &mut self,
        belief: &Belief,
        source: Pos,
        passable: impl Fn(Pos) -> bool,
        is_goal: impl Fn(Pos, u32) -> bool,
    ) -> Vec<Pos> {
        self.wave(belief, source, |_, p| passable(p), is_goal)
    }

    /// [`Grassfire::search_by_distance`] with a test of passable cells that also sees the
    /// cell's index in the storage (the belief's, since [`Grassfire::reset`] takes its bounds).
    fn wave(
        &mut self,
        belief: &Belief,
        source: Pos,
        passable: impl Fn(usize, Pos) -> bool,
        is_goal: impl Fn(Pos, u32) -> bool,
    ) -> Vec<Pos> {
        self.reset(belief, source);
        let Some(s) = self.index(source) else {
            return Vec::new();
        };
        let g = self.generation;
        self.stamp[s] = g;
        self.dist[s] = 0;
        self.queue.push_back((s, source));
        let mut goals = Vec::new();
        let mut goal_dist = u32::MAX;
        while let Some((i, p)) = self.queue.pop_front() {
            let d = self.dist[i];
            if d > goal_dist {
                break;
            }
            self.order.push((p, d));
            if d > 0 && is_goal(p, d) {
                goal_dist = d;
                goals.push(p);
                continue;
            }
            if d == goal_dist {
                continue;
            }
            self.spread(i, p, &passable);
        }
        self.exhausted = goals.is_empty();
        goals
    }

    /// [`Grassfire::search_by_distance`] through the cells `belief` knows free, less the
    /// source's neighbours on which robots stand (bit `k` of `robots`: the neighbour towards
    /// `Action::MOVES[k]`). When the last search of this wavefront went through the same cells
    /// from the same source and found nothing — so it numbered the whole reachable area —
    /// the wave is not spread again: the goals are read off the cells in the order it reached
    /// them ([`Grassfire::later_search`]), the same goals, and the numbers left give the same
    /// paths. A robot with nothing left to do searches every tick; this way only the first
    /// search costs the whole area.
    pub fn search_through(
        &mut self,
        belief: &Belief,
        source: Pos,
        robots: u8,
        is_goal: impl Fn(Pos, u32) -> bool,
    ) -> Vec<Pos> {
        let key = Through {
            free: belief.free_cells(),
            source,
            robots,
        };
        if self.whole.is_some_and(|w| w.same(&key)) {
            let goals = self.scan(is_goal);
            self.exhausted = goals.is_empty();
            return goals;
        }
        let blocked: [Option<Pos>; 4] = std::array::from_fn(|k| {
            (robots & (1 << k) != 0).then(|| source.step(Action::MOVES[k]))
        });
        let known = belief.storage_known();
        let passable = |i: usize, p: Pos| {
            known[i] == crate::belief::derived::FREE && !blocked.contains(&Some(p))
        };
        let goals = self.wave(belief, source, passable, is_goal);
        self.whole = self.exhausted.then_some(key);
        goals
    }

    /// After a search that found no goal — so it numbered the whole area reachable from its
    /// source — the goals a search from the same source through the same cells with
    /// `is_goal` would return, in the same order: the cells come in the order the wave
    /// reached them, which is that search's order up to its goal layer. `None` when the last
    /// search found a goal (it stopped early). A plan of searches tried in turn thus costs one
    /// wavefront, and the numbers left give each later goal's path as its own search would (a
    /// path steps only through smaller numbers).
    pub fn later_search(&self, is_goal: impl Fn(Pos, u32) -> bool) -> Option<Vec<Pos>> {
        self.exhausted.then(|| self.scan(is_goal))
    }

    /// The cells of `order` at the smallest distance for which `is_goal` holds.
    fn scan(&self, is_goal: impl Fn(Pos, u32) -> bool) -> Vec<Pos> {
        let mut goals = Vec::new();
        let mut layer = u32::MAX;
        for &(p, d) in &self.order {
            if d > layer {
                break;
            }
            if d > 0 && is_goal(p, d) {
                layer = d;
                goals.push(p);
            }
        }
        goals
    }

    /// Numbers the unnumbered passable neighbours of cell `i` one more than it (and gives them
    /// its owner), and queues them.
    fn spread(&mut self, i: usize, p: Pos, passable: &impl Fn(usize, Pos) -> bool) {
        let (g, d) = (self.generation, self.dist[i]);
        let (x, y) = ((p.x - self.min.x) as usize, (p.y - self.min.y) as usize);
        for a in Action::MOVES {
            // The neighbour's index from this cell's, when it lies inside the bounds.
            let j = match a.delta() {
                (0, -1) if y > 0 => i - self.width,
                (0, 1) if y + 1 < self.height => i + self.width,
                (-1, 0) if x > 0 => i - 1,
                (1, 0) if x + 1 < self.width => i + 1,
                _ => continue,
            };
            let n = p.step(a);
            if self.stamp[j] != g && passable(j, n) {
                self.stamp[j] = g;
                self.dist[j] = d + 1;
                self.owner[j] = self.owner[i];
                self.queue.push_back((j, n));
            }
        }
    }

    /// Numbers every cell reachable from any of `sources` through cells for which `passable`
    /// holds with its distance in moves to the nearest source (a multi-source wavefront: the
    /// geodesic Voronoi distance of a set of robots). Sources outside the map's bounds are
    /// skipped; read the result with [`Grassfire::distance`]. Paths are not meaningful after
    /// a flood.
    pub fn flood(&mut self, belief: &Belief, sources: &[Pos], passable: impl Fn(Pos) -> bool) {
        self.flood_start(belief, sources);
        self.flood_until(u32::MAX, passable);
    }

    /// The start of a flood spread on demand: numbers the sources 0 and spreads nothing yet
    /// ([`Grassfire::flood_until`] spreads).
    pub fn flood_start(&mut self, belief: &Belief, sources: &[Pos]) {
        self.reset(belief, sources.first().copied().unwrap_or_default());
        let g = self.generation;
        for (k, s) in sources.iter().enumerate() {
            if let Some(i) = self.index(*s) {
                if self.stamp[i] != g {
                    self.stamp[i] = g;
                    self.dist[i] = 0;
                    self.owner[i] = k as u16;
                    self.queue.push_back((i, *s));
                }
            }
        }
    }

    /// Spreads the flood begun by [`Grassfire::flood_start`] until every cell within `depth`
    /// moves of a source is numbered. The wave is breadth first and is only paused between
    /// cells, so every number and owner it has given is what the whole flood gives, and a
    /// cell it has not numbered lies more than `depth` moves from every source.
    pub fn flood_until(&mut self, depth: u32, passable: impl Fn(Pos) -> bool) {
        while let Some(&(i, p)) = self.queue.front() {
            if self.dist[i] >= depth {
                break;
            }
            self.queue.pop_front();
            self.spread(i, p, &|_, n| passable(n));
        }
    }

    /// After [`Grassfire::flood`]: the index (in `sources`) of the source nearest to `p`.
    pub fn owner(&self, p: Pos) -> Option<usize> {
        self.index(p)
            .filter(|i| self.stamp[*i] == self.generation)
            .map(|i| self.owner[i] as usize)
    }

    /// The path from the source (excluded) to `goal` (included), reconstructed backwards from
    /// the goal by stepping each time to a neighbour numbered one less, ties at random. Empty
    /// when the last search did not reach `goal`.
    pub fn path_to(&self, goal: Pos, rng: &mut impl Rng) -> Vec<Pos> {
        let Some(mut d) = self.distance(goal) else {
            return Vec::new();
        };
        let mut path = Vec::with_capacity(d as usize + 1);
        path.push(goal);
        let mut at = goal;
        let mut options = Vec::with_capacity(4);
        while d > 0 {
            options.clear();
            for a in Action::MOVES {
                let n = at.step(a);
                if self.distance(n) == Some(d - 1) {
                    options.push(n);
                }
            }
            at = *options
                .choose(rng)
                .expect("a numbered cell has a smaller neighbour");
            d -= 1;
            path.push(at);
        }
        path.pop(); // the source
        path.reverse();
        path
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// A hand-drawn map in the agent's frame: `#` obstacle, `.` free, `G` free goal, `S` source.
    fn belief(rows: &[&str]) -> (Belief, Pos, Vec<Pos>) {
        let mut b = Belief::new(0.0);
        let mut source = Pos::new(0, 0);
        let mut goals = Vec::new();
        for (y, r) in rows.iter().enumerate() {
            for (x, c) in r.chars().enumerate() {
                let p = Pos::new(x as i32, y as i32);
                match c {
                    '#' => b.mark_obstacle(p),
                    '.' | 'G' | 'S' => {
                        b.read(p, c == 'G');
                        if c == 'G' {
                            goals.push(p);
                        }
                        if c == 'S' {
                            source = p;
                        }
                    }
                    _ => unreachable!(),
                }
            }
        }
        (b, source, goals)
    }

    #[test]
    fn one_wavefront_answers_searches_tried_in_order_as_each_alone_would() {
        let (b, s, _) = belief(&[
            "S...#.....",
            ".##.#.###.",
            "....#...#.",
            ".#.....##.",
            ".#.##.....",
            "..........",
        ]);
        let passable = |p: Pos| b.is_free(p);
        let far = |p: Pos, d: u32| d >= 7 && (p.x + p.y) % 3 == 0;
        let nowhere = |_: Pos, _: u32| false;
        let column = |p: Pos, _: u32| p.x == 9;
        let row = |p: Pos, d: u32| p.y == 5 && d > 4;
        let plans: [[&dyn Fn(Pos, u32) -> bool; 3]; 3] = [
            [&far, &column, &row],
            [&nowhere, &column, &row],
            [&nowhere, &nowhere, &row],
        ];
        for tests in plans {
            let mut sut = Grassfire::new();
            let first = sut.search_by_distance(&b, s, passable, tests[0]);
            // The first test with goals wins; each answer is the one its own search gives.
            let (k, goals) = if first.is_empty() {
                let later = |k: usize| sut.later_search(tests[k]).unwrap();
                (1..3)
                    .map(|k| (k, later(k)))
                    .find(|(_, g)| !g.is_empty())
                    .unwrap()
            } else {
                assert_eq!(sut.later_search(tests[1]), None, "it stopped early");
                (0, first)
            };
            let mut alone = Grassfire::new();
            assert_eq!(goals, alone.search_by_distance(&b, s, passable, tests[k]));
            // And the paths read off the shared numbers are the same, draw for draw.
            for g in &goals {
                let (mut r1, mut r2) = (ChaCha8Rng::seed_from_u64(4), ChaCha8Rng::seed_from_u64(4));
                assert_eq!(sut.path_to(*g, &mut r1), alone.path_to(*g, &mut r2));
            }
        }
    }

    #[test]
    fn the_wavefront_numbers_cells_by_moves_around_walls() {
        // Like Fig. 8.10: the wall forces a detour, so the goal behind it is 6 moves away
        // although it is 2 cells from the source.
        let (b, s, _) = belief(&["S#G", ".#.", "..."]);
        let mut sut = Grassfire::new();
        let goals = sut.search(&b, s, |p| b.is_free(p), |p| b.believed_dirty(p));
        assert_eq!(goals, vec![Pos::new(2, 0)]);
        assert_eq!(sut.distance(Pos::new(0, 1)), Some(1));
        assert_eq!(sut.distance(Pos::new(0, 2)), Some(2));
        assert_eq!(sut.distance(Pos::new(1, 2)), Some(3));
        assert_eq!(sut.distance(Pos::new(2, 2)), Some(4));
        assert_eq!(sut.distance(Pos::new(2, 1)), Some(5));
        assert_eq!(sut.distance(Pos::new(2, 0)), Some(6));
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let path = sut.path_to(Pos::new(2, 0), &mut rng);
        assert_eq!(
            path,
            vec![
                Pos::new(0, 1),
                Pos::new(0, 2),
                Pos::new(1, 2),
                Pos::new(2, 2),
                Pos::new(2, 1),
                Pos::new(2, 0)
            ]
        );
    }

    #[test]
    fn with_two_goals_the_nearer_wins_and_equal_ones_are_all_returned() {
        let (b, s, _) = belief(&["G....", ".....", "..S..", ".....", "....G"]);
        let mut sut = Grassfire::new();
        let goals = sut.search(&b, s, |p| b.is_free(p), |p| b.believed_dirty(p));
        assert_eq!(
            goals,
            vec![Pos::new(0, 0), Pos::new(4, 4)],
            "both 4 moves away"
        );
        let (b, s, _) = belief(&["G....", ".....", "...S.", ".....", "....G"]);
        let goals = sut.search(&b, s, |p| b.is_free(p), |p| b.believed_dirty(p));
        assert_eq!(goals, vec![Pos::new(4, 4)], "3 moves against 5");
    }

    #[test]
    fn reconstructed_paths_descend_one_step_at_a_time_and_break_ties_at_random() {
        let (b, s, _) = belief(&["S...", "....", "...G"]);
        let mut sut = Grassfire::new();
        let goals = sut.search(&b, s, |p| b.is_free(p), |p| b.believed_dirty(p));
        let mut seen = std::collections::HashSet::new();
        for seed in 0..20 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let path = sut.path_to(goals[0], &mut rng);
            assert_eq!(path.len(), 5);
            let mut prev = s;
            for (k, p) in path.iter().enumerate() {
                assert_eq!(prev.manhattan(*p), 1);
                assert_eq!(sut.distance(*p), Some(k as u32 + 1));
                prev = *p;
            }
            seen.insert(path);
        }
        assert!(seen.len() > 1, "ties are broken at random");
    }

    #[test]
    fn an_unreachable_goal_gives_nothing() {
        let (b, s, _) = belief(&["S#G"]);
        let mut sut = Grassfire::new();
        assert!(sut
            .search(&b, s, |p| b.is_free(p), |p| b.believed_dirty(p))
            .is_empty());
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        assert!(sut.path_to(Pos::new(2, 0), &mut rng).is_empty());
    }

    #[test]
    fn a_flood_numbers_cells_by_the_nearest_source() {
        // Sources at (0, 0) and (6, 0) of a corridor with a wall stub under (3, 0):
        //   S . . . . . S
        //   . . . # . . .
        // Top row: distances 0 1 2 3 2 1 0, (3, 0) tied at 3, owned by the first source to
        // reach it (source 0, scanned first). (3, 1) is a wall; (2, 1) is 3 from source 0.
        let (b, _, _) = belief(&["S.....G", "...#..."]);
        let mut sut = Grassfire::new();
        sut.flood(&b, &[Pos::new(0, 0), Pos::new(6, 0)], |p| b.is_free(p));
        let row: Vec<Option<u32>> = (0..7).map(|x| sut.distance(Pos::new(x, 0))).collect();
        assert_eq!(
            row,
            [0, 1, 2, 3, 2, 1, 0].map(Some).to_vec(),
            "distance to the nearest source"
        );
        assert_eq!(sut.owner(Pos::new(1, 0)), Some(0));
        assert_eq!(sut.owner(Pos::new(4, 0)), Some(1));
        assert_eq!(sut.owner(Pos::new(3, 0)), Some(0));
        assert_eq!(sut.distance(Pos::new(2, 1)), Some(3));
        assert_eq!(sut.distance(Pos::new(3, 1)), None);
    }

    #[test]
    fn a_flood_paused_between_depths_numbers_what_the_whole_flood_does() {
        // The same corridor: spread to depth 1, every cell within 1 move of a source is
        // numbered, (5, 1), (2, 0) and (3, 0) (2 or 3 moves away) are not yet; spread on,
        // and every number and owner is the whole flood's.
        let (b, _, _) = belief(&["S.....G", "...#..."]);
        let sources = [Pos::new(0, 0), Pos::new(6, 0)];
        let mut whole = Grassfire::new();
        whole.flood(&b, &sources, |p| b.is_free(p));
        let mut sut = Grassfire::new();
        sut.flood_start(&b, &sources);
        sut.flood_until(1, |p| b.is_free(p));
        assert_eq!(sut.distance(Pos::new(1, 0)), Some(1));
        assert_eq!(sut.distance(Pos::new(6, 1)), Some(1));
        assert_eq!(sut.distance(Pos::new(5, 1)), None);
        assert_eq!(sut.distance(Pos::new(2, 0)), None);
        assert_eq!(sut.distance(Pos::new(3, 0)), None);
        sut.flood_until(2, |p| b.is_free(p));
        assert_eq!(sut.distance(Pos::new(2, 0)), Some(2));
        assert_eq!(sut.distance(Pos::new(3, 0)), None);
        sut.flood_until(u32::MAX, |p| b.is_free(p));
        for y in 0..2 {
            for x in 0..7 {
                let p = Pos::new(x, y);
                assert_eq!(sut.distance(p), whole.distance(p), "{p:?}");
                assert_eq!(sut.owner(p), whole.owner(p), "{p:?}");
            }
        }
    }

    #[test]
    fn a_search_through_unchanged_cells_reads_the_last_wave_and_answers_as_a_fresh_one() {
        let (mut b, s, _) = belief(&["S...#....", ".##.#.##.", "....#..#.", ".#......."]);
        let reachable = 27;
        let fresh = |b: &Belief, robots: &[Pos], g: &dyn Fn(Pos, u32) -> bool| {
            let mut f = Grassfire::new();
            let goals = f.search_by_distance(b, s, |p| b.is_free(p) && !robots.contains(&p), g);
            let paths: Vec<_> = goals
                .iter()
                .map(|q| f.path_to(*q, &mut ChaCha8Rng::seed_from_u64(7)))
                .collect();
            (goals, paths)
        };
        let through =
            |sut: &mut Grassfire, b: &Belief, robots: u8, g: &dyn Fn(Pos, u32) -> bool| {
                let goals = sut.search_through(b, s, robots, g);
                let paths: Vec<_> = goals
                    .iter()
                    .map(|q| sut.path_to(*q, &mut ChaCha8Rng::seed_from_u64(7)))
                    .collect();
                (goals, paths)
            };
        let mut sut = Grassfire::new();
        assert!(sut.search_through(&b, s, 0, |_, _| false).is_empty());
        assert_eq!(
            sut.order.len(),
            reachable,
            "nothing found: the whole area numbered"
        );
        let tests: [&dyn Fn(Pos, u32) -> bool; 3] =
            [&|p, _| p.x == 8, &|p, d| p.y == 3 && d > 4, &|p, _| {
                b.believed_dirty(p)
            }];
        for g in tests {
            assert_eq!(through(&mut sut, &b, 0, g), fresh(&b, &[], g));
            assert_eq!(sut.order.len(), reachable, "answered from the last wave");
        }
        // A dirty reading changes no free cell: the wave is read again, and sees the dirt.
        b.read(Pos::new(3, 3), true);
        let dirty = |p: Pos, _: u32| b.believed_dirty(p);
        assert_eq!(through(&mut sut, &b, 0, &dirty).0, vec![Pos::new(3, 3)]);
        assert_eq!(sut.order.len(), reachable);
        // A robot on the source's right-hand neighbour (bit 3: `Action::MOVES[3]`) blocks it:
        // the wave is spread anew, around the robot.
        assert_eq!(Action::MOVES[3].delta(), (1, 0));
        let column = |p: Pos, _: u32| p.x == 3 && p.y == 0;
        let right = [Pos::new(1, 0)];
        assert_eq!(
            through(&mut sut, &b, 1 << 3, &column),
            fresh(&b, &right, &column)
        );
        assert_eq!(sut.distance(Pos::new(3, 0)), Some(7), "the long way round");
        // A cell becomes a wall: the known free cells changed, and so does the wave.
        b.mark_obstacle(Pos::new(3, 1));
        assert!(sut.search_through(&b, s, 0, |_, _| false).is_empty());
        assert_eq!(through(&mut sut, &b, 0, &column), fresh(&b, &[], &column));
        assert_eq!(sut.order.len(), reachable - 1);
    }
}

//! Move resolution: the world's rule for simultaneous moves of many robots.

use robowire_proto::geom::{Action, Pos};
use robowire_proto::ids::AgentId;
use robowire_proto::map::Grid;
use robowire_proto::world_to_agent::Blocker;

/// Resolves simultaneous moves. `moves[i]` is robot `i`'s action (stay for late or idle
/// robots); robots with `present[i] == false` are off the floor and block no one. Rules,
/// applied until nothing changes:
/// 1. a move into an obstacle or off the map is blocked by the obstacle;
/// 2. two robots asking for one cell: the lower id wins, the others are blocked by it;
/// 3. two robots asking for each other's cells would swap through each other: both blocked;
/// 4. a move into a cell whose robot does not leave it is blocked by that robot.
///
/// Moves along a chain or around a cycle of three or more robots all succeed. Returns each
/// robot's blocker (`None` for a robot that moves or stays by choice). Every robot stands on
/// a cell of `grid`. [`Resolver`] does the same with its tables kept from call to call.
pub fn resolve_moves(
    grid: &Grid,
    pos: &[Pos],
    present: &[bool],
    moves: &[Action],
) -> Vec<Option<Blocker>> {
    Resolver::default().resolve(grid, pos, present, moves)
}

/// [`resolve_moves`] with its tables of robots by cell kept between ticks (cleared cell by
/// cell), so that each rule looks robots up by cell instead of comparing every pair: a pass
/// costs O(n), not O(n²).
#[derive(Debug, Default)]
pub struct Resolver {
    /// Robots still moving, by the cell they ask for.
    wanted: ByCell,
    /// Robots leaving their cells, by that cell.
    leaving: ByCell,
    /// Robots present, by their cell.
    standing: ByCell,
}

impl Resolver {
    /// See [`resolve_moves`].
    pub fn resolve(
        &mut self,
        grid: &Grid,
        pos: &[Pos],
        present: &[bool],
        moves: &[Action],
    ) -> Vec<Option<Blocker>> {
        let n = pos.len();
        debug_assert!(pos.iter().all(|p| grid.index(*p).is_some()));
        let mut blocked: Vec<Option<Blocker>> = vec![None; n];
        let target: Vec<Pos> = (0..n).map(|i| pos[i].step(moves[i])).collect();
        let moving = |i: usize, blocked: &[Option<Blocker>]| {
            moves[i] != Action::Stay && blocked[i].is_none()
        };
        for i in 0..n {
            if moves[i] != Action::Stay && !grid.is_free(target[i]) {
                blocked[i] = Some(Blocker::Obstacle);
            }
        }
        // Rule 2: of the robots still moving into a cell, the lowest id is the first listed.
        self.wanted
            .fill(grid, n, |i| moving(i, &blocked).then_some(target[i]));
        for i in 0..n {
            if !moving(i, &blocked) {
                continue;
            }
            match self.wanted.at(grid, target[i]).next() {
                Some(w) if w != i => blocked[i] = Some(Blocker::Robot(AgentId(w as u16))),
                _ => {}
            }
        }
        // Rule 3, pair by pair in the order (i, j > i).
        let leaving = &mut self.leaving;
        leaving.fill(grid, n, |j| (moves[j] != Action::Stay).then_some(pos[j]));
        for i in 0..n {
            if moves[i] == Action::Stay {
                continue;
            }
            for j in leaving.at(grid, target[i]).filter(|&j| j > i) {
                if target[j] == pos[i] {
                    blocked[i] = Some(Blocker::Robot(AgentId(j as u16)));
                    blocked[j] = Some(Blocker::Robot(AgentId(i as u16)));
                }
            }
        }
        // Rule 4 until nothing changes; the first robot present at the cell is the one asked.
        self.standing
            .fill(grid, n, |j| present[j].then_some(pos[j]));
        loop {
            let mut changed = false;
            for i in 0..n {
                if !moving(i, &blocked) {
                    continue;
                }
                if let Some(j) = self.standing.at(grid, target[i]).find(|&j| j != i) {
                    if !moving(j, &blocked) {
                        blocked[i] = Some(Blocker::Robot(AgentId(j as u16)));
                        changed = true;
                    }
                }
            }
            if !changed {
                return blocked;
            }
        }
    }
}

/// The end of a list.
const END: u32 = u32::MAX;

/// Robots by cell: each cell's robots in ascending order, as lists threaded through one
/// entry per robot; only the cells used are cleared for the next fill.
#[derive(Debug, Default)]
struct ByCell {
    /// Per cell, its first robot.
    head: Vec<u32>,
    /// Per robot, the next robot on its cell.
    next: Vec<u32>,
    /// The cells with a list.
    marked: Vec<usize>,
}

impl ByCell {
    /// Lists robot `i` (of `n`) at `cell(i)`, if any.
    fn fill(&mut self, grid: &Grid, n: usize, cell: impl Fn(usize) -> Option<Pos>) {
        if self.head.len() != grid.len() {
            self.head = vec![END; grid.len()];
            self.marked.clear();
        }
        for c in self.marked.drain(..) {
            self.head[c] = END;
        }
        self.next.clear();
        self.next.resize(n, END);
        for i in (0..n).rev() {
            let Some(c) = cell(i).and_then(|p| grid.index(p)) else {
                continue;
            };
            if self.head[c] == END {
                self.marked.push(c);
            }
            self.next[i] = self.head[c];
            self.head[c] = i as u32;
        }
    }

    /// The robots listed at `p`, ascending.
    fn at(&self, grid: &Grid, p: Pos) -> impl Iterator<Item = usize> + '_ {
        let mut k = grid.index(p).map_or(END, |c| self.head[c]);
        std::iter::from_fn(move || {
            (k != END).then(|| {
                let i = k as usize;
                k = self.next[i];
                i
            })
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const A0: AgentId = AgentId(0);
    const A1: AgentId = AgentId(1);

    use crate::fixtures::corridor;

    #[test]
    fn moves_into_obstacles_are_blocked() {
        let g = corridor();
        let sut = resolve_moves(&g, &[Pos::new(1, 1)], &[true], &[Action::Forward]);
        assert_eq!(sut, vec![Some(Blocker::Obstacle)]);
        let sut = resolve_moves(&g, &[Pos::new(1, 1)], &[true], &[Action::Right]);
        assert_eq!(sut, vec![None]);
    }

    #[test]
    fn two_robots_wanting_one_cell_the_lower_id_wins() {
        let g = corridor();
        // (1,1) → right → (2,1) ; (3,1) → left → (2,1)
        let sut = resolve_moves(
            &g,
            &[Pos::new(1, 1), Pos::new(3, 1)],
            &[true; 2],
            &[Action::Right, Action::Left],
        );
        assert_eq!(sut, vec![None, Some(Blocker::Robot(A0))]);
        let sut = resolve_moves(
            &g,
            &[Pos::new(3, 1), Pos::new(1, 1)],
            &[true; 2],
            &[Action::Left, Action::Right],
        );
        assert_eq!(sut, vec![None, Some(Blocker::Robot(A0))]);
    }

    #[test]
    fn robots_never_swap_through_each_other() {
        let g = corridor();
        let sut = resolve_moves(
            &g,
            &[Pos::new(1, 1), Pos::new(2, 1)],
            &[true; 2],
            &[Action::Right, Action::Left],
        );
        assert_eq!(
            sut,
            vec![Some(Blocker::Robot(A1)), Some(Blocker::Robot(A0))]
        );
    }

    #[test]
    fn a_train_of_robots_moves_together_but_stops_behind_a_staying_one() {
        let g = corridor();
        let pos = [Pos::new(1, 1), Pos::new(2, 1), Pos::new(3, 1)];
        let sut = resolve_moves(
            &g,
            &pos,
            &[true; 3],
            &[Action::Right, Action::Right, Action::Right],
        );
        assert_eq!(sut, vec![None, None, None]);
        let sut = resolve_moves(
            &g,
            &pos,
            &[true; 3],
            &[Action::Right, Action::Right, Action::Stay],
        );
        assert_eq!(
            sut,
            vec![
                Some(Blocker::Robot(A1)),
                Some(Blocker::Robot(AgentId(2))),
                None
            ]
        );
        let sut = resolve_moves(
            &g,
            &pos,
            &[true, true, false],
            &[Action::Right, Action::Right, Action::Stay],
        );
        assert_eq!(
            sut,
            vec![None, None, None],
            "a robot off the floor blocks no one"
        );
    }

    /// The rules as first written, comparing every pair of robots: the reference the indexed
    /// version must match.
    fn quadratic(
        grid: &Grid,
        pos: &[Pos],
        present: &[bool],
        moves: &[Action],
    ) -> Vec<Option<Blocker>> {
        let n = pos.len();
        let mut blocked: Vec<Option<Blocker>> = vec![None; n];
        let target: Vec<Pos> = (0..n).map(|i| pos[i].step(moves[i])).collect();
        let moving = |i: usize, b: &[Option<Blocker>]| moves[i] != Action::Stay && b[i].is_none();
        for i in 0..n {
            if moves[i] != Action::Stay && !grid.is_free(target[i]) {
                blocked[i] = Some(Blocker::Obstacle);
            }
        }
        for i in 0..n {
            if moving(i, &blocked) {
                if let Some(w) = (0..i).find(|&j| moving(j, &blocked) && target[j] == target[i]) {
                    blocked[i] = Some(Blocker::Robot(AgentId(w as u16)));
                }
            }
        }
        for i in 0..n {
            for j in i + 1..n {
                let both = moves[i] != Action::Stay && moves[j] != Action::Stay;
                if both && target[i] == pos[j] && target[j] == pos[i] {
                    blocked[i] = Some(Blocker::Robot(AgentId(j as u16)));
                    blocked[j] = Some(Blocker::Robot(AgentId(i as u16)));
                }
            }
        }
        loop {
            let mut changed = false;
            for i in 0..n {
                if !moving(i, &blocked) {
                    continue;
                }
                if let Some(j) = (0..n).find(|&j| j != i && present[j] && pos[j] == target[i]) {
                    if !moving(j, &blocked) {
                        blocked[i] = Some(Blocker::Robot(AgentId(j as u16)));
                        changed = true;
                    }
                }
            }
            if !changed {
                return blocked;
            }
        }
    }

    /// Robots as `(x, y, action, present)` draws on the floor of the property below.
    type Crowd = Vec<(i32, i32, u8, u8)>;

    fn crowd() -> impl proptest::strategy::Strategy<Value = Crowd> {
        proptest::collection::vec((0..5i32, 0..4i32, 0..5u8, 0..4u8), 0..24)
    }

    fn unpack(robots: &Crowd) -> (Vec<Pos>, Vec<bool>, Vec<Action>) {
        use Action::*;
        let pos = robots.iter().map(|r| Pos::new(r.0, r.1)).collect();
        let present = robots.iter().map(|r| r.3 != 0).collect();
        let all = [Stay, Forward, Back, Left, Right];
        let moves = robots.iter().map(|r| all[r.2 as usize]).collect();
        (pos, present, moves)
    }

    proptest::proptest! {
        /// Crowds on a small floor with pillars (robots may share a cell when some are off
        /// the floor): the indexed rules give every robot the blocker the pairwise ones do,
        /// also with tables left over from an earlier crowd.
        #[test]
        fn the_indexed_rules_match_the_pairwise_ones(before in crowd(), robots in crowd()) {
            let g = Grid::from_rows(&[".....", ".@...", "...@.", "....."]).unwrap();
            let (pos, present, moves) = unpack(&robots);
            let want = quadratic(&g, &pos, &present, &moves);
            proptest::prop_assert_eq!(&resolve_moves(&g, &pos, &present, &moves), &want);
            let mut reused = Resolver::default();
            let (p0, s0, m0) = unpack(&before);
            reused.resolve(&g, &p0, &s0, &m0);
            proptest::prop_assert_eq!(&reused.resolve(&g, &pos, &present, &moves), &want);
        }
    }

    #[test]
    fn a_cycle_of_four_rotates() {
        let g = Grid::from_rows(&["..", ".."]).unwrap();
        let pos = [
            Pos::new(0, 0),
            Pos::new(1, 0),
            Pos::new(1, 1),
            Pos::new(0, 1),
        ];
        let sut = resolve_moves(
            &g,
            &pos,
            &[true; 4],
            &[Action::Right, Action::Back, Action::Left, Action::Forward],
        );
        assert_eq!(sut, vec![None; 4]);
    }
}

//! Which live robot stands on each cell: an index of the robots by cell, so that a robot's
//! observation finds the robots next to it without looking at every robot (with 64 robots the
//! scan was 6 % of an in-process tick). It answers as the scan did: the lowest-numbered live
//! robot on the cell.

use super::Robot;
use robowire_proto::geom::Pos;
use robowire_proto::ids::AgentId;
use robowire_proto::map::Grid;

/// No robot on the cell.
const NONE: u16 = u16::MAX;

/// Per cell of the grid, the lowest-numbered live robot on it.
#[derive(Debug, Default)]
pub(super) struct Occupancy {
    by_cell: Vec<u16>,
    /// The cells holding a robot, to be cleared by the next rebuild.
    marked: Vec<usize>,
}

impl Occupancy {
    /// Takes the robots' places in again (after any robot moved, died or came back).
    pub(super) fn rebuild(&mut self, grid: &Grid, robots: &[Robot]) {
        if self.by_cell.len() != grid.len() {
            self.by_cell = vec![NONE; grid.len()];
            self.marked.clear();
        }
        for i in self.marked.drain(..) {
            self.by_cell[i] = NONE;
        }
        for (k, r) in robots.iter().enumerate() {
            let Some(i) = grid.index(r.pos).filter(|_| r.alive) else {
                continue;
            };
            if self.by_cell[i] == NONE {
                self.by_cell[i] = k as u16;
                self.marked.push(i);
            }
        }
    }

    /// The live robot standing on `p`.
    pub(super) fn at(&self, grid: &Grid, p: Pos) -> Option<AgentId> {
        let i = grid.index(p)?;
        let k = *self.by_cell.get(i)?;
        (k != NONE).then_some(AgentId(k))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn robot(x: i32, alive: bool) -> Robot {
        Robot {
            pos: Pos::new(x, 0),
            alive,
            last: None,
            relocalise: false,
        }
    }

    /// As a scan of the robots finds them: the lowest-numbered live one, none for a dead one,
    /// and the old cell free once a robot left it.
    #[test]
    fn the_index_answers_as_a_scan_of_the_robots() {
        let grid = Grid::parse("type octile\nheight 1\nwidth 5\nmap\n.....\n", "test").unwrap();
        let mut robots = vec![
            robot(1, true),
            robot(3, false),
            robot(1, true),
            robot(4, true),
        ];
        let mut o = Occupancy::default();
        o.rebuild(&grid, &robots);
        let scan = |robots: &[Robot], p: Pos| {
            robots
                .iter()
                .position(|r| r.alive && r.pos == p)
                .map(|i| AgentId(i as u16))
        };
        for x in -1..6 {
            let p = Pos::new(x, 0);
            assert_eq!(o.at(&grid, p), scan(&robots, p), "{p:?}");
        }
        assert_eq!(o.at(&grid, Pos::new(1, 0)), Some(AgentId(0)));
        robots[0].pos = Pos::new(0, 0);
        robots[1].alive = true;
        o.rebuild(&grid, &robots);
        for x in -1..6 {
            let p = Pos::new(x, 0);
            assert_eq!(o.at(&grid, p), scan(&robots, p), "{p:?}");
        }
        assert_eq!(o.at(&grid, Pos::new(1, 0)), Some(AgentId(2)));
    }
}

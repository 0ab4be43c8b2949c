//! Where every robot stood, tick by tick (`paths.csv`): the robots' true cells, written by both
//! engines, the same for a run and its in-process twin. Row `tick = 0` holds the start cells;
//! row `tick = t` the cell a robot stood on after tick `t`, for each robot that was live.

use crate::sim::World;
use robowire_proto::geom::Pos;
use std::fmt::Write;

/// The columns of `paths.csv`, in order (`x` to the right, `y` down, in cells of the map).
pub const HEADER: &str = "tick,robot,x,y";

/// Every live robot's cell after every tick, in tick order, then robot order.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Paths {
    rows: Vec<(u64, u16, Pos)>,
}

impl Paths {
    /// Records where the live robots of `world` stand now, as the cells of tick `tick` (the
    /// tick just played, or 0 before the first).
    pub fn record(&mut self, world: &World, tick: u64) {
        for a in world.live() {
            self.rows.push((tick, a.0, world.pose(a)));
        }
    }

    /// The rows recorded: `(tick, robot, cell)`.
    pub fn rows(&self) -> &[(u64, u16, Pos)] {
        &self.rows
    }

    /// The CSV text: [`HEADER`], then one line per robot and tick.
    pub fn to_csv(&self) -> String {
        let mut out = String::with_capacity(16 * (self.rows.len() + 1));
        out.push_str(HEADER);
        out.push('\n');
        for (t, r, p) in &self.rows {
            let _ = writeln!(out, "{t},{r},{},{}", p.x, p.y);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::WorldConfig;
    use robowire_proto::geom::Action;
    use robowire_proto::ids::AgentId;
    use robowire_proto::map::Grid;

    #[test]
    fn the_paths_start_at_tick_0_and_follow_each_live_robot() {
        let grid = Grid::from_rows(&["....", "...."]).unwrap();
        let cfg = WorldConfig {
            agents: 2,
            seed: 1,
            pe: 0.0,
            starts: vec![Pos::new(0, 0), Pos::new(3, 1)],
            target_coverage: 1.0,
            max_ticks: 10,
            oracle: false,
            typed: None,
        };
        let mut world = World::new(grid, &cfg).unwrap();
        let mut paths = Paths::default();
        paths.record(&world, 0);
        world.step(&[
            (AgentId(0), Some(Action::Right)),
            (AgentId(1), Some(Action::Stay)),
        ]);
        paths.record(&world, 1);
        world.mark_dead(AgentId(1));
        world.step(&[(AgentId(0), Some(Action::Right))]);
        paths.record(&world, 2);
        let csv = paths.to_csv();
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], HEADER);
        // The world's moves are absolute (right is +x), and a dead robot leaves the paths.
        assert_eq!(
            &lines[1..],
            ["0,0,0,0", "0,1,3,1", "1,0,1,0", "1,1,3,1", "2,0,2,0"]
        );
    }
}

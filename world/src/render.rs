//! The floor as text, for a terminal: what `robowire replay --tick T` prints.

use crate::sim::World;
use robowire_proto::geom::Pos;

/// The mark of robot `i`: 0-9, then a-z, then A-Z, then `*` for the rest.
pub fn robot_mark(i: usize) -> char {
    const MARKS: &[u8] = b"0123456789abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ";
    MARKS.get(i).map_or('*', |&b| b as char)
}

/// The floor, one line per row (y grows downwards): `#` an obstacle, `.` a dirty free cell, a
/// space a clean one, and each live robot by [`robot_mark`] of its id.
pub fn floor(world: &World) -> String {
    let grid = world.grid();
    let (w, h) = (grid.width(), grid.height());
    let mut rows: Vec<Vec<char>> = (0..h)
        .map(|y| {
            (0..w)
                .map(|x| {
                    let p = Pos::new(x as i32, y as i32);
                    match (grid.is_free(p), world.is_dirty(p)) {
                        (false, _) => '#',
                        (true, true) => '.',
                        (true, false) => ' ',
                    }
                })
                .collect()
        })
        .collect();
    for a in world.live() {
        let p = world.pose(a);
        if let Some(cell) = rows
            .get_mut(p.y as usize)
            .and_then(|r| r.get_mut(p.x as usize))
        {
            *cell = robot_mark(a.index());
        }
    }
    let mut out = String::with_capacity((w + 1) * h);
    for r in rows {
        out.extend(r);
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::WorldConfig;
    use robowire_proto::geom::Action;
    use robowire_proto::ids::AgentId;
    use robowire_proto::map::Grid;

    #[test]
    fn robots_obstacles_clean_and_dirty_cells_are_drawn() {
        let text = "type octile\nheight 3\nwidth 5\nmap\n@@@@@\n@...@\n@@@@@\n";
        let grid = Grid::parse(text, "t").unwrap();
        let s = robowire_proto::scenario::Scenario {
            agents: 1,
            starts: vec![[1, 1]],
            ..Default::default()
        };
        let mut world = World::new(grid, &WorldConfig::from_scenario(&s)).unwrap();
        assert_eq!(floor(&world), "#####\n#0..#\n#####\n");
        world.step(&[(AgentId(0), Some(Action::Right))]);
        assert_eq!(
            floor(&world),
            "#####\n# 0.#\n#####\n",
            "the start cell was cleaned"
        );
        assert_eq!(
            (
                robot_mark(9),
                robot_mark(10),
                robot_mark(36),
                robot_mark(62)
            ),
            ('9', 'a', 'A', '*')
        );
    }
}

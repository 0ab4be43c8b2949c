//! Counting the obstacle cells a straight radio path crosses on the grid.

use robowire_proto::geom::Pos;

/// The cells the segment between the centres of `a` and `b` passes through (both ends
/// excluded), by walking the grid cell by cell (Amanatides–Woo traversal). Where the segment
/// runs exactly through a cell corner, both side cells count (a wall corner blocks a ray).
pub fn crossed(a: Pos, b: Pos) -> Vec<Pos> {
    let mut out = Vec::new();
    for_each_crossed(a, b, |p| out.push(p));
    out
}

/// Calls `f` for each cell of [`crossed`], in order, without allocating.
pub fn for_each_crossed(a: Pos, b: Pos, mut f: impl FnMut(Pos)) {
    let (dx, dy) = ((b.x - a.x) as f64, (b.y - a.y) as f64);
    let steps_x = (b.x - a.x).unsigned_abs();
    let steps_y = (b.y - a.y).unsigned_abs();
    let sx = (b.x - a.x).signum();
    let sy = (b.y - a.y).signum();
    // Parametric distance (0..1) to the first vertical / horizontal cell boundary, and between
    // boundaries.
    let t_dx = if steps_x > 0 {
        1.0 / dx.abs()
    } else {
        f64::INFINITY
    };
    let t_dy = if steps_y > 0 {
        1.0 / dy.abs()
    } else {
        f64::INFINITY
    };
    let (mut t_x, mut t_y) = (0.5 * t_dx, 0.5 * t_dy);
    let mut at = a;
    let mut out = |p: Pos| {
        if p != a && p != b {
            f(p)
        }
    };
    let (mut nx, mut ny) = (0, 0);
    while nx < steps_x || ny < steps_y {
        if (t_x - t_y).abs() < 1e-12 {
            // Through a corner: both neighbours are touched, then the diagonal cell.
            out(Pos::new(at.x + sx, at.y));
            out(Pos::new(at.x, at.y + sy));
            at = Pos::new(at.x + sx, at.y + sy);
            t_x += t_dx;
            t_y += t_dy;
            nx += 1;
            ny += 1;
        } else if t_x < t_y {
            at = Pos::new(at.x + sx, at.y);
            t_x += t_dx;
            nx += 1;
        } else {
            at = Pos::new(at.x, at.y + sy);
            t_y += t_dy;
            ny += 1;
        }
        if at != b {
            out(at);
        }
    }
}

/// How many obstacle cells the straight path from `a` to `b` crosses.
pub fn count(a: Pos, b: Pos, blocked: impl Fn(Pos) -> bool) -> u32 {
    let mut n = 0;
    for_each_crossed(a, b, |p| n += u32::from(blocked(p)));
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_straight_row_crosses_the_cells_between() {
        assert_eq!(
            crossed(Pos::new(0, 0), Pos::new(3, 0)),
            vec![Pos::new(1, 0), Pos::new(2, 0)]
        );
        assert_eq!(
            crossed(Pos::new(2, 5), Pos::new(2, 2)),
            vec![Pos::new(2, 4), Pos::new(2, 3)]
        );
        assert!(crossed(Pos::new(0, 0), Pos::new(1, 0)).is_empty());
    }

    #[test]
    fn a_diagonal_through_corners_touches_both_side_cells() {
        let c = crossed(Pos::new(0, 0), Pos::new(2, 2));
        assert_eq!(
            c,
            vec![
                Pos::new(1, 0),
                Pos::new(0, 1),
                Pos::new(1, 1),
                Pos::new(2, 1),
                Pos::new(1, 2)
            ]
        );
    }

    #[test]
    fn walls_are_counted_on_a_small_grid() {
        // Two vertical walls at x = 3 and x = 6 (rows 0..5); a link along row 2 from x = 1 to
        // x = 8 crosses both; a link from (1,2) to (2,4) crosses none.
        let blocked = |p: Pos| (p.x == 3 || p.x == 6) && (0..5).contains(&p.y);
        assert_eq!(count(Pos::new(1, 2), Pos::new(8, 2), blocked), 2);
        assert_eq!(count(Pos::new(1, 2), Pos::new(2, 4), blocked), 0);
        // A shallow slope from (0,0) to (9,1) crosses x = 3 and x = 6 once each.
        assert_eq!(count(Pos::new(0, 0), Pos::new(9, 1), blocked), 2);
    }
}

//! Where the access points stand.

use robowire_proto::geom::Pos;

/// The access points' cells: the scenario's `fl.access_points`, each checked to be a free
/// cell of the floor (the error names the entry), or when it lists none the one of
/// [`access_point`].
pub fn access_points(
    grid: &robowire_proto::map::Grid,
    fl: &robowire_proto::scenario::FlConfig,
) -> Result<Vec<Pos>, String> {
    if fl.access_points.is_empty() {
        return Ok(vec![access_point(grid)]);
    }
    fl.access_points
        .iter()
        .enumerate()
        .map(|(i, [x, y])| {
            let p = Pos::new(*x, *y);
            if grid.is_free(p) {
                Ok(p)
            } else {
                Err(format!(
                    "fl.access_points[{i}] = [{x}, {y}] is not a free cell of the map"
                ))
            }
        })
        .collect()
}

/// The default access point's cell: the free cell nearest the floor's centre (ties: the first
/// in row order).
pub fn access_point(grid: &robowire_proto::map::Grid) -> Pos {
    let c = Pos::new(grid.width() as i32 / 2, grid.height() as i32 / 2);
    (0..grid.len())
        .map(|i| grid.pos(i))
        .filter(|p| grid.is_free(*p))
        .min_by_key(|p| p.manhattan(c))
        .expect("a floor has a free cell")
}

//! Small grids shared by the world's unit tests.

use robowire_proto::map::Grid;

/// A 6 × 4 floor: seven free cells, connected through the top row.
pub fn corridor() -> Grid {
    Grid::from_rows(&["@@@@@@", "@....@", "@.@..@", "@@@@@@"]).unwrap()
}

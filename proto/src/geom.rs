//! Grid geometry shared by the world (absolute cells) and the agents (cells of their private
//! reference): positions and the book's action set (Eq. 8.16).

use serde::{Deserialize, Serialize};
use std::fmt;

/// A grid cell: `x` is the column (growing east), `y` the row (growing south). In the world
/// it is absolute; in an agent it is relative to the agent's start cell.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize, Default,
)]
pub struct Pos {
    /// Column.
    pub x: i32,
    /// Row.
    pub y: i32,
}

impl Pos {
    /// A position from column and row.
    pub const fn new(x: i32, y: i32) -> Self {
        Pos { x, y }
    }

    /// The cell one step away in the direction of `action` (itself for [`Action::Stay`]).
    pub fn step(self, action: Action) -> Pos {
        let (dx, dy) = action.delta();
        Pos::new(self.x + dx, self.y + dy)
    }

    /// Manhattan distance `|dx| + |dy|` (the book's `md`, Eq. 8.23).
    pub fn manhattan(self, other: Pos) -> u32 {
        self.x.abs_diff(other.x) + self.y.abs_diff(other.y)
    }

    /// `self - other`, componentwise.
    pub fn minus(self, other: Pos) -> Pos {
        Pos::new(self.x - other.x, self.y - other.y)
    }

    /// `self + other`, componentwise.
    pub fn plus(self, other: Pos) -> Pos {
        Pos::new(self.x + other.x, self.y + other.y)
    }
}

impl fmt::Display for Pos {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "({}, {})", self.x, self.y)
    }
}

/// The action set of the book's Eq. 8.16: stay, forward, back, left, right.
///
/// All robots share one compass (their private references differ by a translation only), so
/// the four moves are absolute directions: forward = north (row − 1), back = south (row + 1),
/// left = west (column − 1), right = east (column + 1).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum Action {
    /// Stay in the current cell.
    Stay,
    /// One cell north.
    Forward,
    /// One cell south.
    Back,
    /// One cell west.
    Left,
    /// One cell east.
    Right,
}

impl Action {
    /// All five actions, in the order of Eq. 8.16.
    pub const ALL: [Action; 5] = [
        Action::Stay,
        Action::Forward,
        Action::Back,
        Action::Left,
        Action::Right,
    ];
    /// The four moves, in the order used for neighbour tables of observations.
    pub const MOVES: [Action; 4] = [Action::Forward, Action::Back, Action::Left, Action::Right];

    /// `(dx, dy)` of this action.
    pub const fn delta(self) -> (i32, i32) {
        match self {
            Action::Stay => (0, 0),
            Action::Forward => (0, -1),
            Action::Back => (0, 1),
            Action::Left => (-1, 0),
            Action::Right => (1, 0),
        }
    }

    /// A small integer code (0..5), stable across versions; used in trace digests.
    pub const fn code(self) -> u8 {
        match self {
            Action::Stay => 0,
            Action::Forward => 1,
            Action::Back => 2,
            Action::Left => 3,
            Action::Right => 4,
        }
    }

    /// The move from `from` to the 4-neighbour `to`, if they are neighbours (or equal: stay).
    pub fn between(from: Pos, to: Pos) -> Option<Action> {
        Action::ALL.into_iter().find(|a| from.step(*a) == to)
    }

    /// The lower-case name used on the command line and in logs.
    pub const fn name(self) -> &'static str {
        match self {
            Action::Stay => "stay",
            Action::Forward => "forward",
            Action::Back => "back",
            Action::Left => "left",
            Action::Right => "right",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moves_are_unit_steps_and_between_inverts_step() {
        let sut = Pos::new(3, 4);
        for a in Action::ALL {
            let n = sut.step(a);
            assert!(sut.manhattan(n) <= 1);
            assert_eq!(Action::between(sut, n), Some(a));
        }
        assert_eq!(Action::between(sut, Pos::new(5, 4)), None);
        assert_eq!(sut.step(Action::Forward), Pos::new(3, 3));
        assert_eq!(sut.step(Action::Right), Pos::new(4, 4));
    }

    #[test]
    fn manhattan_distance_is_sum_of_absolute_differences() {
        assert_eq!(Pos::new(-2, 3).manhattan(Pos::new(4, -1)), 10);
    }
}

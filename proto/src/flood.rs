//! Breadth-first floods over a rectangle of cells, 4-connected (neighbours in the order of
//! [`Action::MOVES`]), indexed row by row (`y · width + x`). One copy for every crate: the
//! floor's connected pieces, the world's rooms, the nearest free cell of a rejoining robot, and
//! the never-sensed pieces of an agent's map.

use crate::geom::{Action, Pos};
use std::collections::VecDeque;

/// The label of a cell that belongs to no piece.
pub const NONE: u32 = u32::MAX;

/// The cell of index `i`.
fn pos(width: usize, i: usize) -> Pos {
    Pos::new((i % width) as i32, (i / width) as i32)
}

/// The index of `p`, if it lies in the `width × height` rectangle.
fn index(width: usize, height: usize, p: Pos) -> Option<usize> {
    (p.x >= 0 && p.y >= 0 && (p.x as usize) < width && (p.y as usize) < height)
        .then(|| p.y as usize * width + p.x as usize)
}

/// Labels the 4-connected pieces of the cells for which `member(index)` holds: a label per
/// cell ([`NONE`] for the others) and each piece's size. Pieces are numbered in the order
/// their first cell comes row by row.
pub fn components(
    width: usize,
    height: usize,
    member: impl Fn(usize) -> bool,
) -> (Vec<u32>, Vec<usize>) {
    let n = width * height;
    let mut label = vec![NONE; n];
    let mut sizes = Vec::new();
    let mut queue = VecDeque::new();
    for start in 0..n {
        if label[start] != NONE || !member(start) {
            continue;
        }
        let id = sizes.len() as u32;
        let mut size = 0;
        label[start] = id;
        queue.push_back(start);
        while let Some(i) = queue.pop_front() {
            size += 1;
            let p = pos(width, i);
            for a in Action::MOVES {
                if let Some(j) = index(width, height, p.step(a)) {
                    if label[j] == NONE && member(j) {
                        label[j] = id;
                        queue.push_back(j);
                    }
                }
            }
        }
        sizes.push(size);
    }
    (label, sizes)
}

/// The first cell, breadth first from `start` through cells where `passable(index)` holds,
/// for which `goal(index)` holds (`start` itself first), or `None`.
pub fn nearest(
    width: usize,
    height: usize,
    start: usize,
    passable: impl Fn(usize) -> bool,
    goal: impl Fn(usize) -> bool,
) -> Option<usize> {
    let mut seen = vec![false; width * height];
    let mut queue = VecDeque::from([start]);
    seen[start] = true;
    while let Some(i) = queue.pop_front() {
        if goal(i) {
            return Some(i);
        }
        let p = pos(width, i);
        for a in Action::MOVES {
            if let Some(j) = index(width, height, p.step(a)).filter(|j| passable(*j)) {
                if !seen[j] {
                    seen[j] = true;
                    queue.push_back(j);
                }
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `#` is a member, `.` is not.
    fn rows(r: &[&str]) -> (usize, usize, Vec<bool>) {
        let cells = r.iter().flat_map(|l| l.chars().map(|c| c == '#')).collect();
        (r[0].len(), r.len(), cells)
    }

    #[test]
    fn pieces_are_4_connected_and_numbered_row_by_row() {
        let (w, h, m) = rows(&["##.#", "#..#", "..##", "#..."]);
        let (label, sizes) = components(w, h, |i| m[i]);
        assert_eq!(sizes, vec![3, 4, 1]);
        assert_eq!(&label[0..4], &[0, 0, NONE, 1]);
        assert_eq!(label[12], 2, "a diagonal neighbour is another piece");
    }

    #[test]
    fn the_nearest_goal_is_found_breadth_first_through_passable_cells() {
        let (w, h, wall) = rows(&["....", ".##.", "...."]);
        // From (1, 0) to the goal (2, 2): around the wall, 4 moves either way.
        let goal = 2 * w + 2;
        let got = nearest(w, h, 1, |i| !wall[i], |i| i == goal);
        assert_eq!(got, Some(goal));
        assert_eq!(nearest(w, h, 1, |i| !wall[i], |i| i == 1), Some(1));
        assert_eq!(nearest(w, h, 1, |i| !wall[i], |i| wall[i]), None);
    }
}

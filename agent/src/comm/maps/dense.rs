//! A peer's map as dense rows of packed codes instead of hash maps: taking in a keyframe (every
//! fact the peer knows, most of them heard before) costs an index per fact, not a hash look-up.
//! A code is a `u32`; the rare fact whose tick does not fit one (only a foreign or corrupt
//! frame dates a cleaning past `u32::MAX / 2` ticks) is kept exactly in a side table.

use robowire_proto::frame::CellFact;
use robowire_proto::geom::Pos;
use robowire_proto::ids::Tick;
use rustc_hash::FxHashMap as HashMap;

/// A grid of `u32` codes (0: nothing) over a bounding box in the peer's frame that grows by at
/// least half of a side when a cell falls outside it.
#[derive(Clone, Debug, Default)]
pub(super) struct Dense {
    min: Pos,
    width: i32,
    height: i32,
    codes: Vec<u32>,
}

impl Dense {
    fn index(&self, p: Pos) -> Option<usize> {
        let (x, y) = (p.x - self.min.x, p.y - self.min.y);
        (x >= 0 && y >= 0 && x < self.width && y < self.height)
            .then(|| y as usize * self.width as usize + x as usize)
    }

    /// The code at `p` (0 outside the box).
    pub(super) fn get(&self, p: Pos) -> u32 {
        self.index(p).map_or(0, |i| self.codes[i])
    }

    /// Sets the code at `p`, growing the box to hold it.
    pub(super) fn set(&mut self, p: Pos, code: u32) {
        let i = match self.index(p) {
            Some(i) => i,
            None => {
                self.grow_to(p);
                self.index(p).expect("grown")
            }
        };
        self.codes[i] = code;
    }

    /// One side's new range `(min, len)` holding `v`: grown by at least half its length (so
    /// that growing is amortised), never shrunk.
    fn side(min: i32, len: i32, v: i32) -> (i32, i32) {
        if len == 0 {
            return (v, 1);
        }
        let more = (len / 2).max(8);
        if v < min {
            let lo = v.min(min - more);
            (lo, len + (min - lo))
        } else if v >= min + len {
            (min, (v - min + 1).max(len + more))
        } else {
            (min, len)
        }
    }

    fn grow_to(&mut self, p: Pos) {
        let (mx, w) = Dense::side(self.min.x, self.width, p.x);
        let (my, h) = Dense::side(self.min.y, self.height, p.y);
        let mut codes = vec![0; w as usize * h as usize];
        for y in 0..self.height {
            let from = y as usize * self.width as usize;
            let to = (y + self.min.y - my) as usize * w as usize + (self.min.x - mx) as usize;
            codes[to..to + self.width as usize]
                .copy_from_slice(&self.codes[from..from + self.width as usize]);
        }
        (self.min, self.width, self.height, self.codes) = (Pos::new(mx, my), w, h, codes);
    }

    /// Every cell with a code, with it, row by row.
    pub(super) fn iter(&self) -> impl Iterator<Item = (Pos, u32)> + '_ {
        let w = self.width.max(1) as usize;
        self.codes
            .iter()
            .enumerate()
            .filter(|(_, c)| **c != 0)
            .map(move |(i, c)| {
                let (x, y) = ((i % w) as i32, (i / w) as i32);
                (Pos::new(self.min.x + x, self.min.y + y), *c)
            })
    }

    /// Every cell with a code, with it, column by column (the order of [`Pos`]).
    pub(super) fn iter_sorted(&self) -> impl Iterator<Item = (Pos, u32)> + '_ {
        (0..self.width).flat_map(move |x| {
            (0..self.height).filter_map(move |y| {
                let p = Pos::new(self.min.x + x, self.min.y + y);
                let c = self.codes[y as usize * self.width as usize + x as usize];
                (c != 0).then_some((p, c))
            })
        })
    }
}

/// The code of a cell whose value is kept in a side table.
pub(super) const ASIDE: u32 = u32::MAX;
/// Ticks below this fit a code.
const FITS: u64 = (u32::MAX as u64 - 8) / 2;

/// A fact's code: 1 free, 2 obstacle, `3 + 2t` cleaned at `t`, `4 + 2t` scrubbed at `t`;
/// [`ASIDE`] when `t` does not fit.
pub(super) fn fact_code(f: CellFact) -> u32 {
    match f {
        CellFact::Free => 1,
        CellFact::Obstacle => 2,
        CellFact::Cleaned(t) if t.0 < FITS => 3 + 2 * t.0 as u32,
        CellFact::Scrubbed(t) if t.0 < FITS => 4 + 2 * t.0 as u32,
        CellFact::Cleaned(_) | CellFact::Scrubbed(_) => ASIDE,
    }
}

/// The fact of a code other than 0 and [`ASIDE`].
pub(super) fn code_fact(c: u32) -> CellFact {
    match c {
        1 => CellFact::Free,
        2 => CellFact::Obstacle,
        c if c % 2 == 1 => CellFact::Cleaned(Tick(((c - 3) / 2) as u64)),
        c => CellFact::Scrubbed(Tick(((c - 4) / 2) as u64)),
    }
}

/// A cleaning's code, `1 + 2t + scrubbed`; [`ASIDE`] when `t` does not fit.
pub(super) fn clean_code((t, scrubbed): (Tick, bool)) -> u32 {
    if t.0 < FITS {
        1 + 2 * t.0 as u32 + u32::from(scrubbed)
    } else {
        ASIDE
    }
}

/// The cleaning of a code other than 0 and [`ASIDE`].
pub(super) fn code_clean(c: u32) -> (Tick, bool) {
    (Tick(((c - 1) / 2) as u64), (c - 1) % 2 == 1)
}

/// Codes of one kind of value with a side table for those that do not fit a code.
#[derive(Clone, Debug)]
pub(super) struct Packed<T> {
    pub(super) grid: Dense,
    aside: HashMap<Pos, T>,
    encode: fn(T) -> u32,
    decode: fn(u32) -> T,
}

impl<T: Copy> Packed<T> {
    pub(super) fn new(encode: fn(T) -> u32, decode: fn(u32) -> T) -> Packed<T> {
        Packed {
            grid: Dense::default(),
            aside: HashMap::default(),
            encode,
            decode,
        }
    }

    fn value(&self, p: Pos, c: u32) -> Option<T> {
        match c {
            0 => None,
            ASIDE => self.aside.get(&p).copied(),
            c => Some((self.decode)(c)),
        }
    }

    /// The value at `p`.
    pub(super) fn get(&self, p: Pos) -> Option<T> {
        self.value(p, self.grid.get(p))
    }

    /// Sets the value at `p`.
    pub(super) fn set(&mut self, p: Pos, v: T) {
        let c = (self.encode)(v);
        if c == ASIDE {
            self.aside.insert(p, v);
        } else if self.grid.get(p) == ASIDE {
            self.aside.remove(&p);
        }
        self.grid.set(p, c);
    }

    /// Every value, row by row.
    pub(super) fn iter(&self) -> impl Iterator<Item = (Pos, T)> + '_ {
        self.grid
            .iter()
            .map(|(p, c)| (p, self.value(p, c).expect("a code is a value")))
    }

    /// Every value, in the order of [`Pos`].
    pub(super) fn iter_sorted(&self) -> impl Iterator<Item = (Pos, T)> + '_ {
        self.grid
            .iter_sorted()
            .map(|(p, c)| (p, self.value(p, c).expect("a code is a value")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_fact_and_cleaning_survives_its_code() {
        for f in [
            CellFact::Free,
            CellFact::Obstacle,
            CellFact::Cleaned(Tick(0)),
            CellFact::Scrubbed(Tick(0)),
            CellFact::Cleaned(Tick(41)),
            CellFact::Scrubbed(Tick(FITS - 1)),
        ] {
            assert_eq!(code_fact(fact_code(f)), f);
        }
        assert_eq!(fact_code(CellFact::Cleaned(Tick(FITS))), ASIDE);
        for c in [
            (Tick(0), false),
            (Tick(0), true),
            (Tick(9), true),
            (Tick(FITS - 1), false),
        ] {
            assert_eq!(code_clean(clean_code(c)), c);
        }
        assert_eq!(clean_code((Tick(u64::MAX), true)), ASIDE);
    }

    #[test]
    fn values_that_do_not_fit_a_code_are_kept_exactly() {
        let mut m = Packed::new(fact_code, code_fact);
        let far = CellFact::Scrubbed(Tick(u64::MAX));
        m.set(Pos::new(-3, 7), far);
        m.set(Pos::new(2, 2), CellFact::Free);
        assert_eq!(m.get(Pos::new(-3, 7)), Some(far));
        m.set(Pos::new(-3, 7), CellFact::Obstacle);
        assert_eq!(m.get(Pos::new(-3, 7)), Some(CellFact::Obstacle));
        assert!(m.aside.is_empty());
    }

    #[test]
    fn the_box_grows_every_way_and_keeps_what_it_held() {
        let mut d = Dense::default();
        let cells = [(0, 0), (-40, 3), (17, -25), (100, 90), (-1, -1)];
        for (k, (x, y)) in cells.iter().enumerate() {
            d.set(Pos::new(*x, *y), k as u32 + 1);
        }
        for (k, (x, y)) in cells.iter().enumerate() {
            assert_eq!(d.get(Pos::new(*x, *y)), k as u32 + 1);
        }
        assert_eq!(d.get(Pos::new(5, 5)), 0);
        assert_eq!(d.get(Pos::new(1000, 5)), 0);
        let mut sorted: Vec<Pos> = cells.iter().map(|(x, y)| Pos::new(*x, *y)).collect();
        sorted.sort();
        let listed: Vec<Pos> = d.iter_sorted().map(|(p, _)| p).collect();
        assert_eq!(listed, sorted);
        assert_eq!(d.iter().count(), cells.len());
    }
}

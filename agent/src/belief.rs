//! The agent's private reference: an occupancy grid whose origin (0, 0) is the agent's start
//! cell, growing as it explores, with a dirt belief per known free cell. The agent knows no map
//! and no absolute position; everything here is in its own frame.

use robowire_proto::geom::{Action, Pos};
use robowire_proto::ids::Tick;
use robowire_proto::world_to_agent::Observation;
use rustc_hash::FxHashMap as HashMap;

/// What the agent knows of one cell.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum Known {
    /// Never sensed.
    #[default]
    Unknown,
    /// Sensed free.
    Free,
    /// Sensed blocked (obstacle or the edge of the map).
    Obstacle,
}

/// Log-odds of the prior belief that a newly seen cell is dirty: ln(0.9 / 0.1).
const PRIOR_LOG_ODDS: f32 = 2.197_224_5;

#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
struct Cell {
    known: Known,
    /// The agent stood on it (and so cleaned it).
    visited: bool,
    /// Log-odds that the cell is dirty, from readings (Eq. 8.18–8.19 as the sensor model).
    dirty_log_odds: f32,
    /// One past the tick of the last dirty reading (0: never read dirty).
    read_dirty: u32,
    /// Read at least once.
    read: bool,
    /// The aligned peer that said it cleaned the cell (its id + 1; 0: none).
    cleaned_by: u16,
    /// Known free from a peer's map only, not yet read by this agent.
    unsure: bool,
    /// The peer whose merged fact made the cell known (its id + 1), until this agent senses
    /// the cell itself; 0 for cells it sensed (or does not know). See [`provenance`].
    from: u16,
}

/// Makes `c` known free, believed dirty by `prior` if it was unknown; returns what it was.
fn free_cell(c: &mut Cell, prior: f32) -> Known {
    let was = c.known;
    if was == Known::Unknown {
        c.dirty_log_odds = prior;
    }
    c.known = Known::Free;
    was
}

impl Cell {
    /// See [`Belief::believed_dirty`].
    fn believed_dirty(&self) -> bool {
        self.known == Known::Free && !self.visited && self.dirty_log_odds > -1e-3
    }
}

/// The bounding rectangle of the known cells, `(lo, hi)` both included (`lo.x > hi.x`: none),
/// kept as cells become known so that scans skip the storage's empty margins (it doubles).
/// Not stored in checkpoints, since it follows from the cells: `None` until first asked for
/// after one is read.
#[derive(Clone, Debug, Default)]
struct KnownRect(std::cell::Cell<Option<(Pos, Pos)>>);

impl PartialEq for KnownRect {
    /// A cache of the cells: beliefs with equal cells have equal rectangles.
    fn eq(&self, _: &KnownRect) -> bool {
        true
    }
}

impl KnownRect {
    fn empty() -> KnownRect {
        let none = (Pos::new(i32::MAX, i32::MAX), Pos::new(i32::MIN, i32::MIN));
        KnownRect(std::cell::Cell::new(Some(none)))
    }

    /// Takes `p` in, unless the rectangle is still to be worked out.
    fn extend(&self, p: Pos) {
        if let Some((lo, hi)) = self.0.get() {
            let lo = Pos::new(lo.x.min(p.x), lo.y.min(p.y));
            let hi = Pos::new(hi.x.max(p.x), hi.y.max(p.y));
            self.0.set(Some((lo, hi)));
        }
    }
}

/// The private occupancy grid with dirt beliefs. Indexing is dense: the grid is a rectangle
/// that doubles when a cell outside it is written.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Belief {
    min: Pos,
    width: usize,
    height: usize,
    cells: Vec<Cell>,
    /// Evidence of one reading, `ln((1 − pe) / pe)`; infinite when readings are exact.
    weight: f32,
    prior: f32,
    known_free: usize,
    known_blocked: usize,
    /// The tick of the observation being folded in.
    now: u32,
    /// Facts learned since the last [`Belief::take_changes`], for map sharing.
    changes: Vec<(Pos, robowire_proto::frame::CellFact)>,
    /// Cells this agent cleaned, each with the first tick after the one it stood there (clean
    /// from then on) and whether it removed dirt there (scrubbed it): dated facts for
    /// keyframes. Kept apart from the cells, which stay small for the searches that scan them.
    clean_from: HashMap<Pos, (u32, bool)>,
    /// Cells whose first reading was clean, with that tick (see [`Belief::found_clean`]).
    found_clean: Vec<(Pos, u64)>,
    #[serde(skip)]
    rect: KnownRect,
    /// Peers whose merged facts this agent's own sensing contradicted since the last
    /// [`Belief::take_contradicted`].
    #[serde(skip)]
    contradicted: Vec<robowire_proto::ids::AgentId>,
    #[serde(skip)]
    free_cells: Stamp,
    #[serde(skip)]
    known_name: Stamp,
    /// What searches read instead of the cells ([`derived`]).
    #[serde(skip)]
    derived: derived::Derived,
}

impl Belief {
    /// An empty belief for readings with error probability `pe`. Known cells start believed
    /// dirty (every cell is dirty at t = 0) with prior probability 0.9.
    pub fn new(pe: f64) -> Belief {
        let weight = if pe <= 0.0 {
            f32::INFINITY
        } else if pe >= 0.5 {
            0.0
        } else {
            ((1.0 - pe) / pe).ln() as f32
        };
        let mut b = Belief {
            min: Pos::new(-8, -8),
            width: 17,
            height: 17,
            cells: vec![Cell::default(); 17 * 17],
            weight,
            prior: PRIOR_LOG_ODDS,
            known_free: 0,
            known_blocked: 0,
            now: 0,
            changes: Vec::new(),
            found_clean: Vec::new(),
            clean_from: HashMap::default(),
            rect: KnownRect::empty(),
            contradicted: Vec::new(),
            free_cells: Stamp::fresh(),
            known_name: Stamp::fresh(),
            derived: derived::Derived::default(),
        };
        b.mark_free(Pos::new(0, 0));
        b
    }

    fn index(&self, p: Pos) -> Option<usize> {
        let x = p.x - self.min.x;
        let y = p.y - self.min.y;
        (x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height)
            .then(|| y as usize * self.width + x as usize)
    }

    fn cell(&self, p: Pos) -> Cell {
        self.index(p).map(|i| self.cells[i]).unwrap_or_default()
    }

    fn grow_to(&mut self, p: Pos) {
        if self.index(p).is_some() {
            return;
        }
        let mut min = self.min;
        let mut w = self.width as i32;
        let mut h = self.height as i32;
        while p.x < min.x || p.x >= min.x + w {
            if p.x < min.x {
                min.x -= w;
            }
            w *= 2;
        }
        while p.y < min.y || p.y >= min.y + h {
            if p.y < min.y {
                min.y -= h;
            }
            h *= 2;
        }
        let mut cells = vec![Cell::default(); (w * h) as usize];
        for y in 0..self.height {
            for x in 0..self.width {
                let old = self.cells[y * self.width + x];
                let nx = x as i32 + self.min.x - min.x;
                let ny = y as i32 + self.min.y - min.y;
                cells[(ny * w + nx) as usize] = old;
            }
        }
        self.min = min;
        self.width = w as usize;
        self.height = h as usize;
        self.cells = cells;
        self.free_cells = Stamp::fresh();
        self.known_name = Stamp::fresh();
        self.derived.forget();
    }

    /// Changes the cell at `p` with `f` (growing the storage to hold it), keeping the facts
    /// [`derived`] from the cells up to date: the one way to change a single cell.
    fn edit<R>(&mut self, p: Pos, f: impl FnOnce(&mut Cell) -> R) -> R {
        self.grow_to(p);
        let i = self.index(p).expect("grown");
        let before = self.cells[i];
        let r = f(&mut self.cells[i]);
        let after = self.cells[i];
        self.derived.changed(i, &before, &after);
        r
    }

    /// Records a cell known free (believed dirty by the prior if it was unknown).
    pub fn mark_free(&mut self, p: Pos) {
        let prior = self.prior;
        let was = self.edit(p, |c| free_cell(c, prior));
        self.became_free(p, was);
    }

    /// `sensed(p, Free)` and then `f` on the cell, in one edit of it (one grow, one index, one
    /// derived update: the updates compose), with the same facts, counts and news in the same
    /// order as the two edits.
    fn sense_free<R>(&mut self, p: Pos, f: impl FnOnce(&mut Cell) -> R) -> R {
        self.grow_to(p);
        let i = self.index(p).expect("grown");
        let before = self.cells[i];
        self.contradicts(before, Known::Free);
        let c = &mut self.cells[i];
        let was = free_cell(c, self.prior);
        c.from = 0;
        let r = f(c);
        let after = *c;
        self.derived.changed(i, &before, &after);
        self.became_free(p, was);
        r
    }

    /// The counts, stamps and news of `p` made known free, when it was `was` before.
    fn became_free(&mut self, p: Pos, was: Known) {
        if was != Known::Free {
            let was_blocked = was == Known::Obstacle;
            self.rect.extend(p);
            self.known_free += 1;
            self.free_cells = Stamp::fresh();
            self.known_name = Stamp::fresh();
            if was_blocked {
                self.known_blocked -= 1;
            }
            self.changes
                .push((p, robowire_proto::frame::CellFact::Free));
        }
    }

    /// What is known of `p`.
    pub fn known(&self, p: Pos) -> Known {
        self.cell(p).known
    }

    /// Known free from a peer's map only ([`Belief::merge_free`]): never read by this
    /// agent, and no aligned peer said it cleaned it.
    pub fn unsure(&self, p: Pos) -> bool {
        let c = self.cell(p);
        c.unsure && !c.read && c.cleaned_by == 0 && !c.visited
    }

    /// Known free.
    pub fn is_free(&self, p: Pos) -> bool {
        self.known(p) == Known::Free
    }

    /// What is known of every cell of the storage, one byte each ([`derived::FREE`],
    /// [`derived::BLOCKED`], 0 for never sensed), row by row over the rectangle
    /// [`Belief::bounds`] gives (for searches that index their own buffers the same way).
    pub fn storage_known(&self) -> &[u8] {
        self.derived.bytes(&self.cells)
    }

    /// How many cells are [believed dirty](Belief::believed_dirty).
    pub fn believed_dirty_cells(&self) -> usize {
        self.derived.dirty(&self.cells)
    }

    /// The agent stood on `p`.
    pub fn visited(&self, p: Pos) -> bool {
        self.cell(p).visited
    }

    /// Known free cells.
    pub fn known_free(&self) -> usize {
        self.known_free
    }

    /// The name of the set of cells known free now ([`Stamp`]).
    pub fn free_cells(&self) -> Stamp {
        self.free_cells
    }

    /// The name of what is known of every cell now (free, blocked or never sensed): fresh
    /// whenever a cell's [`Known`] changes or the storage is laid out anew, as
    /// [`Belief::free_cells`] is for the free cells.
    pub fn known_name(&self) -> Stamp {
        self.known_name
    }

    /// The bounding rectangle of the storage: `(min corner, width, height)`.
    pub fn bounds(&self) -> (Pos, usize, usize) {
        (self.min, self.width, self.height)
    }

    /// Believed dirty: known free, not cleaned by the agent itself, and not more likely clean
    /// than dirty given the readings. An even posterior (the prior and one clean reading
    /// cancel out) still counts as dirty: with noisy readings, dropping such a cell would leave
    /// it dirty for good, while visiting it costs a few ticks at most.
    pub fn believed_dirty(&self, p: Pos) -> bool {
        self.cell(p).believed_dirty()
    }

    /// R+ in the reward map of the Q-learning policies (Eq. 8.17: a cell "not yet cleaned"):
    /// believed dirty, or known free only from an aligned peer's map that did not say it
    /// cleaned it ([`Belief::unsure`]). With sharing, a peer's map brings cells this agent never
    /// sensed; counting them R− would make the book's step 3 (no positive cell left: stop)
    /// stop every robot while rooms whose doors only peers have seen are still dirty.
    pub fn uncleaned(&self, p: Pos) -> bool {
        self.believed_dirty(p) || self.unsure(p)
    }

    /// Readings are noisy (pe > 0), so a cell read clean may still be dirty.
    pub fn noisy(&self) -> bool {
        self.weight.is_finite()
    }

    /// A frontier cell: known free with at least one never-sensed 4-neighbour. Standing on it
    /// (or next to the unknown cell) reveals more of the floor.
    pub fn is_frontier(&self, p: Pos) -> bool {
        let Some(i) = self.index(p) else {
            return false;
        };
        let bytes = self.storage_known();
        if bytes[i] != derived::FREE {
            return false;
        }
        // A neighbour outside the storage was never sensed.
        let (x, y) = ((p.x - self.min.x) as usize, (p.y - self.min.y) as usize);
        (x == 0 || bytes[i - 1] == 0)
            || (x + 1 == self.width || bytes[i + 1] == 0)
            || (y == 0 || bytes[i - self.width] == 0)
            || (y + 1 == self.height || bytes[i + self.width] == 0)
    }

    /// The posterior probability that `p` is dirty (0 for cells the agent cleaned).
    pub fn p_dirty(&self, p: Pos) -> f64 {
        let c = self.cell(p);
        if c.known != Known::Free || c.visited {
            return 0.0;
        }
        1.0 / (1.0 + (-(c.dirty_log_odds as f64)).exp())
    }

    /// Records that the agent stood on `p` for a tick and so cleaned it; `scrubbed`: the world
    /// said it removed dirt there (the cell was dirty until then).
    pub fn mark_cleaned(&mut self, p: Pos, scrubbed: bool) {
        let first = self.sense_free(p, |c| {
            let first = !c.visited;
            c.visited = true;
            c.dirty_log_odds = f32::NEG_INFINITY;
            first
        });
        if first {
            // Called with the next tick's outcome, before that tick's observation: `now` is
            // still the tick it stood here, so the cell is clean from `now + 1`.
            let from = self.now.saturating_add(1);
            self.clean_from.insert(p, (from, scrubbed));
            self.changes.push((p, cleaned_fact(from, scrubbed)));
        }
    }

    /// The tick from which this agent knows `p` clean because it stood there, and whether it
    /// scrubbed it then ([`Belief::mark_cleaned`]).
    pub fn own_clean_from(&self, p: Pos) -> Option<(u64, bool)> {
        self.clean_from
            .get(&p)
            .map(|(from, scrubbed)| (u64::from(*from), *scrubbed))
    }

    /// Every fact this agent knows, for a keyframe.
    pub fn all_facts(&self) -> Vec<(Pos, robowire_proto::frame::CellFact)> {
        use robowire_proto::frame::CellFact;
        let mut out = Vec::new();
        for y in 0..self.height {
            for x in 0..self.width {
                let c = self.cells[y * self.width + x];
                let p = Pos::new(x as i32 + self.min.x, y as i32 + self.min.y);
                match c.known {
                    Known::Free if c.visited => {
                        let (from, scrubbed) = self.clean_from[&p]; // dated by `mark_cleaned`
                        out.push((p, cleaned_fact(from, scrubbed)))
                    }
                    Known::Free => out.push((p, CellFact::Free)),
                    Known::Obstacle => out.push((p, CellFact::Obstacle)),
                    Known::Unknown => {}
                }
            }
        }
        out
    }

    /// Records one dirt reading of a free cell: the log-odds move by `±ln((1 − pe)/pe)`, kept
    /// within two readings' worth of evidence so a cell read dirty long ago can be seen cleaned
    /// by a peer after a few clean readings. With exact readings (`pe = 0`) the last reading wins.
    pub fn read(&mut self, p: Pos, dirty: bool) {
        let (w, prior, now) = (self.weight, self.prior, self.now);
        let first_clean = self.sense_free(p, |c| {
            if dirty {
                c.read_dirty = c.read_dirty.max(now.saturating_add(1));
            }
            let first = !c.read;
            c.read = true;
            if c.visited {
                return false;
            }
            if w.is_infinite() {
                c.dirty_log_odds = if dirty { prior } else { f32::NEG_INFINITY };
            } else {
                let bound = 2.0 * w + prior;
                let v = c.dirty_log_odds + if dirty { w } else { -w };
                c.dirty_log_odds = v.clamp(-bound, bound);
            }
            first && !dirty
        });
        if first_clean {
            self.found_clean.push((p, now as u64));
        }
    }

    /// Records a cell seen blocked.
    pub fn mark_obstacle(&mut self, p: Pos) {
        self.sensed(p, Known::Obstacle);
        self.set_obstacle(p);
    }

    /// Makes `p` an obstacle, whoever said so.
    fn set_obstacle(&mut self, p: Pos) {
        let was = self.edit(p, |c| std::mem::replace(&mut c.known, Known::Obstacle));
        let was_free = was == Known::Free;
        let new = was != Known::Obstacle;
        if was_free {
            self.known_free -= 1;
            self.free_cells = Stamp::fresh();
        }
        if new {
            self.known_name = Stamp::fresh();
            self.rect.extend(p);
            self.known_blocked += 1;
            self.changes
                .push((p, robowire_proto::frame::CellFact::Obstacle));
        }
    }

    /// Folds one observation in, taken while standing at `pos`.
    pub fn observe(&mut self, pos: Pos, obs: &Observation) {
        self.now = obs.tick.0.min(u32::MAX as u64 - 1) as u32;
        self.read(pos, obs.here_dirty);
        for (k, a) in Action::MOVES.into_iter().enumerate() {
            let n = obs.neighbours[k];
            let p = pos.step(a);
            if n.blocked {
                self.mark_obstacle(p);
            } else {
                self.read(p, n.dirty);
            }
        }
    }

    /// The last tick `p` was read dirty, if ever.
    pub fn last_read_dirty(&self, p: Pos) -> Option<u64> {
        let r = self.cell(p).read_dirty;
        (r > 0).then(|| r as u64 - 1)
    }

    /// The cells whose first reading was clean although this agent had not stood on them,
    /// with the tick of that reading. Every free cell is dirty at t = 0, so with exact
    /// readings some peer cleaned each of them before that tick: the evidence grid matching
    /// by cleaning looks for ([`crate::comm::matching`]). With noisy readings a clean reading
    /// proves nothing, and the list is not used.
    pub fn found_clean(&self) -> &[(Pos, u64)] {
        &self.found_clean
    }

    /// Cells known free or blocked.
    pub fn known_cells(&self) -> usize {
        self.known_free + self.known_blocked
    }

    /// The occupancy known: `(cell, free)` for every cell known free or blocked.
    pub fn occupancy(&self) -> Vec<(Pos, bool)> {
        let mut v = Vec::with_capacity(self.known_cells());
        for y in 0..self.height {
            for x in 0..self.width {
                let k = self.cells[y * self.width + x].known;
                if k != Known::Unknown {
                    let p = Pos::new(x as i32 + self.min.x, y as i32 + self.min.y);
                    v.push((p, k == Known::Free));
                }
            }
        }
        v
    }

    /// The smallest rectangle holding every known cell, `(lo, hi)` both included; `None`
    /// while nothing is known.
    pub fn known_rect(&self) -> Option<(Pos, Pos)> {
        let (lo, hi) = match self.rect.0.get() {
            Some(r) => r,
            None => {
                let r = KnownRect::empty();
                for (p, _) in self.occupancy() {
                    r.extend(p);
                }
                let r = r.0.get().expect("worked out");
                self.rect.0.set(Some(r));
                r
            }
        };
        (lo.x <= hi.x).then_some((lo, hi))
    }

    /// Calls `f` for every known free cell, row by row (y, then x, ascending).
    pub fn for_each_free(&self, mut f: impl FnMut(Pos)) {
        let Some((lo, hi)) = self.known_rect() else {
            return;
        };
        for y in lo.y..=hi.y {
            let row = (y - self.min.y) as usize * self.width;
            for x in lo.x..=hi.x {
                if self.cells[row + (x - self.min.x) as usize].known == Known::Free {
                    f(Pos::new(x, y));
                }
            }
        }
    }
}

mod changes;
pub mod derived;
pub mod provenance;
mod stamp;
pub use stamp::Stamp;

/// The fact of a cell this agent cleaned, clean from tick `from`.
fn cleaned_fact(from: u32, scrubbed: bool) -> robowire_proto::frame::CellFact {
    use robowire_proto::frame::CellFact;
    let t = Tick(u64::from(from));
    if scrubbed {
        CellFact::Scrubbed(t)
    } else {
        CellFact::Cleaned(t)
    }
}

#[cfg(test)]
mod tests;

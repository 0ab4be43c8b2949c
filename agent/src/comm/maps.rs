//! Map sharing. A sender turns the changes of its private map into [`MapDelta`] frames each
//! tick and sends a keyframe of everything it knows every K ticks, both split into bounded
//! parts. A receiver keeps each peer's facts in the peer's frame until it knows the peer's
//! offset. Facts are monotone (free cells stay free, obstacles stay, cleaned cells stay clean),
//! so merging is a union in any order: a lost delta's facts come back with the next keyframe.

use robowire_proto::frame::{CellFact, MapDelta};
use robowire_proto::geom::Pos;
use robowire_proto::ids::Tick;

mod dense;
use dense::Packed;

/// The most cells one map frame carries (about 5 bytes each on the wire).
pub const MAX_CELLS_PER_FRAME: usize = 128;

/// Splits `cells` into frames of at most [`MAX_CELLS_PER_FRAME`] cells, numbered from `seq`.
pub fn split(cells: &[(Pos, CellFact)], seq: &mut u32, keyframe: bool) -> Vec<MapDelta> {
    let chunks: Vec<&[(Pos, CellFact)]> = cells.chunks(MAX_CELLS_PER_FRAME).collect();
    let parts = chunks.len().max(1) as u16;
    let mut out = Vec::new();
    for (k, chunk) in chunks.into_iter().enumerate() {
        out.push(MapDelta {
            seq: *seq,
            cells: chunk.to_vec(),
            keyframe: keyframe.then_some((k as u16, parts)),
        });
        *seq = seq.wrapping_add(1);
    }
    out
}

/// The stronger of two facts about one cell: an obstacle or a cleaned cell outranks "free",
/// a scrub outranks a cleaning; of two dates of one cleaning, the earlier holds.
pub fn merge(old: CellFact, new: CellFact) -> CellFact {
    use CellFact::{Cleaned, Free, Scrubbed};
    match (old, new) {
        (Free, n) => n,
        (Cleaned(a), Cleaned(b)) => Cleaned(a.min(b)),
        (Scrubbed(a), Scrubbed(b)) => Scrubbed(a.min(b)),
        (Cleaned(_), Scrubbed(b)) => Scrubbed(b),
        (o, _) => o,
    }
}

/// What one agent has heard of a peer's map, in the peer's frame.
#[derive(Clone, Debug)]
pub struct PeerMap {
    facts: Packed<CellFact>,
    known: usize,
    /// For cells the peer cleaned: the earliest tick it was clean from, as dated by the
    /// peer's facts (never later than the frame that said so), and whether the peer scrubbed
    /// it then (a scrub dated later than its frame is taken as a plain cleaning).
    cleaned_by: Packed<(Tick, bool)>,
    /// The cells of `cleaned_by`, in the order they were first heard.
    cleaned_cells: Vec<Pos>,
    unmerged: Vec<(Pos, CellFact)>,
    next_seq: Option<u32>,
    missed: u64,
}

impl Default for PeerMap {
    fn default() -> PeerMap {
        PeerMap {
            facts: Packed::new(dense::fact_code, dense::code_fact),
            known: 0,
            cleaned_by: Packed::new(dense::clean_code, dense::code_clean),
            cleaned_cells: Vec::new(),
            unmerged: Vec::new(),
            next_seq: None,
            missed: 0,
        }
    }
}

impl PeerMap {
    /// Takes in one frame, sent at tick `sent`. Returns how many map frames were missed before
    /// it (by sequence).
    pub fn apply(&mut self, d: &MapDelta, sent: Tick) -> u64 {
        let missed = match self.next_seq {
            Some(n) if d.seq > n => (d.seq - n) as u64,
            _ => 0,
        };
        self.missed += missed;
        self.next_seq = Some(self.next_seq.map_or(d.seq + 1, |n| n.max(d.seq + 1)));
        for (p, f) in &d.cells {
            if let Some(at) = f.clean_from() {
                // No fact is newer than its frame.
                let scrubbed = matches!(f, CellFact::Scrubbed(_)) && at <= sent;
                let at = at.min(sent);
                let t = match self.cleaned_by.get(*p) {
                    None => {
                        self.cleaned_cells.push(*p);
                        (at, scrubbed)
                    }
                    Some(t) => ((t.0).min(at), t.1 || scrubbed),
                };
                self.cleaned_by.set(*p, t);
            }
            // Only news is queued for merging: a new cell, or a stronger fact about a known one.
            match self.facts.get(*p) {
                None => {
                    self.facts.set(*p, *f);
                    self.known += 1;
                    self.unmerged.push((*p, *f));
                }
                Some(old) => {
                    let m = merge(old, *f);
                    if m != old {
                        self.facts.set(*p, m);
                        self.unmerged.push((*p, m));
                    }
                }
            }
        }
        missed
    }

    /// The fact known of `p` (peer's frame).
    pub fn fact(&self, p: Pos) -> Option<CellFact> {
        self.facts.get(p)
    }

    /// The cells the peer cleaned, each with the earliest tick it was clean from.
    pub fn cleaned(&self) -> impl Iterator<Item = (Pos, Tick)> + '_ {
        self.cleaned_scrubbed().map(|(p, t, _)| (p, t))
    }

    /// The cells the peer cleaned, each with the earliest tick it was clean from and whether
    /// the peer scrubbed it (removed its dirt) then.
    pub fn cleaned_scrubbed(&self) -> impl Iterator<Item = (Pos, Tick, bool)> + '_ {
        self.cleaned_cells.iter().map(|p| {
            let (t, s) = self.cleaned_by.get(*p).expect("a cleaned cell");
            (*p, t, s)
        })
    }

    /// The earliest tick the peer's facts say `p` was clean from, if it cleaned `p`.
    pub fn cleaned_at(&self, p: Pos) -> Option<Tick> {
        self.cleaned_by.get(p).map(|(t, _)| t)
    }

    /// The tick the peer scrubbed `p` (the cell was dirty until the tick before), if it did.
    pub fn scrubbed_at(&self, p: Pos) -> Option<Tick> {
        self.cleaned_by.get(p).and_then(|(t, s)| s.then_some(t))
    }

    /// Cells the peer cleaned, as heard.
    pub fn cleaned_len(&self) -> usize {
        self.cleaned_cells.len()
    }

    /// Cells known.
    pub fn len(&self) -> usize {
        self.known
    }

    /// True before the first fact.
    pub fn is_empty(&self) -> bool {
        self.known == 0
    }

    /// Map frames missed so far (by sequence numbers).
    pub fn missed(&self) -> u64 {
        self.missed
    }

    /// The facts received since the last call, to merge into one's own map.
    pub fn take_unmerged(&mut self) -> Vec<(Pos, CellFact)> {
        std::mem::take(&mut self.unmerged)
    }

    /// The occupancy the peer knows: `(cell, free)` for every fact (cleaned cells are free).
    pub fn occupancy(&self) -> Vec<(Pos, bool)> {
        self.facts
            .iter()
            .map(|(p, f)| (p, f != CellFact::Obstacle))
            .collect()
    }

    /// Every fact, in the order of [`Pos`], to merge when the peer's offset has just become
    /// known.
    pub fn all(&self) -> Vec<(Pos, CellFact)> {
        self.facts.iter_sorted().collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cells(n: i32, fact: CellFact) -> Vec<(Pos, CellFact)> {
        (0..n).map(|x| (Pos::new(x, 0), fact)).collect()
    }

    #[test]
    fn large_updates_are_split_into_bounded_frames() {
        let mut seq = 7;
        let frames = split(&cells(300, CellFact::Free), &mut seq, true);
        assert_eq!(frames.len(), 3);
        assert!(frames.iter().all(|f| f.cells.len() <= MAX_CELLS_PER_FRAME));
        assert_eq!(
            frames.iter().map(|f| f.seq).collect::<Vec<_>>(),
            vec![7, 8, 9]
        );
        assert_eq!(frames[2].keyframe, Some((2, 3)));
        assert_eq!(seq, 10);
    }

    #[test]
    fn a_lost_delta_is_counted_and_recovered_by_the_next_keyframe() {
        let mut seq = 0;
        let d1 = split(&[(Pos::new(1, 0), CellFact::Free)], &mut seq, false);
        let d2 = split(
            &[(Pos::new(2, 0), CellFact::Cleaned(Tick(2)))],
            &mut seq,
            false,
        ); // lost
        let d3 = split(&[(Pos::new(3, 0), CellFact::Obstacle)], &mut seq, false);
        let key = split(
            &[
                (Pos::new(1, 0), CellFact::Cleaned(Tick(3))),
                (Pos::new(2, 0), CellFact::Cleaned(Tick(2))),
                (Pos::new(3, 0), CellFact::Obstacle),
            ],
            &mut seq,
            true,
        );
        let mut sut = PeerMap::default();
        assert_eq!(sut.apply(&d1[0], Tick(1)), 0);
        assert_eq!(
            sut.apply(&d3[0], Tick(3)),
            1,
            "one delta missing before this one"
        );
        assert_eq!(sut.fact(Pos::new(2, 0)), None);
        drop(d2);
        sut.apply(&key[0], Tick(50));
        assert_eq!(
            sut.fact(Pos::new(2, 0)),
            Some(CellFact::Cleaned(Tick(2))),
            "recovered"
        );
        assert_eq!(
            sut.fact(Pos::new(1, 0)),
            Some(CellFact::Cleaned(Tick(3))),
            "free became cleaned"
        );
        assert_eq!(
            sut.cleaned_at(Pos::new(2, 0)),
            Some(Tick(2)),
            "the keyframe of tick 50 dates the lost delta's cleaning at tick 2, not 50"
        );
        assert_eq!(sut.missed(), 1);
    }

    #[test]
    fn only_news_is_queued_for_merging() {
        let mut sut = PeerMap::default();
        let d = MapDelta {
            seq: 0,
            cells: vec![
                (Pos::new(0, 0), CellFact::Free),
                (Pos::new(1, 0), CellFact::Free),
            ],
            keyframe: None,
        };
        sut.apply(&d, Tick(0));
        assert_eq!(sut.take_unmerged().len(), 2);
        sut.apply(
            &MapDelta {
                seq: 1,
                ..d.clone()
            },
            Tick(0),
        );
        assert!(
            sut.take_unmerged().is_empty(),
            "a keyframe repeating known facts is no news"
        );
        sut.apply(
            &MapDelta {
                seq: 2,
                cells: vec![(Pos::new(1, 0), CellFact::Cleaned(Tick(0)))],
                keyframe: None,
            },
            Tick(0),
        );
        assert_eq!(
            sut.take_unmerged(),
            vec![(Pos::new(1, 0), CellFact::Cleaned(Tick(0)))]
        );
    }

    #[test]
    fn facts_never_weaken_whatever_the_order() {
        let mut sut = PeerMap::default();
        sut.apply(
            &MapDelta {
                seq: 5,
                cells: vec![(Pos::new(0, 0), CellFact::Cleaned(Tick(0)))],
                keyframe: None,
            },
            Tick(0),
        );
        sut.apply(
            &MapDelta {
                seq: 4,
                cells: vec![(Pos::new(0, 0), CellFact::Free)],
                keyframe: None,
            },
            Tick(0),
        );
        assert_eq!(sut.fact(Pos::new(0, 0)), Some(CellFact::Cleaned(Tick(0))));
        assert_eq!(sut.missed(), 0, "an old frame arriving late is no gap");
    }

    #[test]
    fn a_cleaned_cell_keeps_the_earliest_tick_it_was_clean_from() {
        // The cell was cleaned in tick 8, so it is clean from tick 9: a delta of tick 9 says
        // so; a keyframe of tick 50 repeats it, and a frame of tick 7 that claims tick 9 (no
        // fact is newer than its frame) dates it at 7 at the latest.
        let mut sut = PeerMap::default();
        let cleaned = |seq, from| MapDelta {
            seq,
            cells: vec![(Pos::new(1, 0), CellFact::Cleaned(Tick(from)))],
            keyframe: None,
        };
        sut.apply(&cleaned(1, 9), Tick(9));
        assert_eq!(sut.cleaned_at(Pos::new(1, 0)), Some(Tick(9)));
        sut.apply(&cleaned(2, 9), Tick(50));
        assert_eq!(sut.cleaned_at(Pos::new(1, 0)), Some(Tick(9)));
        sut.apply(&cleaned(0, 9), Tick(7));
        assert_eq!(
            sut.cleaned().collect::<Vec<_>>(),
            vec![(Pos::new(1, 0), Tick(7))]
        );
        assert_eq!(
            merge(CellFact::Cleaned(Tick(9)), CellFact::Cleaned(Tick(4))),
            CellFact::Cleaned(Tick(4))
        );
        assert_eq!(
            merge(CellFact::Cleaned(Tick(4)), CellFact::Free),
            CellFact::Cleaned(Tick(4))
        );
    }

    #[test]
    fn a_scrub_is_kept_with_its_date_unless_its_frame_is_older() {
        // Scrubbed in tick 11 (clean from 12), said at tick 12: a scrub dated 12. A scrub of
        // (2, 0) dated 30 in a frame of tick 20 cannot be dated exactly: a plain cleaning,
        // clean from 20 at the latest.
        let mut sut = PeerMap::default();
        let facts = vec![
            (Pos::new(1, 0), CellFact::Scrubbed(Tick(12))),
            (Pos::new(2, 0), CellFact::Scrubbed(Tick(30))),
        ];
        sut.apply(
            &MapDelta {
                seq: 0,
                cells: facts,
                keyframe: None,
            },
            Tick(20),
        );
        assert_eq!(sut.scrubbed_at(Pos::new(1, 0)), Some(Tick(12)));
        assert_eq!(sut.cleaned_at(Pos::new(1, 0)), Some(Tick(12)));
        assert_eq!(sut.scrubbed_at(Pos::new(2, 0)), None);
        assert_eq!(sut.cleaned_at(Pos::new(2, 0)), Some(Tick(20)));
        // A scrub outranks a cleaning of the same cell; of two scrubs the earlier holds.
        let (c, s) = (CellFact::Cleaned, CellFact::Scrubbed);
        assert_eq!(merge(c(Tick(9)), s(Tick(12))), s(Tick(12)));
        assert_eq!(merge(s(Tick(12)), c(Tick(9))), s(Tick(12)));
        assert_eq!(merge(s(Tick(12)), s(Tick(10))), s(Tick(10)));
        assert_eq!(merge(CellFact::Free, s(Tick(3))), s(Tick(3)));
    }
}

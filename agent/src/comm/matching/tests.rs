use super::*;

/// The known cells of `rows` ('.' free, '#' blocked, ' ' unknown) with `origin` as (0, 0).
fn cells(rows: &[&str], origin: Pos) -> Vec<(Pos, bool)> {
    let mut v = Vec::new();
    for (y, r) in rows.iter().enumerate() {
        for (x, c) in r.chars().enumerate() {
            let p = Pos::new(x as i32 - origin.x, y as i32 - origin.y);
            match c {
                '.' => v.push((p, true)),
                '#' => v.push((p, false)),
                _ => {}
            }
        }
    }
    v
}

/// A floor of 30 × 12 with rooms of different shapes, so every part is distinctive.
const FLOOR: [&str; 12] = [
    "##############################",
    "#.....#.........#............#",
    "#.....#.........#..###.......#",
    "#.....#..##.....#............#",
    "#...............#.......#....#",
    "#.....#.........#.......#....#",
    "###.#####.###########.####.###",
    "#............................#",
    "#...#........#......##.......#",
    "#...#........#...............#",
    "#............................#",
    "##############################",
];

/// Two rooms alike side by side (room 1: columns 0..=7, room 2: 7..=14, the same furniture
/// and door).
const TWINS: [&str; 5] = [
    "###.######.####",
    "#......#......#",
    "#..##..#..##..#",
    "#......#......#",
    "###.######.####",
];

/// The part of `rows` inside columns `xs` and rows `ys`, the rest unknown.
fn part(rows: &[&str], xs: std::ops::Range<usize>, ys: std::ops::Range<usize>) -> Vec<String> {
    rows.iter()
        .enumerate()
        .map(|(y, r)| {
            r.chars()
                .enumerate()
                .map(|(x, c)| {
                    if xs.contains(&x) && ys.contains(&y) {
                        c
                    } else {
                        ' '
                    }
                })
                .collect()
        })
        .collect()
}

const SMALL: MatchParams = MatchParams {
    min_overlap: 60,
    min_walls: 15,
    slack: 1,
    min_overlap_cleaning: 0,
    min_walls_cleaning: 0,
    min_support: 0,
};

#[test]
fn the_known_cells_of_an_overlap_bound_the_agreeing_ones() {
    // Mine (origin at its top left): 6 known cells in two rows.
    //   ".#. "      x 0..4, y 0..2
    //   " ..#"
    // Theirs: 4 known cells, "..", "#." (origin at its top left).
    let a = BitGrid::from_cells(&cells(&[".#. ", " ..#"], Pos::new(0, 0)));
    let b = BitGrid::from_cells(&cells(&["..", "#."], Pos::new(0, 0)));
    let (ka, kb) = (KnownTable::of(&a), KnownTable::of(&b));
    assert_eq!(ka.known_in(0, 0, 4, 2), 6);
    assert_eq!(ka.known_in(1, 0, 3, 2), 4, "columns 1..3: '#.' and '..'");
    assert_eq!(ka.known_in(3, 0, 4, 1), 0, "the unknown top right cell");
    let overlap_known = |o: Pos| overlap_known((&a, &ka), (&b, &kb), o);
    // At offset (1, 0) their 2 × 2 lies on my columns 1..3: 4 known of mine, 4 of theirs;
    // at (3, 1) only their top left cell lies on mine (my (3, 1), known): min(1, 1) = 1;
    // at (2, 0) it covers my columns 2..4 ('. ' and '.#': 3 known) and all of theirs (4).
    assert_eq!(overlap_known(Pos::new(1, 0)), 4);
    assert_eq!(overlap_known(Pos::new(3, 1)), 1);
    assert_eq!(overlap_known(Pos::new(2, 0)), 3);
    assert_eq!(overlap_known(Pos::new(9, 9)), 0, "no overlap");
    for (x, y) in [(1, 0), (3, 1), (2, 0), (0, 0), (-1, 1)] {
        let s = score_at(&a, &b, Pos::new(x, y));
        assert!(s.agree + s.conflicts <= overlap_known(Pos::new(x, y)));
    }
}

#[test]
fn a_band_of_rows_or_columns_bounds_every_offset_in_it() {
    // The same two grids. Offsets with row shift 0 overlap my row 0 with their row 0 and my
    // row 1 with their row 1: min(6 known of mine, 4 of theirs) = 4; row shift 1 overlaps my
    // row 1 (3 known: " ..#") with their row 0 (2 known): 2. Column shift 3 puts their
    // column 0 on my column 3 (1 known, the '#'), their 2 cells there: 1.
    let a = BitGrid::from_cells(&cells(&[".#. ", " ..#"], Pos::new(0, 0)));
    let b = BitGrid::from_cells(&cells(&["..", "#."], Pos::new(0, 0)));
    let (ka, kb) = (KnownTable::of(&a), KnownTable::of(&b));
    let grids = ((&a, &ka), (&b, &kb));
    let (ox, oy) = offsets_to_search(&a, &b);
    assert_eq!((ox.clone(), oy.clone()), (-1..=3, -1..=1));
    let rows = bands(grids, oy.clone(), true);
    let cols = bands(grids, ox.clone(), false);
    assert_eq!(rows, vec![2, 4, 2]);
    assert_eq!(cols[4], 1);
    for (y, r) in oy.zip(&rows) {
        for (x, c) in ox.clone().zip(&cols) {
            let known = overlap_known(grids.0, grids.1, Pos::new(x, y));
            assert!(known <= *r && known <= *c, "offset ({x}, {y})");
        }
    }
}

#[test]
fn two_overlapping_partial_maps_give_the_true_offset() {
    // Mine: the left 20 columns, my origin at floor (2, 1). Theirs: columns 8.., their
    // origin at floor (25, 9). Floor cell f is my f − (2, 1) and their f − (25, 9), so my
    // cell = their cell + (25 − 2, 9 − 1) = their cell + (23, 8).
    let mine: Vec<String> = part(&FLOOR, 0..20, 0..12);
    let theirs: Vec<String> = part(&FLOOR, 8..30, 0..12);
    let a = BitGrid::from_cells(&cells(
        &mine.iter().map(String::as_str).collect::<Vec<_>>(),
        Pos::new(2, 1),
    ));
    let b = BitGrid::from_cells(&cells(
        &theirs.iter().map(String::as_str).collect::<Vec<_>>(),
        Pos::new(25, 9),
    ));
    // Occupancy alone proposes it (the peer's evidence is to confirm it).
    match find_offset(&a, &b, &SMALL, |_| Evidence::default()) {
        Match::Proposed(s) => {
            assert_eq!(s.offset, Pos::new(23, 8));
            assert_eq!(s.conflicts, 0);
            // The overlap is columns 8..20 of all 12 rows: 144 cells, all known in both.
            assert_eq!(s.agree, 144);
        }
        other => panic!("expected a proposal, got {other:?}"),
    }
    // With my own cleaning evidence for it (12 found-clean cells the peer had cleaned,
    // none unexplained), it is found.
    let support = |o: Pos| Evidence {
        support: if o == Pos::new(23, 8) { 12 } else { 0 },
        ..Evidence::default()
    };
    let sut = find_offset(&a, &b, &SMALL, support);
    assert!(
        matches!(sut, Match::Found(s) if s.offset == Pos::new(23, 8)),
        "{sut:?}"
    );
    // Half of it unexplained is still enough; more is not.
    let half = |o: Pos| Evidence {
        unexplained: 12,
        ..support(o)
    };
    assert!(matches!(find_offset(&a, &b, &SMALL, half), Match::Found(_)));
    let less = |o: Pos| Evidence {
        unexplained: 13,
        ..support(o)
    };
    assert!(matches!(
        find_offset(&a, &b, &SMALL, less),
        Match::Proposed(_)
    ));
}

#[test]
fn too_small_an_overlap_is_no_match() {
    let mine = part(&FLOOR, 0..12, 0..12);
    let theirs = part(&FLOOR, 9..30, 0..12);
    let a = BitGrid::from_cells(&cells(
        &mine.iter().map(String::as_str).collect::<Vec<_>>(),
        Pos::new(0, 0),
    ));
    let b = BitGrid::from_cells(&cells(
        &theirs.iter().map(String::as_str).collect::<Vec<_>>(),
        Pos::new(0, 0),
    ));
    // The true overlap, columns 9..12, has 36 cells, fewer than 60.
    assert_eq!(
        find_offset(&a, &b, &SMALL, |_| Evidence::default()),
        Match::NoMatch
    );
}

#[test]
fn two_identical_rooms_are_refused() {
    // Two rooms alike side by side (room 1: columns 0..=7, room 2: 7..=14, the same
    // furniture and door). I know both; the peer knows room 1 only. Its room fits my room 1
    // (the truth) and my room 2 (shifted by 7) with no conflict and 40 agreeing cells each:
    // nothing tells them apart, so the match is refused.
    let a = BitGrid::from_cells(&cells(&TWINS, Pos::new(1, 1)));
    let theirs = part(&TWINS, 0..8, 0..5);
    let b = BitGrid::from_cells(&cells(
        &theirs.iter().map(String::as_str).collect::<Vec<_>>(),
        Pos::new(4, 3),
    ));
    let p = MatchParams {
        min_overlap: 30,
        min_walls: 10,
        slack: 1,
        min_overlap_cleaning: 0,
        min_walls_cleaning: 0,
        min_support: 0,
    };
    match find_offset(&a, &b, &p, |_| Evidence::default()) {
        Match::Ambiguous(fits) => {
            let zero: Vec<Pos> = fits
                .iter()
                .filter(|s| s.conflicts == 0)
                .map(|s| s.offset)
                .collect();
            // Their cell p is floor p + (4, 3), mine floor q − (1, 1): truth (3, 2).
            assert_eq!(zero, vec![Pos::new(3, 2), Pos::new(10, 2)]);
            assert!(fits.iter().all(|s| s.agree == 40 || s.conflicts > 0));
        }
        other => panic!("expected a refusal, got {other:?}"),
    }
    // Time refutes room 2 (the peer had cleaned its room's cell (2, 1), its frame, by
    // tick 5 and I read my room 2's cell (2, 1) + (10, 2) dirty at tick 9), but my map
    // repeats with shift 7: a third room at (3, 2) − (7, 0), where I know no cell, is not
    // refuted, so the match is still refused.
    let refutes = |o: Pos| Evidence {
        refutations: u32::from(o == Pos::new(10, 2)),
        ..Evidence::default()
    };
    let sut = find_offset(&a, &b, &p, refutes);
    assert!(
        matches!(&sut, Match::Ambiguous(f) if f.iter().any(|s| s.offset == Pos::new(-4, 2))),
        "{sut:?}"
    );
    // The same peer map against my room 1 alone fits uniquely, and is proposed.
    let mine = part(&TWINS, 0..8, 0..5);
    let a = BitGrid::from_cells(&cells(
        &mine.iter().map(String::as_str).collect::<Vec<_>>(),
        Pos::new(1, 1),
    ));
    assert!(
        matches!(find_offset(&a, &b, &p, |_| Evidence::default()), Match::Proposed(s) if s.offset == Pos::new(3, 2))
    );
}

/// The twin rooms with every free cell marked: mine (both rooms, found clean) and the
/// peer's (room 1, cleaned), and thresholds of 30 cells, 10 walls and support 12.
fn marked_twins() -> (BitGrid, BitGrid, MatchParams) {
    let free_of = |rows: &[&str], origin: Pos| -> Vec<Pos> {
        cells(rows, origin)
            .into_iter()
            .filter(|(_, free)| *free)
            .map(|(p, _)| p)
            .collect()
    };
    let mut a = BitGrid::from_cells(&cells(&TWINS, Pos::new(1, 1)));
    a.mark(free_of(&TWINS, Pos::new(1, 1)));
    let theirs = part(&TWINS, 0..8, 0..5);
    let theirs: Vec<&str> = theirs.iter().map(String::as_str).collect();
    let mut b = BitGrid::from_cells(&cells(&theirs, Pos::new(4, 3)));
    b.mark(free_of(&theirs, Pos::new(4, 3)));
    let p = MatchParams {
        min_overlap: 30,
        min_walls: 10,
        slack: 1,
        min_overlap_cleaning: 30,
        min_walls_cleaning: 10,
        min_support: 12,
    };
    (a, b, p)
}

#[test]
fn cleaning_evidence_proposes_the_twin_that_occupancy_cannot_tell() {
    // The twin rooms again: by occupancy the peer's room fits my room 1 (the truth, (3, 2))
    // and my room 2 ((10, 2)) alike. I found every free cell of both rooms already clean;
    // the peer cleaned every free cell of its room (18: 6 + 4 + 6 in rows 1–3, and the two
    // doors), so both offsets have 18 marked cells on marked cells.
    let (a, b, p) = marked_twins();
    assert_eq!(b.marked(), 18);
    // Times tell: the peer had cleaned its room before I found my room 1 clean (support
    // 18), but after I found room 2 clean (support 0). Only the truth is proposed — to be
    // confirmed by the peer, not taken outright.
    let timed = |o: Pos| Evidence {
        support: if o == Pos::new(3, 2) { 18 } else { 0 },
        ..Evidence::default()
    };
    match find_offset(&a, &b, &p, timed) {
        Match::Proposed(s) => {
            assert_eq!(s.offset, Pos::new(3, 2));
            assert_eq!(s.marked, 18);
        }
        other => panic!("expected a proposal, got {other:?}"),
    }
    // If room 2's cells are also supported by more than half the minimum, it is a rival.
    let both = |o: Pos| Evidence {
        support: if o == Pos::new(3, 2) { 18 } else { 6 },
        ..Evidence::default()
    };
    assert!(matches!(
        find_offset(&a, &b, &p, both),
        Match::Ambiguous(f) if f.len() == 2
    ));
    // Support below the minimum proposes nothing, and occupancy's refusal stands.
    let weak = |o: Pos| Evidence {
        support: u32::from(o == Pos::new(3, 2)) * 11,
        ..Evidence::default()
    };
    assert!(matches!(
        find_offset(&a, &b, &p, weak),
        Match::Ambiguous(f) if f.len() == 2
    ));
}

#[test]
fn a_fit_that_leaves_most_found_clean_cells_to_nobody_is_dropped() {
    // The twin rooms and marks of the test above. Room 2 has as much support as the truth
    // (18: say its walls were cleaned alike), but puts 19 other found-clean cells on cells
    // the peer knows and never cleaned; the truth leaves 18 such cells (a third robot's
    // work). 18 ≥ 18: the truth explains half and is proposed; 18 < 19: room 2 does not,
    // and is no rival.
    let (a, b, p) = marked_twins();
    let truth = Pos::new(3, 2);
    let evidence = |unexplained_truth: u32| {
        move |o: Pos| Evidence {
            refutations: 0,
            support: 18,
            unexplained: if o == truth { unexplained_truth } else { 19 },
        }
    };
    match find_offset(&a, &b, &p, evidence(18)) {
        Match::Proposed(s) => assert_eq!(s.offset, truth),
        other => panic!("expected a proposal, got {other:?}"),
    }
    // With both below half, cleaning proposes nothing and occupancy's refusal stands.
    assert!(matches!(
        find_offset(&a, &b, &p, evidence(19)),
        Match::Ambiguous(f) if f.len() == 2
    ));
    assert!(Evidence {
        refutations: 0,
        support: 2,
        unexplained: 2
    }
    .explains_half());
    assert!(!Evidence {
        refutations: 0,
        support: 2,
        unexplained: 3
    }
    .explains_half());
}

/// Mine: FLOOR's columns 0..w, theirs: columns 12..30 with their origin at column 12 (the
/// true offset is (12, 0)), for growing `w`; plus TWINS (which repeat) for the self-search.
fn growing_floor() -> Vec<(BitGrid, BitGrid)> {
    (14..=30)
        .step_by(4)
        .map(|w| {
            let mine = BitGrid::from_cells(&cells(
                &part(&FLOOR, 0..w, 0..12)
                    .iter()
                    .map(String::as_str)
                    .collect::<Vec<_>>(),
                Pos::new(0, 0),
            ));
            let xs = 12..(12 + w.min(18));
            let theirs_rows = part(&FLOOR, xs, 0..12);
            let rows: Vec<&str> = theirs_rows.iter().map(String::as_str).collect();
            (mine, BitGrid::from_cells(&cells(&rows, Pos::new(12, 0))))
        })
        .collect()
}

#[test]
fn remembering_refuted_offsets_gives_the_full_search_answer_and_skips_them() {
    let (mut refuted, mut a, mut b) = (Refuted::new(), RepeatMemo::new(), RepeatMemo::new());
    let no_evidence = |_: Pos| Evidence::default();
    let (mut remembered, mut last) = (0, Match::NoMatch);
    for (mine, theirs) in growing_floor() {
        let full = find_offset(&mine, &theirs, &SMALL, no_evidence);
        let memory = Memory {
            refuted: &mut refuted,
            repeats: [&mut a, &mut b],
        };
        let fast = find_offset_remembering(&mine, &theirs, &SMALL, no_evidence, memory);
        assert_eq!(full, fast);
        // Every remembered offset really has more than `slack` conflicts now.
        let (ox, oy) = offsets_to_search(&mine, &theirs);
        for y in oy {
            for x in ox.clone() {
                if refuted.is_refuted(Pos::new(x, y)) {
                    assert!(score_at(&mine, &theirs, Pos::new(x, y)).conflicts > SMALL.slack);
                }
            }
        }
        remembered = refuted.count();
        last = fast;
    }
    assert!(remembered > 100, "{remembered} offsets remembered");
    assert!(
        matches!(last, Match::Proposed(s) if s.offset == Pos::new(12, 0)),
        "{last:?}"
    );
}

#[test]
fn a_grid_that_changed_a_known_cell_forgets_what_was_refuted() {
    let (mine, theirs) = growing_floor().remove(0);
    let mut refuted = Refuted::new();
    let range = offsets_to_search(&mine, &theirs);
    refuted.renew((&mine, &theirs), 1, range.clone());
    refuted.refute(Pos::new(3, 2));
    // The same grids again (they grew by nothing): kept.
    refuted.renew((&mine, &theirs), 1, range.clone());
    assert!(refuted.is_refuted(Pos::new(3, 2)));
    // A different slack: forgotten.
    refuted.refute(Pos::new(3, 2));
    refuted.renew((&mine, &theirs), 2, range.clone());
    assert!(!refuted.is_refuted(Pos::new(3, 2)));
    // One of my known cells turned from free to blocked: forgotten.
    refuted.renew((&mine, &theirs), 1, range.clone());
    refuted.refute(Pos::new(3, 2));
    let mut changed = cells(
        &part(&FLOOR, 0..14, 0..12)
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
        Pos::new(0, 0),
    );
    let free = changed.iter().position(|(_, f)| *f).unwrap();
    changed[free].1 = false;
    let changed = BitGrid::from_cells(&changed);
    assert!(mine.grew_into(&mine) && !mine.grew_into(&changed));
    refuted.renew((&changed, &theirs), 1, offsets_to_search(&changed, &theirs));
    assert!(!refuted.is_refuted(Pos::new(3, 2)));
    // A grid that lost a known cell did not grow into the smaller one either.
    let fewer = BitGrid::from_cells(&cells(
        &part(&FLOOR, 0..13, 0..12)
            .iter()
            .map(String::as_str)
            .collect::<Vec<_>>(),
        Pos::new(0, 0),
    ));
    assert!(fewer.grew_into(&mine) && !mine.grew_into(&fewer));
}

use super::*;
use robowire_proto::ids::Tick;
use robowire_proto::world_to_agent::Neighbour;

fn obs(dirty: [bool; 4], blocked: [bool; 4]) -> Observation {
    let mut neighbours = [Neighbour {
        blocked: false,
        robot: None,
        dirty: false,
    }; 4];
    for k in 0..4 {
        neighbours[k] = Neighbour {
            blocked: blocked[k],
            robot: None,
            dirty: dirty[k] && !blocked[k],
        };
    }
    Observation {
        tick: Tick(1),
        here_dirty: true,
        neighbours,
        last: None,
        oracle: Vec::new(),
        broker_alive: true,
        features: None,
        pose: None,
    }
}

#[test]
fn the_start_cell_is_the_origin_and_the_grid_grows_in_every_direction() {
    let mut sut = Belief::new(0.0);
    assert!(sut.is_free(Pos::new(0, 0)));
    sut.read(Pos::new(-40, 3), true);
    sut.read(Pos::new(25, -70), true);
    sut.mark_obstacle(Pos::new(100, 100));
    assert!(sut.is_free(Pos::new(-40, 3)) && sut.is_free(Pos::new(25, -70)));
    assert!(sut.is_free(Pos::new(0, 0)), "growing keeps what was known");
    assert_eq!(sut.known(Pos::new(100, 100)), Known::Obstacle);
    assert_eq!(sut.known(Pos::new(99, 100)), Known::Unknown);
    assert_eq!(sut.known_free(), 3);
}

#[test]
fn an_observation_marks_neighbours_in_the_agents_own_frame() {
    let mut sut = Belief::new(0.0);
    sut.observe(
        Pos::new(2, 1),
        &obs([true, false, true, false], [false, false, false, true]),
    );
    assert!(sut.believed_dirty(Pos::new(2, 0)), "forward = north");
    assert!(sut.is_free(Pos::new(2, 2)) && !sut.believed_dirty(Pos::new(2, 2)));
    assert!(sut.believed_dirty(Pos::new(1, 1)));
    assert_eq!(sut.known(Pos::new(3, 1)), Known::Obstacle);
}

#[test]
fn frontier_cells_are_known_free_cells_next_to_unknown_ones() {
    let mut sut = Belief::new(0.0);
    sut.observe(Pos::new(0, 0), &obs([false; 4], [false, true, true, true]));
    assert!(
        sut.is_frontier(Pos::new(0, -1)),
        "north neighbour borders the unknown"
    );
    assert!(
        !sut.is_frontier(Pos::new(0, 0)),
        "every neighbour of the start is sensed"
    );
    assert!(
        !sut.is_frontier(Pos::new(1, 0)),
        "an obstacle is no frontier"
    );
}

#[test]
fn a_cleaned_cell_is_dated_from_the_tick_after_it_was_stood_on() {
    // Observed at tick 7 standing on (0, 0); the outcome of tick 7 (read at tick 8,
    // before that tick's observation) says it removed the cell's dirt: scrubbed, clean from
    // tick 8, in the delta and in every later keyframe.
    use robowire_proto::frame::CellFact;
    let mut sut = Belief::new(0.0);
    let mut o = obs([false; 4], [false; 4]);
    o.tick = Tick(7);
    sut.observe(Pos::new(0, 0), &o);
    sut.take_changes();
    sut.mark_cleaned(Pos::new(0, 0), true);
    assert_eq!(
        sut.take_changes(),
        vec![(Pos::new(0, 0), CellFact::Scrubbed(Tick(8)))]
    );
    assert_eq!(sut.own_clean_from(Pos::new(0, 0)), Some((8, true)));
    o.tick = Tick(60);
    sut.observe(Pos::new(0, 0), &o);
    sut.mark_cleaned(Pos::new(0, 0), true);
    assert!(sut.take_changes().is_empty(), "cleaned once, dated once");
    // At tick 60 it stands on (1, 0), already clean: a plain cleaning, clean from 61.
    sut.mark_cleaned(Pos::new(1, 0), false);
    assert_eq!(sut.own_clean_from(Pos::new(1, 0)), Some((61, false)));
    let facts = sut.all_facts();
    assert!(facts.contains(&(Pos::new(0, 0), CellFact::Scrubbed(Tick(8)))));
    assert!(facts.contains(&(Pos::new(1, 0), CellFact::Cleaned(Tick(61)))));
    assert_eq!(sut.own_clean_from(Pos::new(2, 0)), None);
}

#[test]
fn cleaned_cells_stay_clean_whatever_is_read() {
    let mut sut = Belief::new(0.1);
    sut.mark_cleaned(Pos::new(0, 0), true);
    sut.read(Pos::new(0, 0), true);
    assert!(!sut.believed_dirty(Pos::new(0, 0)));
    assert_eq!(sut.p_dirty(Pos::new(0, 0)), 0.0);
}

#[test]
fn noisy_readings_accumulate_as_log_odds() {
    // pe = 0.1: one reading is worth ln 9 = 2.197; the prior is ln 9 too.
    let mut sut = Belief::new(0.1);
    let p = Pos::new(1, 0);
    sut.read(p, false); // prior ln 9 plus one clean reading: log-odds 0, p = 0.5
    assert!((sut.p_dirty(p) - 0.5).abs() < 1e-5);
    assert!(
        sut.believed_dirty(p),
        "an even posterior still counts as dirty"
    );
    sut.read(p, false); // −ln 9: p = 0.1
    assert!(!sut.believed_dirty(p));
    assert!((sut.p_dirty(p) - 0.1).abs() < 1e-5);
    sut.read(p, true);
    sut.read(p, true); // +ln 9: p = 0.9
    assert!(sut.believed_dirty(p));
    assert!((sut.p_dirty(p) - 0.9).abs() < 1e-5);
    for _ in 0..10 {
        sut.read(p, true);
    }
    // capped at 2·ln 9 + ln 9 = ln 729: three clean readings bring it back to even odds
    // (still dirty), a fourth to −ln 9 (clean)
    for _ in 0..3 {
        sut.read(p, false);
    }
    assert!(sut.believed_dirty(p));
    assert!((sut.p_dirty(p) - 0.5).abs() < 1e-5);
    sut.read(p, false);
    assert!(!sut.believed_dirty(p));
}

#[test]
fn the_last_dirty_reading_is_remembered_with_its_tick() {
    let mut sut = Belief::new(0.0);
    let free = Neighbour {
        blocked: false,
        robot: None,
        dirty: true,
    };
    let obs = |t: u64, dirty: bool| Observation {
        tick: Tick(t),
        here_dirty: dirty,
        neighbours: [free; 4],
        last: None,
        oracle: vec![],
        broker_alive: true,
        features: None,
        pose: None,
    };
    sut.observe(Pos::new(0, 0), &obs(3, true));
    sut.observe(Pos::new(0, 0), &obs(7, false));
    assert_eq!(
        sut.last_read_dirty(Pos::new(0, 0)),
        Some(3),
        "a clean reading keeps it"
    );
    assert_eq!(
        sut.last_read_dirty(Pos::new(1, 0)),
        Some(7),
        "neighbours read dirty"
    );
    assert_eq!(sut.last_read_dirty(Pos::new(5, 5)), None);
}

#[test]
fn cells_first_read_clean_are_found_clean() {
    let mut sut = Belief::new(0.0);
    sut.now = 7;
    sut.read(Pos::new(1, 0), false); // first reading clean: someone cleaned it
    sut.read(Pos::new(2, 0), true); // first reading dirty
    sut.now = 9;
    sut.read(Pos::new(2, 0), false); // clean later: not found clean
    sut.read(Pos::new(1, 0), false); // a second clean reading adds nothing
    sut.mark_cleaned(Pos::new(3, 0), true); // cleaned by this agent before any reading
    sut.read(Pos::new(3, 0), false);
    assert_eq!(sut.found_clean(), &[(Pos::new(1, 0), 7)]);
}

#[test]
fn a_peers_free_cell_is_unsure_until_read() {
    let mut sut = Belief::new(0.0);
    let p = Pos::new(4, 4);
    sut.merge_free(p, robowire_proto::ids::AgentId(1));
    assert!(sut.is_free(p) && sut.unsure(p) && !sut.believed_dirty(p));
    sut.read(p, true);
    assert!(!sut.unsure(p) && sut.believed_dirty(p));
    // A cell this agent knows already is left as it is.
    let q = Pos::new(5, 4);
    sut.read(q, true);
    sut.merge_free(q, robowire_proto::ids::AgentId(1));
    assert!(!sut.unsure(q) && sut.believed_dirty(q));
}

#[test]
fn a_cell_not_yet_cleaned_is_positive_until_someone_is_known_to_have_cleaned_it() {
    let mut sut = Belief::new(0.0);
    let (peer_only, read_clean, by_peer, mine) = (
        Pos::new(1, 0),
        Pos::new(2, 0),
        Pos::new(3, 0),
        Pos::new(4, 0),
    );
    for p in [peer_only, read_clean, by_peer] {
        sut.merge_free(p, robowire_proto::ids::AgentId(1));
    }
    sut.read(mine, true);
    assert!(sut.uncleaned(peer_only) && !sut.believed_dirty(peer_only));
    assert!(sut.uncleaned(mine));
    sut.read(read_clean, false);
    sut.merge_cleaned(by_peer, robowire_proto::ids::AgentId(1));
    sut.mark_cleaned(mine, true);
    for p in [read_clean, by_peer, mine] {
        assert!(!sut.uncleaned(p), "{p}");
    }
    assert!(!sut.uncleaned(Pos::new(9, 9)), "an unknown cell");
}

#[test]
fn the_known_rectangle_follows_the_cells_and_survives_a_checkpoint() {
    let mut b = Belief::new(0.0);
    assert_eq!(b.known_rect(), Some((Pos::new(0, 0), Pos::new(0, 0))));
    // Far enough to grow the storage twice: its margins are not in the rectangle.
    b.mark_free(Pos::new(-20, 3));
    b.mark_obstacle(Pos::new(5, -30));
    b.merge_free(Pos::new(2, 2), robowire_proto::ids::AgentId(1));
    let rect = (Pos::new(-20, -30), Pos::new(5, 3));
    assert_eq!(b.known_rect(), Some(rect));
    let (min, w, h) = b.bounds();
    assert!(w > 26 && h > 34 && min.x < -20, "{min:?} {w} {h}");
    // Every free cell, in row order, as a scan of the whole storage finds them.
    let mut seen = Vec::new();
    b.for_each_free(|p| seen.push(p));
    let mut all: Vec<Pos> = (b.occupancy().into_iter())
        .filter(|(_, free)| *free)
        .map(|(p, _)| p)
        .collect();
    all.sort_by_key(|p| (p.y, p.x));
    assert_eq!(seen, all);
    assert_eq!(
        seen,
        [(0, 0), (2, 2), (-20, 3)]
            .map(|(x, y)| Pos::new(x, y))
            .to_vec()
    );
    // Not stored: a belief read back works it out from its cells.
    let mut bytes = Vec::new();
    robowire_proto::codec::encode_tagged(*b"TEST", &b, &mut bytes);
    let back: Belief = robowire_proto::codec::decode_tagged(*b"TEST", &bytes).unwrap();
    assert_eq!(back.known_rect(), Some(rect));
    assert_eq!(back, b);
}

#[test]
fn the_known_cells_take_a_new_name_when_a_cell_is_learned_or_forgotten_and_only_then() {
    let mut b = Belief::new(0.0);
    let start = b.known_name();
    b.read(Pos::new(0, 0), false);
    assert!(
        b.known_name().same(start),
        "a reading changes dirt, not what is known"
    );
    let free = b.free_cells();
    b.mark_obstacle(Pos::new(1, 0));
    let walled = b.known_name();
    assert!(
        !walled.same(start),
        "a wall learned: the known cells are new"
    );
    assert!(b.free_cells().same(free), "but the free cells are not");
    b.mark_obstacle(Pos::new(1, 0));
    assert!(b.known_name().same(walled), "the same wall again");
    assert_eq!(
        b.merge_free(Pos::new(0, 1), robowire_proto::ids::AgentId(3)),
        provenance::Merged::Taken
    );
    let merged = b.known_name();
    assert!(!merged.same(walled));
    assert_eq!(b.forget_from(robowire_proto::ids::AgentId(3)), 1);
    assert!(
        !b.known_name().same(merged),
        "a forgotten cell is never sensed again"
    );
}

/// A list of changes handed back or cleared records only what comes after: a reused list
/// never brings back facts already taken.
#[test]
fn changes_handed_back_or_cleared_start_empty() {
    use robowire_proto::frame::CellFact;
    let mut sut = Belief::new(0.0);
    sut.read(Pos::new(0, 0), true);
    let first = sut.take_changes();
    assert_eq!(first, vec![(Pos::new(0, 0), CellFact::Free)]);
    sut.recycle_changes(first);
    sut.read(Pos::new(1, 0), true);
    assert_eq!(sut.take_changes(), vec![(Pos::new(1, 0), CellFact::Free)]);
    sut.read(Pos::new(2, 0), true);
    sut.clear_changes();
    sut.read(Pos::new(3, 0), true);
    assert_eq!(sut.take_changes(), vec![(Pos::new(3, 0), CellFact::Free)]);
}

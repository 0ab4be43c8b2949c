//! Criterion benches of the agent core: one grassfire search from a corner of the default floor
//! with the whole floor known, and one grid match. (One agent step per policy, which needs a
//! running world, is benched in the workspace's `benches/steps.rs`.)

// criterion_group! generates an undocumented function.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, Criterion};
use robowire_agent::belief::Belief;
use robowire_agent::plan::grassfire::Grassfire;
use robowire_proto::geom::Pos;
use robowire_proto::map::Grid;

fn grassfire(c: &mut Criterion) {
    let grid = Grid::default_floor();
    // The robot starts in the north-west corner room; its frame's origin is that cell.
    let start = (0..grid.len())
        .map(|i| grid.pos(i))
        .find(|p| grid.is_free(*p))
        .unwrap();
    let mut belief = Belief::new(0.0);
    for i in 0..grid.len() {
        let p = grid.pos(i);
        let local = Pos::new(p.x - start.x, p.y - start.y);
        if grid.is_free(p) {
            belief.read(local, false);
        } else {
            belief.mark_obstacle(local);
        }
    }
    assert_eq!(belief.known_free(), 6760);
    let mut fire = Grassfire::new();
    c.bench_function("grassfire_full_default_floor_from_corner", |b| {
        b.iter(|| {
            let goals = fire.search(&belief, Pos::new(0, 0), |p| belief.is_free(p), |_| false);
            std::hint::black_box(goals);
        })
    });
    let far = Pos::new(159 - start.x, 46 - start.y);
    fire.search(&belief, Pos::new(0, 0), |p| belief.is_free(p), |_| false);
    assert!(fire.distance(far).is_some(), "the far corner is reached");
}

/// One grid match as an agent runs it late in a mission: my map is the left 100 columns of the
/// default floor, the peer's the right 100 (37 columns overlap), both with walls, in frames
/// 20 cells apart.
fn grid_match(c: &mut Criterion) {
    use robowire_agent::comm::matching::{find_offset, BitGrid, Evidence, Match, MatchParams};
    let grid = Grid::default_floor();
    let cells = |xs: std::ops::Range<i32>, origin: Pos| -> Vec<(Pos, bool)> {
        (0..grid.len())
            .map(|i| grid.pos(i))
            .filter(|p| xs.contains(&p.x))
            .map(|p| (p.minus(origin), grid.is_free(p)))
            .collect()
    };
    let mine = BitGrid::from_cells(&cells(0..100, Pos::new(10, 5)));
    let theirs = BitGrid::from_cells(&cells(63..163, Pos::new(30, 5)));
    let params = MatchParams::default();
    assert!(matches!(
        find_offset(&mine, &theirs, &params, |_| Evidence::default()),
        Match::Found(s) if s.offset == Pos::new(20, 0)
    ));
    c.bench_function("grid_match_default_floor_100x49_each", |b| {
        b.iter(|| find_offset(&mine, &theirs, &params, |_| Evidence::default()))
    });
}

criterion_group!(benches, grassfire, grid_match);
criterion_main!(benches);

//! Criterion benches of the agent core: one agent step of each policy on the default floor
//! (inside a running single-agent simulation, timing the step alone), and one grassfire
//! search from a corner of the default floor with the whole floor known.

// criterion_group! generates an undocumented function.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, Criterion};
use robowire_agent::belief::Belief;
use robowire_agent::brain::{Agent, AgentConfig};
use robowire_agent::plan::grassfire::Grassfire;
use robowire_proto::broker_to_agent::Inbox;
use robowire_proto::geom::Pos;
use robowire_proto::ids::AgentId;
use robowire_proto::map::Grid;
use robowire_proto::scenario::{PolicyKind, Scenario};
use robowire_world::sim::{World, WorldConfig};
use std::time::{Duration, Instant};

fn agent_steps(c: &mut Criterion) {
    let mut group = c.benchmark_group("agent_step");
    for policy in PolicyKind::ALL {
        group.bench_function(policy.name(), |b| {
            b.iter_custom(|iters| {
                let s = Scenario {
                    agents: 1,
                    policy,
                    ..Scenario::default()
                };
                let fresh = || {
                    (
                        World::new(Grid::default_floor(), &WorldConfig::from_scenario(&s)).unwrap(),
                        Agent::new(AgentConfig::from_scenario(&s, AgentId(0))),
                    )
                };
                let (mut world, mut agent) = fresh();
                let mut total = Duration::ZERO;
                for _ in 0..iters {
                    if world.end().is_some() {
                        (world, agent) = fresh();
                    }
                    let obs = world.observe(AgentId(0), false);
                    let inbox = Inbox {
                        tick: obs.tick,
                        frames: Vec::new(),
                    };
                    let t0 = Instant::now();
                    let step = std::hint::black_box(agent.step(&obs, &inbox));
                    total += t0.elapsed();
                    world.step(&[(AgentId(0), Some(step.action))]);
                }
                total
            })
        });
    }
    group.finish();
}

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

/// One round of local training as a robot runs it at the end of a mission: 845 samples (its
/// share of the default floor) from the world's sensor model, 5 epochs of mini-batch SGD.
fn local_training(c: &mut Criterion) {
    use rand::SeedableRng;
    use robowire_agent::learn::softmax::{Sample, Softmax, TrainParams};
    let d = robowire_world::dirt::Dirt::new(&Grid::default_floor(), 1);
    let samples: Vec<Sample> = d
        .test_set()
        .into_iter()
        .cycle()
        .take(845)
        .map(|t| Sample {
            x: t.x.to_vec(),
            y: t.y,
        })
        .collect();
    let p = TrainParams::default();
    c.bench_function("local_training_845_samples_5_epochs", |b| {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        b.iter(|| {
            let mut m = Softmax::zeros(3, 6);
            m.train(&samples, &p, &mut rng);
            m
        })
    });
}

criterion_group!(benches, agent_steps, grassfire, grid_match, local_training);
criterion_main!(benches);

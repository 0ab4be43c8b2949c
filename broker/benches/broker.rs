//! Criterion bench of the broker core: one tick of the `multiwall` medium for 8, 32 and 64
//! agents on the default floor. Every agent sends what a sharing agent sends in a typical
//! tick — one beacon (position, goal, offsets to every peer) and one map delta of 6 cells —
//! from a random free cell, and every robot moves one cell per tick (a random walk, so the
//! broker's wall-count cache only helps within a tick, as in a run); the broker judges each frame for every receiver (path loss, walls
//! on the line, shadowing, PER) and fills the inboxes.

// criterion_group! generates an undocumented function.
#![allow(missing_docs)]

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use rand::seq::SliceRandom;
use rand::SeedableRng;
use robowire_broker::relay::Broker;
use robowire_proto::agent_to_broker::AgentStep;
use robowire_proto::codec;
use robowire_proto::frame::{Beacon, CellFact, FrameBody, FrameHeader, MapDelta, RadioFrame};
use robowire_proto::geom::{Action, Pos};
use robowire_proto::ids::{AgentId, Tick};
use robowire_proto::map::Grid;
use robowire_proto::scenario::{MediumKind, Scenario};
use robowire_proto::world_to_broker::TickStart;

fn steps(n: usize, tick: Tick) -> Vec<(AgentId, AgentStep)> {
    (0..n)
        .map(|a| {
            let id = AgentId(a as u16);
            let header = |seq| FrameHeader {
                sender: id,
                tick,
                seq,
            };
            let beacon = RadioFrame {
                header: header(0),
                body: FrameBody::Beacon(Beacon {
                    pos: Pos::new(a as i32, 3),
                    goal: Some(Pos::new(a as i32 + 4, 3)),
                    offsets: (0..n as u16)
                        .filter(|b| *b as usize != a)
                        .map(|b| (AgentId(b), Pos::new(b as i32, -(b as i32))))
                        .collect(),
                    proposals: Vec::new(),
                }),
            };
            let delta = RadioFrame {
                header: header(1),
                body: FrameBody::Map(MapDelta {
                    seq: tick.0 as u32,
                    cells: (0..6).map(|k| (Pos::new(k, 1), CellFact::Free)).collect(),
                    keyframe: None,
                }),
            };
            let step = AgentStep {
                tick,
                action: Action::Stay,
                frames: vec![codec::encode_frame(&beacon), codec::encode_frame(&delta)],
                mode: None,
                offsets_known: 0,
            };
            (id, step)
        })
        .collect()
}

fn broker_tick(c: &mut Criterion) {
    let grid = Grid::default_floor();
    let mut free: Vec<Pos> = (0..grid.len())
        .map(|i| grid.pos(i))
        .filter(|p| grid.is_free(*p))
        .collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    free.shuffle(&mut rng);
    let mut group = c.benchmark_group("broker_tick_multiwall");
    for n in [8usize, 32, 64] {
        let mut s = Scenario::default();
        s.medium.kind = MediumKind::Multiwall;
        let mut broker = Broker::from_scenario(&s, &grid);
        let live: Vec<AgentId> = (0..n as u16).map(AgentId).collect();
        let mut poses: Vec<Pos> = free[..n].to_vec();
        let mut t = 0u64;
        group.bench_with_input(BenchmarkId::from_parameter(n), &n, |b, &n| {
            b.iter_batched(
                || {
                    t += 1;
                    for p in poses.iter_mut() {
                        let options: Vec<Pos> = Action::MOVES
                            .iter()
                            .map(|a| p.step(*a))
                            .filter(|q| grid.is_free(*q))
                            .collect();
                        *p = *options.choose(&mut rng).unwrap_or(p);
                    }
                    (
                        TickStart {
                            tick: Tick(t),
                            live: live.clone(),
                            poses: poses.clone(),
                            deadline_ms: 2000,
                        },
                        steps(n, Tick(t)),
                    )
                },
                |(start, steps)| broker.step(&start, &steps),
                criterion::BatchSize::SmallInput,
            )
        });
    }
    group.finish();
}

/// The fusion center aggregating 64 updates of the dirt model (3 × 7 weights) with each rule.
fn aggregation(c: &mut Criterion) {
    use robowire_broker::fusion::aggregate;
    use robowire_proto::scenario::Aggregator;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2);
    let updates: Vec<(Vec<f32>, u32)> = (0..64)
        .map(|k| {
            let w = (0..21)
                .map(|_| rand::Rng::gen_range(&mut rng, -2.0..2.0))
                .collect();
            (w, 100 + k)
        })
        .collect();
    let mut group = c.benchmark_group("aggregate_64_updates");
    for (name, agg) in [
        ("mean", Aggregator::Mean),
        ("median", Aggregator::Median),
        ("trimmed", Aggregator::Trimmed),
    ] {
        group.bench_function(name, |b| b.iter(|| aggregate(&updates, agg, 0.2)));
    }
    group.finish();
}

criterion_group!(benches, broker_tick, aggregation);
criterion_main!(benches);

//! The in-process twin: the very same world, broker and agent cores as the processes, driven
//! through the same tick protocol. With the same scenario it produces the same per-tick trace
//! as a multi-process run, bit for bit.
//!
//! Within a tick the agents' steps are independent (each reads its own observation and inbox
//! and changes only itself), so [`Threads`] may run them on several cores: observations and
//! steps are computed in parallel and collected in agent order, and the broker and the world
//! then go on exactly as with one thread, so the trace does not depend on the thread count.

use robowire_agent::brain::{Agent, AgentConfig};
use robowire_broker::relay::Broker;
use robowire_proto::agent_to_broker::AgentStep;
use robowire_proto::broker_to_agent::Inbox;
use robowire_proto::broker_to_world::MediumTotals;
use robowire_proto::ids::{AgentId, Tick};
use robowire_proto::map::Grid;
use robowire_proto::scenario::Scenario;
use robowire_proto::world_to_broker::TickStart;
use robowire_world::alignment_check::{self, FoundOffset};
use robowire_world::paths::Paths;
use robowire_world::result::WorldResult;
use robowire_world::sim::{StepReport, World, WorldConfig, WorldConfigError};
use robowire_world::timeseries::{Row, Timeseries};

/// How many threads step the agents of a tick.
#[derive(Debug)]
pub enum Threads {
    /// All in the calling thread (sweeps, which run one run per core).
    One,
    /// A crew of this many threads (at least 2), the calling thread one of them.
    Pool(crate::crew::Crew),
}

impl Threads {
    /// `n` threads: 0 means one per core; 1 means the calling thread alone.
    pub fn new(n: usize) -> std::io::Result<Threads> {
        let n = if n == 0 {
            std::thread::available_parallelism().map_or(1, |c| c.get())
        } else {
            n
        };
        if n <= 1 {
            return Ok(Threads::One);
        }
        Ok(Threads::Pool(crate::crew::Crew::new(n)?))
    }

    /// The threads for a tick of `steps` agents' steps: the calling thread alone for one,
    /// which no pool can share out.
    fn for_steps(&self, steps: usize) -> &Threads {
        if steps < 2 {
            &Threads::One
        } else {
            self
        }
    }

    /// The number of threads.
    pub fn count(&self) -> usize {
        match self {
            Threads::One => 1,
            Threads::Pool(p) => p.count(),
        }
    }
}

/// Runs a whole scenario in this thread. `progress` sees every tick's report.
pub fn run(
    s: &Scenario,
    grid: Grid,
    progress: impl FnMut(&StepReport),
) -> Result<WorldResult, WorldConfigError> {
    run_returning_offsets(s, grid, progress).map(|(r, _)| r)
}

/// The world after `tick` ticks of `s` (or at the run's end, if it ends sooner), played in
/// this thread: what `robowire replay --tick` draws.
pub fn world_after(s: &Scenario, grid: Grid, tick: u64) -> Result<World, WorldConfigError> {
    let mut e = Engine::new(s, &grid)?;
    while e.world.end().is_none() && e.world.tick().0 <= tick {
        e.tick(s, &Threads::One);
    }
    Ok(e.world)
}

/// [`run`] with the agents' steps spread over `threads`; the result is the same.
pub fn run_on(
    s: &Scenario,
    grid: Grid,
    threads: &Threads,
    progress: impl FnMut(&StepReport),
) -> Result<WorldResult, WorldConfigError> {
    run_on_watching(s, grid, threads, progress, |_, _| {}).map(|f| f.result)
}

/// What a run leaves besides its [`WorldResult`]: what only the agents and the medium know.
#[derive(Debug)]
pub struct Finished {
    /// The run's result.
    pub result: WorldResult,
    /// Every offset the agents found, with when and how.
    pub found: Vec<FoundOffset>,
    /// Every frame's fate per sender and receiver.
    pub links: robowire_broker::links::Links,
}

/// [`run_on`], returning the offsets found and the links' counts too (what `robowire run`
/// writes into the run folder).
pub fn run_finished(
    s: &Scenario,
    grid: Grid,
    threads: &Threads,
    progress: impl FnMut(&StepReport),
    rec: Option<&mut crate::record::roles::InProcess>,
) -> Result<Finished, WorldConfigError> {
    run_on_recording(s, grid, threads, progress, |_, _| {}, rec)
}

/// [`run_watching_agents`], recorded into `rec` when given (`--record` of the experiments).
pub fn run_watching_recorded(
    s: &Scenario,
    grid: Grid,
    progress: impl FnMut(&StepReport),
    watch: impl FnMut(Tick, &[Agent]),
    rec: Option<&mut crate::record::roles::InProcess>,
) -> Result<Finished, WorldConfigError> {
    run_on_recording(s, grid, &Threads::One, progress, watch, rec)
}

/// [`run`], also returning every offset the agents found (with when and how).
pub fn run_returning_offsets(
    s: &Scenario,
    grid: Grid,
    progress: impl FnMut(&StepReport),
) -> Result<(WorldResult, Vec<FoundOffset>), WorldConfigError> {
    run_watching_agents(s, grid, progress, |_, _| {})
}

/// [`run_returning_offsets`], letting `watch` look at the agents after every tick (for
/// experiments that evaluate the robots' models as the run goes).
pub fn run_watching_agents(
    s: &Scenario,
    grid: Grid,
    progress: impl FnMut(&StepReport),
    watch: impl FnMut(Tick, &[Agent]),
) -> Result<(WorldResult, Vec<FoundOffset>), WorldConfigError> {
    run_on_watching(s, grid, &Threads::One, progress, watch).map(|f| (f.result, f.found))
}

fn run_on_watching(
    s: &Scenario,
    grid: Grid,
    threads: &Threads,
    progress: impl FnMut(&StepReport),
    watch: impl FnMut(Tick, &[Agent]),
) -> Result<Finished, WorldConfigError> {
    run_on_recording(s, grid, threads, progress, watch, None)
}

fn run_on_recording(
    s: &Scenario,
    grid: Grid,
    threads: &Threads,
    mut progress: impl FnMut(&StepReport),
    mut watch: impl FnMut(Tick, &[Agent]),
    mut rec: Option<&mut crate::record::roles::InProcess>,
) -> Result<Finished, WorldConfigError> {
    let mut e = Engine::new(s, &grid)?;
    if let Some(r) = &mut rec {
        e.broker.record_fates();
        e.recording = true;
        r.start(&e.world);
    }
    let started = std::time::Instant::now();
    while e.world.end().is_none() {
        let t = e.world.tick();
        let report = e.tick(s, threads);
        progress(&report);
        watch(t, &e.agents);
        if let (Some(r), Some((start, fates))) = (&mut rec, &e.last) {
            r.tick(&e.world, e.series.last(), start, fates, &e.agents);
        }
    }
    let found = e.found_offsets();
    let origins = e.world.origins().to_vec();
    let ticks = e.world.tick().0 - 1;
    let learned: Vec<crate::fl::AgentModel> = e.agents.iter().map(|a| a.model_file()).collect();
    let result = WorldResult {
        fl: crate::fl::evaluate(s, &grid, &learned),
        origins: origins.iter().map(|p| [p.x, p.y]).collect(),
        offsets: alignment_check::check(&found, &origins, ticks),
        outcome: e.world.outcome(),
        medium: e.totals,
        brokerless_ticks: 0,
        broker_rejoins: 0,
        undeliverable: 0,
        malformed_messages: 0,
        wall_seconds: started.elapsed().as_secs_f64(),
        timeseries: std::mem::take(&mut e.series),
        paths: std::mem::take(&mut e.paths),
    };
    Ok(Finished {
        result,
        found,
        links: e.broker.links().clone(),
    })
}

/// The three cores of a run in one thread, and what passes between them.
struct Engine {
    world: World,
    broker: Broker,
    agents: Vec<Agent>,
    /// Each agent's inbox for the coming tick.
    inboxes: Vec<Inbox>,
    totals: MediumTotals,
    series: Timeseries,
    paths: Paths,
    chooser: Chooser,
    /// The last tick's start and every frame's fate in it (kept for a recording only).
    last: Option<(TickStart, Vec<robowire_broker::links::Fate>)>,
    recording: bool,
}

/// Picks, tick by tick, whether the agents' steps go to the pool or stay in the calling
/// thread: handing a tick to the pool costs a wake-up of its threads, which ticks of a few
/// cheap steps do not repay (1 frontier robot: 505 000 ticks/s alone, 67 000 through a pool of
/// 2). The first [`Chooser::TRIAL`] ticks of every [`Chooser::PERIOD`] try the two ways in
/// turn, [`Chooser::BLOCK`] ticks at a time, and are timed but for each block's first tick
/// (which wakes the pool's threads or finds the agents' memory in the other core's cache); the
/// rest of the period takes the pool if its median tick took at least 10 % less (a sum let one
/// slow tick decide: 8 robots, whose ticks take about 10 µs, went to the pool in periods where
/// it halved the rate, after one calling-thread tick took 80 µs; medians, 2026-12-24). In turns,
/// both ways see the same stretch of the run (its first ticks are cheap, later ones not),
/// which trials of one way after the other did not: with 4 ticks of each in every 1024, 64
/// `frontier` robots on the default floor stepped in one thread at 165 000 agent-steps/s where
/// the pool made 217 000 (medians of 9 runs each way, 2026-12-24). Ticks alternating one by
/// one favoured the calling thread: 32 robots stayed in it at 137 000 where the pool made
/// 155 000. The way taken never changes a result, only how long it takes.
#[derive(Debug, Default)]
struct Chooser {
    tick: u64,
    /// Seconds of each of this period's timed ticks: in one thread, in the pool.
    serial: Vec<f64>,
    parallel: Vec<f64>,
    /// The pool was faster in the last trial.
    pool: bool,
}

impl Chooser {
    const PERIOD: u64 = 256;
    const TRIAL: u64 = 16;
    const BLOCK: u64 = 4;

    /// Whether this tick is timed: one of a trial, not the first of its block.
    fn trial(&self) -> bool {
        let t = self.tick % Self::PERIOD;
        t < Self::TRIAL && !t.is_multiple_of(Self::BLOCK)
    }

    /// Whether this tick's steps go to the pool.
    fn parallel(&self) -> bool {
        let t = self.tick % Self::PERIOD;
        if t < Self::TRIAL {
            (t / Self::BLOCK) % 2 == 1
        } else {
            self.pool
        }
    }

    /// A tick's steps went to the pool or not, and took `seconds` if it was timed.
    fn record(&mut self, parallel: bool, seconds: Option<f64>) {
        if self.tick.is_multiple_of(Self::PERIOD) {
            self.serial.clear();
            self.parallel.clear();
        }
        if let Some(t) = seconds {
            if parallel {
                self.parallel.push(t);
            } else {
                self.serial.push(t);
            }
        }
        self.tick += 1;
        if self.tick % Self::PERIOD == Self::TRIAL {
            // Clearly faster only, tick by tick: a trial of a few ticks is noisy, and one slow
            // tick (a helper thread woken from its sleep takes milliseconds on a virtual
            // machine) would outweigh the rest of a sum.
            let median = |v: &mut Vec<f64>| {
                v.sort_by(f64::total_cmp);
                v.get(v.len() / 2).copied().unwrap_or(f64::INFINITY)
            };
            self.pool = median(&mut self.parallel) < 0.9 * median(&mut self.serial);
        }
    }
}

impl Engine {
    fn new(s: &Scenario, grid: &Grid) -> Result<Engine, WorldConfigError> {
        let world = World::new(grid.clone(), &WorldConfig::from_scenario(s))?;
        let key = crate::fl::fresh_key();
        let test = crate::fl::test_set(s, grid);
        let mut broker = Broker::with_fusion(s, grid, key, test);
        broker.hand_decoded();
        let agents = (0..s.agents)
            .map(|i| {
                let mut c = AgentConfig::from_scenario(s, AgentId(i));
                c.keys = robowire_proto::trust::RobotKeys::of(&key, AgentId(i));
                Agent::new(c)
            })
            .collect();
        let inboxes = (0..s.agents)
            .map(|_| Inbox {
                tick: Tick(1),
                frames: Vec::new(),
            })
            .collect();
        Ok(Engine {
            world,
            broker,
            agents,
            inboxes,
            totals: MediumTotals::default(),
            series: Timeseries::default(),
            paths: Paths::default(),
            chooser: Chooser::default(),
            last: None,
            recording: false,
        })
    }

    /// One lockstep tick, as the processes play it: the world's word to the broker, every live
    /// agent's step, the broker closing the tick, the world applying the steps it took.
    fn tick(&mut self, s: &Scenario, threads: &Threads) -> StepReport {
        let t = self.world.tick();
        let live = self.world.live();
        let start = TickStart {
            tick: t,
            poses: live.iter().map(|a| self.world.pose(*a)).collect(),
            live: live.clone(),
            deadline_ms: s.deadline_ms(),
        };
        let steps = self.step_agents(&live, threads);
        let mut closed = self.broker.step(&start, &steps);
        let fates = std::mem::take(&mut closed.fates);
        self.totals.add(&closed.done);
        for (a, inbox) in closed.inboxes {
            self.inboxes[a.index()] = inbox;
        }
        let mut modes = vec![None; s.agents as usize];
        let mut taken = vec![None; s.agents as usize];
        for x in &closed.done.taken {
            if let Some(slot) = taken.get_mut(x.agent.index()) {
                *slot = Some(x);
            }
        }
        let actions: Vec<_> = live
            .iter()
            .map(|a| {
                let took = taken[a.index()];
                modes[a.index()] = took.and_then(|x| x.mode);
                (*a, took.map(|x| x.action))
            })
            .collect();
        let offsets = closed
            .done
            .taken
            .iter()
            .map(|x| u64::from(x.offsets_known))
            .sum();
        if t.0 == 1 {
            self.paths.record(&self.world, 0);
        }
        let report = self.world.step_with_modes(&actions, &modes);
        self.series
            .push(Row::of(&report, live.len(), Some(&closed.done), offsets));
        self.paths.record(&self.world, t.0);
        if self.recording {
            self.last = Some((start, fates));
        }
        report
    }

    /// Every live agent's observation and step, in agent order, on `threads`.
    fn step_agents(&mut self, live: &[AgentId], threads: &Threads) -> Vec<(AgentId, AgentStep)> {
        let world = &self.world;
        let mut work: Vec<(AgentId, &mut Agent, Inbox)> = Vec::with_capacity(live.len());
        let mut wanted = live.iter().peekable();
        for (i, (agent, inbox)) in self.agents.iter_mut().zip(&mut self.inboxes).enumerate() {
            if wanted.next_if(|a| a.index() == i).is_some() {
                work.push((AgentId(i as u16), agent, std::mem::take(inbox)));
            }
        }
        let step = |(a, agent, inbox): (AgentId, &mut Agent, Inbox)| {
            let obs = world.observe(a, true);
            (a, agent.step(&obs, &inbox))
        };
        let Threads::Pool(pool) = threads.for_steps(work.len()) else {
            return work.into_iter().map(step).collect();
        };
        let parallel = self.chooser.parallel();
        // Only trial ticks are timed: reading the clock costs too, on some virtual machines
        // a system call.
        let started = self.chooser.trial().then(std::time::Instant::now);
        let steps = if parallel {
            pool.map(work, step)
        } else {
            work.into_iter().map(step).collect()
        };
        self.chooser
            .record(parallel, started.map(|s| s.elapsed().as_secs_f64()));
        steps
    }

    /// Every offset the agents found, with how and when, and when they took it back.
    fn found_offsets(&self) -> Vec<FoundOffset> {
        self.agents
            .iter()
            .flat_map(|a| {
                let held = a
                    .alignment()
                    .methods()
                    .into_iter()
                    .map(move |(peer, offset, how)| FoundOffset {
                        agent: a.id().0,
                        peer: peer.0,
                        offset,
                        method: how.name().to_string(),
                        tick: a.alignment().found_at(peer).map_or(0, |t| t.0),
                        retracted: None,
                    });
                let gone = a.alignment().history().iter().map(move |r| FoundOffset {
                    agent: a.id().0,
                    peer: r.peer.0,
                    offset: r.offset,
                    method: r.method.name().to_string(),
                    tick: r.found.0,
                    retracted: Some(r.at.0),
                });
                gone.chain(held)
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The embedded default scenario (sharing over the multi-wall radio, federated learning),
    /// smaller and shorter.
    fn scenario(agents: u16, policy: &str) -> Scenario {
        let mut s = Scenario::from_toml(crate::scenario_args::DEFAULT_SCENARIO, "embedded")
            .expect("the embedded scenario parses");
        s.agents = agents;
        s.max_ticks = 150;
        s.policy = policy.parse().expect("a policy");
        s
    }

    #[test]
    fn the_chooser_tries_both_ways_in_turn_then_keeps_the_faster() {
        // The pool takes 3 ms a tick, the calling thread 1 ms; then the other way round.
        for (pool, alone, keeps) in [(3e-3, 1e-3, false), (1e-3, 3e-3, true)] {
            let mut c = Chooser::default();
            let mut ways = Vec::new();
            for _ in 0..2 * Chooser::PERIOD {
                let par = c.parallel();
                ways.push(par);
                let timed = c.trial().then_some(if par { pool } else { alone });
                c.record(par, timed);
            }
            let (trial, period) = (Chooser::TRIAL as usize, Chooser::PERIOD as usize);
            for start in [0, period] {
                let tried = &ways[start..start + trial];
                let block = Chooser::BLOCK as usize;
                assert!(
                    tried
                        .iter()
                        .enumerate()
                        .all(|(k, p)| *p == ((k / block) % 2 == 1)),
                    "the trial takes turns, the calling thread first"
                );
                let rest = &ways[start + trial..start + period];
                assert!(
                    rest.iter().all(|p| *p == keeps),
                    "then keeps the faster way"
                );
            }
        }
        // Both about as fast: the calling thread, unless the pool is clearly faster.
        let mut c = Chooser::default();
        for _ in 0..Chooser::TRIAL {
            let par = c.parallel();
            let timed = c.trial().then_some(if par { 0.95e-3 } else { 1e-3 });
            c.record(par, timed);
        }
        assert!(!c.parallel(), "5 % faster is not clearly faster");
    }

    #[test]
    fn the_trace_is_the_same_with_one_thread_or_several() {
        let pool = Threads::new(3).unwrap();
        assert_eq!(pool.count(), 3);
        for (agents, policy) in [(12, "tidy"), (9, "q-cep")] {
            let s = scenario(agents, policy);
            let one = run_on(&s, Grid::default_floor(), &Threads::One, |_| {}).unwrap();
            let many = run_on(&s, Grid::default_floor(), &pool, |_| {}).unwrap();
            assert!(one.medium.frames_delivered > 0, "the radio carried frames");
            assert_eq!(
                one.outcome.trace_digest, many.outcome.trace_digest,
                "{policy}"
            );
            assert_eq!(one.outcome.coverage, many.outcome.coverage);
            assert_eq!(
                serde_json::to_string(&one.fl).unwrap(),
                serde_json::to_string(&many.fl).unwrap(),
                "the learned models too"
            );
        }
    }

    #[test]
    fn a_robot_that_skips_the_observation_of_its_move_is_told_its_pose_and_stays_right() {
        // A process stopped right after a step it made in time misses the next observation
        // (the one whose outcome says it moved) when it catches up on the newest: the world,
        // having counted it late, tells it its pose, so its frame does not drift.
        let s = scenario(1, "frontier");
        let grid = Grid::default_floor();
        let mut world = World::new(grid, &WorldConfig::from_scenario(&s)).unwrap();
        let mut agent = Agent::new(AgentConfig::from_scenario(&s, AgentId(0)));
        let origin = world.origins()[0];
        let a = AgentId(0);
        let mut moved = false;
        while !moved {
            let step = agent.step(&world.observe(a, false), &Inbox::default());
            let before = world.pose(a);
            world.step(&[(a, Some(step.action))]);
            moved = world.pose(a) != before;
        }
        // Its next observation is never read; the world closes that tick without its step.
        let _missed = world.observe(a, false);
        world.step(&[(a, None)]);
        let obs = world.observe(a, false);
        assert!(obs.pose.is_some(), "a late robot is told its pose");
        agent.step(&obs, &Inbox::default());
        assert_eq!(agent.pos(), world.pose(a).minus(origin));
    }
}

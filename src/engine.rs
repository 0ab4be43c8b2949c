//! The in-process twin: the very same world, broker and agent cores as the processes, driven
//! in one thread through the same tick protocol. With the same scenario it produces the same
//! per-tick trace as a multi-process run, bit for bit.

use robowire_agent::brain::{Agent, AgentConfig};
use robowire_broker::relay::Broker;
use robowire_proto::broker_to_agent::Inbox;
use robowire_proto::broker_to_world::MediumTotals;
use robowire_proto::ids::{AgentId, Tick};
use robowire_proto::map::Grid;
use robowire_proto::scenario::Scenario;
use robowire_proto::world_to_broker::TickStart;
use robowire_world::alignment_check::{self, FoundOffset};
use robowire_world::result::WorldResult;
use robowire_world::sim::{StepReport, World, WorldConfig, WorldConfigError};

/// Runs a whole scenario in this thread. `progress` sees every tick's report.
pub fn run(
    s: &Scenario,
    grid: Grid,
    progress: impl FnMut(&StepReport),
) -> Result<WorldResult, WorldConfigError> {
    run_returning_offsets(s, grid, progress).map(|(r, _)| r)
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
    mut progress: impl FnMut(&StepReport),
    mut watch: impl FnMut(Tick, &[Agent]),
) -> Result<(WorldResult, Vec<FoundOffset>), WorldConfigError> {
    let mut e = Engine::new(s, &grid)?;
    let started = std::time::Instant::now();
    while e.world.end().is_none() {
        let t = e.world.tick();
        let report = e.tick(s);
        progress(&report);
        watch(t, &e.agents);
    }
    let found = e.found_offsets();
    let origins = e.world.origins().to_vec();
    let ticks = e.world.tick().0 - 1;
    let learned: Vec<crate::fl::AgentModel> =
        e.agents.iter().map(|a| a.learner().model_file()).collect();
    let result = WorldResult {
        fl: crate::fl::evaluate(s, &grid, &learned, ticks),
        origins: origins.iter().map(|p| [p.x, p.y]).collect(),
        offsets: alignment_check::check(&found, &origins, ticks),
        outcome: e.world.outcome(),
        medium: e.totals,
        brokerless_ticks: 0,
        undeliverable: 0,
        malformed_messages: 0,
        wall_seconds: started.elapsed().as_secs_f64(),
    };
    Ok((result, found))
}

/// The three cores of a run in one thread, and what passes between them.
struct Engine {
    world: World,
    broker: Broker,
    agents: Vec<Agent>,
    /// Each agent's inbox for the coming tick.
    inboxes: Vec<Inbox>,
    totals: MediumTotals,
}

impl Engine {
    fn new(s: &Scenario, grid: &Grid) -> Result<Engine, WorldConfigError> {
        let world = World::new(grid.clone(), &WorldConfig::from_scenario(s))?;
        let key = crate::fl::fresh_key();
        let test = robowire_world::dirt::test_samples(grid, s.seed);
        let broker = Broker::with_fusion(s, grid, key, test);
        let agents = (0..s.agents)
            .map(|i| {
                let mut c = AgentConfig::from_scenario(s, AgentId(i));
                c.key = key;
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
        })
    }

    /// One lockstep tick, as the processes play it: the world's word to the broker, every live
    /// agent's step, the broker closing the tick, the world applying the steps it took.
    fn tick(&mut self, s: &Scenario) -> StepReport {
        let t = self.world.tick();
        let live = self.world.live();
        let start = TickStart {
            tick: t,
            poses: live.iter().map(|a| self.world.pose(*a)).collect(),
            live: live.clone(),
            deadline_ms: s.tick_deadline_ms,
        };
        let steps: Vec<_> = live
            .iter()
            .map(|a| {
                let obs = self.world.observe(*a, true);
                let inbox = std::mem::take(&mut self.inboxes[a.index()]);
                (*a, self.agents[a.index()].step(&obs, &inbox))
            })
            .collect();
        let closed = self.broker.step(&start, &steps);
        self.totals.add(&closed.done);
        for (a, inbox) in closed.inboxes {
            self.inboxes[a.index()] = inbox;
        }
        let mut modes = vec![None; s.agents as usize];
        let actions: Vec<_> = live
            .iter()
            .map(|a| {
                let taken = closed.done.taken.iter().find(|x| x.agent == *a);
                modes[a.index()] = taken.and_then(|x| x.mode);
                (*a, taken.map(|x| x.action))
            })
            .collect();
        self.world.step_with_modes(&actions, &modes)
    }

    /// Every offset the agents found, with how and when.
    fn found_offsets(&self) -> Vec<FoundOffset> {
        self.agents
            .iter()
            .flat_map(|a| {
                a.alignment()
                    .methods()
                    .into_iter()
                    .map(move |(peer, offset, how)| FoundOffset {
                        agent: a.id().0,
                        peer: peer.0,
                        offset,
                        method: how.name().to_string(),
                        tick: a.alignment().found_at(peer).map_or(0, |t| t.0),
                    })
            })
            .collect()
    }
}

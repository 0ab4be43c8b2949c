//! What each part of a run records, tick by tick: the world, the broker, each agent, and at
//! the end the alignment events. Each takes the cores' values and a [`Recorder`].

use super::scene::{self, Outcome};
use super::{Recorder, SchemaSpec};
use anyhow::Result;
use robowire_agent::brain::Agent;
use robowire_broker::links::Fate;
use robowire_proto::broker_to_world::DropReason;
use robowire_proto::geom::Pos;
use robowire_proto::world_to_broker::TickStart;
use robowire_world::alignment_check::{self, FoundOffset};
use robowire_world::sim::World;
use robowire_world::timeseries::Row;
use serde_json::json;

/// Topics and what they carry (`docs/run-folder.md` lists them for users).
pub mod topic {
    /// The floor's cleaning state (`foxglove.Grid` in `world`).
    pub const FLOOR: &str = "/floor";
    /// The same as an image (`foxglove.RawImage`), for Rerun.
    pub const FLOOR_IMAGE: &str = "/floor/image";
    /// The robots as coloured points (`foxglove.PointCloud`), for Rerun.
    pub const ROBOT_POINTS: &str = "/robots/points";
    /// Where each robot's private frame lies (`foxglove.FrameTransforms`).
    pub const TF: &str = "/tf";
    /// The robots at their true cells (`foxglove.SceneUpdate`).
    pub const ROBOTS: &str = "/robots";
    /// The tick's figures (JSON: the row of `timeseries.csv`).
    pub const COVERAGE: &str = "/coverage";
    /// Each closed learning round (JSON).
    pub const LEARNING: &str = "/learning";
    /// The tick's radio links (`foxglove.SceneUpdate`).
    pub const RADIO: &str = "/radio";
    /// Every offset found, right or wrong (`foxglove.Log`).
    pub const ALIGNMENT: &str = "/alignment";

    /// Robot `i`'s believed map (`foxglove.Grid` in `robot_i`).
    pub fn belief(i: u16) -> String {
        format!("/robot_{i}/belief")
    }

    /// Robot `i`'s goal (`foxglove.SceneUpdate` in `robot_i`).
    pub fn goal(i: u16) -> String {
        format!("/robot_{i}/goal")
    }
}

fn coverage_schema() -> &'static SchemaSpec {
    static SPEC: std::sync::OnceLock<SchemaSpec> = std::sync::OnceLock::new();
    SPEC.get_or_init(coverage_spec)
}

fn coverage_spec() -> SchemaSpec {
    let int = json!({"type": "integer"});
    let num = json!({"type": "number"});
    SchemaSpec::json(
        "robowire.Tick",
        &json!({"type": "object", "properties": {
            "tick": int, "cleaned": int, "clean": int, "coverage": num, "robots_live": int,
            "late_steps": int, "frames_sent": int, "frames_delivered": int,
            "frames_dropped": int, "offsets_known": int}}),
    )
}

fn learning_schema() -> &'static SchemaSpec {
    static SPEC: std::sync::OnceLock<SchemaSpec> = std::sync::OnceLock::new();
    SPEC.get_or_init(learning_spec)
}

fn learning_spec() -> SchemaSpec {
    let int = json!({"type": "integer"});
    let num = json!({"type": "number"});
    SchemaSpec::json(
        "robowire.Round",
        &json!({"type": "object", "properties": {
            "round": int, "aggregated": int, "accuracy": num, "loss": num}}),
    )
}

/// The world's part: every tick the robots and the tick's figures (and a learning round when
/// one closed); every `every` ticks, and at the first and last, the floor and the frames.
#[derive(Debug)]
pub struct WorldPart {
    /// Ticks between two floor grids.
    pub every: u64,
}

impl WorldPart {
    /// Records `world` after tick `row.tick` (before the first tick without a row).
    pub fn tick(&self, rec: &mut Recorder, world: &World, row: Option<&Row>) -> Result<()> {
        let t = row.map_or(0, |r| r.tick);
        let h = world.grid().height();
        let live: Vec<(u16, Pos)> = world.live().iter().map(|a| (a.0, world.pose(*a))).collect();
        rec.log(topic::ROBOTS, t, &scene::robots(t, &live, h))?;
        rec.log(topic::ROBOT_POINTS, t, &scene::robot_points(t, &live, h))?;
        if t.is_multiple_of(self.every.max(1)) || world.end().is_some() {
            let g = world.grid();
            let state = |x: usize, y: usize| {
                let p = Pos::new(x as i32, y as i32);
                match (g.is_free(p), world.is_dirty(p)) {
                    (false, _) => 0,
                    (true, true) => 1,
                    (true, false) => 2,
                }
            };
            let floor = scene::grid(
                "world",
                t,
                (0.0, 0.0),
                (g.width(), h),
                state,
                &scene::FLOOR_PALETTE,
            );
            rec.log(topic::FLOOR, t, &floor)?;
            let size = (g.width(), h);
            let image = scene::image("world", t, size, state, &scene::FLOOR_PALETTE);
            rec.log(topic::FLOOR_IMAGE, t, &image)?;
            rec.log(topic::TF, t, &scene::transforms(t, world.origins(), h))?;
        }
        let Some(r) = row else {
            return Ok(());
        };
        let v = json!({"tick": r.tick, "cleaned": r.cleaned, "clean": r.clean,
            "coverage": r.coverage, "robots_live": r.robots_live, "late_steps": r.late_steps,
            "frames_sent": r.frames_sent, "frames_delivered": r.frames_delivered,
            "frames_dropped": r.frames_dropped, "offsets_known": r.offsets_known});
        rec.log_json(topic::COVERAGE, coverage_schema(), t, &v)?;
        if let Some((round, aggregated, accuracy, loss)) = r.fl {
            let v = json!({"round": round, "aggregated": aggregated, "accuracy": accuracy, "loss": loss});
            rec.log_json(topic::LEARNING, learning_schema(), t, &v)?;
        }
        Ok(())
    }
}

/// The broker's part: each recorded tick, a line per link that carried or dropped a frame.
/// Every tick with up to 16 live robots; with more, every `every` ticks (the lines grow with
/// the square of the robots).
#[derive(Debug)]
pub struct BrokerPart {
    /// Ticks between two recorded ticks with more than 16 robots.
    pub every: u64,
    /// The floor's rows (for the `world` frame).
    pub height: usize,
    /// The access points' cells: a link of the fusion center is drawn from the one nearest
    /// the robot (the medium took the best link, most often that one).
    pub access_points: Vec<Pos>,
}

impl BrokerPart {
    /// Records tick `start.tick`'s fates.
    pub fn tick(&self, rec: &mut Recorder, start: &TickStart, fates: &[Fate]) -> Result<()> {
        let t = start.tick.0;
        if start.live.len() > 16 && !t.is_multiple_of(self.every.max(1)) {
            return Ok(());
        }
        let center = robowire_proto::ids::CENTER;
        let ap_near = |p: Pos| {
            self.access_points
                .iter()
                .copied()
                .min_by_key(|q| q.manhattan(p))
        };
        let ends = |from, to| match (from == center, to == center) {
            (true, _) => start.pose_of(to).and_then(|p| Some((ap_near(p)?, p))),
            (_, true) => start.pose_of(from).and_then(|p| Some((p, ap_near(p)?))),
            _ => Some((start.pose_of(from)?, start.pose_of(to)?)),
        };
        let mut links: std::collections::BTreeMap<(u16, u16), (Pos, Pos, Outcome)> =
            Default::default();
        for (from, to, verdict) in fates {
            let Some((a, b)) = ends(*from, *to) else {
                continue;
            };
            let outcome = match verdict {
                Ok(()) => Outcome::Delivered,
                Err(DropReason::Range) => Outcome::OutOfRange,
                Err(_) => Outcome::Lost,
            };
            let e = links.entry((from.0, to.0)).or_insert((a, b, outcome));
            e.2 = e.2.min(outcome);
        }
        let links: Vec<_> = links.into_values().collect();
        rec.log(topic::RADIO, t, &scene::radio(t, &links, self.height))
    }
}

/// An agent's part: its goal whenever it changes, its believed map every `every` ticks.
#[derive(Debug)]
pub struct AgentPart {
    /// Ticks between two believed maps.
    pub every: u64,
    last_goal: Option<Option<Pos>>,
}

impl AgentPart {
    /// A part recording every `every` ticks.
    pub fn new(every: u64) -> AgentPart {
        AgentPart {
            every,
            last_goal: None,
        }
    }

    /// Records `agent` after its step of tick `t`.
    pub fn tick(&mut self, rec: &mut Recorder, agent: &Agent, t: u64) -> Result<()> {
        let id = agent.id().0;
        let goal = agent.goal();
        if self.last_goal != Some(goal) {
            self.last_goal = Some(goal);
            rec.log(&topic::goal(id), t, &scene::goal(t, id, goal))?;
        }
        if !t.is_multiple_of(self.every.max(1)) && t != 1 {
            return Ok(());
        }
        let b = agent.belief();
        let (min, w, h) = b.bounds();
        let state = |x: usize, row: usize| {
            let p = Pos::new(min.x + x as i32, min.y + row as i32);
            match b.known(p) {
                robowire_agent::belief::Known::Unknown => 0,
                robowire_agent::belief::Known::Obstacle => 3,
                robowire_agent::belief::Known::Free if b.uncleaned(p) => 1,
                robowire_agent::belief::Known::Free => 2,
            }
        };
        // The lower-left corner of its storage in its frame: its lowest row is min.y + h − 1.
        let corner = (min.x as f64, -((min.y + h as i32 - 1) as f64));
        let frame = format!("robot_{id}");
        let g = scene::grid(&frame, t, corner, (w, h), state, &scene::BELIEF_PALETTE);
        rec.log(&topic::belief(id), t, &g)
    }
}

/// Logs every offset found at its tick, marked right or wrong against the true origins, and
/// every one taken back at the tick it went.
pub fn alignment(rec: &mut Recorder, found: &[FoundOffset], origins: &[Pos]) -> Result<()> {
    let mut lines: Vec<(u64, u16, u16, String, bool)> = Vec::new();
    for f in found {
        let right = alignment_check::is_right(f, origins);
        let text = format!(
            "robot {} found robot {}'s frame at ({}, {}) by {}{}",
            f.agent,
            f.peer,
            f.offset.x,
            f.offset.y,
            f.method,
            if right {
                ""
            } else {
                ": WRONG (disagrees with the truth)"
            }
        );
        lines.push((f.tick, f.agent, f.peer, text, !right));
        if let Some(t) = f.retracted {
            let text = format!(
                "robot {} took back robot {}'s frame at ({}, {}), found at tick {} ({})",
                f.agent,
                f.peer,
                f.offset.x,
                f.offset.y,
                f.tick,
                if right {
                    "it was right"
                } else {
                    "it was wrong"
                }
            );
            lines.push((t, f.agent, f.peer, text, false));
        }
    }
    lines.sort_by_key(|(t, a, p, _, _)| (*t, *a, *p));
    for (t, agent, _, text, warn) in lines {
        let line = scene::log_line(t, &format!("robot-{agent}"), text, warn);
        rec.log(topic::ALIGNMENT, t, &line)?;
    }
    Ok(())
}

/// Every part of a run in one file, for the in-process engine: the same topics as the
/// processes' parts merged.
#[derive(Debug)]
pub struct InProcess {
    sink: super::Sink,
    world: WorldPart,
    broker: BrokerPart,
    agents: Vec<AgentPart>,
}

impl InProcess {
    /// Records into `path`, grids every `every` ticks, for the robots and access points of `s` on `grid`.
    pub fn create(
        path: &std::path::Path,
        every: u64,
        grid: &robowire_proto::map::Grid,
        s: &robowire_proto::scenario::Scenario,
    ) -> Result<InProcess> {
        let agents = s.agents;
        Ok(InProcess {
            sink: super::Sink::open(Some(path))?,
            world: WorldPart { every },
            broker: BrokerPart {
                every,
                height: grid.height(),
                access_points: robowire_broker::relay::access_points(grid, &s.fl)
                    .map_err(|e| anyhow::anyhow!(e))?,
            },
            agents: (0..agents).map(|_| AgentPart::new(every)).collect(),
        })
    }

    /// The world before the first tick.
    pub fn start(&mut self, world: &World) {
        let part = &self.world;
        self.sink.with(|rec| part.tick(rec, world, None));
    }

    /// Tick `start.tick`: the agents that stepped, the radio, then the world after it.
    pub fn tick(
        &mut self,
        world: &World,
        row: Option<&Row>,
        start: &TickStart,
        fates: &[Fate],
        agents: &[Agent],
    ) {
        let t = start.tick.0;
        for a in &start.live {
            if let (Some(part), Some(agent)) =
                (self.agents.get_mut(a.index()), agents.get(a.index()))
            {
                self.sink.with(|rec| part.tick(rec, agent, t));
            }
        }
        let (broker, world_part) = (&self.broker, &self.world);
        self.sink.with(|rec| broker.tick(rec, start, fates));
        self.sink.with(|rec| world_part.tick(rec, world, row));
    }

    /// Adds the alignment events and closes the file.
    pub fn finish(mut self, found: &[FoundOffset], origins: &[Pos]) -> Result<()> {
        self.sink.with(|rec| alignment(rec, found, origins));
        self.sink.finish()
    }
}

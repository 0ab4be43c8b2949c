//! The bare lockstep barrier: the same processes, services, messages and wake-ups as a real
//! run — world → `TickStart` + an `Observation` to each agent + one opening of the agents'
//! gate; agent → `AgentStep` + ring the
//! broker; broker → `Inbox` for each agent + `MediumDone` + ring the world — but no work: no
//! world model, no planning, no channel model. Its tick rate is the floor the protocol can
//! reach on this machine.

use anyhow::{bail, Result};
use robowire_proto::agent_to_broker::{AgentStep, Hello};
use robowire_proto::broker_to_agent::Inbox;
use robowire_proto::broker_to_world::MediumDone;
use robowire_proto::codec::{Envelope, Message, Origin};
use robowire_proto::geom::{Action, Pos};
use robowire_proto::ids::{AgentId, Tick};
use robowire_proto::services;
use robowire_proto::services::wake_peers;
use robowire_proto::transport::{
    Countdown, Domain, Endpoint, Gate, GateWait, Inlet, Outlet, Ringer, Shape, Sleeper, Spin, Wake,
};
use robowire_proto::world_to_agent::{Neighbour, Observation};
use robowire_proto::world_to_broker::TickStart;
use std::time::{Duration, Instant};

const POLL: Duration = Duration::from_millis(20);

/// An envelope from this process. The pid is read once, as the runtime's nodes do: glibc does
/// not cache `getpid`, and a system call per message would weigh on the barrier's floor.
pub fn env(from: Origin, tick: u64, body: Message) -> Envelope {
    static PID: std::sync::OnceLock<u32> = std::sync::OnceLock::new();
    Envelope {
        from,
        tick: Tick(tick),
        seq: 0,
        pid: *PID.get_or_init(std::process::id),
        host: 0,
        body,
    }
}

/// A `MediumDone` that took no steps and carried no frames.
pub fn empty_done(t: u64) -> MediumDone {
    MediumDone {
        tick: Tick(t),
        taken: Vec::new(),
        frames_sent: 0,
        frames_delivered: 0,
        frames_dropped: Vec::new(),
        bytes_sent: 0,
        fl: Default::default(),
    }
}

/// A minimal observation, the size of a real one.
pub fn dummy_observation(t: u64) -> Observation {
    let n = Neighbour {
        blocked: false,
        robot: None,
        dirty: true,
    };
    Observation {
        tick: Tick(t),
        here_dirty: true,
        neighbours: [n; 4],
        last: None,
        oracle: Vec::new(),
        broker_alive: true,
        features: None,
        pose: None,
    }
}

/// The world side: plays `ticks` ticks and returns the tick rate.
pub fn world(domain: &Domain, agents: usize, ticks: u64, spin: Duration) -> Result<f64> {
    let ep = Endpoint::create(domain, services::WORLD_NODE)?;
    let ids = || (0..agents as u16).map(AgentId);
    let mut w = BareWorld {
        countdown: Countdown::create(domain)?,
        obs: ids()
            .map(|a| ep.outlet(&services::observations(a), Shape::one_to_one()))
            .collect::<Result<_, _>>()?,
        gate: Gate::create(domain)?,
        to_broker: ep.outlet(services::WORLD_TO_BROKER, Shape::one_to_one())?,
        from_broker: ep.inlet(services::BROKER_TO_WORLD, Shape::one_to_one())?,
        broker_wake: ep.ringer(services::BROKER_WAKE, wake_peers(agents))?,
        steps: ep.inlet(services::STEPS, Shape::many_to_few(agents))?,
        spin: Spin::new(spin),
    };
    let bell = ep.bell(services::WORLD_WAKE, wake_peers(agents))?;
    bell.with_sleeper(|sleeper| -> Result<f64> {
        w.wait_for_everyone(sleeper, agents)?;
        let started = Instant::now();
        for t in 1..=ticks {
            w.tick(sleeper, t, agents)?;
        }
        let rate = ticks as f64 / started.elapsed().as_secs_f64();
        w.shut_down();
        Ok(rate)
    })?
}

/// The bare world's ports.
struct BareWorld {
    countdown: Countdown,
    obs: Vec<Outlet>,
    gate: Gate,
    steps: Inlet,
    to_broker: Outlet,
    from_broker: Inlet,
    broker_wake: Ringer,
    spin: Spin,
}

impl BareWorld {
    /// Waits (up to 60 s) for every agent's and the broker's hello.
    fn wait_for_everyone(&mut self, sleeper: &Sleeper<'_>, agents: usize) -> Result<()> {
        let mut joined = std::collections::BTreeSet::new();
        let mut broker = false;
        let deadline = Instant::now() + Duration::from_secs(60);
        while joined.len() < agents || !broker {
            while let Some(m) = self.steps.receive()? {
                if let Ok(Envelope {
                    from: Origin::Agent(a),
                    body: Message::Hello(_),
                    ..
                }) = m
                {
                    joined.insert(a);
                }
            }
            while let Some(m) = self.from_broker.receive()? {
                if let Ok(Envelope {
                    body: Message::Hello(_),
                    ..
                }) = m
                {
                    broker = true;
                }
            }
            if Instant::now() > deadline {
                bail!(
                    "barrier: only {} agents and broker={broker} joined",
                    joined.len()
                );
            }
            sleeper.sleep(POLL)?;
        }
        Ok(())
    }

    /// One tick: the world's word to the broker, an observation and a wake-up to every agent,
    /// then a wait for the broker's `MediumDone`.
    fn tick(&mut self, sleeper: &Sleeper<'_>, t: u64, agents: usize) -> Result<()> {
        let start = TickStart {
            tick: Tick(t),
            live: (0..agents as u16).map(AgentId).collect(),
            poses: vec![Pos::new(0, 0); agents],
            deadline_ms: 2000,
        };
        self.countdown.arm(t, agents as u32);
        self.to_broker
            .send(&env(Origin::World, t, Message::TickStart(start)))?;
        for o in self.obs.iter_mut() {
            let m = Message::Observation(dummy_observation(t));
            o.send(&env(Origin::World, t, m))?;
        }
        self.gate.open_all()?;
        self.spin.restart();
        let mut polled = false;
        loop {
            // The world reads (and drops) the steps, as the real one does every tick, so its
            // queue never fills; as the real one, not on a poll while steps are to come.
            if !(std::mem::take(&mut polled) && self.countdown.pending(t)) {
                while self.steps.receive()?.is_some() {}
            }
            while let Some(m) = self.from_broker.receive()? {
                if let Ok(Envelope {
                    body: Message::MediumDone(d),
                    ..
                }) = m
                {
                    if d.tick == Tick(t) {
                        self.spin.finish();
                        return Ok(());
                    }
                }
            }
            if self.spin.again() {
                polled = true;
                continue;
            }
            if sleeper.sleep(POLL)? == Wake::Terminate {
                bail!("terminated");
            }
        }
    }

    /// Tells everyone the bench is over.
    fn shut_down(&mut self) {
        let bye = Message::Shutdown {
            reason: "bench over".into(),
        };
        for o in self.obs.iter_mut() {
            let _ = o.send(&env(Origin::World, 0, bye.clone()));
        }
        let _ = self.gate.open_all();
        let _ = self.to_broker.send(&env(Origin::World, 0, bye));
        let _ = self.broker_wake.ring();
    }
}

/// The broker side.
pub fn broker(domain: &Domain, agents: usize, spin: Duration) -> Result<()> {
    let ep = Endpoint::create(domain, services::BROKER_NODE)?;
    let from_world = ep.inlet(services::WORLD_TO_BROKER, Shape::one_to_one())?;
    let mut to_world = ep.outlet(services::BROKER_TO_WORLD, Shape::one_to_one())?;
    let mut inboxes: Vec<_> = (0..agents as u16)
        .map(|a| ep.outlet(&services::inbox(AgentId(a)), Shape::one_to_one()))
        .collect::<Result<_, _>>()?;
    let world_wake = ep.ringer(services::WORLD_WAKE, wake_peers(agents))?;
    // Last, as in the real broker: hellos must not fill its queue while the inboxes open.
    let steps = ep.inlet(services::STEPS, Shape::many_to_few(agents))?;
    let bell = ep.bell(services::BROKER_WAKE, wake_peers(agents))?;
    bell.with_sleeper(|sleeper| -> Result<()> {
        let mut st = BrokerTicks::new(spin);
        let mut last_hello = Instant::now() - Duration::from_secs(1);
        loop {
            if !st.joined && last_hello.elapsed() > Duration::from_millis(100) {
                last_hello = Instant::now();
                // Not there yet, or busy: the next hello tries again.
                let _ = to_world.send(&env(
                    Origin::Broker,
                    0,
                    Message::Hello(Hello {
                        scenario: String::new(),
                    }),
                ));
                world_wake.ring()?;
            }
            if st.read_world(&from_world)? {
                return Ok(());
            }
            if st.countdown.is_none() && st.joined {
                st.countdown = Countdown::open(domain).ok();
            }
            // As the real broker: a poll for the next tick, or while the count says steps are
            // to come, reads none.
            let skip = std::mem::take(&mut st.polled) && (!st.open || st.pending());
            if !skip {
                st.read_steps(&steps)?;
                if st.current > 0 && st.got == agents {
                    close(st.current, &mut inboxes, &mut to_world, &world_wake)?;
                    st.closed();
                    continue;
                }
            }
            if st.poll() {
                st.polled = true;
                continue;
            }
            if sleeper.sleep(POLL)? == Wake::Terminate {
                return Ok(());
            }
        }
    })?
}

/// What the bare broker knows of the ticks: the one open, the steps in for it and for the
/// next, and its two polled waits (as the real broker's).
struct BrokerTicks {
    current: u64,
    got: usize,
    ahead: usize,
    joined: bool,
    open: bool,
    next: Spin,
    stepping: Spin,
    /// This look follows a poll.
    polled: bool,
    countdown: Option<Countdown>,
}

impl BrokerTicks {
    fn new(spin: Duration) -> BrokerTicks {
        BrokerTicks {
            current: 0,
            got: 0,
            ahead: 0,
            joined: false,
            open: false,
            next: Spin::new(spin),
            stepping: Spin::new(spin),
            polled: false,
            countdown: None,
        }
    }

    /// The open tick's steps are not all in, by the world's count.
    fn pending(&self) -> bool {
        self.open
            && self
                .countdown
                .as_ref()
                .is_some_and(|c| c.pending(self.current))
    }

    /// Reads the world's messages: a tick start opens its tick; true on a shutdown.
    fn read_world(&mut self, from_world: &Inlet) -> Result<bool> {
        while let Some(m) = from_world.receive()? {
            match m {
                Ok(Envelope {
                    body: Message::TickStart(s),
                    ..
                }) => {
                    self.joined = true;
                    self.current = s.tick.0;
                    self.got = self.ahead;
                    self.ahead = 0;
                    self.open = true;
                    self.next.finish();
                    self.stepping.restart();
                }
                Ok(Envelope {
                    body: Message::Shutdown { .. },
                    ..
                }) => return Ok(true),
                _ => {}
            }
        }
        Ok(false)
    }

    /// Counts the steps of the open tick, and those of the next that came early.
    fn read_steps(&mut self, steps: &Inlet) -> Result<()> {
        while let Some(m) = steps.receive()? {
            if let Ok(Envelope {
                body: Message::Step(s),
                ..
            }) = m
            {
                if s.tick.0 == self.current {
                    self.got += 1;
                } else if s.tick.0 > self.current {
                    self.ahead += 1;
                }
            }
        }
        Ok(())
    }

    /// The open tick is closed. As the real broker, it polls for the next tick, and for the
    /// steps, while each wait ends within the budget.
    fn closed(&mut self) {
        self.got = 0;
        self.open = false;
        self.stepping.finish();
        self.next.restart();
    }

    /// Whether to look again at once instead of sleeping.
    fn poll(&mut self) -> bool {
        if self.open {
            self.stepping.again()
        } else {
            self.joined && self.next.again()
        }
    }
}

/// Closes tick `t` as the broker does: an empty inbox to every agent, `MediumDone` to the world.
fn close(t: u64, inboxes: &mut [Outlet], to_world: &mut Outlet, world_wake: &Ringer) -> Result<()> {
    for o in inboxes.iter_mut() {
        let inbox = Inbox {
            tick: Tick(t + 1),
            frames: Vec::new(),
        };
        o.send(&env(Origin::Broker, t, Message::Inbox(inbox)))?;
    }
    let done = empty_done(t);
    to_world.send(&env(Origin::Broker, t, Message::MediumDone(done)))?;
    world_wake.ring()?;
    Ok(())
}

/// One agent side.
pub fn agent(domain: &Domain, agents: usize, id: AgentId) -> Result<()> {
    // Scheduled as a real agent process is.
    robowire_proto::transport::run_as_batch()?;
    let ep = Endpoint::create(domain, &services::agent_node(id))?;
    let obs = ep.inlet(&services::observations(id), Shape::one_to_one())?;
    let inbox = ep.inlet(&services::inbox(id), Shape::one_to_one())?;
    let mut steps = ep.outlet(services::STEPS, Shape::many_to_few(agents))?;
    let broker_wake = ep.ringer(services::BROKER_WAKE, wake_peers(agents))?;
    let world_wake = ep.ringer(services::WORLD_WAKE, wake_peers(agents))?;
    let me = Origin::Agent(id);
    let mut countdown = None;
    let mut gate = GateWait::new(domain);
    let mut joined = false;
    let mut last_hello = Instant::now() - Duration::from_secs(1);
    loop {
        if !joined && last_hello.elapsed() > Duration::from_millis(100) {
            last_hello = Instant::now();
            // Not there yet, or busy: the next hello tries again.
            let _ = steps.send(&env(
                me,
                0,
                Message::Hello(Hello {
                    scenario: String::new(),
                }),
            ));
            world_wake.ring()?;
        }
        let seen = gate.look();
        let mut latest = None;
        while let Some(m) = obs.receive()? {
            match m {
                Ok(Envelope {
                    body: Message::Observation(o),
                    ..
                }) => latest = Some(o.tick),
                Ok(Envelope {
                    body: Message::Shutdown { .. },
                    ..
                }) => return Ok(()),
                _ => {}
            }
        }
        if let Some(t) = latest {
            joined = true;
            if countdown.is_none() {
                countdown = Some(Countdown::open(domain)?);
            }
            while inbox.receive()?.is_some() {}
            let step = AgentStep {
                tick: t,
                action: Action::Stay,
                frames: Vec::new(),
                mode: None,
                offsets_known: 0,
            };
            steps.send(&env(me, t.0, Message::Step(step)))?;
            // The broker is woken once a tick, by the step that completes it.
            if countdown.as_ref().is_some_and(|c| c.count_off(t.0, 1)) {
                broker_wake.ring()?;
            }
            continue;
        }
        let wake = gate.wait(seen, POLL)?;
        if wake == Wake::Terminate {
            return Ok(());
        }
    }
}

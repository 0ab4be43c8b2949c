//! Reading a tick's answers: the broker's `MediumDone` (with the steps it took) or, without
//! a broker, the agents' steps, until every live agent stepped or the deadline passed.

use super::*;

impl Run<'_> {
    /// Reads every pending step; keeps those of `t` from `live` agents, notes hellos of agents
    /// that are not live (joins).
    pub(super) fn drain_steps(
        &mut self,
        t: Tick,
        actions: &mut BTreeMap<AgentId, Command>,
        live: &BTreeSet<AgentId>,
    ) {
        loop {
            match self.ports.steps.receive() {
                Ok(Some(Ok(env))) => match (env.from, (env.pid, self.here(env.host)), env.body) {
                    (Origin::Agent(a), _, Message::Step(step))
                        if step.tick == t && live.contains(&a) =>
                    {
                        actions.insert(a, (step.action, step.mode, step.offsets_known));
                    }
                    (Origin::Agent(a), pid, Message::Hello(h))
                        if a.index() < self.world.agents() =>
                    {
                        self.agent_hello(a, pid, &h, live)
                    }
                    _ => {}
                },
                Ok(Some(Err(e))) => {
                    self.malformed += 1;
                    warn!(service = services::STEPS, error = %e, "malformed_message");
                }
                Ok(None) => return,
                Err(e) => {
                    warn!(error = %e, "receive_failed");
                    return;
                }
            }
        }
    }

    /// Reads every pending broker message; returns when `MediumDone(t)` is among them.
    pub(super) fn drain_broker(&mut self, t: Tick, done: &mut Option<Vec<(AgentId, Command)>>) {
        loop {
            match self.ports.from_broker.receive() {
                Ok(Some(Ok(env))) => match env.body {
                    Message::Hello(h) => self.broker_hello((env.pid, self.here(env.host)), &h),
                    Message::MediumDone(d) if d.tick == t => {
                        self.medium.add(&d);
                        *done = Some(
                            d.taken
                                .iter()
                                .map(|x| (x.agent, (x.action, x.mode, x.offsets_known)))
                                .collect(),
                        );
                        self.last_done = Some(d);
                    }
                    _ => {}
                },
                Ok(Some(Err(e))) => {
                    self.malformed += 1;
                    warn!(service = services::BROKER_TO_WORLD, error = %e, "malformed_message");
                }
                Ok(None) => return,
                Err(e) => {
                    warn!(error = %e, "receive_failed");
                    return;
                }
            }
        }
    }

    /// Waits for tick `t`'s commands: from the broker's `MediumDone` (which carries the steps it
    /// took), or, without a broker, from the agents' steps until all live agents stepped or the
    /// deadline passed. Agents found dead meanwhile leave `live`; a broker silent for twice the
    /// deadline is given up for the rest of the run.
    pub(super) fn collect(
        &mut self,
        sleeper: &Sleeper<'_>,
        t: Tick,
        with_broker: bool,
        live: &mut BTreeSet<AgentId>,
    ) -> Result<BTreeMap<AgentId, Command>, WorldNodeError> {
        let deadline_ms = self.cfg.scenario.deadline_ms() as u64;
        let started = Instant::now();
        // The broker closes the tick after its deadline; allow it as long again to report.
        let broker_deadline = started + Duration::from_millis(2 * deadline_ms);
        let own_deadline = started + Duration::from_millis(deadline_ms);
        let mut actions: BTreeMap<AgentId, Command> = BTreeMap::new();
        self.spin.restart();
        // This look follows a poll, not a wake-up.
        let mut polled = false;
        loop {
            if self.broker_alive && with_broker {
                let mut done = None;
                self.drain_broker(t, &mut done);
                // Kept, not used while the broker closes the tick: should it die now, the
                // tick closes on these without waiting out the deadline. A poll while the
                // count says steps are still to come leaves them queued (every look at the
                // steps reads each agent's queue); the next look that is not a poll, or the
                // one after the count reached zero, takes them.
                if !(std::mem::take(&mut polled) && self.ports.countdown.pending(t.0)) {
                    self.drain_steps(t, &mut actions, live);
                }
                if let Some(taken) = done {
                    return Ok(taken
                        .into_iter()
                        .filter(|(a, _)| live.contains(a))
                        .collect());
                }
                if Instant::now() >= broker_deadline {
                    warn!(tick = t.0, "broker_silent: closing the tick without it");
                    self.broker_alive = false;
                }
            }
            if !(self.broker_alive && with_broker) {
                self.drain_steps(t, &mut actions, live);
            }
            if !self.broker_alive && !self.broker_back {
                // A restarted broker's hello (no tick 0 is ever closed).
                self.drain_broker(Tick(0), &mut None);
            }
            self.drop_replaced(t, with_broker, live, &mut actions);
            if !(self.broker_alive && with_broker)
                && (actions.len() == live.len() || Instant::now() >= own_deadline)
            {
                return Ok(actions);
            }
            if self.spin.again() {
                polled = true;
                continue;
            }
            if sleeper.sleep(POLL)? == Wake::Terminate {
                return Err(WorldNodeError::Terminated(t.0));
            }
            // Only a tick that takes long makes the world look at its peers: a fast tick never
            // pays for listing the domain's nodes.
            if started.elapsed() >= POLL && self.last_peer_check.elapsed() >= POLL {
                self.check_peers(t, live);
                if live.is_empty() {
                    return Ok(actions);
                }
            }
        }
    }
}

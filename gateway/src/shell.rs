//! The gateway's shell: the Zenoh session, the local node listing, the proxies and the export
//! threads kept in line with the [`Table`]'s plan, and the samples that arrive from the network
//! published in the local domain with the wake-ups they need.

use crate::export::{self, zenoh_err, Counters, Ctx, Export, Running};
use crate::inbound::Inbound;
use crate::route::{self, Drop, Service};
use crate::table::Table;
use crate::{GatewayConfig, GatewayError, GatewayStats, CHECK_EVERY, GATEWAY_NODE};
use robowire_proto::ids::AgentId;
use robowire_proto::services;
use robowire_proto::transport::{self, Endpoint};
use std::collections::{BTreeMap, BTreeSet};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{mpsc, Arc, RwLock};
use std::time::Instant;
use tracing::{info, warn};
use zenoh::Wait;

/// What the network said.
enum Event {
    /// A liveliness token appeared (true) or went (false).
    Token(String, bool),
}

struct Shell {
    cfg: GatewayConfig,
    ctx: Ctx,
    zid: String,
    ep: Endpoint,
    table: Table,
    tokens: BTreeMap<String, zenoh::liveliness::LivelinessToken>,
    proxies: BTreeMap<String, Endpoint>,
    exports: BTreeMap<String, Running>,
    /// `None`: the steps key (hub); `Some(a)`: agent `a`'s keys (spoke).
    subs: BTreeMap<Option<AgentId>, zenoh::pubsub::Subscriber<()>>,
    inbound: Arc<Inbound>,
    proxies_made: u64,
    world_seen: bool,
    /// Spoke: the gate this host's agents wait on, which a local world would have made.
    gate: Option<transport::Gate>,
}

/// Runs the gateway until `stop` is set, a termination signal arrives, or (with `once`) the
/// run it served is over. Returns what it did.
pub fn serve(cfg: &GatewayConfig, stop: &AtomicBool) -> Result<GatewayStats, GatewayError> {
    crate::check_prefix(&cfg.prefix)?;
    let session = zenoh::open(cfg.net.config()?)
        .wait()
        .map_err(zenoh_err("open session".into()))?;
    let zid = session.zid().to_string();
    let ep = Endpoint::join(&cfg.domain, GATEWAY_NODE)?;
    let (tx, rx) = mpsc::channel();
    let _tokens = session
        .liveliness()
        .declare_subscriber(route::node_tokens(&cfg.prefix))
        .history(true)
        .callback(move |s: zenoh::sample::Sample| {
            let put = s.kind() == zenoh::sample::SampleKind::Put;
            let _ = tx.send(Event::Token(s.key_expr().as_str().to_string(), put));
        })
        .wait()
        .map_err(zenoh_err("liveliness subscriber".into()))?;
    let _echo = crate::probe::declare_echo(&session, &cfg.prefix, &zid)?;
    let probe_stop = Arc::new(AtomicBool::new(false));
    let probe = cfg.rtt_file.clone().map(|file| {
        let (s, p, z) = (session.clone(), cfg.prefix.clone(), zid.clone());
        crate::probe::spawn(s, p, z, file, probe_stop.clone())
    });
    info!(zid = %zid, domain = cfg.domain.name(), prefix = %cfg.prefix, "gateway_up");
    let counters = Arc::new(Counters::default());
    let served = Arc::new(RwLock::new(BTreeSet::new()));
    let mut shell = Shell {
        ctx: Ctx {
            domain: cfg.domain.clone(),
            session: session.clone(),
            prefix: cfg.prefix.clone(),
            counters: counters.clone(),
            served: served.clone(),
        },
        cfg: cfg.clone(),
        zid,
        ep,
        table: Table::default(),
        tokens: BTreeMap::new(),
        proxies: BTreeMap::new(),
        exports: BTreeMap::new(),
        subs: BTreeMap::new(),
        inbound: Arc::new(Inbound {
            domain: cfg.domain.clone(),
            prefix: cfg.prefix.clone(),
            counters: counters.clone(),
            served,
            broker_here: AtomicBool::new(false),
        }),
        proxies_made: 0,
        world_seen: false,
        gate: None,
    };
    shell.run(&rx, stop);
    probe_stop.store(true, Ordering::Relaxed);
    if let Some(p) = probe {
        let _ = p.join();
    }
    let stats = shell.close();
    drop(_tokens);
    let _ = session.close().wait();
    info!(
        sent = stats.sent,
        received = stats.received,
        dropped = stats.dropped_total(),
        undeliverable = stats.undeliverable,
        "gateway_down"
    );
    Ok(stats)
}

impl Shell {
    fn run(&mut self, rx: &mpsc::Receiver<Event>, stop: &AtomicBool) {
        let mut listed = Instant::now() - CHECK_EVERY;
        loop {
            match rx.recv_timeout(CHECK_EVERY) {
                Ok(Event::Token(key, put)) => self.token(&key, put),
                Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => return,
            }
            if listed.elapsed() >= CHECK_EVERY {
                listed = Instant::now();
                self.list();
            }
            self.reconcile();
            if stop.load(Ordering::Relaxed) || transport::termination_requested() {
                return;
            }
            if self.cfg.once && self.served_one_run() {
                info!("gateway_run_over");
                return;
            }
        }
    }

    /// A world was seen (here or elsewhere), is gone, and no agent is left anywhere.
    fn served_one_run(&self) -> bool {
        self.world_seen
            && !self.table.hub()
            && !self.table.remote_world()
            && !self.table.any_agent()
    }

    fn list(&mut self) {
        match self.ep.peers() {
            Ok(listing) => {
                let proxies: BTreeSet<String> = self.proxies.keys().cloned().collect();
                self.table.listed(&listing, &proxies);
                self.world_seen |= self.table.hub();
            }
            Err(e) => warn!(error = %e, "gateway_listing_failed"),
        }
    }

    fn token(&mut self, key: &str, put: bool) {
        let Some((name, zid)) = route::of_node_token(&self.cfg.prefix, key) else {
            return;
        };
        if zid == self.zid {
            return;
        }
        if name == services::WORLD_NODE && put {
            self.world_seen = true;
        }
        info!(
            node = name,
            gateway = zid,
            alive = put,
            "gateway_remote_node"
        );
        self.table.token(name, zid, put);
    }

    /// Brings tokens, subscriptions, export threads and proxies in line with the plan.
    fn reconcile(&mut self) {
        let plan = self.table.plan();
        // Spoke: an agent's keys are subscribed before its steps may go out.
        let wanted: BTreeSet<Option<AgentId>> = if self.table.hub() {
            [None].into()
        } else {
            plan.imports.iter().map(|a| Some(*a)).collect()
        };
        self.subs.retain(|k, _| wanted.contains(k));
        for k in wanted {
            if !self.subs.contains_key(&k) {
                match self.subscribe(k) {
                    Ok(s) => drop(self.subs.insert(k, s)),
                    Err(e) => warn!(error = %e, "gateway_subscribe_failed"),
                }
            }
        }
        self.tokens.retain(|n, _| plan.tokens.contains(n));
        for name in &plan.tokens {
            if !self.tokens.contains_key(name) {
                let key = route::node_token(&self.cfg.prefix, name, &self.zid);
                match self.ctx.session.liveliness().declare_token(key).wait() {
                    Ok(t) => drop(self.tokens.insert(name.clone(), t)),
                    Err(e) => warn!(node = %name, error = %e, "gateway_token_failed"),
                }
            }
        }
        let mut exports: BTreeMap<String, Export> = plan
            .exports
            .iter()
            .map(|a| (services::agent_node(*a), Export::Agent(*a)))
            .collect();
        if !plan.imports.is_empty() {
            exports.insert("steps".into(), Export::Steps);
            exports.insert("relay".into(), Export::Relay);
        }
        self.keep_exports(&exports);
        // Spoke: the local agents wait on the host's gate, which no world here creates.
        if !self.table.hub() && !plan.imports.is_empty() && self.gate.is_none() {
            match transport::Gate::create(&self.cfg.domain) {
                Ok(g) => self.gate = Some(g),
                Err(e) => warn!(error = %e, "gateway_gate_failed"),
            }
        }
        let broker = self.table.broker_here();
        self.inbound.broker_here.store(broker, Ordering::Relaxed);
        // Hub: a remote agent is served once its export runs. Spoke: once its keys are
        // subscribed and its token declared, so the hub hears of the agent before its hello.
        if let Ok(mut served) = self.ctx.served.write() {
            *served = if self.table.hub() {
                plan.exports
                    .iter()
                    .filter(|a| self.exports.contains_key(&services::agent_node(**a)))
                    .copied()
                    .collect()
            } else {
                plan.imports
                    .iter()
                    .filter(|a| self.subs.contains_key(&Some(**a)))
                    .filter(|a| self.tokens.contains_key(&services::agent_node(**a)))
                    .copied()
                    .collect()
            };
        }
        // A remote agent's proxy stands only while its export runs.
        let proxies: BTreeSet<String> = plan
            .proxies
            .into_iter()
            .filter(|n| services::agent_of_node(n).is_none() || self.exports.contains_key(n))
            .collect();
        self.keep_proxies(&proxies);
    }

    fn keep_exports(&mut self, wanted: &BTreeMap<String, Export>) {
        let gone: Vec<String> = self
            .exports
            .keys()
            .filter(|k| !wanted.contains_key(*k))
            .cloned()
            .collect();
        for k in gone {
            if let Some(running) = self.exports.remove(&k) {
                running.stop();
            }
        }
        for (k, what) in wanted {
            if !self.exports.contains_key(k) {
                match export::spawn(*what, self.ctx.clone()) {
                    Ok(r) => drop(self.exports.insert(k.clone(), r)),
                    // The local service may not be there yet: tried again next time.
                    Err(e) => tracing::debug!(export = %k, error = %e, "gateway_export_not_ready"),
                }
            }
        }
    }

    fn keep_proxies(&mut self, wanted: &BTreeSet<String>) {
        self.proxies.retain(|n, _| {
            let keep = wanted.contains(n);
            if !keep {
                info!(node = %n, "gateway_proxy_dropped");
            }
            keep
        });
        for name in wanted {
            if !self.proxies.contains_key(name) {
                match Endpoint::create(&self.cfg.domain, name) {
                    Ok(ep) => {
                        info!(node = %name, "gateway_proxy");
                        self.proxies_made += 1;
                        self.proxies.insert(name.clone(), ep);
                    }
                    Err(e) => warn!(node = %name, error = %e, "gateway_proxy_failed"),
                }
            }
        }
    }

    fn subscribe(
        &self,
        what: Option<AgentId>,
    ) -> Result<zenoh::pubsub::Subscriber<()>, GatewayError> {
        let key = match what {
            None => Service::Steps.key(&self.cfg.prefix),
            Some(a) => route::agent_keys(&self.cfg.prefix, a),
        };
        let inbound = self.inbound.clone();
        self.ctx
            .session
            .declare_subscriber(key.clone())
            .allowed_origin(zenoh::sample::Locality::Remote)
            .callback(move |s: zenoh::sample::Sample| {
                inbound.on_sample(s.key_expr().as_str(), &s.payload().to_bytes());
            })
            .wait()
            .map_err(zenoh_err(format!("subscriber {key}")))
    }

    /// Stops every thread, drops proxies and tokens; the counters.
    fn close(mut self) -> GatewayStats {
        for (_, running) in std::mem::take(&mut self.exports) {
            running.stop();
        }
        self.proxies.clear();
        self.tokens.clear();
        self.subs.clear();
        let c = &self.ctx.counters;
        GatewayStats {
            sent: c.sent.load(Ordering::Relaxed),
            received: c.received.load(Ordering::Relaxed),
            unsent: c.unsent.load(Ordering::Relaxed),
            dropped: Drop::ALL
                .iter()
                .map(|d| (d.name(), c.dropped[*d as usize].load(Ordering::Relaxed)))
                .collect(),
            undeliverable: c.undeliverable.load(Ordering::Relaxed),
            proxies: self.proxies_made,
        }
    }
}

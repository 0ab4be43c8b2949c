//! Bad bytes from the network: a gateway serving a world (this test plays it, in its own
//! domain) is sent random, truncated, foreign-version and misrouted samples by a foreign Zenoh
//! peer on loopback. It counts and drops every one, keeps running, and the world's steps
//! service receives exactly the good samples that followed them.

use robowire_gateway::{route, GatewayConfig, Mode, Net};
use robowire_proto::agent_to_broker::{AgentStep, Hello};
use robowire_proto::codec::{self, Envelope, Message, Origin};
use robowire_proto::geom::Action;
use robowire_proto::ids::{AgentId, Tick};
use robowire_proto::services;
use robowire_proto::transport::{Domain, Endpoint, Shape};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use zenoh::Wait;

/// The test's domain, cleaned up even when the test fails.
struct Cleaned(Domain);

impl Drop for Cleaned {
    fn drop(&mut self) {
        let _ = self.0.remove_leftovers();
    }
}

fn envelope(from: Origin, tick: u64, body: Message) -> Vec<u8> {
    let mut out = Vec::new();
    let env = Envelope {
        from,
        tick: Tick(tick),
        seq: 1,
        pid: 1,
        host: 1,
        body,
    };
    codec::encode(&env, &mut out);
    out
}

fn step(agent: u16, tick: u64) -> Vec<u8> {
    step_with(agent, tick, vec![])
}

fn step_with(agent: u16, tick: u64, frames: Vec<Vec<u8>>) -> Vec<u8> {
    let body = Message::Step(AgentStep {
        tick: Tick(tick),
        action: Action::Forward,
        frames,
        mode: None,
        offsets_known: 0,
    });
    envelope(Origin::Agent(AgentId(agent)), tick, body)
}

/// Bad samples of every kind: (bytes, the reason they must be dropped for).
fn bad_samples() -> Vec<(Vec<u8>, &'static str)> {
    let good = step(1, 5);
    let mut v = vec![
        (vec![], "malformed"),
        (b"hello world".to_vec(), "malformed"),
        (good[..good.len() - 2].to_vec(), "malformed"),
        (good[..4].to_vec(), "malformed"),
    ];
    let mut foreign = good.clone();
    foreign[4..6].copy_from_slice(&(codec::VERSION + 1).to_le_bytes());
    v.push((foreign, "foreign_version"));
    let bye = Message::Shutdown { reason: "x".into() };
    v.push((envelope(Origin::World, 5, bye), "misrouted"));
    let mut x: u32 = 12345;
    for len in [1usize, 7, 64, 300, 5000] {
        let junk = (0..len)
            .map(|_| {
                x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
                (x >> 16) as u8
            })
            .collect();
        v.push((junk, "malformed"));
    }
    v
}

/// Reads `steps` until `done` holds for what arrived (calling `resend` before each look), or
/// fails with `what` after `limit`. Every sample must decode: only good bytes reach the domain.
fn receive_until(
    steps: &robowire_proto::transport::Inlet,
    (limit, what): (Duration, &str),
    mut resend: impl FnMut(),
    done: impl Fn(&[Envelope]) -> bool,
) -> Vec<Envelope> {
    let deadline = Instant::now() + limit;
    let mut got = Vec::new();
    while !done(&got) {
        assert!(Instant::now() < deadline, "{what}");
        resend();
        std::thread::sleep(Duration::from_millis(20));
        while let Some(m) = steps.receive().unwrap() {
            got.push(m.expect("only good bytes reach the domain"));
        }
    }
    got
}

/// A foreign Zenoh peer connected to `endpoint`.
fn foreign_peer(endpoint: String) -> zenoh::Session {
    let mut zc = Net::new(Mode::Peer, vec![], vec![endpoint])
        .unwrap()
        .config()
        .unwrap();
    zc.insert_json5("connect/timeout_ms", "10000").unwrap();
    zenoh::open(zc).wait().unwrap()
}

/// A free loopback port (bound, read and released; the gateway binds it a moment later), as a
/// Zenoh endpoint.
fn free_loopback_endpoint() -> String {
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    format!("tcp/127.0.0.1:{port}")
}

#[test]
fn bad_bytes_from_the_network_are_counted_and_dropped_and_never_reach_a_robot() {
    let name = Domain::unique_name("gwin");
    let domain = Cleaned(Domain::new(&name).unwrap());
    let endpoint = free_loopback_endpoint();
    // The world's side of the services a gateway serves for remote agent 1.
    let world = Endpoint::create(&domain.0, services::WORLD_NODE).unwrap();
    let steps = world.inlet(services::STEPS, Shape::many_to_few(4)).unwrap();
    let _obs = world.outlet(&services::observations(AgentId(1)), Shape::one_to_one());
    let _inbox = world.outlet(&services::inbox(AgentId(1)), Shape::one_to_one());
    let _gate = robowire_proto::transport::Gate::create(&domain.0).unwrap();
    let _world_wake = world.bell(services::WORLD_WAKE, 16).unwrap();
    let cfg = GatewayConfig {
        domain: domain.0.clone(),
        prefix: name.clone(),
        net: Net::new(Mode::Peer, vec![endpoint.clone()], vec![]).unwrap(),
        once: false,
        rtt_file: None,
    };
    let stop = Arc::new(AtomicBool::new(false));
    let gateway = {
        let stop = stop.clone();
        std::thread::spawn(move || robowire_gateway::serve(&cfg, &stop))
    };
    // A foreign peer: announces agent 1 as if it were another host's gateway, then sends.
    let peer = foreign_peer(endpoint);
    let token_key = route::node_token(&name, "agent-1", "foreign");
    let _token = peer.liveliness().declare_token(token_key).wait().unwrap();
    let key = route::Service::Steps.key(&name);
    let publisher = peer.declare_publisher(key).wait().unwrap();
    // Until the gateway serves agent 1 (its proxy node is up), hellos go nowhere.
    let hello = envelope(
        Origin::Agent(AgentId(1)),
        0,
        Message::Hello(Hello {
            scenario: String::new(),
        }),
    );
    let limit = (Duration::from_secs(30), "the gateway never served agent 1");
    let resend = || publisher.put(hello.clone()).wait().unwrap();
    receive_until(&steps, limit, resend, |got| !got.is_empty());
    let bad = bad_samples();
    for (bytes, _) in &bad {
        publisher.put(bytes.clone()).wait().unwrap();
    }
    // A good step far larger than one network batch (a big keyframe or model) goes through.
    let big = step_with(1, 5, vec![vec![7; 3 << 20]]);
    publisher.put(big.clone()).wait().unwrap();
    let limit = (Duration::from_secs(10), "the good step never arrived");
    let got = receive_until(
        &steps,
        limit,
        || {},
        |got| got.iter().any(|e| matches!(e.body, Message::Step(_))),
    );
    assert!(!gateway.is_finished(), "the gateway still runs");
    stop.store(true, Ordering::Relaxed);
    let stats = gateway.join().unwrap().unwrap();
    for reason in ["malformed", "foreign_version", "misrouted"] {
        let want = bad.iter().filter(|(_, r)| *r == reason).count() as u64;
        assert_eq!(stats.dropped[reason], want, "{reason}: {stats:?}");
    }
    // Every sample that reached the domain was a good one: the hellos and the step.
    assert!(got.iter().all(|e| e.from == Origin::Agent(AgentId(1))));
    let steps_got: Vec<_> = got
        .iter()
        .filter(|e| matches!(e.body, Message::Step(_)))
        .collect();
    assert_eq!(steps_got.len(), 1);
    let mut again = Vec::new();
    codec::encode(steps_got[0], &mut again);
    assert_eq!(again, big, "the big step arrived whole");
    assert_eq!(stats.unsent, 0);
    assert_eq!(stats.undeliverable, 0);
    drop(world);
    let _ = peer.close().wait();
}

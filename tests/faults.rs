//! Faults and hand-started processes: exact kills and pauses, deaths in start-up, a domain
//! or a process's place in it taken twice, a process without its peers, cleaning up.

use crate::util::*;
use robowire_proto::transport::Endpoint;
use std::time::{Duration, Instant};

#[test]
fn clean_removes_a_domains_leftovers_but_not_while_it_is_in_use() {
    let d = TestDomain::new("clean");
    let squatter = Endpoint::create(&d.domain(), "squatter").unwrap();
    let o = robowire(&["clean", "--domain", &d.name]);
    assert!(!o.status.success(), "refused while a process is alive");
    assert!(String::from_utf8_lossy(&o.stderr).contains("squatter"));
    drop(squatter);
    assert!(
        !d.leftovers().is_empty(),
        "a node leaves iceoryx2's global_mgmt file behind"
    );
    let shm = d
        .leftovers()
        .iter()
        .filter(|p| p.starts_with("/dev/shm"))
        .count();
    let o = robowire(&["clean", "--domain", &d.name]);
    assert!(o.status.success(), "{}", text(&o));
    let said = String::from_utf8_lossy(&o.stdout).to_string();
    let plural = if shm == 1 { "" } else { "s" };
    assert!(
        said.contains(&format!("removed {shm} shared-memory object{plural}")),
        "says what it removed: {said}"
    );
    assert!(d.leftovers().is_empty(), "leftovers: {:?}", d.leftovers());
    let o = robowire(&["clean", "--domain", &d.name]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("nothing to remove"));
    // Without --domain: every abandoned domain (here, one left as a killed launcher leaves it).
    drop(Endpoint::create(&d.domain(), "squatter").unwrap());
    assert!(!d.leftovers().is_empty());
    let o = robowire(&["clean"]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains(&format!("domain {}: removed", d.name)),
        "{}",
        text(&o)
    );
    assert!(d.leftovers().is_empty(), "leftovers: {:?}", d.leftovers());
}

#[test]
fn a_second_process_with_one_id_is_refused_at_once_naming_the_first() {
    let d = TestDomain::new("dupid");
    let hand = ByHand::on_default_floor(&d, 2);
    let first = hand.spawn(&["agent", "--id", "0", "--startup-timeout-s", "60"]);
    // The first holds its claim from before its node exists: wait until it is there.
    let deadline = Instant::now() + Duration::from_secs(20);
    while !d.domain().claim_path("agent-0").exists() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    let pid = first.0.as_ref().unwrap().id();
    let o = hand
        .spawn(&["agent", "--id", "0"])
        .wait(Duration::from_secs(20));
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains(&format!("`agent-0` already runs (pid {pid})")),
        "{}",
        text(&o)
    );
}

#[test]
fn a_process_no_world_takes_in_gives_up_after_its_start_up_timeout_saying_why() {
    let d = TestDomain::new("alone");
    let hand = ByHand::on_default_floor(&d, 2);
    for role in [&["agent", "--id", "1"][..], &["broker"][..]] {
        let mut args = role.to_vec();
        args.extend(["--startup-timeout-s", "1"]);
        let o = hand.spawn(&args).wait(Duration::from_secs(30));
        assert_eq!(o.status.code(), Some(1), "{}", text(&o));
        assert!(
            text(&o).contains("no world took this process into a run within 1s"),
            "{}",
            text(&o)
        );
    }
}

#[test]
fn a_world_whose_broker_never_comes_fails_unless_told_to_run_without_one() {
    let dir = TempDir::new("nobroker");
    let d = TestDomain::new("nobroker");
    let hand = ByHand::new(&dir, &d, 1);
    let world = hand.spawn(&["world", "--startup-timeout-s", "2"]);
    let _agent = hand.spawn(&["agent", "--id", "0"]);
    let o = world.wait(Duration::from_secs(60));
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("no broker joined within 2s"),
        "{}",
        text(&o)
    );
    drop(_agent);
    let world = hand.spawn(&["world", "--startup-timeout-s", "20", "--without-broker"]);
    let _agent = hand.spawn(&["agent", "--id", "0"]);
    let o = world.wait(Duration::from_secs(120));
    assert!(o.status.success(), "{}", text(&o));
    let result: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(result["outcome"]["coverage"], 1.0);
}

#[test]
fn a_process_started_with_another_scenario_is_refused_and_the_keys_are_named() {
    // By hand: world and broker with seed 1, an agent with seed 2 and another PER.
    let dir = TempDir::new("mismatch");
    let d = TestDomain::new("mismatch");
    let hand = ByHand::new(&dir, &d, 1);
    let world = hand.spawn(&["world", "--startup-timeout-s", "60"]);
    let _broker = hand.spawn(&["broker"]);
    let _agent = hand.spawn(&["agent", "--id", "0", "--seed", "2", "--per", "0.3"]);
    let o = world.wait(Duration::from_secs(60));
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let err = text(&o);
    assert!(
        err.contains("agent-0 was started with another scenario")
            && err.contains("medium.per, seed differ"),
        "{err}"
    );
}

#[test]
fn a_kill_strikes_at_exactly_its_tick_and_gives_the_same_run_every_time() {
    let dir = TempDir::new("exact-kill");
    let runs: Vec<_> = (0..2)
        .map(|k| {
            let d = TestDomain::new(&format!("ek{k}"));
            let args = [
                "--agents",
                "4",
                "--max-ticks",
                "400",
                "--kill",
                "agent-1@50",
                "--kill",
                "broker@120",
            ];
            let (o, out) = run_in(&dir, &format!("r{k}"), Some(&d), &args);
            assert!(
                o.status.code() == Some(0) || o.status.code() == Some(3),
                "{}",
                text(&o)
            );
            out
        })
        .collect();
    let (a, b) = (summary(&runs[0]), summary(&runs[1]));
    assert_eq!(a["dead_agents"], 1);
    assert_eq!(
        a["trace_digest"], b["trace_digest"],
        "the same faults, the same run"
    );
    assert_eq!(a["brokerless_ticks"], b["brokerless_ticks"]);
    assert!(
        a["brokerless_ticks"].as_u64().unwrap() > 0,
        "the broker died"
    );
    // Robot 1 stood on the floor until tick 49 and was gone from tick 50.
    let paths = std::fs::read_to_string(runs[0].join("paths.csv")).unwrap();
    let last = paths
        .lines()
        .skip(1)
        .filter(|l| l.split(',').nth(1) == Some("1"))
        .map(|l| l.split(',').next().unwrap().parse::<u64>().unwrap())
        .max();
    assert_eq!(last, Some(49));
}

#[test]
fn a_process_that_dies_in_start_up_fails_the_run_at_once_and_says_who() {
    let dir = TempDir::new("start-dead");
    for victim in ["agent-1", "broker"] {
        let d = TestDomain::new(&format!("sd{}", &victim[..2]));
        let started = Instant::now();
        let kill = format!("{victim}@0");
        let (o, _) = run_in(&dir, victim, Some(&d), &["--agents", "2", "--kill", &kill]);
        assert_eq!(o.status.code(), Some(1), "{}", text(&o));
        assert!(
            text(&o).contains(&format!("{victim} exited during start-up (signal SIGKILL)")),
            "{}",
            text(&o)
        );
        assert!(
            started.elapsed() < Duration::from_secs(15),
            "not after the start-up timeout"
        );
        assert!(d.leftovers().is_empty(), "leftovers: {:?}", d.leftovers());
    }
}

#[test]
fn a_paused_agent_is_late_for_the_pause_then_catches_up_and_the_run_finishes() {
    // A robot that stands still for 1 s at tick 100 (as if SIGSTOPped and resumed) misses the
    // 200 ms deadlines of about five ticks, then steps again; the others go on cleaning.
    let dir = TempDir::new("pause");
    let d = TestDomain::new("pause");
    let args = [
        "--agents",
        "4",
        "--tick-deadline-ms",
        "200",
        "--pause",
        "agent-2@100:1000",
    ];
    let s = run_ok(&dir, "p", Some(&d), &args);
    assert_eq!(s["coverage"], 1.0, "the run finishes");
    assert_eq!(s["dead_agents"], 0);
    let late = s["late_steps"].as_u64().unwrap();
    assert!(
        (3..=10).contains(&late),
        "{late} late steps for a 1 s pause"
    );
    let log = std::fs::read_to_string(dir.join("p").join("agent-2.jsonl")).unwrap();
    assert!(log.contains("\"pause_injected\""), "the pause is logged");
}

#[test]
fn two_launchers_started_at_once_on_one_domain_never_share_it() {
    let dir = TempDir::new("race");
    let d = TestDomain::new("race");
    let out = |k: &str| dir.join(k).display().to_string();
    let (oa, ob) = (out("a"), out("b"));
    let args = |o: &str| {
        [
            "run",
            "--quiet",
            "--agents",
            "2",
            "--max-ticks",
            "200",
            "--domain",
            &d.name,
            "--out",
        ]
        .iter()
        .map(|s| s.to_string())
        .chain([o.to_string()])
        .collect::<Vec<_>>()
    };
    let (wa, wb) = (args(&oa), args(&ob));
    let a = ChildGuard::spawn(&wa.iter().map(String::as_str).collect::<Vec<_>>());
    let b = ChildGuard::spawn(&wb.iter().map(String::as_str).collect::<Vec<_>>());
    let outs = [
        a.wait(Duration::from_secs(120)),
        b.wait(Duration::from_secs(120)),
    ];
    let refused = outs
        .iter()
        .filter(|o| text(o).contains("in use by another robowire launcher"))
        .count();
    let ran = outs
        .iter()
        .filter(|o| o.status.code() == Some(0) || o.status.code() == Some(3))
        .count();
    // Either one ran while the other was refused, or (if the first had ended already) both
    // ran one after the other; never two at once in one domain.
    assert!(
        refused + ran == 2 && ran >= 1,
        "{}\n{}",
        text(&outs[0]),
        text(&outs[1])
    );
    for (o, dir) in outs.iter().zip([&oa, &ob]) {
        if o.status.code() == Some(3) || o.status.code() == Some(0) {
            let s = summary(std::path::Path::new(dir));
            assert_eq!(s["dead_agents"], 0, "undisturbed");
            assert_eq!(s["late_steps"], 0);
        }
    }
}

#[test]
fn run_files_are_never_written_through_a_planted_link_and_a_folder_in_their_place_fails_at_once() {
    let dir = TempDir::new("links");
    let out = dir.join("run");
    std::fs::create_dir_all(&out).unwrap();
    let precious = dir.join("precious");
    std::fs::write(&precious, "keep me").unwrap();
    for name in ["summary.json", "world.jsonl", "run.mcap", "scenario.toml"] {
        std::os::unix::fs::symlink(&precious, out.join(name)).unwrap();
    }
    let d = TestDomain::new("links");
    let args = ["--agents", "2", "--max-ticks", "50"];
    let (o, _) = run_in(&dir, "run", Some(&d), &args);
    assert!(matches!(o.status.code(), Some(0) | Some(3)), "{}", text(&o));
    assert_eq!(std::fs::read_to_string(&precious).unwrap(), "keep me");
    for name in ["summary.json", "world.jsonl", "run.mcap", "scenario.toml"] {
        let m = std::fs::symlink_metadata(out.join(name)).unwrap();
        assert!(m.is_file(), "{name} is the run's own file now");
    }
    // A folder where the run writes summary.json: refused before anything starts.
    std::fs::remove_file(out.join("summary.json")).unwrap();
    std::fs::create_dir(out.join("summary.json")).unwrap();
    let log = std::fs::read(out.join("world.jsonl")).unwrap();
    let started = Instant::now();
    let (o, _) = run_in(&dir, "run", Some(&d), &args);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("summary.json is a folder"),
        "{}",
        text(&o)
    );
    assert!(started.elapsed() < Duration::from_secs(10), "at once");
    assert_eq!(
        std::fs::read(out.join("world.jsonl")).unwrap(),
        log,
        "nothing started, the earlier run's files kept"
    );
}

#[test]
fn a_run_in_a_reused_folder_does_not_take_up_the_earlier_runs_checkpoints() {
    let dir = TempDir::new("reuse-checkpoints");
    let d = TestDomain::new("reuse-checkpoints");
    let args = [
        "--agents",
        "3",
        "--restart",
        "on-failure:1",
        "--max-ticks",
        "120",
        "--fl",
        "none",
    ];
    let (o, out) = run_in(&dir, "r", Some(&d), &args);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(
        out.join("checkpoint-agent-0.bin").is_file(),
        "the first run wrote its checkpoints"
    );
    let (o, out) = run_in(&dir, "r", Some(&d), &args);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    for a in 0..3 {
        let log = std::fs::read_to_string(out.join(format!("agent-{a}.jsonl"))).unwrap();
        assert!(
            !log.contains("checkpoint_restored"),
            "agent {a} started afresh, not from the earlier run's tick 100"
        );
    }
}

#[test]
fn with_restarts_a_killed_agent_resumes_from_its_checkpoint_and_a_killed_broker_comes_back() {
    let dir = TempDir::new("restart");
    let d = TestDomain::new("restart");
    let args = [
        "--agents",
        "4",
        "--restart",
        "on-failure:2",
        "--kill",
        "agent-1@120",
        "--kill",
        "broker@300",
    ];
    let (o, out) = run_in(&dir, "r", Some(&d), &args);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let s = summary(&out);
    assert_eq!(s["coverage"], 1.0);
    assert_eq!(s["dead_agents"], 1);
    assert_eq!(s["agents_rejoined"], 1);
    assert_eq!(s["broker_rejoined"], 1);
    assert_eq!(s["offsets_wrong"], 0, "its frame is the one its peers know");
    assert_eq!(s["late_steps"], 0, "a death costs no deadline");
    let log = std::fs::read_to_string(out.join("agent-1.jsonl")).unwrap();
    assert!(
        log.contains("\"checkpoint_restored\"") && log.contains("\"tick\":100"),
        "resumed from the checkpoint of tick 100 (every 50 ticks)"
    );
    let log = std::fs::read_to_string(out.join("broker.jsonl")).unwrap();
    assert!(
        log.contains("\"checkpoint_restored\""),
        "the broker took up its checkpoint"
    );
    assert_eq!(
        s["fl"]["updates_rejected"]["unknown_version"], 0,
        "the restarted fusion center knows every version a robot holds"
    );
    let procs: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("processes.json")).unwrap())
            .unwrap();
    let restarts: Vec<(String, u64)> = procs
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            (
                p["name"].as_str().unwrap().to_string(),
                p["restarts"].as_u64().unwrap(),
            )
        })
        .filter(|(_, n)| *n > 0)
        .collect();
    assert_eq!(
        restarts,
        [("broker".to_string(), 1), ("agent-1".to_string(), 1)]
    );
    assert!(d.leftovers().is_empty(), "leftovers: {:?}", d.leftovers());
    // Without --restart the same faults leave the agent dead.
    let (o, out) = run_in(
        &dir,
        "n",
        Some(&d),
        &args[..2]
            .iter()
            .chain(&args[4..])
            .copied()
            .collect::<Vec<_>>(),
    );
    assert!(matches!(o.status.code(), Some(0) | Some(3)), "{}", text(&o));
    assert_eq!(summary(&out)["agents_rejoined"], 0);
}

#[test]
fn a_bad_restart_policy_is_refused_naming_it() {
    for (v, want) in [
        ("always", "expected never or on-failure"),
        ("on-failure:0", "within 1..=100"),
    ] {
        let o = robowire(&["run", "--restart", v]);
        assert_eq!(o.status.code(), Some(2), "{}", text(&o));
        assert!(text(&o).contains(want), "{}", text(&o));
    }
}

#[test]
fn chaos_runs_seeded_fault_scripts_and_judges_every_trial() {
    let dir = TempDir::new("chaos");
    let out = dir.join("c").display().to_string();
    let o = robowire(&["chaos", "--trials", "3", "--seed", "5", "--out", &out]);
    let csv = std::fs::read_to_string(dir.join("c").join("chaos.csv")).unwrap();
    assert_eq!(csv.lines().count(), 4, "{csv}");
    assert!(
        csv.lines().skip(1).all(|l| l.contains("\"sane: ")),
        "{}\n{csv}",
        text(&o)
    );
    assert!(o.status.success(), "{}", text(&o));
    assert!(text(&o).contains("| 3 | 3 |"), "{}", text(&o));
}

#[test]
fn a_launcher_killed_by_sigkill_leaves_no_process_and_no_shared_memory() {
    let dir = TempDir::new("lkill");
    let d = TestDomain::new("lkill");
    let out = dir.join("r").display().to_string();
    let mut launcher = ChildGuard::spawn(&[
        "run",
        "-q",
        "--agents",
        "3",
        "--no-record",
        "--domain",
        &d.name,
        "--out",
        &out,
    ]);
    // Until the run is under way: every process has claimed its place.
    let deadline = Instant::now() + Duration::from_secs(30);
    while !d.domain().claim_path("agent-2").exists() && Instant::now() < deadline {
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    launcher.0.as_mut().unwrap().kill().unwrap();
    launcher.0.as_mut().unwrap().wait().unwrap();
    let gone = Instant::now() + Duration::from_secs(10);
    let alive = || {
        std::fs::read_dir("/proc")
            .unwrap()
            .flatten()
            .filter_map(|e| std::fs::read(e.path().join("cmdline")).ok())
            .filter(|c| {
                let words: Vec<&[u8]> = c.split(|b| *b == 0).collect();
                words
                    .windows(2)
                    .any(|w| w[0] == b"--domain" && w[1] == d.name.as_bytes())
            })
            .count()
    };
    while (alive() > 0 || !d.leftovers().is_empty()) && Instant::now() < gone {
        std::thread::sleep(Duration::from_millis(50));
    }
    assert_eq!(alive(), 0, "every child exited with its launcher");
    assert!(d.leftovers().is_empty(), "leftovers: {:?}", d.leftovers());
    assert!(d.domain().stale_locks().is_empty(), "no lock file left");
}

#[test]
fn a_restarted_broker_takes_up_the_vertical_split_model_and_its_version() {
    // Killed at tick 800, after several training steps: without the split model in its
    // checkpoint the center would be back at version 0, with an untrained model, and refuse
    // the robots' partials of a later version until they heard its model (measured with the
    // restore taken out: 315 refused, and the versions start again at 1).
    let dir = TempDir::new("vrestart");
    let d = TestDomain::new("vrestart");
    let args = [
        "--fl",
        "vertical",
        "--medium",
        "ideal",
        "--restart",
        "on-failure:1",
        "--kill",
        "broker@800",
    ];
    let (o, out) = run_in(&dir, "r", Some(&d), &args);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let s = summary(&out);
    assert_eq!(s["broker_rejoined"], 1);
    let log = std::fs::read_to_string(out.join("broker.jsonl")).unwrap();
    assert!(log.contains("\"checkpoint_restored\""));
    let fl = &s["fl"];
    assert_eq!(fl["updates_rejected"]["unknown_version"], 0, "{fl}");
    let steps: Vec<u64> = fl["history"]
        .as_array()
        .unwrap()
        .iter()
        .map(|h| h["round"].as_u64().unwrap())
        .collect();
    assert!(steps.len() >= 20, "{steps:?}");
    assert!(
        steps.windows(2).all(|w| w[1] > w[0]),
        "versions go on from the checkpoint's: {steps:?}"
    );
    assert!(d.leftovers().is_empty(), "leftovers: {:?}", d.leftovers());
}

#[test]
fn a_broker_killed_before_its_first_checkpoint_comes_back_afresh_above_every_version() {
    // Killed on reaching tick 1, before closing it: its first checkpoint is written when tick 1
    // closes, so the restarted process has no state to take up. Its async center numbers its
    // versions from 16 x its first tick, above any version a robot may hold, so the robots
    // take its models as new and their updates are averaged again.
    let dir = TempDir::new("afresh");
    let d = TestDomain::new("afresh");
    let args = ["--restart", "on-failure:1", "--kill", "broker@1"];
    let (o, out) = run_in(&dir, "r", Some(&d), &args);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let s = summary(&out);
    assert_eq!(s["broker_rejoined"], 1);
    let log = std::fs::read_to_string(out.join("broker.jsonl")).unwrap();
    assert!(
        !log.contains("\"checkpoint_restored\""),
        "nothing to restore"
    );
    let afresh: serde_json::Value = log
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .find(|v| v["fields"]["message"] == "fusion_center_afresh")
        .expect("the center said it started afresh");
    let tick = afresh["fields"]["tick"].as_u64().unwrap();
    let first = afresh["fields"]["version"].as_u64().unwrap();
    assert!(tick > 1, "it came back during the run");
    assert_eq!(first, 16 * tick);
    let fl = &s["fl"];
    let versions: Vec<u64> = fl["history"]
        .as_array()
        .unwrap()
        .iter()
        .map(|h| h["round"].as_u64().unwrap())
        .collect();
    assert!(versions.len() >= 5, "{versions:?}");
    assert!(versions[0] > first, "{versions:?}");
    assert!(versions.windows(2).all(|w| w[1] > w[0]), "{versions:?}");
    assert_eq!(fl["updates_rejected"]["unknown_version"], 0, "{fl}");
    assert!(fl["updates_aggregated"].as_u64().unwrap() >= 20, "{fl}");
    assert!(d.leftovers().is_empty(), "leftovers: {:?}", d.leftovers());
}

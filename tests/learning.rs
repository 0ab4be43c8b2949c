//! Federated learning of the dirt sensor: processes match the in-process twin over a lossy
//! medium, the medium carries only updates and global models (never samples), a Byzantine
//! minority does not move the median, bad learning flags and key files are refused, and
//! vertical learning over split sensor suites runs the same in processes and learns across
//! the suites.

use crate::util::*;

#[test]
fn fedavg_processes_over_a_lossy_medium_match_the_in_process_twin_and_carry_no_samples() {
    let dir = TempDir::new("fl-proc");
    let a = twin_runs(
        &dir,
        "fl-proc",
        &["--fl", "fedavg", "--medium", "fixed", "--per", "0.3"],
    );
    assert_eq!(a["coverage"], 1.0);
    let fl = &a["fl"];
    assert_eq!(fl["mode"], "fedavg");
    assert!(fl["rounds"].as_u64().unwrap() > 0);
    let (sent, aggregated) = (
        fl["updates_sent"].as_u64().unwrap(),
        fl["updates_aggregated"].as_u64().unwrap(),
    );
    assert!(
        aggregated > 0 && aggregated < sent,
        "PER 0.3 loses some: {aggregated} of {sent}"
    );
    assert!(fl["delta"].as_f64().unwrap() <= 0.1, "{}", fl["delta"]);
    // What the broker received: beacons, map frames, updates, global models and relays of
    // either, nothing else; an update is one model (21 weights) — the robot's thousand samples
    // would be ~30 kB — and a relayed one or a signed global model little more.
    let kinds = fl["frames_by_kind"].as_object().unwrap();
    for k in kinds.keys() {
        assert!(
            ["beacon", "map", "update", "global", "relay"].contains(&k.as_str()),
            "{k}"
        );
    }
    let largest_update = kinds["update"]["largest"].as_u64().unwrap();
    assert!(largest_update < 200, "an update of {largest_update} bytes");
    let largest_relay = kinds["relay"]["largest"].as_u64().unwrap();
    assert!(
        largest_relay < 300,
        "a relayed frame of {largest_relay} bytes"
    );
    assert!(fl["samples"].as_u64().unwrap() > 1000);
    // The key file is the owner's only.
    use std::os::unix::fs::PermissionsExt;
    let mode = std::fs::metadata(dir.join("p").join("fl.key"))
        .unwrap()
        .permissions()
        .mode();
    assert_eq!(mode & 0o777, 0o600);
    // Each agent has a key file of its own, its own only.
    for i in 0..8 {
        let f = dir.join("p").join(format!("fl-agent-{i}.key"));
        let mode = std::fs::metadata(&f).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o600, "{}", f.display());
    }
}

#[test]
fn learning_beats_the_untrained_prior_and_a_byzantine_minority_does_not_move_the_median() {
    let dir = TempDir::new("fl-byz");
    let base = ["--in-process", "--medium", "ideal", "--seed", "2"];
    let off = run_ok(&dir, "off", None, &[&base[..], &["--fl", "off"]].concat());
    let honest = run_ok(
        &dir,
        "honest",
        None,
        &[&base[..], &["--fl", "fedavg", "--aggregator", "median"]].concat(),
    );
    let byz = run_ok(
        &dir,
        "byz",
        None,
        &[
            &base[..],
            &[
                "--fl",
                "fedavg",
                "--aggregator",
                "median",
                "--byzantine",
                "2",
            ],
        ]
        .concat(),
    );
    let acc = |s: &serde_json::Value| s["fl"]["accuracy"].as_f64().unwrap();
    assert!(
        (acc(&honest) - acc(&byz)).abs() <= 0.02,
        "{} vs {}",
        acc(&honest),
        acc(&byz)
    );
    assert!(acc(&honest) > acc(&off) + 0.3);
    let wrong = |s: &serde_json::Value| s["wrong_mode_ticks"].as_u64().unwrap();
    assert!(wrong(&honest) < wrong(&off));
    let ticks = |s: &serde_json::Value| s["ticks_to_100"].as_u64().unwrap();
    assert!(ticks(&honest) < ticks(&off));
    let mean = run_ok(
        &dir,
        "mean",
        None,
        &[&base[..], &["--fl", "fedavg", "--byzantine", "2"]].concat(),
    );
    assert!(
        acc(&mean) < acc(&honest) - 0.3,
        "the plain mean is poisoned"
    );
    assert_eq!(off["fl"]["privacy_preserving"], true);
    let central = run_ok(
        &dir,
        "central",
        None,
        &[&base[..], &["--fl", "central"]].concat(),
    );
    assert_eq!(central["fl"]["privacy_preserving"], false);
}

#[test]
fn bad_learning_flags_and_key_files_are_refused_with_the_flag_or_file_named() {
    for (args, want) in [
        (vec!["--fl-round", "1"], "--fl-round 1"),
        (vec!["--trim", "0.6"], "--trim 0.6"),
        (vec!["--fl-quant", "4"], "--fl-quant 4"),
        (vec!["--byzantine", "9"], "--byzantine 9"),
        (vec!["--fl", "gossips"], "gossips"),
        (vec!["--fl-buffer", "1025"], "--fl-buffer 1025"),
        (vec!["--fl-relay-hops", "17"], "--fl-relay-hops 17"),
        (vec!["--fl-staleness", "-1"], "--fl-staleness -1"),
        (vec!["--fl-schedule", "later"], "later"),
        (vec!["--fl-sensor", "noisy"], "noisy"),
        (vec!["--aggregator", "max"], "max"),
    ] {
        let o = robowire(&[&["run", "--in-process", "-q"][..], &args[..]].concat());
        assert!(!o.status.success(), "{args:?}");
        assert!(text(&o).contains(want), "{args:?}: {}", text(&o));
    }
    let dir = TempDir::new("fl-key");
    let o = robowire(&["broker", "--domain", "flkey", "--fl", "fedavg"]);
    assert!(!o.status.success());
    assert!(text(&o).contains("--fl-key"), "{}", text(&o));
    use std::os::unix::fs::PermissionsExt;
    let bad = dir.join("bad.key");
    let agent_with = |key: &std::path::Path| {
        robowire(&[
            "agent",
            "--id",
            "0",
            "--domain",
            "flkey",
            "--fl",
            "fedavg",
            "--fl-key",
            key.to_str().unwrap(),
        ])
    };
    for (content, mode, want) in [
        ("not a key", 0o600, "found 'n' at character 1"),
        ("abcd", 0o600, "expected 64 hex digits, found 4"),
        (
            &"ab".repeat(32)[..],
            0o644,
            "readable by others (mode 0644)",
        ),
    ] {
        std::fs::write(&bad, content).unwrap();
        std::fs::set_permissions(&bad, std::fs::Permissions::from_mode(mode)).unwrap();
        let o = agent_with(&bad);
        assert_eq!(o.status.code(), Some(1), "{}", text(&o));
        assert!(
            text(&o).contains("bad.key") && text(&o).contains(want),
            "{want}: {}",
            text(&o)
        );
    }
    // A good key of its own, but no or a bad public key of the center.
    std::fs::write(&bad, "ab".repeat(32)).unwrap();
    std::fs::set_permissions(&bad, std::fs::Permissions::from_mode(0o600)).unwrap();
    let o = agent_with(&bad);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("--fl-center-key"), "{}", text(&o));
    let mut args = vec!["agent", "--id", "0", "--domain", "flkey", "--fl", "fedavg"];
    args.extend(["--fl-key", bad.to_str().unwrap(), "--fl-center-key", "12zz"]);
    let o = robowire(&args);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("--fl-center-key: expected 64 hex digits, found 'z'"),
        "{}",
        text(&o)
    );
}

#[test]
fn a_reused_run_folder_gets_a_fresh_owner_only_key() {
    let dir = TempDir::new("fl-reuse");
    let out = dir.join("run").display().to_string();
    let key = dir.join("run").join("fl.key");
    let mut keys = Vec::new();
    for k in 0..2 {
        let d = TestDomain::new(&format!("fl-reuse{k}"));
        let o = robowire(&[
            "run",
            "-q",
            "--agents",
            "2",
            "--max-ticks",
            "30",
            "--out",
            &out,
            "--domain",
            &d.name,
        ]);
        assert!(matches!(o.status.code(), Some(0) | Some(3)), "{}", text(&o));
        use std::os::unix::fs::PermissionsExt;
        assert_eq!(
            std::fs::metadata(&key).unwrap().permissions().mode() & 0o777,
            0o600
        );
        keys.push(std::fs::read_to_string(&key).unwrap());
        assert!(d.leftovers().is_empty());
    }
    assert_ne!(keys[0], keys[1], "every run has its own key");
}

#[test]
fn keys_for_hand_started_agents_are_their_own_and_a_bad_master_is_named() {
    use std::os::unix::fs::PermissionsExt;
    let dir = TempDir::new("fl-keys");
    let master = dir.join("lab.key");
    std::fs::write(&master, "cd".repeat(32)).unwrap();
    std::fs::set_permissions(&master, std::fs::Permissions::from_mode(0o600)).unwrap();
    let out = dir.join("keys");
    let (m, o) = (master.to_str().unwrap(), out.to_str().unwrap());
    let r = robowire(&["keys", "--master", m, "--agents", "3", "--out", o]);
    assert!(r.status.success(), "{}", text(&r));
    let key: [u8; 32] = [0xcd; 32];
    let public = String::from_utf8_lossy(&r.stdout).trim().to_string();
    assert_eq!(
        public,
        robowire_proto::learning::key_hex(&robowire_proto::trust::center_public(&key))
    );
    for i in 0..3u16 {
        let f = out.join(format!("fl-agent-{i}.key"));
        let mode = std::fs::metadata(&f).unwrap().permissions().mode();
        assert_eq!(mode & 0o777, 0o600);
        let own = robowire_proto::trust::robot_key(&key, robowire_proto::ids::AgentId(i));
        let written = std::fs::read_to_string(&f).unwrap();
        assert_eq!(written.trim(), robowire_proto::learning::key_hex(&own));
        assert_ne!(written.trim(), "cd".repeat(32), "never the master key");
    }
    std::fs::set_permissions(&master, std::fs::Permissions::from_mode(0o644)).unwrap();
    let r = robowire(&["keys", "--master", m, "--agents", "3", "--out", o]);
    assert_eq!(r.status.code(), Some(1), "{}", text(&r));
    assert!(
        text(&r).contains("--master")
            && text(&r).contains("lab.key")
            && text(&r).contains("readable by others"),
        "{}",
        text(&r)
    );
}

#[test]
fn vertical_processes_match_the_in_process_twin_and_learn_across_the_two_suites() {
    let dir = TempDir::new("fl-vert");
    let a = twin_runs(
        &dir,
        "fl-vert",
        &["--fl", "vertical", "--medium", "fixed", "--per", "0.1"],
    );
    let fl = &a["fl"];
    assert_eq!(fl["mode"], "vertical");
    // The exchange went over the air: partials, gradients and block gradients, and a model
    // after every step; no update.
    let kinds = &fl["frames_by_kind"];
    assert!(
        kinds["vertical"]["count"].as_u64().unwrap() > 100,
        "{kinds}"
    );
    assert!(kinds["global"]["count"].as_u64().unwrap() >= fl["rounds"].as_u64().unwrap());
    assert_eq!(fl["updates_sent"], 0);
    assert!(fl["rounds"].as_u64().unwrap() >= 20, "{}", fl["rounds"]);
    assert!(
        fl["shared_ids"].as_u64().unwrap() > 50,
        "{}",
        fl["shared_ids"]
    );
    // The split model, trained over cells both suites read, beats a robot's own half-suite
    // model (about 0.79 against 0.73 on this floor), and stays below what the same exchange
    // would reach with no frame lost.
    let (acc, own) = (
        fl["accuracy"].as_f64().unwrap(),
        a["mode_accuracy"].as_f64().unwrap(),
    );
    assert!(acc > own, "{acc} vs {own}");
    assert!(
        acc <= fl["lossless_accuracy"].as_f64().unwrap() + 0.05,
        "{fl}"
    );
}

#[test]
fn scaffold_brings_drifting_robots_back_to_the_pooled_optimum() {
    // Seed 3 of the non-iid sensor over `ideal`: plain federated averaging ends 0.124 above
    // the pooled model's loss (client drift), SCAFFOLD 0.005 (docs/results.md, "SCAFFOLD").
    let dir = TempDir::new("fl-scaffold");
    let base = [
        "--in-process",
        "--medium",
        "ideal",
        "--seed",
        "3",
        "--fl",
        "fedavg",
        "--fl-sensor",
        "non-iid",
    ];
    let plain = run_ok(&dir, "plain", None, &base);
    let corrected = run_ok(
        &dir,
        "scaffold",
        None,
        &[&base[..], &["--fl-correction", "scaffold"]].concat(),
    );
    let delta = |s: &serde_json::Value| s["fl"]["delta"].as_f64().unwrap();
    assert!(delta(&plain) > 0.1, "{}", delta(&plain));
    assert!(delta(&corrected) < 0.02, "{}", delta(&corrected));
    let fl = &corrected["fl"];
    assert_eq!(fl["updates_aggregated"], fl["updates_sent"], "none refused");
    // An update is the model and the control: 42 values instead of 21.
    let largest = fl["frames_by_kind"]["update"]["largest"].as_u64().unwrap();
    let plain_largest = plain["fl"]["frames_by_kind"]["update"]["largest"]
        .as_u64()
        .unwrap();
    assert!(
        largest >= plain_largest + 21 * 4,
        "{largest} against {plain_largest}"
    );
    let quantised = robowire(&[
        "run",
        "--in-process",
        "--fl-correction",
        "scaffold",
        "--fl-quant",
        "8",
        "--out",
        dir.join("q8").to_str().unwrap(),
    ]);
    assert!(!quantised.status.success());
    assert!(
        text(&quantised).contains("--fl-quant 8"),
        "{}",
        text(&quantised)
    );
}

//! Many processes on a small machine: 64 agent processes keep the lockstep, lose nothing and
//! play the in-process twin's trace.

use crate::util::*;

/// The log lines of a run folder's process logs at WARN or ERROR.
fn complaints(dir: &std::path::Path) -> Vec<String> {
    let mut found = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap().flatten() {
        let name = entry.file_name().to_string_lossy().to_string();
        if !name.ends_with(".jsonl") {
            continue;
        }
        let log = std::fs::read_to_string(entry.path()).unwrap();
        for line in log.lines() {
            if line.contains("\"level\":\"WARN\"") || line.contains("\"level\":\"ERROR\"") {
                found.push(format!("{name}: {line}"));
            }
        }
    }
    found
}

#[test]
fn sixty_four_agent_processes_keep_the_lockstep_and_play_the_twins_trace() {
    let dir = TempDir::new("sixty4");
    let d = TestDomain::new("sixty4");
    let flags = [
        "--agents",
        "64",
        "--policy",
        "frontier",
        "--comm",
        "none",
        "--fl",
        "none",
        "--medium",
        "fixed",
        "--per",
        "0.2",
        "--target-coverage",
        "0.95",
    ];
    let (o, a) = run_in(&dir, "p", Some(&d), &flags);
    assert!(o.status.success(), "{}", text(&o));
    let mut twin = flags.to_vec();
    twin.push("--in-process");
    let b = run_ok(&dir, "i", None, &twin);
    let s = summary(&a);
    assert_eq!(s["agents"], 64);
    assert!(s["coverage"].as_f64().unwrap() >= 0.95);
    assert_eq!(s["late_steps"], 0, "every step in time");
    assert_eq!(s["dead_agents"], 0);
    assert_eq!(s["undeliverable"], 0, "no sample may be lost");
    assert!(s["frames_delivered"].as_u64().unwrap() > 0);
    assert_eq!(
        complaints(&a),
        Vec::<String>::new(),
        "no warning in any log"
    );
    assert_eq!(
        comparable(s),
        comparable(b),
        "processes and in-process twin"
    );
    assert!(d.leftovers().is_empty(), "leftovers: {:?}", d.leftovers());
}

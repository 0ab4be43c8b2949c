//! `run.mcap` read back with the `mcap` crate: its topics and message counts, the same
//! messages from processes and the in-process twin, a floor grid's cells against the world's
//! truth (`replay --tick`), and a recording that survives a killed robot.

use crate::util::*;
use foxglove::Decode;
use std::collections::BTreeMap;
use std::path::Path;

/// Every message of `dir/run.mcap`: topic → `(log_time, data)` in time order.
fn messages(dir: &Path) -> BTreeMap<String, Vec<(u64, Vec<u8>)>> {
    let bytes = std::fs::read(dir.join("run.mcap")).expect("run.mcap is written");
    let mut out: BTreeMap<String, Vec<(u64, Vec<u8>)>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&bytes).expect("an MCAP file") {
        let m = m.expect("every record reads");
        out.entry(m.channel.topic.clone())
            .or_default()
            .push((m.log_time, m.data.into_owned()));
    }
    for v in out.values_mut() {
        v.sort();
    }
    out
}

fn lines_of(dir: &Path, file: &str) -> usize {
    std::fs::read_to_string(dir.join(file))
        .unwrap()
        .lines()
        .count()
        - 1
}

#[test]
fn the_recording_holds_every_topic_and_its_floor_is_the_worlds_truth() {
    let dir = TempDir::new("mcap");
    let d = TestDomain::new("mcap");
    let args = ["--max-ticks", "200", "--record-every", "50"];
    let (o, run) = run_in(&dir, "run", Some(&d), &args);
    assert_eq!(
        o.status.code(),
        Some(3),
        "200 ticks do not finish: {}",
        text(&o)
    );
    let twin_args: Vec<&str> = args.iter().copied().chain(["--in-process"]).collect();
    let (o, twin) = run_in(&dir, "twin", None, &twin_args);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    let m = messages(&run);
    let count = |t: &str| m.get(t).map_or(0, |v| v.len());
    // Ticks 1..=200: the robots every tick and before the first, the floor and the frames
    // at 0, 50, 100, 150 and 200, each believed map at tick 1 and every 50.
    assert_eq!(count("/robots"), 201);
    assert_eq!(count("/coverage"), 200);
    assert_eq!(count("/radio"), 200, "every tick with up to 16 robots");
    assert_eq!(count("/robots/points"), 201);
    assert_eq!(count("/floor"), 5);
    assert_eq!(count("/floor/image"), 5);
    assert_eq!(count("/tf"), 5);
    for i in 0..8 {
        assert_eq!(count(&format!("/robot_{i}/belief")), 5, "robot {i}");
        assert!(count(&format!("/robot_{i}/goal")) > 0, "robot {i}");
    }
    assert_eq!(count("/alignment"), lines_of(&run, "offsets.csv"));
    assert!(count("/alignment") > 0, "the robots aligned");
    assert!(
        !run.join("world.mcap.part").exists(),
        "the parts are merged away"
    );
    // The same messages from the in-process twin, topic by topic, bit for bit.
    assert_eq!(
        m,
        messages(&twin),
        "processes and in-process twin record alike"
    );
    the_floor_at_tick_100_is_the_truth(&run, &m["/floor"]);
}

/// The `/floor` grid of tick 100 cell by cell against `replay --tick 100`'s floor (`#`
/// obstacle, `.` dirty, space clean; a robot's mark hides its cell).
fn the_floor_at_tick_100_is_the_truth(run: &Path, floor: &[(u64, Vec<u8>)]) {
    let (_, data) = floor
        .iter()
        .find(|(t, _)| *t == 100 * 100_000_000)
        .expect("the floor of tick 100");
    let g = foxglove::messages::Grid::decode(&data[..]).expect("a foxglove.Grid");
    let o = robowire(&["replay", run.to_str().unwrap(), "--tick", "100"]);
    assert!(o.status.success(), "{}", text(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    let rows: Vec<&str> = stdout.lines().skip(1).collect();
    let (w, h) = (g.column_count as usize, rows.len());
    assert_eq!(g.data.len(), w * h * 5, "5 bytes per cell");
    let mut checked = 0;
    for (y, row) in rows.iter().enumerate() {
        for (x, c) in row.chars().enumerate() {
            // Grid rows go up from the bottom of the map.
            let state = g.data[(h - 1 - y) * g.row_stride as usize + x * 5 + 4];
            let want = match c {
                '#' => 0,
                '.' => 1,
                ' ' => 2,
                _ => continue,
            };
            assert_eq!(state, want, "cell ({x}, {y})");
            checked += 1;
        }
    }
    assert_eq!(checked, w * h - 8, "every cell but the 8 robots'");
}

#[test]
fn a_killed_robot_leaves_its_part_out_and_the_rest_is_recorded() {
    let dir = TempDir::new("mcap-kill");
    let d = TestDomain::new("mcapk");
    let args = [
        "--agents",
        "3",
        "--max-ticks",
        "120",
        "--kill",
        "agent-1@40",
    ];
    let (o, run) = run_in(&dir, "run", Some(&d), &args);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(
        text(&o).contains("agent-1.mcap.part"),
        "the broken part is named: {}",
        text(&o)
    );
    let m = messages(&run);
    assert_eq!(m["/robots"].len(), 121, "the world's part is whole");
    assert!(m["/robot_0/belief"].len() >= 3);
    assert!(!run.join("agent-1.mcap.part").exists());
}

#[test]
fn processes_started_by_hand_into_a_run_folder_are_collected_like_a_run() {
    let dir = TempDir::new("hand-dir");
    let d = TestDomain::new("hdir");
    let hand = ByHand::new(&dir, &d, 2);
    let folder = dir.join("lab");
    let f = folder.display().to_string();
    let world = hand.spawn(&["world", "--run-dir", &f, "--startup-timeout-s", "60"]);
    let broker = hand.spawn(&["broker", "--run-dir", &f]);
    let a0 = hand.spawn(&["agent", "--id", "0", "--run-dir", &f]);
    let a1 = hand.spawn(&["agent", "--id", "1", "--run-dir", &f]);
    let o = world.wait(std::time::Duration::from_secs(120));
    assert!(o.status.success(), "{}", text(&o));
    for p in [broker, a0, a1] {
        let o = p.wait(std::time::Duration::from_secs(30));
        assert!(o.status.success(), "{}", text(&o));
    }
    let o = robowire(&["collect", &f]);
    assert!(o.status.success(), "{}", text(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains("report      ") && stdout.contains("recording   "),
        "{stdout}"
    );
    // The same summary and files as the in-process twin of the same scenario.
    let map = small_map(&dir);
    let twin_args: Vec<&str> = [
        "--agents",
        "2",
        "--fl",
        "none",
        "--in-process",
        "--map",
        &map,
    ]
    .to_vec();
    let (o, c) = run_in(&dir, "twin", None, &twin_args);
    assert!(o.status.success(), "{}", text(&o));
    let s = summary(&folder);
    assert_eq!(s["engine"], "process");
    assert_eq!(comparable(s), comparable(summary(&c)));
    for file in ["timeseries.csv", "paths.csv", "links.csv", "offsets.csv"] {
        assert_eq!(
            std::fs::read_to_string(folder.join(file)).unwrap(),
            std::fs::read_to_string(c.join(file)).unwrap(),
            "{file}"
        );
    }
    assert_eq!(messages(&folder), messages(&c), "the recordings");
    assert!(folder.join("report/index.html").is_file());
    assert!(
        folder.join("agent-1.jsonl").is_file(),
        "the logs went to the folder"
    );
}

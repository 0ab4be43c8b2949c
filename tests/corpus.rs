//! The robots on the map corpus (`maps/corpus/`), not only on the floor they were tuned on:
//! the path-planning policies finish every small floor with and without radio, sharing
//! accepts no wrong offset there, and the maze where robots once moved in lockstep for ever
//! is finished.

use crate::util::*;
use std::path::{Path, PathBuf};

/// The small floors of the corpus: every generated family and the MovingAI maps of 32 × 32.
fn small_floors() -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("maps/corpus");
    let mut maps: Vec<PathBuf> = std::fs::read_dir(&root)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.to_string_lossy().ends_with("-small.map"))
        .collect();
    for m in [
        "room-32-32-4",
        "random-32-32-10",
        "random-32-32-20",
        "maze-32-32-2",
        "maze-32-32-4",
        "empty-32-32",
    ] {
        maps.push(root.join(format!("movingai/{m}.map")));
    }
    maps.sort();
    assert!(maps.len() >= 18, "{maps:?}");
    maps
}

/// Runs 8 robots in-process and returns the summary; the run must reach 100 %.
fn covers(dir: &TempDir, map: &Path, policy: &str, comm: &[&str], seed: u64) -> serde_json::Value {
    let name = map.file_stem().unwrap().to_string_lossy();
    let out = dir.join(&format!("{name}-{policy}-{}-{seed}", comm[1]));
    let (map_s, out_s, seed_s) = (
        map.display().to_string(),
        out.display().to_string(),
        seed.to_string(),
    );
    let mut args = vec![
        "run",
        "-q",
        "--in-process",
        "--map",
        &map_s,
        "--policy",
        policy,
        "--agents",
        "8",
        "--seed",
        &seed_s,
        "--fl",
        "none",
        "--max-ticks",
        "20000",
        "--out",
        &out_s,
    ];
    args.extend(comm);
    let o = robowire(&args);
    assert_eq!(
        o.status.code(),
        Some(0),
        "{name} {policy} {comm:?} seed {seed}: {}",
        text(&o)
    );
    summary(&out)
}

fn every_small_floor_is_finished_by(policy: &str) {
    let dir = TempDir::new(policy);
    for map in small_floors() {
        for seed in 1..=2 {
            covers(&dir, &map, policy, &["--comm", "none"], seed);
            let s = covers(
                &dir,
                &map,
                policy,
                &["--comm", "share", "--medium", "ideal"],
                seed,
            );
            assert_eq!(s["offsets_wrong"], 0, "{} seed {seed}: {s}", map.display());
        }
    }
}

#[test]
fn tidy_finishes_every_small_corpus_floor_with_and_without_radio() {
    every_small_floor_is_finished_by("tidy");
}

#[test]
fn frontier_finishes_every_small_corpus_floor_with_and_without_radio() {
    every_small_floor_is_finished_by("frontier");
}

#[test]
fn q_cep_finishes_every_small_corpus_floor_with_and_without_radio() {
    // Before a robot with nothing left made way for a robot next to it, one that stopped in
    // a doorway walled off the cells behind it: twin-small seed 1 and random-32-32-10 seed 2
    // stalled without radio until max-ticks.
    every_small_floor_is_finished_by("q-cep");
}

#[test]
fn q_fdp_finishes_every_small_corpus_floor_with_and_without_radio() {
    // maze-w1-small seed 1 without radio stalled the same way.
    every_small_floor_is_finished_by("q-fdp");
}

#[test]
fn robots_side_by_side_in_a_two_wide_maze_no_longer_move_in_lockstep() {
    // Before the random wait of a robot that turned round with nothing learned, seeds 1, 3
    // and 5 stalled here until max-ticks (at 79.6 % for seed 5): robots in a column planned
    // around each other through the free column, all at once, back and forth.
    let dir = TempDir::new("lockstep");
    let map = Path::new(env!("CARGO_MANIFEST_DIR")).join("maps/corpus/maze-w2-large.map");
    for seed in [1, 3, 5] {
        covers(&dir, &map, "tidy", &["--comm", "none"], seed);
    }
}

/// 8 `tidy` robots share over an ideal medium on the large corpus floor `name` for each seed,
/// reach 100 % and take no wrong offset.
fn no_wrong_offset_over_ideal(name: &str, seeds: &[u64]) {
    let dir = TempDir::new(name);
    let map = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("maps/corpus/{name}.map"));
    for &seed in seeds {
        let s = covers(
            &dir,
            &map,
            "tidy",
            &["--comm", "share", "--medium", "ideal"],
            seed,
        );
        assert_eq!(s["offsets_wrong"], 0, "{name} seed {seed}: {s}");
    }
}

#[test]
fn shelving_rows_no_longer_fool_matching_by_occupancy() {
    // Before the repeats check, one occupancy match 8 rows (two shelving periods) or 12
    // columns off, relayed through the group, gave 32 and 34 wrong offsets on these seeds.
    no_wrong_offset_over_ideal("warehouse-large", &[1, 3]);
}

#[test]
fn radio_over_maps_writes_a_table_per_family_and_per_map() {
    let dir = TempDir::new("radio-maps");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("maps/corpus");
    let maps = format!(
        "{},{}",
        root.join("twin-small.map").display(),
        root.join("movingai/maze-32-32-2.map").display()
    );
    let out = dir.join("radio").display().to_string();
    let args = [
        "radio",
        "--maps",
        &maps,
        "--seeds",
        "2",
        "--settings",
        "none,ideal",
        "--fl",
        "none",
        "--out",
        &out,
    ];
    let o = robowire(&args);
    assert!(o.status.success(), "{}", text(&o));
    let md = std::fs::read_to_string(dir.join("radio/radio.md")).unwrap();
    assert!(
        md.contains("## Per family") && md.contains("## Per map"),
        "{md}"
    );
    for row in [
        "| twin | 1 | ideal |",
        "| maze | 1 | ideal |",
        "| twin-small | twin | 646 | ideal |",
    ] {
        assert!(md.contains(row), "{row} missing:\n{md}");
    }
    let csv = std::fs::read_to_string(dir.join("radio/maps.csv")).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * 2, "{csv}");
    assert!(dir.join("radio/twin-small/radio.csv").exists());
    assert!(dir.join("radio/maze-32-32-2/radio.md").exists());
    let bad = format!(
        "{},{}",
        root.join("twin-small.map").display(),
        "no/such.map"
    );
    let o = robowire(&["radio", "--maps", &bad, "--seeds", "1", "--out", &out]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("no/such.map"), "{}", text(&o));
}

#[test]
fn bench_measures_sharing_against_no_radio_per_floor() {
    let map = Path::new(env!("CARGO_MANIFEST_DIR")).join("maps/corpus/twin-small.map");
    let map = map.display().to_string();
    let args = [
        "bench",
        "--only-sharing",
        "--repeat",
        "1",
        "--sharing-maps",
        &map,
    ];
    let o = robowire(&args);
    assert!(o.status.success(), "{}", text(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("| twin-small | 646 |"), "{out}");
    assert!(
        !out.contains("full runtime"),
        "only the sharing table: {out}"
    );
    let o = robowire(&["bench", "--only-sharing", "--sharing-maps", "no/such.map"]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(text(&o).contains("no/such.map"));
}

#[test]
fn sweep_over_maps_writes_a_table_per_family_and_per_map() {
    let dir = TempDir::new("sweep-maps");
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("maps/corpus");
    let maps = format!(
        "{},{}",
        root.join("twin-small.map").display(),
        root.join("maze-w2-small.map").display()
    );
    let out = dir.join("sweep").display().to_string();
    let args = [
        "sweep",
        "--maps",
        &maps,
        "--policies",
        "tidy,frontier",
        "--agents-list",
        "4",
        "--pe-list",
        "0",
        "--seeds",
        "2",
        "--fl",
        "none",
        "--out",
        &out,
    ];
    let o = robowire(&args);
    assert!(o.status.success(), "{}", text(&o));
    let md = std::fs::read_to_string(dir.join("sweep/results.md")).unwrap();
    assert!(
        md.contains("## Per family") && md.contains("## Per map"),
        "{md}"
    );
    for row in [
        "| twin | 0 | 4 |",
        "| maze-w2 | 0 | 4 |",
        "| maze-w2-small | 0 | 4 |",
    ] {
        assert!(md.contains(row), "{row} missing:\n{md}");
    }
    assert!(dir.join("sweep/twin-small/sweep.csv").exists());
    assert!(dir.join("sweep/maze-w2-small/results.md").exists());
}

#[test]
fn twin_wings_are_not_taken_for_one_another() {
    // Each robot had seen one wing: the peer's wing fitted its own, unique and conflict-free,
    // while the truth lay on cells no map knew. Taking occupancy fits without cleaning
    // evidence gave 24 and 14 wrong offsets on these seeds, and both runs stalled until
    // max-ticks on rooms believed clean.
    no_wrong_offset_over_ideal("twin-large", &[1, 2]);
}

#[test]
fn a_corridor_shifted_by_one_cell_is_a_rival_of_a_match_by_cleaning() {
    // The true offset had the same cleaning evidence as one a column off along the corridor
    // but one agreeing wall fewer than a match needs, so it was not counted as a rival: 14
    // wrong offsets over ideal on this seed.
    no_wrong_offset_over_ideal("corridors-large", &[4]);
}

#[test]
fn twin_wings_under_heavy_loss_take_no_wrong_offset() {
    // Over fixed PER 0.9 a grid match put one wing on the other (about tick 800, seeds 5 and
    // 7) with twelve found-clean cells of support, and relaying spread it: 30 wrong offsets
    // held to the end before retraction, 27 (all taken back) after. The wings are scrubbed
    // by different robots at different ticks, and a cell loses its dirt once: the match's
    // peer's scrub times refute it against the matching robot's group.
    let dir = TempDir::new("twin-loss");
    let map = Path::new(env!("CARGO_MANIFEST_DIR")).join("maps/corpus/twin-large.map");
    let lossy = ["--comm", "share", "--medium", "fixed", "--per", "0.9"];
    for seed in [5, 7] {
        let s = covers(&dir, &map, "tidy", &lossy, seed);
        assert_eq!(s["offsets_wrong"], 0, "seed {seed}: {s}");
        assert_eq!(
            offsets_found(&s),
            56,
            "seed {seed}: every ordered pair aligned: {s}"
        );
    }
}

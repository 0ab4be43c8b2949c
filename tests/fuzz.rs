//! `robowire fuzz` over the committed corpus: every decoder takes mutated input without a
//! panic or a hang (a bounded run; the closing figures come from runs of 10^6 inputs each).

use crate::util::*;

#[test]
fn every_decoder_takes_mutated_input_without_a_panic() {
    let dir = TempDir::new("fuzz");
    let corpus = concat!(env!("CARGO_MANIFEST_DIR"), "/fuzz/corpus");
    let out = dir.join("out").display().to_string();
    let o = robowire(&[
        "fuzz", "--inputs", "3000", "--corpus", corpus, "--out", &out,
    ]);
    assert!(o.status.success(), "{}", text(&o));
    let csv = std::fs::read_to_string(dir.join("out").join("fuzz.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    let names: Vec<&str> = rows.iter().map(|r| r[0]).collect();
    assert_eq!(
        names,
        [
            "envelope",
            "frame",
            "hearing",
            "scenario",
            "map",
            "key",
            "checkpoint"
        ]
    );
    for r in &rows {
        assert_eq!(r[1], "3000", "{r:?}");
        assert_eq!(r[3], "0", "no panics: {r:?}");
        assert!(
            r[2].parse::<u64>().unwrap() > 0,
            "some inputs decode: {r:?}"
        );
    }
}

#[test]
fn a_bad_fuzz_target_or_empty_corpus_is_refused_naming_it() {
    let o = robowire(&["fuzz", "--targets", "nope"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        text(&o).contains("`nope`: not a fuzz target"),
        "{}",
        text(&o)
    );
    let dir = TempDir::new("fuzz-empty");
    std::fs::create_dir_all(dir.join("key")).unwrap();
    let corpus = dir.path().display().to_string();
    let o = robowire(&[
        "fuzz",
        "--targets",
        "key",
        "--corpus",
        &corpus,
        "--inputs",
        "10",
    ]);
    assert_eq!(o.status.code(), Some(1));
    assert!(text(&o).contains("no seed inputs"), "{}", text(&o));
}

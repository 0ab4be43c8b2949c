//! The run report in a real browser (headless Chromium): every figure drawn, the numbers shown
//! those of `summary.json`, a screenshot kept; and the report's refusals of bad run folders.

use crate::util::*;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

/// The browser: `$ROBOWIRE_CHROMIUM`, else `chromium` or `chromium-browser` on the PATH. A
/// machine without one fails the test (install Debian's `chromium`), unless
/// `ROBOWIRE_SKIP_BROWSER=1` says to skip it on purpose.
fn chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("ROBOWIRE_CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    for dir in std::env::split_paths(&path) {
        for name in ["chromium", "chromium-browser", "google-chrome"] {
            let p = dir.join(name);
            if p.is_file() {
                return Some(p);
            }
        }
    }
    if std::env::var("ROBOWIRE_SKIP_BROWSER").as_deref() == Ok("1") {
        return None;
    }
    panic!(
        "no Chromium found: the report's browser test needs one (Debian: apt-get install \
         chromium), or ROBOWIRE_SKIP_BROWSER=1 to skip it on purpose"
    );
}

/// Runs the browser headless on `page` with `args` (as root it needs `--no-sandbox`).
fn browse(browser: &Path, profile: &Path, page: &Path, args: &[&str]) -> String {
    let url = format!("file://{}", page.canonicalize().unwrap().display());
    let o = Command::new(browser)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--hide-scrollbars",
            "--virtual-time-budget=10000",
        ])
        .arg(format!("--user-data-dir={}", profile.display()))
        .args(args)
        .arg(url)
        .output()
        .expect("the browser starts");
    assert!(o.status.success(), "{}", text(&o));
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// The value of attribute `name` of the first element that has it.
fn attribute<'a>(dom: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let start = dom.find(&key)? + key.len();
    Some(&dom[start..start + dom[start..].find('"')?])
}

/// The table cells `data-key="K">TEXT<` of run `run` in the DOM.
fn shown(dom: &str, run: usize) -> Vec<(String, String)> {
    let tag = format!("data-run=\"{run}\" data-key=\"");
    dom.match_indices(&tag)
        .map(|(i, _)| {
            let rest = &dom[i + tag.len()..];
            let key = &rest[..rest.find('"').unwrap()];
            let cell = &rest[rest.find('>').unwrap() + 1..];
            let value = &cell[..cell.find('<').unwrap()];
            (key.to_string(), value.replace("&amp;", "&"))
        })
        .collect()
}

/// The scalar leaves of `v`, keys joined by dots.
fn leaves(prefix: &str, v: &Value, out: &mut Vec<(String, Value)>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                leaves(&key, x, out);
            }
        }
        Value::Array(_) => {}
        x => out.push((prefix.to_string(), x.clone())),
    }
}

/// Every scalar of `summary` is in the table as the same number, string or empty mark.
fn the_table_shows_the_summary(dom: &str, run: usize, summary: &Value) {
    let table = shown(dom, run);
    let mut expected = Vec::new();
    leaves("", summary, &mut expected);
    assert!(expected.len() > 40, "a full summary");
    for (key, v) in expected {
        let (_, got) = table
            .iter()
            .find(|(k, _)| *k == key)
            .unwrap_or_else(|| panic!("`{key}` is not in the report's table"));
        match &v {
            Value::Null => assert_eq!(got, "—", "{key}"),
            Value::String(s) => assert_eq!(got, s, "{key}"),
            Value::Bool(b) => assert_eq!(got, &b.to_string(), "{key}"),
            Value::Number(n) => {
                let (want, have) = (n.as_f64().unwrap(), got.parse::<f64>().unwrap());
                assert!(
                    (want - have).abs() <= 1e-6 * want.abs().max(1.0),
                    "{key}: shown {got}, summary.json {n}"
                );
            }
            _ => unreachable!("leaves are scalars"),
        }
    }
}

/// Every figure of the page drew something, as the page's own check found after layout.
fn every_figure_rendered(dom: &str, html: &str) -> usize {
    let figures: usize = attribute(dom, "data-figures")
        .expect("the page's check ran")
        .parse()
        .unwrap();
    assert_eq!(figures, html.matches("<figure data-fig=").count());
    assert_eq!(
        attribute(dom, "data-figures-empty"),
        Some(""),
        "figures that drew nothing"
    );
    figures
}

/// Two runs side by side: the in-process twin beside the processes' run `run`, whose page
/// alone had `figures` figures.
fn two_runs_side_by_side(browser: &Path, dir: &TempDir, run: &Path, figures: usize) {
    let (o, twin) = run_in(
        dir,
        "twin",
        None,
        &["--agents", "4", "--max-ticks", "900", "--in-process"],
    );
    assert!(
        o.status.code() == Some(0) || o.status.code() == Some(3),
        "{}",
        text(&o)
    );
    let both = dir.join("both");
    let (r, t) = (run.display().to_string(), twin.display().to_string());
    let o = robowire(&["report", &r, &t, "--out", both.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let html = std::fs::read_to_string(both.join("index.html")).unwrap();
    let dom = browse(
        browser,
        &dir.join("profile"),
        &both.join("index.html"),
        &["--dump-dom"],
    );
    assert!(
        every_figure_rendered(&dom, &html) > 2 * figures,
        "both runs and the comparison"
    );
    the_table_shows_the_summary(&dom, 1, &summary(&twin));
}

#[test]
fn the_report_opens_in_a_browser_with_every_figure_and_the_summarys_numbers() {
    let Some(browser) = chromium() else {
        eprintln!("ROBOWIRE_SKIP_BROWSER=1: the browser test is skipped");
        return;
    };
    let dir = TempDir::new("report");
    let d = TestDomain::new("report");
    let (o, run) = run_in(
        &dir,
        "run",
        Some(&d),
        &["--agents", "4", "--max-ticks", "900"],
    );
    assert!(
        o.status.code() == Some(0) || o.status.code() == Some(3),
        "{}",
        text(&o)
    );
    let page = run.join("report/index.html");
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        stdout.contains(&format!("report      {}", page.display())),
        "`run` prints the report's path: {stdout}"
    );
    let html = std::fs::read_to_string(&page).unwrap();
    assert!(
        !html.contains("src=\"http") && !html.contains("href=\"http"),
        "nothing fetched"
    );
    assert!(
        !html.contains("<script src") && !html.contains("<link "),
        "self-contained"
    );
    let dom = browse(&browser, &dir.join("profile"), &page, &["--dump-dom"]);
    let figures = every_figure_rendered(&dom, &html);
    // Paths, heat map, the 4 believed maps, coverage, time use, links, pairs, timeline,
    // accuracy, loss.
    assert_eq!(
        figures, 13,
        "every figure of a run with sharing and learning"
    );
    assert!(
        html.contains("red cells contradict the floor (0 in the maps drawn)"),
        "every believed map agrees with the floor"
    );
    the_table_shows_the_summary(&dom, 0, &summary(&run));
    let shot = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join("report-screenshot.png");
    let _ = std::fs::remove_file(&shot);
    browse(
        &browser,
        &dir.join("profile"),
        &page,
        &[
            "--window-size=1100,6000",
            &format!("--screenshot={}", shot.display()),
        ],
    );
    let size = std::fs::metadata(&shot).map(|m| m.len()).unwrap_or(0);
    assert!(size > 50_000, "a screenshot of the page ({size} bytes)");
    eprintln!("screenshot kept at {}", shot.display());
    two_runs_side_by_side(&browser, &dir, &run, figures);
}

#[test]
fn the_report_refuses_a_folder_that_is_no_run_and_names_a_broken_line() {
    let dir = TempDir::new("report-bad");
    let o = robowire(&["report", dir.path().to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("summary.json: cannot read it"),
        "{}",
        text(&o)
    );
    let o = robowire(&["collect", dir.path().to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(
        text(&o).contains("scenario.toml: missing; the world writes it"),
        "{}",
        text(&o)
    );
    let (o, folder) = run_in(
        &dir,
        "run",
        None,
        &["--in-process", "--agents", "2", "--max-ticks", "30"],
    );
    assert_eq!(
        o.status.code(),
        Some(3),
        "30 ticks do not clean the floor: {}",
        text(&o)
    );
    let paths = folder.join("paths.csv");
    let mut csv = std::fs::read_to_string(&paths).unwrap();
    csv.push_str("31,0,seven,2\n");
    std::fs::write(&paths, csv).unwrap();
    let o = robowire(&["report", folder.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let lines = std::fs::read_to_string(&paths).unwrap().lines().count();
    assert!(
        text(&o).contains(&format!(
            "paths.csv:{lines}: column `x`: `seven` is not a number"
        )),
        "{}",
        text(&o)
    );
    // A run folder without the recorded files still gets a report, which says what is missing.
    for f in ["paths.csv", "links.csv", "offsets.csv"] {
        std::fs::remove_file(folder.join(f)).unwrap();
    }
    let o = robowire(&["report", folder.to_str().unwrap()]);
    assert!(o.status.success(), "{}", text(&o));
    let html = std::fs::read_to_string(folder.join("report/index.html")).unwrap();
    assert!(html.contains("paths.csv is missing") && html.contains("links.csv is missing"));
}

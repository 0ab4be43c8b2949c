//! One module per subcommand; each parses its flags and calls a library's `run`.

pub mod clean;
pub mod learn;
pub mod map;
pub mod nodes;
pub mod pool;
pub mod radio;
pub mod run;
pub mod sweep;

/// The median of run results where `None` means "not reached": those sort last, as infinity.
pub fn median_opt(mut v: Vec<Option<u64>>) -> Option<u64> {
    v.sort_by_key(|x| x.unwrap_or(u64::MAX));
    v[v.len() / 2]
}

/// The median (the upper one of an even count).
pub fn median_f64(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

//! Running many independent in-process runs on all cores, for `sweep` and `radio`.

use anyhow::Result;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

/// The worker count: `jobs`, or every core.
pub fn jobs(jobs: Option<usize>) -> usize {
    jobs.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    })
}

/// Parses `--jobs`: a worker count of at least 1.
pub fn parse_jobs(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(0) => Err("at least 1 worker".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(e.to_string()),
    }
}

/// `f(i, item)` of every item (`i` its index) on `jobs` threads, results in the items'
/// order; progress on stderr every 10 items, prefixed `label`. The first error stops the
/// workers and is returned.
pub fn map<T: Sync, R: Send>(
    items: &[T],
    jobs: usize,
    label: &str,
    f: impl Fn(usize, &T) -> Result<R> + Sync,
) -> Result<Vec<R>> {
    let total = items.len();
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<R>>> = Mutex::new((0..total).map(|_| None).collect());
    eprintln!("{label}: {total} runs on {jobs} threads");
    std::thread::scope(|scope| -> Result<()> {
        let handles: Vec<_> = (0..jobs)
            .map(|_| {
                scope.spawn(|| -> Result<()> {
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        if i >= total {
                            return Ok(());
                        }
                        let r = f(i, &items[i]).inspect_err(|_| {
                            next.store(total, Ordering::Relaxed);
                        })?;
                        results.lock().expect("no worker panics")[i] = Some(r);
                        let d = done.fetch_add(1, Ordering::Relaxed) + 1;
                        if d.is_multiple_of(10) || d == total {
                            eprintln!("{label}: {d}/{total}");
                        }
                    }
                })
            })
            .collect();
        for h in handles {
            h.join().expect("worker panicked")?;
        }
        Ok(())
    })?;
    Ok(results
        .into_inner()
        .expect("no worker panics")
        .into_iter()
        .map(|r| r.expect("every item ran"))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_worker_count_is_at_least_one() {
        assert_eq!(parse_jobs("3"), Ok(3));
        assert!(parse_jobs("0").unwrap_err().contains("at least 1"));
        assert!(parse_jobs("x").is_err());
    }

    #[test]
    fn results_keep_the_items_order_and_an_error_is_returned() {
        let items: Vec<u32> = (0..25).collect();
        assert_eq!(
            map(&items, 3, "test", |i, x| Ok((i as u32, x * 2))).unwrap(),
            items.iter().map(|x| (*x, x * 2)).collect::<Vec<_>>(),
            "each item with its index, in order"
        );
        let err = map(&items, 2, "test", |_, x| {
            if *x == 7 {
                anyhow::bail!("item 7 failed")
            }
            Ok(*x)
        })
        .unwrap_err();
        assert!(err.to_string().contains("item 7"));
    }
}

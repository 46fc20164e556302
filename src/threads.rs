//! Worker threads: the rayon pool every command and profiler runs its parallel work on.
//!
//! ```
//! let sum = raylit::threads::install(Some(2), || {
//!     assert_eq!(rayon::current_num_threads(), 2);
//!     (1..=4).sum::<u32>()
//! })
//! .unwrap();
//! assert_eq!(sum, 10);
//! ```

/// A new rayon pool of `threads` workers (`None`: one per core; `Some(0)` is taken as 1).
pub fn pool(threads: Option<usize>) -> Result<rayon::ThreadPool, rayon::ThreadPoolBuildError> {
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        builder = builder.num_threads(n.max(1));
    }
    builder.build()
}

/// Runs `f` on a new [`pool`] of `threads` workers and returns what it returns; an error when the
/// pool's threads could not be started.
pub fn install<T: Send>(threads: Option<usize>, f: impl FnOnce() -> T + Send) -> Result<T, rayon::ThreadPoolBuildError> {
    Ok(pool(threads)?.install(f))
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_pool_has_the_threads_asked_for() {
        assert_eq!(super::install(Some(3), rayon::current_num_threads).unwrap(), 3);
        assert_eq!(super::install(Some(0), rayon::current_num_threads).unwrap(), 1);
        assert!(super::install(None, rayon::current_num_threads).unwrap() >= 1);
    }
}

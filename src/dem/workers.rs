//! Keeping the thread pool's workers awake through a loop of steps.
//!
//! A step is half a dozen short parallel phases (drift, walls, pairs
//! between blocks, blocks, walls onto particles, kick). Between two of
//! them a worker that has run out of work sleeps after a few microseconds,
//! and waking a sleeping thread on a virtual machine costs 20–60 µs
//! (measured on the benchmark machine: two 10 µs tasks took 11 µs back to
//! back, 33 µs after a 20 µs serial gap and 60 µs after 1 ms, and 11–13 µs
//! after any gap with the other worker kept awake). A phase's threads
//! rarely finish together, so that happens at nearly every phase of a
//! 1–2 ms step. [`keep_awake`] runs a loop with every other worker of the pool
//! busy-waiting in [`rayon::yield_now`], which runs any job the loop's
//! phases post, so no phase waits for a wake-up.
//!
//! Only the schedule changes: which thread runs a job never changes a
//! value (the parallel phases split their work at fixed places,
//! `system/gather.rs`). The price is a busy core while the loop does
//! serial work, so it suits a dedicated run of one system (`fexdem bench`)
//! and not RVEs that run beside each other on the pool.

use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Run `work` with the other workers of the current rayon pool
/// busy-waiting for its parallel jobs (module doc). On one thread, or
/// outside a pool of several, it is `work()`.
pub fn keep_awake<R>(work: impl FnOnce() -> R) -> R {
    let others = rayon::current_num_threads().saturating_sub(1);
    if others == 0 || rayon::current_thread_index().is_none() {
        return work();
    }
    let done = AtomicBool::new(false);
    let started = AtomicUsize::new(0);
    rayon::in_place_scope(|scope| {
        for _ in 0..others {
            scope.spawn(|_| {
                started.fetch_add(1, Ordering::AcqRel);
                while !done.load(Ordering::Acquire) {
                    if rayon::yield_now() != Some(rayon::Yield::Executed) {
                        std::hint::spin_loop();
                    }
                }
            });
        }
        // Until the waiters have been taken by the other workers they sit
        // in this thread's queue, where a join of `work` waiting for a
        // stolen half could pick one up and spin on it forever (`done` is
        // only set below). So wait, without running jobs, until all started.
        while started.load(Ordering::Acquire) < others {
            std::hint::spin_loop();
        }
        // Set `done` even when `work` panics, so that the scope can end.
        struct Done<'a>(&'a AtomicBool);
        impl Drop for Done<'_> {
            fn drop(&mut self) {
                self.0.store(true, Ordering::Release);
            }
        }
        let _done = Done(&done);
        work()
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rayon::prelude::*;

    fn pool(threads: usize) -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a test pool")
    }

    #[test]
    fn parallel_work_inside_gives_the_plain_result() {
        for threads in [1, 2, 3] {
            let sum = pool(threads).install(|| {
                keep_awake(|| {
                    (0..200)
                        .map(|round| {
                            (0..10_000u64)
                                .into_par_iter()
                                .map(|k| k * round)
                                .sum::<u64>()
                        })
                        .sum::<u64>()
                })
            });
            // Σ_round round · Σ_k k = (199·200/2) (9999·10000/2)
            assert_eq!(sum, 19_900 * 49_995_000, "{threads} threads");
        }
    }

    #[test]
    fn a_panic_inside_reaches_the_caller() {
        let outcome = pool(2).install(|| {
            std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                keep_awake(|| panic!("inside"));
            }))
        });
        assert!(outcome.is_err());
    }

    #[test]
    fn outside_a_pool_it_just_runs() {
        assert_eq!(keep_awake(|| 7), 7);
    }
}

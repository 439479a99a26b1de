//! A fork-join over numbered blocks in which the calling thread takes part.
//!
//! `rayon::join` called from outside the pool (as from Python) queues the whole job and blocks
//! the caller, so a sub-millisecond kernel pays for waking a worker, then a second one, then the
//! caller again; on a small VM that costs as much as the kernel. Here the caller starts on the
//! blocks at once, and helper tasks, once a worker wakes, claim the remaining blocks from a
//! shared counter. The result never depends on which participant counted which block.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, PoisonError};

/// Runs `work(&mut acc, k)` for every block `k` in `0..blocks`, spread over the calling thread
/// and up to `rayon::current_num_threads() - 1` helpers; returns one accumulator per participant
/// that counted at least one block, each created by `init`.
pub(crate) fn fold_blocks<T, I, W>(blocks: usize, init: I, work: W) -> Vec<T>
where
    T: Send,
    I: Fn() -> T + Sync,
    W: Fn(&mut T, usize) + Sync,
{
    let next = AtomicUsize::new(0);
    let run = || {
        let mut k = next.fetch_add(1, Ordering::Relaxed);
        if k >= blocks {
            return None;
        }
        let mut acc = init();
        while k < blocks {
            work(&mut acc, k);
            k = next.fetch_add(1, Ordering::Relaxed);
        }
        Some(acc)
    };
    let helpers = rayon::current_num_threads().min(blocks).saturating_sub(1);
    if helpers == 0 {
        return run().into_iter().collect();
    }
    let done = Mutex::new(Vec::with_capacity(helpers + 1));
    let keep = |acc: Option<T>| {
        if let Some(acc) = acc {
            done.lock()
                .unwrap_or_else(PoisonError::into_inner)
                .push(acc);
        }
    };
    rayon::in_place_scope(|scope| {
        for _ in 0..helpers {
            scope.spawn(|_| keep(run()));
        }
        keep(run());
    });
    done.into_inner().unwrap_or_else(PoisonError::into_inner)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_block_is_counted_once() {
        for blocks in [0, 1, 2, 7, 100] {
            let parts = fold_blocks(blocks, Vec::new, |seen: &mut Vec<usize>, k| seen.push(k));
            let mut all: Vec<usize> = parts.into_iter().flatten().collect();
            all.sort_unstable();
            assert_eq!(all, (0..blocks).collect::<Vec<_>>());
        }
    }
}

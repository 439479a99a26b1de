//! Long batched kernels run in chunks, each without the GIL, with a check for Python signals
//! (Ctrl-C) between chunks, so that a large batch can be interrupted.

use std::ops::Range;

use pyo3::prelude::*;

/// Items per chunk when each item costs about `cost` units of work and a chunk should cost
/// about `budget` (at least one item).
pub fn chunk_len(cost: usize, budget: usize) -> usize {
    (budget / cost.max(1)).max(1)
}

/// Runs `work` on consecutive ranges of `0..n` of at most `chunk` items (at least once, on an
/// empty range when `n` is 0), each without the GIL, checks for signals after each, and
/// concatenates the results. A signal's exception (`KeyboardInterrupt`) ends the run.
pub fn in_chunks<T: Send>(
    py: Python<'_>,
    n: usize,
    chunk: usize,
    mut work: impl FnMut(Range<usize>) -> PyResult<Vec<T>> + Send,
) -> PyResult<Vec<T>> {
    let mut out = Vec::with_capacity(n);
    let mut start: usize = 0;
    loop {
        let end = n.min(start.saturating_add(chunk.max(1)));
        out.extend(py.detach(|| work(start..end))?);
        py.check_signals()?;
        if end >= n {
            return Ok(out);
        }
        start = end;
    }
}

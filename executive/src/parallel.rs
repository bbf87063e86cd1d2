//! In-process flights on every core: a search's flights (margins, the cost by cause, the worst
//! timing) are independent of each other, so they are flown side by side. Each thread takes the
//! next item not yet taken, so one whose flights end early (a failsafe trip stops one) does not
//! idle while another has a queue.

use std::sync::atomic::{AtomicUsize, Ordering};

/// The cores this machine offers (at least 1).
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, std::num::NonZero::get)
}

/// `f` of each of `items`, on up to `threads` threads; the results in the items' order.
pub fn map<T: Sync, R: Send>(items: &[T], threads: usize, f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let work = || {
        let mut done = Vec::new();
        loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            let Some(item) = items.get(i) else { return done };
            done.push((i, f(item)));
        }
    };
    let mut out: Vec<Option<R>> = std::iter::repeat_with(|| None).take(items.len()).collect();
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads.clamp(1, items.len().max(1))).map(|_| scope.spawn(work)).collect();
        for (i, r) in handles.into_iter().flat_map(|h| h.join().expect("a flight panicked")) {
            out[i] = Some(r);
        }
    });
    out.into_iter().map(|r| r.expect("every item was taken")).collect()
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_item_is_mapped_once_in_order_whatever_the_threads() {
        let items: Vec<u64> = (0..37).collect();
        for threads in [1, 2, 5, 64] {
            assert_eq!(super::map(&items, threads, |x| x * x), items.iter().map(|x| x * x).collect::<Vec<_>>(), "{threads} threads");
        }
        assert!(super::map(&[] as &[u8], 4, |x| *x).is_empty());
    }
}

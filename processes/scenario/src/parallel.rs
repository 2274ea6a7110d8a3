//! Independent runs of a study in parallel: an order-keeping map over a list on all cores.
//! Each scenario run is deterministic and shares nothing, so the result is the serial one.

/// Threads to use: the machine's available parallelism (1 if unknown).
pub fn workers() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// `f` applied to every item on `workers` threads (at least one), results in the items' order.
pub fn map<T: Sync, R: Send>(items: &[T], workers: usize, f: impl Fn(&T) -> R + Sync) -> Vec<R> {
    let next = std::sync::atomic::AtomicUsize::new(0);
    let slots: Vec<std::sync::Mutex<Option<R>>> =
        items.iter().map(|_| std::sync::Mutex::new(None)).collect();
    std::thread::scope(|s| {
        for _ in 0..workers.clamp(1, items.len().max(1)) {
            s.spawn(|| {
                loop {
                    let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(item) = items.get(k) else { return };
                    let r = f(item);
                    *slots[k].lock().unwrap_or_else(|e| e.into_inner()) = Some(r);
                }
            });
        }
    });
    slots
        .into_iter()
        .map(|m| {
            m.into_inner()
                .unwrap_or_else(|e| e.into_inner())
                .expect("every item is mapped before the scope ends")
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Order kept and every item mapped once, for more, fewer and as many workers as items.
    #[test]
    fn keeps_order_for_any_worker_count() {
        let items: Vec<u64> = (0..37).collect();
        let want: Vec<u64> = items.iter().map(|x| x * x + 1).collect();
        for w in [0, 1, 2, 5, 37, 100] {
            assert_eq!(map(&items, w, |x| x * x + 1), want, "{w} workers");
        }
        assert!(map(&Vec::<u64>::new(), 4, |x| *x).is_empty());
    }
}

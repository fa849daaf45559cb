//! Work shared out over threads: the collector's simulations and the importer's file copies.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Runs `work(state, item)` for every item of `items`, on one thread per element of `states`
/// (each thread owning its state: a backend, say), items taken in order as threads free up.
/// `done()` is called after each item that succeeds. The first error stops every thread after
/// its current item and is returned.
pub fn for_each_parallel<S, T, E, W>(
    states: Vec<S>,
    items: &[T],
    work: W,
    done: &(dyn Fn() + Sync),
) -> Result<(), E>
where
    S: Send,
    T: Sync,
    E: Send,
    W: Fn(&mut S, &T) -> Result<(), E> + Sync,
{
    let next = AtomicUsize::new(0);
    let stop = AtomicBool::new(false);
    let first_error: Mutex<Option<E>> = Mutex::new(None);
    std::thread::scope(|scope| {
        for mut state in states {
            let (next, stop, first_error, work) = (&next, &stop, &first_error, &work);
            scope.spawn(move || {
                while !stop.load(Ordering::Relaxed) {
                    let Some(item) = items.get(next.fetch_add(1, Ordering::Relaxed)) else {
                        break;
                    };
                    match work(&mut state, item) {
                        Ok(()) => done(),
                        Err(e) => {
                            stop.store(true, Ordering::Relaxed);
                            first_error
                                .lock()
                                .expect("no worker panics holding it")
                                .get_or_insert(e);
                        }
                    }
                }
            });
        }
    });
    match first_error.into_inner().expect("workers are done") {
        Some(e) => Err(e),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_item_runs_once_and_an_error_stops_the_rest() {
        let seen = Mutex::new(Vec::new());
        let count = AtomicUsize::new(0);
        let items: Vec<usize> = (0..100).collect();
        for_each_parallel(
            vec![(), (), ()],
            &items,
            |_, &i| {
                seen.lock().unwrap().push(i);
                Ok::<_, String>(())
            },
            &|| {
                count.fetch_add(1, Ordering::Relaxed);
            },
        )
        .unwrap();
        let mut seen = seen.into_inner().unwrap();
        seen.sort_unstable();
        assert_eq!(seen, items);
        assert_eq!(count.load(Ordering::Relaxed), 100);

        let ran = AtomicUsize::new(0);
        let e = for_each_parallel(
            vec![()],
            &items,
            |_, &i| {
                ran.fetch_add(1, Ordering::Relaxed);
                if i == 10 {
                    Err(format!("item {i}"))
                } else {
                    Ok(())
                }
            },
            &|| {},
        )
        .unwrap_err();
        assert_eq!(e, "item 10");
        assert_eq!(ran.load(Ordering::Relaxed), 11);
    }
}

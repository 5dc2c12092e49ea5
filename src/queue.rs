//! The one bounded-queue policy of the daemon: a producer that must never
//! wait (a live source, a sink's feed) drops the oldest waiting item to make
//! room; a producer that may wait (a replay at full speed) waits and loses
//! nothing. Used by the capture stage and by every sink's queue.

use crossbeam_channel::{Receiver, Sender, TrySendError};

/// Sends `item` on `tx`; when the queue is full, `drop_oldest` takes the
/// oldest item off it through `drain` (the receiving end of the same
/// channel) until there is room, otherwise the send waits. Returns how many
/// items were dropped, or `None` when the receiver has gone away.
pub fn push<T>(tx: &Sender<T>, drain: &Receiver<T>, mut item: T, drop_oldest: bool) -> Option<u64> {
    if !drop_oldest {
        return tx.send(item).ok().map(|_| 0);
    }
    let mut dropped = 0;
    loop {
        match tx.try_send(item) {
            Ok(()) => return Some(dropped),
            Err(TrySendError::Full(back)) => {
                item = back;
                if drain.try_recv().is_ok() {
                    dropped += 1;
                }
            }
            Err(TrySendError::Disconnected(_)) => return None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crossbeam_channel::bounded;

    #[test]
    fn full_queue_drops_oldest_and_keeps_order() {
        let (tx, rx) = bounded(2);
        for i in 0..5 {
            let d = push(&tx, &rx, i, true).unwrap();
            assert_eq!(d, if i < 2 { 0 } else { 1 }, "item {i}");
        }
        assert_eq!(rx.try_iter().collect::<Vec<_>>(), vec![3, 4]);
    }

    #[test]
    fn gone_receiver_is_reported() {
        let (tx, rx) = bounded(1);
        drop(rx.clone());
        let keep = rx;
        push(&tx, &keep, 1, true).unwrap();
        drop(keep);
        assert_eq!(push(&tx, &bounded::<i32>(1).1, 2, false), None);
    }
}

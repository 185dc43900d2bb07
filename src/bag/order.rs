//! Putting messages into log-time order with a bounded reorder window, so a
//! bag of any length streams in constant memory. Messages that arrive later
//! than the window can hold are still yielded (counted as late), not dropped.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use super::{BagError, RawMessage};

/// Bytes counted per message on top of its data, so empty messages fill the window too.
const PER_MESSAGE_BYTES: usize = 64;

struct Entry {
    log_time_ns: u64,
    arrival: u64,
    message: RawMessage,
}

impl PartialEq for Entry {
    fn eq(&self, other: &Self) -> bool {
        self.key() == other.key()
    }
}
impl Eq for Entry {}
impl PartialOrd for Entry {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Entry {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.key().cmp(&other.key())
    }
}
impl Entry {
    fn key(&self) -> (u64, u64) {
        (self.log_time_ns, self.arrival)
    }
}

/// Reorders `inner` by log time (ties keep arrival order). Errors pass through at once.
pub struct LogTimeOrder<I> {
    inner: I,
    heap: BinaryHeap<Reverse<Entry>>,
    buffered_bytes: usize,
    window_bytes: usize,
    arrivals: u64,
    inner_done: bool,
    last_emitted_ns: Option<u64>,
    late: u64,
}

impl<I: Iterator<Item = Result<RawMessage, BagError>>> LogTimeOrder<I> {
    pub fn new(inner: I, window_bytes: usize) -> Self {
        LogTimeOrder {
            inner,
            heap: BinaryHeap::new(),
            buffered_bytes: 0,
            window_bytes,
            arrivals: 0,
            inner_done: false,
            last_emitted_ns: None,
            late: 0,
        }
    }

    /// Messages yielded after a message with a later log time (the window was too small).
    pub fn late_messages(&self) -> u64 {
        self.late
    }
}

impl<I: Iterator<Item = Result<RawMessage, BagError>>> Iterator for LogTimeOrder<I> {
    type Item = Result<RawMessage, BagError>;

    fn next(&mut self) -> Option<Self::Item> {
        while !self.inner_done && self.buffered_bytes <= self.window_bytes {
            match self.inner.next() {
                Some(Ok(message)) => {
                    self.buffered_bytes += message.data.len() + PER_MESSAGE_BYTES;
                    self.arrivals += 1;
                    let entry = Entry { log_time_ns: message.log_time_ns, arrival: self.arrivals, message };
                    self.heap.push(Reverse(entry));
                }
                Some(Err(e)) => return Some(Err(e)),
                None => self.inner_done = true,
            }
        }
        let Reverse(entry) = self.heap.pop()?;
        self.buffered_bytes -= entry.message.data.len() + PER_MESSAGE_BYTES;
        if self.last_emitted_ns.is_some_and(|last| entry.log_time_ns < last) {
            self.late += 1;
        } else {
            self.last_emitted_ns = Some(entry.log_time_ns);
        }
        Some(Ok(entry.message))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn msg(t: u64) -> Result<RawMessage, BagError> {
        Ok(RawMessage {
            topic: "/t".into(),
            type_name: "x".into(),
            encoding: "cdr".into(),
            log_time_ns: t,
            data: vec![0; 10],
        })
    }

    fn times(it: impl Iterator<Item = Result<RawMessage, BagError>>) -> Vec<u64> {
        it.map(|m| m.unwrap().log_time_ns).collect()
    }

    #[test]
    fn sorts_within_the_window_and_counts_what_it_cannot() {
        let input = [5, 1, 4, 2, 3, 9, 7];
        let mut wide = LogTimeOrder::new(input.iter().map(|&t| msg(t)), 1 << 20);
        assert_eq!(times(&mut wide), [1, 2, 3, 4, 5, 7, 9]);
        assert_eq!(wide.late_messages(), 0);
        let mut none = LogTimeOrder::new(input.iter().map(|&t| msg(t)), 0);
        assert_eq!(times(&mut none), input);
        assert_eq!(none.late_messages(), 5);
    }
}

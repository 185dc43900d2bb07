//! The node's clock, as ROS 2 nodes keep it: the system clock, or with
//! `use_sim_time` the latest time received on `/clock` (zero until the first
//! one, as rcl's ROS time source). Results, /diagnostics and header-less
//! audio chunks are stamped from it, so a bag replayed with `bag play
//! --clock` gives results in bag time. No DDS here: the node feeds it each
//! `/clock` message.

use std::sync::atomic::{AtomicI64, Ordering};

use crate::wire::Time;

#[derive(Debug, Default)]
pub struct NodeClock {
    /// Nanoseconds of the latest `/clock` message (0: none yet).
    sim_ns: AtomicI64,
}

impl NodeClock {
    /// A `/clock` message. Time may jump backwards (a looped bag), as rcl allows.
    pub fn on_clock(&self, t: Time) {
        self.sim_ns.store(t.as_nanos(), Ordering::Relaxed);
    }

    /// The node's time now: simulated time when `use_sim_time`, else the system clock.
    pub fn now(&self, use_sim_time: bool) -> Time {
        if use_sim_time {
            Time::from_nanos(self.sim_ns.load(Ordering::Relaxed))
        } else {
            system_now()
        }
    }
}

/// The system clock as a ROS stamp.
pub fn system_now() -> Time {
    let d = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap_or_default();
    Time::from_nanos(d.as_nanos() as i64)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sim_time_is_zero_until_the_first_clock_then_follows_it() {
        let c = NodeClock::default();
        assert_eq!(c.now(true).as_nanos(), 0);
        c.on_clock(Time::from_nanos(1_000_000_000_000));
        assert_eq!(c.now(true).as_nanos(), 1_000_000_000_000);
        // a looped bag goes back in time
        c.on_clock(Time::from_nanos(5));
        assert_eq!(c.now(true).as_nanos(), 5);
        // without use_sim_time: the system clock (after 2026-01-01)
        assert!(c.now(false).as_nanos() > 1_767_225_600_000_000_000);
    }
}

//! The host's monotonic clock, for timing controller steps (and pacing in real time).

use std::time::{Duration, Instant};

/// Seconds since the clock was made, from [`Instant`]; `wait_until` sleeps.
#[derive(Clone, Copy, Debug)]
pub struct MonotonicClock {
    origin: Instant,
}

impl MonotonicClock {
    /// A clock reading 0 now.
    pub fn new() -> Self {
        Self { origin: Instant::now() }
    }
}

impl Default for MonotonicClock {
    fn default() -> Self {
        Self::new()
    }
}

impl kfc_core::Clock for MonotonicClock {
    fn now_s(&self) -> f64 {
        self.origin.elapsed().as_secs_f64()
    }

    fn wait_until(&mut self, deadline_s: f64) {
        let now = self.now_s();
        if deadline_s > now {
            std::thread::sleep(Duration::from_secs_f64(deadline_s - now));
        }
    }
}

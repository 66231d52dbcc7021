//! The loop's time: `CLOCK_MONOTONIC`, absolute deadlines, deadline-miss counting.

use rustix::thread::clock_nanosleep_absolute;
use rustix::time::{ClockId, Timespec, clock_gettime};

/// `CLOCK_MONOTONIC` now, ns. The same clock stamps the wire messages of both processes.
pub fn monotonic_ns() -> u64 {
    let ts = clock_gettime(ClockId::Monotonic);
    (ts.tv_sec as u64).saturating_mul(1_000_000_000).saturating_add(ts.tv_nsec as u64)
}

/// CPU time of this process (all threads, user + system), ns: `CLOCK_PROCESS_CPUTIME_ID`, the
/// same accounting as `getrusage` and `/proc/self/stat`, at ns resolution.
pub fn process_cpu_ns() -> u64 {
    let ts = clock_gettime(ClockId::ProcessCPUTime);
    (ts.tv_sec as u64).saturating_mul(1_000_000_000).saturating_add(ts.tv_nsec as u64)
}

/// Sleep until the absolute `CLOCK_MONOTONIC` time `deadline_ns` (`clock_nanosleep` with
/// `TIMER_ABSTIME`: no drift). Returns early when a signal arrives.
pub fn sleep_until_ns(deadline_ns: u64) {
    let ts = Timespec { tv_sec: (deadline_ns / 1_000_000_000) as _, tv_nsec: (deadline_ns % 1_000_000_000) as _ };
    // EINTR: a signal (SIGINT/SIGTERM); the caller looks at its flags and calls again.
    let _ = clock_nanosleep_absolute(ClockId::Monotonic, &ts);
}

/// Paces a loop at a fixed period on absolute deadlines `start + k · period` and counts the
/// ticks that overran.
#[derive(Clone, Copy, Debug)]
pub struct Pacer {
    period_ns: u64,
    start_ns: u64,
    next: u64,
    misses: u64,
}

/// One wake-up of a [`Pacer`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Wake {
    /// Index of the deadline (periods since the start).
    pub index: u64,
    /// The deadline, ns.
    pub deadline_ns: u64,
    /// How late the wake-up was, ns.
    pub late_ns: u64,
}

impl Pacer {
    /// A pacer whose first deadline is now.
    pub fn new(period_ns: u64) -> Self {
        Self { period_ns: period_ns.max(1), start_ns: monotonic_ns(), next: 0, misses: 0 }
    }

    /// The period, ns.
    pub fn period_ns(&self) -> u64 {
        self.period_ns
    }

    /// Deadline misses so far: ticks still running when their successor's deadline passed.
    pub fn misses(&self) -> u64 {
        self.misses
    }

    /// Sleep until the next deadline (at once if it passed). `stop` is polled before and after
    /// each sleep (a signal ends the sleep early): returns `None` when it says to stop.
    pub fn wait(&mut self, mut stop: impl FnMut() -> bool) -> Option<Wake> {
        let deadline = self.start_ns + self.next * self.period_ns;
        loop {
            if stop() {
                return None;
            }
            if monotonic_ns() >= deadline {
                break;
            }
            sleep_until_ns(deadline);
        }
        let late_ns = monotonic_ns().saturating_sub(deadline);
        let wake = Wake { index: self.next, deadline_ns: deadline, late_ns };
        self.next += 1;
        Some(wake)
    }

    /// Call at the end of each tick. A tick that ends after the next deadline is a deadline
    /// miss; the deadlines it overran are skipped (the loop never runs ticks back to back to
    /// catch up), so the tick index stays `(deadline − start) / period`.
    pub fn end_tick(&mut self) {
        let now = monotonic_ns();
        let next_deadline = self.start_ns + self.next * self.period_ns;
        if now > next_deadline {
            self.misses += 1;
            self.next += (now - next_deadline) / self.period_ns + 1;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pacer_keeps_absolute_deadlines_and_counts_an_overrun() {
        let mut p = Pacer::new(2_000_000);
        let a = p.wait(|| false).unwrap();
        p.end_tick();
        let b = p.wait(|| false).unwrap();
        assert_eq!(b.deadline_ns - a.deadline_ns, 2_000_000);
        std::thread::sleep(std::time::Duration::from_millis(7));
        p.end_tick();
        assert!(p.misses() >= 1);
        let c = p.wait(|| false).unwrap();
        assert_eq!((c.deadline_ns - a.deadline_ns) % 2_000_000, 0);
        assert!(p.wait(|| true).is_none());
    }
}

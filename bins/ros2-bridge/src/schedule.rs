//! When the bridge looks for the loop's next command: iceoryx2 does not signal a command, so the
//! bridge predicts when it is sent and wakes then.
//!
//! The loop ticks on absolute deadlines one control period apart and sends each command a
//! little after its tick: its wake-up lateness plus its step, a delay `d` of some tens of
//! microseconds that varies from tick to tick. A command carries its send time (`stamp_ns`, the
//! loop's `CLOCK_MONOTONIC`, the bridge's clock too: iceoryx2 is shared memory on one machine),
//! so the bridge recovers the tick grid from the earliest send times (a send earlier than the
//! grid predicts moves it back at once, a later one by at most [`GRID_CREEP_NS`];
//! [`PHASE_JUMP_COMMANDS`] sends in a row more than [`PHASE_JUMP_NS`] late move it to a
//! restarted loop's new phase) and tracks the 90th percentile of `d` (a stochastic quantile
//! estimate, [`QUANTILE_STEP_NS`] a step). Its first look for the next command is at the next
//! tick plus that percentile: nine commands in ten are there at the first wake-up, the others at
//! the following looks, every `[ros2] poll_period_s`.
//!
//! Before (stop 30) the looks started 0.5 ms before the earliest time a command had been seen,
//! every 0.25 ms: about four wake-ups per command, 524 a second for the bridge's thread with the
//! odometry at 100 Hz, where each costs about 25 µs of CPU on this machine (`perf`), and a
//! median command wait of 0.21 ms.

/// The most the tick grid moves later per command, ns: enough for a loop whose period is a
/// little longer than the bridge reckons (rounding of `1 / rate_hz`); an earlier send moves the
/// grid back at once.
pub const GRID_CREEP_NS: u64 = 1_000;
/// A send this much later than the grid's tick is not a late wake-up but a loop that restarted at
/// another phase, once [`PHASE_JUMP_COMMANDS`] come in a row, ns.
pub const PHASE_JUMP_NS: u64 = 1_000_000;
/// Commands in a row beyond [`PHASE_JUMP_NS`] that move the grid to the loop's new phase.
pub const PHASE_JUMP_COMMANDS: u8 = 3;
/// The quantile of the send delay after the tick the first look waits for.
const QUANTILE: f64 = 0.9;
/// Step of the quantile estimate per command, ns: it moves up `0.9` steps on a command later than
/// the estimate and down `0.1` on one earlier (about 50 commands, half a second, to settle from 0
/// to a delay of 0.1 ms).
pub const QUANTILE_STEP_NS: f64 = 20_000.0;

/// The prediction of the loop's next command (module doc).
#[derive(Clone, Copy, Debug)]
pub struct CommandSchedule {
    period_ns: u64,
    /// The loop's last tick, ns (`None` before the first command and after the grid was lost).
    tick_ns: Option<u64>,
    /// The estimate of the send delay's 90th percentile after the tick, ns.
    delay_q_ns: f64,
    /// Commands in a row sent more than [`PHASE_JUMP_NS`] after their tick.
    late_run: u8,
}

impl CommandSchedule {
    /// For a loop that ticks every `period_ns`.
    pub fn new(period_ns: u64) -> Self {
        Self { period_ns: period_ns.max(1), tick_ns: None, delay_q_ns: 0.0, late_run: 0 }
    }

    /// Forget the grid (the loop stopped: the watchdog tripped); the next command starts it again.
    /// The delay estimate is kept: it is the loop's and the machine's, not the phase's.
    pub fn lose_grid(&mut self) {
        self.tick_ns = None;
    }

    /// A command sent at `sent_ns` (its `stamp_ns`) was received at `rx_ns`. A send time after
    /// the receipt or more than a period before it (a clock that is not this machine's) is taken
    /// as the receipt.
    pub fn command(&mut self, sent_ns: u64, rx_ns: u64) {
        let sent = if sent_ns <= rx_ns && rx_ns - sent_ns <= self.period_ns { sent_ns } else { rx_ns };
        let Some(tick) = self.tick_ns else {
            self.tick_ns = Some(sent);
            return;
        };
        // The tick this command belongs to: the grid's next one, or further on when commands
        // were missed (the grid's tick nearest the send time).
        let periods = ((sent.saturating_sub(tick) + self.period_ns / 2) / self.period_ns).max(1);
        let expected = tick + periods * self.period_ns;
        if sent < expected {
            // Earlier than the grid: the grid was late (or the loop restarted earlier in the
            // period); the tick is this send.
            self.tick_ns = Some(sent);
            self.late_run = 0;
            return;
        }
        let delay = sent - expected;
        if delay > PHASE_JUMP_NS {
            // One late wake-up of the loop keeps the grid; several in a row are a new phase.
            self.late_run += 1;
            let jump = self.late_run >= PHASE_JUMP_COMMANDS;
            self.tick_ns = Some(if jump { sent } else { expected });
            if jump {
                self.late_run = 0;
            }
            return;
        }
        self.late_run = 0;
        let up = if delay as f64 > self.delay_q_ns { QUANTILE } else { -(1.0 - QUANTILE) };
        let half_period = 0.5 * self.period_ns as f64;
        self.delay_q_ns = (self.delay_q_ns + up * QUANTILE_STEP_NS).clamp(0.0, half_period);
        self.tick_ns = Some(expected + delay.min(GRID_CREEP_NS));
    }

    /// When to look first for the command after the last one, ns (`None` before the first).
    pub fn next_look_ns(&self) -> Option<u64> {
        self.tick_ns.map(|t| t + self.period_ns + self.delay_q_ns as u64)
    }

    /// The estimate of the send delay's 90th percentile after the loop's tick, ns.
    pub fn delay_quantile_ns(&self) -> f64 {
        self.delay_q_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: u64 = 10_000_000;

    /// A deterministic sequence of send delays in [0, 100] µs, uniform.
    fn delays(n: usize) -> impl Iterator<Item = u64> {
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        (0..n).map(move |_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x % 100_001
        })
    }

    #[test]
    fn the_first_look_finds_nine_commands_in_ten() {
        let mut s = CommandSchedule::new(P);
        let t0 = 5 * P + 1234;
        let mut found = 0;
        let n = 2000;
        for (k, d) in delays(n).enumerate() {
            let sent = t0 + k as u64 * P + d;
            if k >= 200 && s.next_look_ns().is_some_and(|look| look >= sent) {
                found += 1;
            }
            s.command(sent, sent + 30_000);
        }
        let share = f64::from(found) / (n - 200) as f64;
        assert!((0.85..0.95).contains(&share), "found at the first look: {share}");
        // The 90th percentile of a uniform delay in [0, 100] µs, within a quantile step.
        assert!((s.delay_quantile_ns() - 90_000.0).abs() < 25_000.0, "{}", s.delay_quantile_ns());
        // The grid is the loop's tick (the earliest sends), not a late one.
        let look = s.next_look_ns().unwrap();
        let next_tick = t0 + n as u64 * P;
        assert!(look >= next_tick && look <= next_tick + 120_000, "{look} vs tick {next_tick}");
    }

    #[test]
    fn a_restarted_loop_is_followed_at_its_new_phase() {
        let mut s = CommandSchedule::new(P);
        for k in 0..100 {
            s.command(k * P + 50_000, k * P + 60_000);
        }
        // Restarted 3.3 ms later in the period (and a missed tick between).
        let t1 = 101 * P + 3_300_000;
        for k in 0..50 {
            s.command(t1 + k * P + 50_000, t1 + k * P + 60_000);
        }
        let look = s.next_look_ns().unwrap();
        let next = t1 + 50 * P + 50_000;
        assert!(look >= next && look <= next + 100_000, "look {look}, next command {next}");
        // Restarted earlier in the period: followed at once.
        let t2 = 200 * P + 1_000_000;
        s.command(t2, t2 + 10_000);
        assert_eq!(s.next_look_ns().unwrap() - s.delay_quantile_ns() as u64, t2 + P);
    }

    #[test]
    fn missed_commands_and_foreign_stamps_keep_the_grid() {
        let mut s = CommandSchedule::new(P);
        s.command(P, P + 10_000);
        // Three commands lost, then one on the grid.
        s.command(5 * P + 20_000, 5 * P + 30_000);
        assert!(s.next_look_ns().unwrap() <= 6 * P + 20_000 + 20_000);
        // A stamp from another clock (after the receipt) counts as the receipt.
        let mut t = CommandSchedule::new(P);
        t.command(u64::MAX, 7 * P);
        assert_eq!(t.next_look_ns(), Some(8 * P));
        t.lose_grid();
        assert_eq!(t.next_look_ns(), None);
    }
}

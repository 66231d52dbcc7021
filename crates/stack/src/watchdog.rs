//! A bridge's watchdog: what it applies of the loop's commands, and when it brakes by itself
//! because they stopped. One implementation for every bridge (the simulated cars of kfc-sim,
//! `kfc-ros2-bridge`).

use kfc_core::{Command, DriveMode};

/// What the watchdog has to say on stderr, as data (the front end prints it).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum WatchNotice {
    /// No command for `silent_ns`, longer than the timeout: braking.
    Watchdog {
        /// Time since the last command, ns.
        silent_ns: u64,
    },
    /// A command after a watchdog episode: released.
    Released,
}

impl std::fmt::Display for WatchNotice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Watchdog { silent_ns } => {
                write!(f, "WATCHDOG: no command for {:.1} ms: braking", *silent_ns as f64 * 1e-6)
            }
            Self::Released => f.write_str("commands again: watchdog released"),
        }
    }
}

/// A bridge's command side: the newest command applied (anything but drive brakes, keeping its
/// steering), held before the first command, and braking by itself when commands stop for
/// longer than the timeout. The simulated cars (`kfc-bridge-sim`, `python -m kfc.bridge`) and
/// `kfc-ros2-bridge` all run it; the front end receives the commands and prints the notices.
#[derive(Clone, Debug)]
pub struct CommandWatch {
    /// What the car does now.
    pub applied: Command,
    /// A command has arrived since the start (until then the car is held).
    pub commanded: bool,
    /// When the last command arrived, ns of the caller's clock.
    pub last_rx_ns: Option<u64>,
    /// Braking by the watchdog now.
    pub tripped: bool,
    /// The watchdog's timeout, ns.
    pub timeout_ns: u64,
    /// Watchdog episodes so far.
    pub episodes: u64,
    /// Commands received so far.
    pub received: u64,
}

impl CommandWatch {
    /// Holding the car, with a watchdog of `timeout_ns`.
    pub fn new(timeout_ns: u64) -> Self {
        Self {
            applied: Command::brake(0.0),
            commanded: false,
            last_rx_ns: None,
            tripped: false,
            timeout_ns,
            episodes: 0,
            received: 0,
        }
    }

    /// Take the newest command, if one came, and run the watchdog at `now_ns`.
    pub fn poll(&mut self, command: Option<Command>, now_ns: u64) -> Option<WatchNotice> {
        let mut notice = None;
        if let Some(c) = command {
            self.applied = if c.mode == DriveMode::Drive { c } else { Command::brake(c.steer_rad) };
            self.last_rx_ns = Some(now_ns);
            self.commanded = true;
            self.received += 1;
            if self.tripped {
                self.tripped = false;
                notice = Some(WatchNotice::Released);
            }
        }
        let rx = self.last_rx_ns?;
        let silent_ns = now_ns.saturating_sub(rx);
        if silent_ns > self.timeout_ns && !self.tripped {
            self.tripped = true;
            self.episodes += 1;
            self.applied = Command::brake(self.applied.steer_rad);
            notice = Some(WatchNotice::Watchdog { silent_ns });
        }
        notice
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn drive(speed_mps: f64) -> Command {
        Command { speed_mps, steer_rad: 0.1, accel_mps2: 0.0, mode: DriveMode::Drive }
    }

    #[test]
    fn the_watchdog_brakes_after_the_timeout_and_releases_on_a_command() {
        let mut w = CommandWatch::new(100_000_000);
        assert_eq!(w.poll(None, 0), None);
        assert!(!w.commanded);
        assert_eq!(w.poll(Some(drive(2.0)), 1_000), None);
        assert_eq!(w.applied, drive(2.0));
        assert_eq!(w.poll(None, 100_001_000), None, "not longer than the timeout yet");
        assert_eq!(w.poll(None, 100_001_001), Some(WatchNotice::Watchdog { silent_ns: 100_000_001 }));
        assert_eq!((w.applied, w.tripped, w.episodes), (Command::brake(0.1), true, 1));
        assert_eq!(w.poll(None, 200_000_000), None, "one notice per episode");
        assert_eq!(w.poll(Some(drive(1.0)), 200_000_001), Some(WatchNotice::Released));
        assert_eq!(
            WatchNotice::Watchdog { silent_ns: 100_300_000 }.to_string(),
            "WATCHDOG: no command for 100.3 ms: braking"
        );
        let idle = Command { mode: DriveMode::Idle, ..drive(3.0) };
        w.poll(Some(idle), 200_000_002);
        assert_eq!(w.applied, Command::brake(0.1), "anything but drive brakes");
    }
}

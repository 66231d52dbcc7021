//! Seeded measurement noise and actuator delay.

use kfc_core::{Command, State};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Standard deviations of the zero-mean Gaussian noise added to each measured state.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NoiseSettings {
    /// Position noise, each axis, m.
    pub position_m: f64,
    /// Heading noise, rad.
    pub heading_rad: f64,
    /// Speed noise, m/s.
    pub speed_mps: f64,
}

impl NoiseSettings {
    /// No noise.
    pub const NONE: Self = Self { position_m: 0.0, heading_rad: 0.0, speed_mps: 0.0 };

    /// A motion-capture / particle-filter grade estimate: 5 mm, 0.005 rad, 0.02 m/s.
    pub const ESTIMATOR: Self = Self { position_m: 0.005, heading_rad: 0.005, speed_mps: 0.02 };
}

/// Adds seeded noise to states: the same seed gives the same sequence.
#[derive(Clone, Debug)]
pub struct Noise {
    settings: NoiseSettings,
    rng: ChaCha8Rng,
}

impl Noise {
    /// Noise with these deviations from `seed`.
    pub fn new(settings: NoiseSettings, seed: u64) -> Self {
        Self { settings, rng: ChaCha8Rng::seed_from_u64(seed) }
    }

    /// `state` plus one draw of noise (exactly the state when every deviation is 0).
    pub fn apply(&mut self, state: &State) -> State {
        let s = &self.settings;
        if s.position_m == 0.0 && s.heading_rad == 0.0 && s.speed_mps == 0.0 {
            return *state;
        }
        let rng = &mut self.rng;
        let mut draw = |sigma: f64| -> f64 {
            let z: f64 = StandardNormal.sample(rng);
            sigma * z
        };
        State {
            x_m: state.x_m + draw(s.position_m),
            y_m: state.y_m + draw(s.position_m),
            theta_rad: state.theta_rad + draw(s.heading_rad),
            v_mps: state.v_mps + draw(s.speed_mps),
        }
    }
}

/// A pure delay of whole control periods between a command being sent and taking effect.
#[derive(Clone, Debug)]
pub struct Delay {
    queue: std::collections::VecDeque<Command>,
    steps: usize,
}

impl Delay {
    /// A delay of `steps` control periods, initially holding `initial`.
    pub fn new(steps: usize, initial: Command) -> Self {
        let mut queue = std::collections::VecDeque::with_capacity(steps + 1);
        queue.extend(std::iter::repeat_n(initial, steps));
        Self { queue, steps }
    }

    /// Push the newest command; returns the one that takes effect now.
    pub fn push(&mut self, command: Command) -> Command {
        if self.steps == 0 {
            return command;
        }
        self.queue.push_back(command);
        self.queue.pop_front().unwrap_or(command)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_gives_the_same_noise() {
        let s = State { x_m: 1.0, y_m: 2.0, theta_rad: 0.3, v_mps: 4.0 };
        let mut a = Noise::new(NoiseSettings::ESTIMATOR, 7);
        let mut b = Noise::new(NoiseSettings::ESTIMATOR, 7);
        let mut c = Noise::new(NoiseSettings::ESTIMATOR, 8);
        let (xa, xb, xc) = (a.apply(&s), b.apply(&s), c.apply(&s));
        assert_eq!(xa, xb);
        assert_ne!(xa, xc);
        assert_eq!(Noise::new(NoiseSettings::NONE, 1).apply(&s), s);
    }

    #[test]
    fn delay_holds_commands_for_whole_steps() {
        let c = |v| Command { speed_mps: v, ..Command::default() };
        let mut d = Delay::new(2, c(0.0));
        assert_eq!(d.push(c(1.0)).speed_mps, 0.0);
        assert_eq!(d.push(c(2.0)).speed_mps, 0.0);
        assert_eq!(d.push(c(3.0)).speed_mps, 1.0);
        assert_eq!(Delay::new(0, c(0.0)).push(c(5.0)).speed_mps, 5.0);
    }
}

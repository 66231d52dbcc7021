//! Seeded measurement noise and actuator delay.
//!
//! The noise is white Gaussian noise on each measured state plus, optionally, a correlated
//! position bias: a first-order Gauss-Markov process (an AR(1) sequence sampled at the control
//! period `dt`), the slowly wandering offset of a particle filter's estimate,
//!
//! ```text
//! b_0 ~ N(0, σ_b²),   b_k = φ b_(k-1) + σ_b √(1 − φ²) w_k,   φ = exp(−dt / τ_b),   w_k ~ N(0, 1),
//! ```
//!
//! per axis, stationary from the first step (its standard deviation is σ_b at every step, its
//! autocorrelation at lag j is φ^j = exp(−j dt / τ_b)).

use kfc_core::{Command, State};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

pub use kfc_stack::NoiseSettings;

/// Adds seeded noise to states, one call per control period: the same seed gives the same
/// sequence.
///
/// Each call draws, in this order, the white noise of x, y, heading and speed and then, only when
/// σ_b > 0, the two bias innovations (x, y), all from one ChaCha8 stream: without a bias the
/// draws are exactly those of the noise before the bias existed.
#[derive(Clone, Debug)]
pub struct Noise {
    settings: NoiseSettings,
    rng: ChaCha8Rng,
    /// φ = exp(−dt / τ_b).
    phi: f64,
    /// The bias [x, y], m; `None` until the first call draws it from the stationary law.
    bias: Option<[f64; 2]>,
}

impl Noise {
    /// Noise with these deviations from `seed`, applied once every `period_s` seconds (the
    /// control period, which sets the bias's step-to-step correlation).
    pub fn new(settings: NoiseSettings, period_s: f64, seed: u64) -> Self {
        let phi =
            if settings.bias_time_constant_s > 0.0 { (-period_s / settings.bias_time_constant_s).exp() } else { 0.0 };
        Self { settings, rng: ChaCha8Rng::seed_from_u64(seed), phi, bias: None }
    }

    /// `state` plus one draw of noise (exactly the state when every deviation is 0).
    pub fn apply(&mut self, state: &State) -> State {
        let s = self.settings;
        if s.is_none() {
            return *state;
        }
        let mut measured = State {
            x_m: state.x_m + self.draw(s.position_m),
            y_m: state.y_m + self.draw(s.position_m),
            theta_rad: state.theta_rad + self.draw(s.heading_rad),
            v_mps: state.v_mps + self.draw(s.speed_mps),
        };
        if s.bias_position_m > 0.0 {
            let [bx, by] = self.next_bias();
            measured.x_m += bx;
            measured.y_m += by;
        }
        measured
    }

    /// `sigma` times one standard normal draw.
    fn draw(&mut self, sigma: f64) -> f64 {
        let z: f64 = StandardNormal.sample(&mut self.rng);
        sigma * z
    }

    /// The bias of this step: b_0 from the stationary law, then the AR(1) recursion.
    fn next_bias(&mut self) -> [f64; 2] {
        let sigma = self.settings.bias_position_m;
        let b = match self.bias {
            None => [self.draw(sigma), self.draw(sigma)],
            Some([bx, by]) => {
                let innovation = sigma * (1.0 - self.phi * self.phi).sqrt();
                [self.phi * bx + self.draw(innovation), self.phi * by + self.draw(innovation)]
            }
        };
        self.bias = Some(b);
        b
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
        let mut a = Noise::new(NoiseSettings::ESTIMATOR, DT, 7);
        let mut b = Noise::new(NoiseSettings::ESTIMATOR, DT, 7);
        let mut c = Noise::new(NoiseSettings::ESTIMATOR, DT, 8);
        let (xa, xb, xc) = (a.apply(&s), b.apply(&s), c.apply(&s));
        assert_eq!(xa, xb);
        assert_ne!(xa, xc);
        assert_eq!(Noise::new(NoiseSettings::NONE, DT, 1).apply(&s), s);
    }

    const DT: f64 = 0.01;

    /// The measured-minus-true states of `n` calls on a state at the origin.
    fn errors(settings: NoiseSettings, n: usize, seed: u64) -> Vec<State> {
        let zero = State { x_m: 0.0, y_m: 0.0, theta_rad: 0.0, v_mps: 0.0 };
        let mut noise = Noise::new(settings, DT, seed);
        (0..n).map(|_| noise.apply(&zero)).collect()
    }

    fn std(xs: &[f64]) -> f64 {
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / xs.len() as f64).sqrt()
    }

    /// Sample autocorrelation of `xs` at lag `j`.
    fn autocorrelation(xs: &[f64], j: usize) -> f64 {
        let mean = xs.iter().sum::<f64>() / xs.len() as f64;
        let var: f64 = xs.iter().map(|x| (x - mean).powi(2)).sum();
        let cov: f64 = xs.iter().zip(&xs[j..]).map(|(a, b)| (a - mean) * (b - mean)).sum();
        cov / var
    }

    #[test]
    fn default_estimator_noise_draws_exactly_as_before_the_bias_existed() {
        // The noise as it was: four standard normals per call from one ChaCha8 stream.
        let s = NoiseSettings::ESTIMATOR;
        let mut rng = ChaCha8Rng::seed_from_u64(42);
        let mut old = |sigma: f64| -> f64 {
            let z: f64 = StandardNormal.sample(&mut rng);
            sigma * z
        };
        for (k, e) in errors(s, 10_000, 42).iter().enumerate() {
            let expected = [old(s.position_m), old(s.position_m), old(s.heading_rad), old(s.speed_mps)];
            let got = [e.x_m, e.y_m, e.theta_rad, e.v_mps];
            assert_eq!(got.map(f64::to_bits), expected.map(f64::to_bits), "step {k}");
        }
    }

    #[test]
    fn realistic_noise_has_the_stated_standard_deviations() {
        let s = NoiseSettings::REALISTIC;
        let e = errors(s, 400_000, 3);
        let col = |f: fn(&State) -> f64| e.iter().map(f).collect::<Vec<_>>();
        // Position: white noise plus the independent bias.
        let position = s.position_m.hypot(s.bias_position_m);
        for (name, got, want) in [
            ("x", std(&col(|e| e.x_m)), position),
            ("y", std(&col(|e| e.y_m)), position),
            ("heading", std(&col(|e| e.theta_rad)), s.heading_rad),
            ("speed", std(&col(|e| e.v_mps)), s.speed_mps),
        ] {
            assert!((got / want - 1.0).abs() < 0.03, "{name}: std {got}, want {want}");
        }
    }

    #[test]
    fn position_bias_is_correlated_with_the_stated_time_constant() {
        let s = NoiseSettings { bias_position_m: 0.02, bias_time_constant_s: 0.5, ..NoiseSettings::NONE };
        let e = errors(s, 400_000, 5);
        for bias in [e.iter().map(|e| e.x_m).collect::<Vec<_>>(), e.iter().map(|e| e.y_m).collect()] {
            let sigma = std(&bias);
            assert!((sigma / 0.02 - 1.0).abs() < 0.05, "bias std {sigma}");
            let lag1 = autocorrelation(&bias, 1);
            assert!((lag1 - (-DT / 0.5f64).exp()).abs() < 0.002, "lag-1 autocorrelation {lag1}");
            // One time constant (50 steps) apart the correlation is 1/e.
            let lag50 = autocorrelation(&bias, 50);
            assert!((lag50 - (-1.0f64).exp()).abs() < 0.05, "lag-50 autocorrelation {lag50}");
        }
        assert!(e.iter().all(|e| e.theta_rad == 0.0 && e.v_mps == 0.0));
    }

    #[test]
    fn realistic_noise_is_reproducible_from_its_seed() {
        let (a, b) = (errors(NoiseSettings::REALISTIC, 500, 9), errors(NoiseSettings::REALISTIC, 500, 9));
        assert_eq!(a, b);
        assert_ne!(a, errors(NoiseSettings::REALISTIC, 500, 10));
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

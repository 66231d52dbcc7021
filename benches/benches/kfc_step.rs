//! Cost of one step of the flatness controllers, the faithful KFC and `kfc-path` (reference
//! samples included), on the states of a closed-loop lap, side by side in one run.

use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use kfc_bicycle::{FlatSample, Reference};
use kfc_core::{Controller, Kfc, Params, PathKfc, PathSettings, Settings};

/// A reference that counts the samples taken from it (most of a flatness step's cost).
struct Counted<R> {
    inner: R,
    samples: u64,
}

impl<R: Reference> Reference for Counted<R> {
    fn sample(&mut self, t_s: f64) -> FlatSample {
        self.samples += 1;
        self.inner.sample(t_s)
    }
}

/// Criterion's mean and the per-step distribution of `controller` over the lap, as `name`;
/// for a controller with work of its own every `period` steps from a reset (`kfc-path`'s speed
/// governor), the median of those steps and of the others apart.
fn bench_controller(c: &mut Criterion, name: &str, controller: &mut dyn Controller, period: Option<usize>) {
    let (traj, states) = kfc_benches::kfc_lap_states();
    let mut reference = traj.sampler();
    controller.reset(0.0, &states[0].1);
    let mut i = 0;
    c.bench_function(name, |b| {
        b.iter(|| {
            let (t, s) = states[i % states.len()];
            i += 1;
            black_box(controller.step(black_box(t), black_box(&s), &mut reference))
        })
    });
    // Per-step distribution over the lap, timed one by one as the runner does, and the
    // reference samples each step takes.
    let mut ns: Vec<f64> = Vec::with_capacity(states.len() * 20);
    let (mut periodic, mut others) = (Vec::new(), Vec::new());
    let mut counted = Counted { inner: traj.sampler(), samples: 0 };
    for _ in 0..20 {
        controller.reset(0.0, &states[0].1);
        for (k, (t, s)) in states.iter().enumerate() {
            let start = Instant::now();
            black_box(controller.step(*t, s, &mut counted).ok());
            let step = start.elapsed().as_nanos() as f64;
            ns.push(step);
            if period.is_some_and(|p| k % p == 0) { &mut periodic } else { &mut others }.push(step);
        }
    }
    println!("{name}: {:.2} reference samples per step", counted.samples as f64 / ns.len() as f64);
    println!("{name}: mean {:.0} ns per step timed one by one", ns.iter().sum::<f64>() / ns.len() as f64);
    // The nearest-rank quantile of kfc-sim's metrics, as every p99 of this project.
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        kfc_stack::metrics::quantile_sorted(v, 0.5)
    };
    if let Some(p) = period {
        println!(
            "{name}: median {:.0} ns on the steps that run the periodic work (every {p}th), {:.0} ns on the others",
            median(&mut periodic),
            median(&mut others)
        );
    }
    ns.sort_by(f64::total_cmp);
    let q = |p: f64| kfc_stack::metrics::quantile_sorted(&ns, p);
    kfc_benches::report_budget(&format!("{name} median"), q(0.5));
    kfc_benches::report_budget(&format!("{name} p99 (nearest rank)"), q(0.99));
}

fn kfc_step(c: &mut Criterion) {
    let mut kfc = Kfc::new(Params::default(), Settings::default()).expect("settings");
    bench_controller(c, "kfc_step", &mut kfc, None);
    let mut path = PathKfc::new(Params::default(), PathSettings::default()).expect("settings");
    bench_controller(c, "kfc_path_step", &mut path, Some(usize::from(kfc_core::GOVERNOR_PERIOD)));
}

criterion_group!(benches, kfc_step);
criterion_main!(benches);

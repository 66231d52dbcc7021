//! What the state monitor adds to the control tick: the KFC stepped directly, and the shared
//! `kfc_core::tick` (monitor, step, command) on the same states of a closed-loop lap, side by
//! side in one run; and `StateMonitor::judge` alone.

use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use kfc_core::{
    Command, Controller, Kfc, Measurement, Params, Plant, Settings, StateMonitor, TickSettings, TransportError, tick,
};

/// The recorded lap as a transport: each read hands the next state, stamped now.
struct Replay {
    states: Vec<(f64, kfc_core::State)>,
    i: usize,
}

impl Plant for Replay {
    fn read_state(&mut self) -> Result<Measurement, TransportError> {
        let (t, state) = self.states[self.i % self.states.len()];
        Ok(Measurement { state, stamp_s: t, seq: self.i as u64 })
    }
    fn write_command(&mut self, command: &Command) -> Result<(), TransportError> {
        black_box(command);
        Ok(())
    }
}

fn monitor() -> StateMonitor {
    TickSettings::default().monitor_for(&Params::default(), 0.01).expect("monitor")
}

/// Median of `f` over every state of the lap, 20 times, timed one by one, ns.
fn median_ns(states: usize, mut f: impl FnMut(usize)) -> f64 {
    let mut ns: Vec<f64> = Vec::with_capacity(states * 20);
    for _ in 0..20 {
        for i in 0..states {
            let start = Instant::now();
            f(i);
            ns.push(start.elapsed().as_nanos() as f64);
        }
    }
    ns.sort_by(f64::total_cmp);
    kfc_stack::metrics::quantile_sorted(&ns, 0.5)
}

fn state_monitor(c: &mut Criterion) {
    let (traj, states) = kfc_benches::kfc_lap_states();
    let n = states.len();
    let mut reference = traj.sampler();
    let mut kfc = Kfc::new(Params::default(), Settings::default()).expect("settings");
    kfc.reset(0.0, &states[0].1);
    let mut link = Replay { states: states.clone(), i: 0 };
    let mut m = monitor();
    let mut k = 0usize;
    c.bench_function("monitor_judge", |b| {
        b.iter(|| {
            // Each lap starts a new monitor run (the replay jumps back to the start line).
            if k.is_multiple_of(n) {
                m = monitor();
            }
            link.i = k;
            let t = states[k % n].0;
            k += 1;
            black_box(m.judge(link.read_state(), t))
        })
    });
    c.bench_function("kfc_step_direct", |b| {
        let mut i = 0;
        b.iter(|| {
            let (t, s) = states[i % n];
            i += 1;
            black_box(kfc.step(black_box(t), black_box(&s), &mut reference))
        })
    });
    c.bench_function("kfc_tick_with_monitor", |b| {
        let mut i = 0usize;
        let mut m = monitor();
        b.iter(|| {
            if i.is_multiple_of(n) {
                m = monitor();
            }
            link.i = i;
            let t = states[i % n].0;
            i += 1;
            black_box(tick(&mut kfc, &mut link, &mut reference, &mut m, t, t, 0.0))
        })
    });

    // Per-call medians, timed one by one over the lap, side by side.
    let mut m = monitor();
    let judge = median_ns(n, |i| {
        if i == 0 {
            m = monitor();
        }
        link.i = i;
        black_box(m.judge(link.read_state(), states[i].0));
    });
    let direct = median_ns(n, |i| {
        let (t, s) = states[i];
        black_box(kfc.step(t, &s, &mut reference).ok());
    });
    let mut m = monitor();
    let ticked = median_ns(n, |i| {
        if i == 0 {
            m = monitor();
        }
        link.i = i;
        let t = states[i].0;
        black_box(tick(&mut kfc, &mut link, &mut reference, &mut m, t, t, 0.0));
    });
    kfc_benches::report_budget("monitor_judge median", judge);
    kfc_benches::report_budget("kfc step direct median", direct);
    kfc_benches::report_budget("kfc tick (monitor + step + command) median", ticked);
    println!("tick - direct step: {:.1} ns median (target < 200 ns)", ticked - direct);
}

criterion_group!(benches, state_monitor);
criterion_main!(benches);

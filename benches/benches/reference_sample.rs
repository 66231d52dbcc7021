//! Cost of one reference sample, sequential (cursor) and random (binary search).

use std::hint::black_box;
use std::time::Instant;

use criterion::{Criterion, criterion_group, criterion_main};
use kfc_trajectory::{FeasibleSettings, FrictionLimit, Track, Trajectory};

fn reference_sample(c: &mut Criterion) {
    let track = Track::resolve("Monza", Some(&kfc_benches::tracks_dir())).expect("Monza track (set KFC_TRACKS_DIR)");
    let traj =
        Trajectory::feasible(&track, &FeasibleSettings::default(), &FrictionLimit::default()).expect("trajectory");
    let lap = traj.lap_time_s();
    let mut g = c.benchmark_group("reference_sample");
    let mut cursor = traj.cursor();
    let mut t = 0.0;
    g.bench_function("cursor_100hz", |b| {
        b.iter(|| {
            t += 0.01;
            if t >= lap {
                t -= lap;
            }
            black_box(traj.sample_with(&mut cursor, black_box(t)))
        })
    });
    let mut k: u64 = 0;
    g.bench_function("random", |b| {
        b.iter(|| {
            k = k.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let tt = (k >> 11) as f64 / (1u64 << 53) as f64 * lap;
            black_box(traj.sample(black_box(tt)))
        })
    });
    g.finish();
    // Side-by-side figure against the budget, from one timed run of 1e6 sequential samples.
    let mut cursor = traj.cursor();
    let start = Instant::now();
    for i in 0..1_000_000 {
        black_box(traj.sample_with(&mut cursor, i as f64 * 0.01));
    }
    kfc_benches::report_budget("reference_sample/cursor_100hz (1e6 calls)", start.elapsed().as_nanos() as f64 / 1e6);
}

criterion_group!(benches, reference_sample);
criterion_main!(benches);

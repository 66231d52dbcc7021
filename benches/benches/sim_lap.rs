//! Wall time of one simulated lap (dynamic plant, 1 ms substeps, metrics), per controller.

use criterion::{Criterion, criterion_group, criterion_main};
use kfc_sim::{Cell, ControllerKind, PlantKind, SimConfig, run_cell};
use kfc_trajectory::{Kind, builtin};

fn sim_lap(c: &mut Criterion) {
    let track = builtin::by_name("figure8").expect("built-in track");
    let config = SimConfig::default();
    let mut g = c.benchmark_group("sim_lap");
    g.sample_size(10);
    for controller in ControllerKind::ALL {
        let cell = Cell::new("figure8", Kind::Infeasible, 3.0, controller, PlantKind::Dynamic)
            .with(|r| r.reference.a_max_mps2 = 0.5);
        g.bench_function(format!("figure8_3mps_dynamic/{controller}"), |b| {
            b.iter(|| run_cell(&cell, &track, &config).expect("lap"))
        });
        let (s, _) = run_cell(&cell, &track, &config).expect("lap");
        println!(
            "sim_lap/{controller}: {} control steps per lap; controller step median {:.2} us = {:.4} % of the 10 ms budget",
            s.steps,
            s.step_us_median,
            s.step_us_median / 100.0
        );
    }
    g.finish();
}

criterion_group!(benches, sim_lap);
criterion_main!(benches);

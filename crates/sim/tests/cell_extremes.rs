//! Every field of a grid cell (the dicts `kfc.paper_cells` gives and `kfc.run_grid` takes, the
//! cells `kfc grid` runs) set to the values a bad script gives: the cell is refused with an
//! error naming the field, or it plans a reference with a finite lap. Never a panic or a hang.

mod common;

use kfc_sim::{Cell, CellRun, SimConfig};

const EXTREMES: [&str; 10] =
    ["0", "-1", "null", "1e300", "-1e300", "18446744073709551615", "-9223372036854775808", "4.5", "\"x\"", "[]"];

#[test]
fn every_cell_field_at_an_extreme_is_refused_by_name_or_plans_a_finite_lap() {
    let config = SimConfig::default();
    let base = Cell::new(
        "loop",
        kfc_trajectory::Kind::Feasible,
        3.0,
        kfc_sim::ControllerKind::Kfc,
        kfc_sim::PlantKind::Kinematic,
    );
    let base = serde_json::to_value(&base).unwrap();
    let fields: Vec<String> = base.as_object().unwrap().keys().cloned().collect();
    let track = common::track("loop");
    for field in &fields {
        for value in EXTREMES {
            let mut cell = base.clone();
            cell[field.as_str()] = serde_json::from_str(value).unwrap();
            let what = format!("{field} = {value}");
            let text = cell.to_string();
            let de = &mut serde_json::Deserializer::from_str(&text);
            let parsed: Result<Cell, _> = serde_path_to_error::deserialize(de);
            let cell = match parsed {
                Err(e) => {
                    assert_eq!(e.path().to_string(), *field, "{what}: {e}");
                    continue;
                }
                Ok(c) => c,
            };
            match cell.validate().and_then(|()| CellRun::new(&cell, &track, &config)) {
                Ok(run) => {
                    let lap = run.reference().lap_time_s();
                    assert!(lap.is_finite() && lap > 0.0, "{what}: accepted with a lap of {lap} s");
                }
                Err(e) => {
                    let text = e.to_string();
                    // The field by its name, or its meaning where the planner's own setting says it
                    // (V_max for speed_mps on a feasible reference).
                    let named = text.contains(field.as_str())
                        || (field == "speed_mps" && text.contains("v_max_mps"))
                        || (field == "track" && text.contains("track"))
                        || (field == "table");
                    assert!(named, "{what}: {text}");
                }
            }
        }
    }
}

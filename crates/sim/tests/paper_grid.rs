//! The paper grid has the tables, tracks and speeds of the paper, and its CSV the paper's columns.

use kfc_sim::ControllerKind;
use kfc_sim::{CSV_HEADER, PaperGrid};
use kfc_trajectory::Kind;

#[test]
fn paper_grid_has_the_cells_of_tables_one_to_four() {
    let g = PaperGrid { controllers: vec![ControllerKind::Kfc], ..PaperGrid::default() };
    let cells = g.cells();
    let count = |t: &str| cells.iter().filter(|c| c.table.as_deref() == Some(t)).count();
    assert_eq!((count("I"), count("II"), count("III"), count("IV")), (12, 14, 3, 12));
    assert!(cells.iter().filter(|c| c.table.as_deref() == Some("I")).all(|c| c.run.reference.kind == Kind::Feasible));
    let monza_ii: Vec<f64> = cells
        .iter()
        .filter(|c| c.table.as_deref() == Some("II") && c.run.reference.track == "Monza")
        .map(|c| c.run.reference.speed_mps)
        .collect();
    assert_eq!(monza_ii, [5.0, 8.0, 10.0, 12.0]);
    let paper = std::fs::read_to_string(kfc_testkit::paper_dir().join("paper_tables.csv"))
        .expect("../shared/paper/paper_tables.csv beside the checkout");
    let header = paper.lines().find(|l| !l.starts_with('#')).unwrap();
    assert!(CSV_HEADER.starts_with(header), "our CSV starts with the paper's columns");
}

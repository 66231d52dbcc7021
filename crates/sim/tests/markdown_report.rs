//! The markdown report beside the paper: its columns and its note on Tables I and II.

mod common;

use kfc_sim::{Cell, ControllerKind, PlantKind, SimConfig, run_cell};
use kfc_sim::{PAPER_TABLES_CSV, markdown_report, paper_rows};
use kfc_trajectory::Kind;

#[test]
fn the_report_notes_where_tables_i_and_ii_share_their_reference() {
    let config = SimConfig::default();
    let mut summaries = Vec::new();
    for (track, speed) in [("IMS", 8.0), ("Monza", 8.0)] {
        for (table, kind) in [("I", Kind::Feasible), ("II", Kind::Infeasible)] {
            let cell = Cell {
                table: Some(table.into()),
                ..Cell::new(track, kind, speed, ControllerKind::Kfc, PlantKind::Kinematic)
                    .with(|r| r.reference.a_max_mps2 = 2.0)
            };
            summaries.push(run_cell(&cell, &common::track(track), &config).unwrap().0);
        }
    }
    let text = markdown_report(&summaries, &paper_rows(PAPER_TABLES_CSV));
    assert!(text.lines().next().unwrap().ends_with("| kfc | each metric: ours ≤ paper's best |"), "{text}");
    assert_eq!(text.lines().filter(|l| l.starts_with("| I |") || l.starts_with("| II |")).count(), 4, "{text}");
    // IMS at 8 m/s never reaches the curvature limit (its feasible reference is the constant
    // speed); Monza does.
    let note = text.lines().find(|l| l.starts_with("Tables I and II have the same reference")).expect(&text);
    assert!(note.contains("IMS 8 m/s") && !note.contains("Monza"), "{note}");
}

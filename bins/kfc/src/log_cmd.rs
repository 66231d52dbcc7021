//! `kfc log summary FILE.mcap`: the paper's metrics computed from a kfc-car log, so a run on the
//! real car is judged like a simulated one.

use std::path::PathBuf;

use clap::Subcommand;

use crate::{CmdResult, Ctx, output};

/// `kfc log` subcommands.
#[derive(Subcommand)]
pub enum LogCommand {
    /// Metrics (rmse_t, rmse_p, eps, lap time), message counts and loop timing of an MCAP log.
    Summary {
        /// The MCAP file written by kfc-car (a truncated one is read up to its last flush).
        file: PathBuf,
    },
}

/// Run `kfc log`.
pub fn run(ctx: &Ctx, command: LogCommand) -> CmdResult {
    match command {
        LogCommand::Summary { file } => {
            let s = kfc_stack::log::summarize(&file)?;
            if ctx.json {
                return output::print_json(&s);
            }
            println!(
                "{}: {} on {}{}",
                s.file,
                s.controller.as_deref().unwrap_or("?"),
                s.track,
                if s.truncated { " (truncated: read to the last flush)" } else { "" }
            );
            println!(
                "  ticks {} (+{} stop brakes; {} with a state, {} accepted), deadline misses {}, late wake-up max {:.0} us, \
                 dropped records {}, lost states {}",
                s.ticks,
                s.stop_brake_ticks,
                s.state_ticks,
                s.accepted_state_ticks,
                s.deadline_misses,
                s.wake_late_us_max,
                s.ticks_dropped.map_or("?".to_string(), |d| d.to_string()),
                s.state_seq_gaps
            );
            let faults = s
                .faults
                .iter()
                .map(|(name, c)| format!("{name} {} episode(s) {} tick(s)", c.episodes, c.ticks))
                .collect::<Vec<_>>();
            println!(
                "  brake ticks {} in {} episode(s){}",
                s.brake_ticks,
                s.episodes,
                if faults.is_empty() { String::new() } else { format!("; state faults: {}", faults.join(", ")) }
            );
            match s.sampled_metrics() {
                None => println!("  no samples: no run tick with an accepted state (no rmse, eps or lap)"),
                Some(m) => {
                    println!(
                        "  rmse_t {:.4} m, rmse_p {:.4} m, eps {:.4} m{}",
                        m.rmse_t_m,
                        m.rmse_p_m,
                        m.eps_m,
                        if m.left_track { " (left the track)" } else { "" }
                    );
                    match m.lap_time_s {
                        Some(t) => println!("  lap completed in {t:.2} s over {} steps", m.steps),
                        None => println!("  lap not completed ({} steps)", m.steps),
                    }
                    println!(
                        "  step median {:.1} us, p99 {:.1} us, max {:.1} us; braked samples {}, steering saturated {}",
                        m.step_us_median, m.step_us_p99, m.step_us_max, m.brake_steps, m.steer_saturated_steps
                    );
                }
            }
            println!(
                "  messages: {}",
                s.messages.iter().map(|(k, v)| format!("{k} {v}")).collect::<Vec<_>>().join(", ")
            );
            Ok(())
        }
    }
}

//! The command-line form of the specs (feature `clap`): `kfc run`, `kfc grid`, `kfc compare`
//! and `kfc traj` flatten these, so a flag exists once. Every field is optional and overrides
//! its spec field when given ([`ReferenceArgs::apply`], [`RunSpecArgs::apply`]): each command keeps
//! its own base spec (`kfc run`: [`RunSpec::default`]; `kfc compare`: a figure 8 preset; `kfc
//! grid`: the paper's cells), and the ranges stay on the specs and the planner, checked once.

use std::path::PathBuf;

use clap::{Args, ValueEnum};
use kfc_trajectory::Kind;

use crate::spec::{ControllerKind, PlantKind, ReferenceSpec, RunSpec, Start};

/// A planned kind of reference on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum KindArg {
    /// Near time-optimal within V_max, a_max, u_min and the curvature speed limit.
    Feasible,
    /// Constant speed along the path.
    Infeasible,
    /// The track's race line (`<Name>_raceline.csv`) at its own speed profile times --speed-scale.
    Raceline,
}

impl From<KindArg> for Kind {
    fn from(k: KindArg) -> Self {
        match k {
            KindArg::Feasible => Kind::Feasible,
            KindArg::Infeasible => Kind::Infeasible,
            KindArg::Raceline => Kind::Raceline,
        }
    }
}

/// The reference's flags: [`ReferenceSpec`]'s fields but the track (each command names it its
/// own way).
#[derive(Args, Clone, Debug, Default)]
pub struct ReferenceArgs {
    /// Time law (default: the command's; `kfc run` and `kfc traj` need it or --reference).
    #[arg(long, value_enum)]
    pub kind: Option<KindArg>,
    /// V_max (feasible) or the average speed (infeasible), m/s (`speed_mps`).
    #[arg(long)]
    pub speed: Option<f64>,
    /// Feasible only: a_max, m/s² (`a_max_mps2`, default 2).
    #[arg(long)]
    pub amax: Option<f64>,
    /// Feasible only: u_min, m/s (`u_min_mps`, default 0.5).
    #[arg(long)]
    pub umin: Option<f64>,
    /// Raceline only: factor on the race line's speed profile (`speed_scale`, default 1).
    #[arg(long)]
    pub speed_scale: Option<f64>,
    /// A CSV of timed samples to follow instead of a planned reference: a header line, then rows
    /// with at least the columns `t_s,x_m,y_m` (others are ignored). A closed lap when its last
    /// point returns to its first (within 1 cm). The track names the track whose centre line ε
    /// is measured against.
    #[arg(long, value_name = "FILE.csv", conflicts_with = "kind")]
    pub reference: Option<PathBuf>,
}

impl ReferenceArgs {
    /// The kind these flags ask for, if they ask: `samples` with --reference, else --kind.
    pub fn kind(&self) -> Option<Kind> {
        if self.reference.is_some() { Some(Kind::Samples) } else { self.kind.map(Kind::from) }
    }

    /// `spec` with every given flag in place of its field.
    pub fn apply(&self, mut spec: ReferenceSpec) -> ReferenceSpec {
        if let Some(kind) = self.kind() {
            spec.kind = kind;
        }
        let numbers = [
            (self.speed, &mut spec.speed_mps),
            (self.amax, &mut spec.a_max_mps2),
            (self.umin, &mut spec.u_min_mps),
            (self.speed_scale, &mut spec.speed_scale),
        ];
        for (given, field) in numbers {
            if let Some(v) = given {
                *field = v;
            }
        }
        if let Some(file) = &self.reference {
            spec.reference = Some(file.clone());
        }
        spec
    }

    /// For the commands that plan from scratch (`kfc run`, `kfc traj`): a kind or a file must be
    /// given, and a speed for the planned kinds (`speed_given`: another flag, such as `kfc
    /// traj --lap-time`, stands for it).
    ///
    /// # Errors
    /// A message naming the missing flag.
    pub fn require_kind(&self, speed_given: bool) -> Result<Kind, String> {
        let kind = self.kind().ok_or("give --kind (feasible, infeasible or raceline) or --reference FILE.csv")?;
        if matches!(kind, Kind::Feasible | Kind::Infeasible) && !speed_given {
            return Err(format!("a {kind} reference needs --speed (V_max or the average speed, m/s)"));
        }
        Ok(kind)
    }
}

/// The run's flags that every experiment command shares: [`RunSpec`]'s plant, runs, seed and
/// start.
#[derive(Args, Clone, Debug, Default)]
pub struct RunSpecArgs {
    /// Simulated car: dynamic or kinematic (default dynamic).
    #[arg(long)]
    pub plant: Option<PlantKind>,
    /// Runs, each with its own noise seed (default: the command's; 1 for `kfc run`).
    #[arg(long)]
    pub runs: Option<u32>,
    /// Seed of the first run; run i uses seed + i (default 1).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Start on the reference at speed (flying), or at rest (default flying).
    #[arg(long)]
    pub start: Option<Start>,
}

impl RunSpecArgs {
    /// `run` with every given flag in place of its field.
    pub fn apply(&self, mut run: RunSpec) -> RunSpec {
        run.plant = self.plant.unwrap_or(run.plant);
        run.runs = self.runs.unwrap_or(run.runs);
        run.seed = self.seed.unwrap_or(run.seed);
        run.start = self.start.unwrap_or(run.start);
        run
    }
}

/// The controller's flags of a single-controller run (`kfc run`).
#[derive(Args, Clone, Debug, Default)]
pub struct ControllerArgs {
    /// Controller: kfc, nmpc, kfc-path or nmpc-fallback (default kfc).
    #[arg(long)]
    pub controller: Option<ControllerKind>,
    /// NMPC horizon N (default: the configuration's, 10).
    #[arg(long)]
    pub nmpc_n: Option<usize>,
    /// NMPC prediction step dt, s (default: the configuration's, 0.1).
    #[arg(long)]
    pub nmpc_dt: Option<f64>,
}

impl ControllerArgs {
    /// `run` with every given flag in place of its field.
    pub fn apply(&self, mut run: RunSpec) -> RunSpec {
        run.controller = self.controller.unwrap_or(run.controller);
        run.nmpc_horizon = self.nmpc_n.or(run.nmpc_horizon);
        run.nmpc_dt_s = self.nmpc_dt.or(run.nmpc_dt_s);
        run
    }
}

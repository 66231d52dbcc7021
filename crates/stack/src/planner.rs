//! The reference planner: the trajectory a [`ReferenceSpec`] describes, with the curvature
//! speed limit of the car it is planned for.

use kfc_trajectory::{CurvatureSpeedLimit, FeasibleSettings, FrictionLimit, Kind, Samples, Scaled, Track, Trajectory};

use crate::config::{StackConfig, check_limit_speed_factor};
use crate::error::StackError;
use crate::spec::{PlantKind, ReferenceSpec, SpecError};

/// The reference `spec` describes on `track` (its `track` field already resolved to `track`):
/// feasible trajectories use the friction bound on the kinematic plant and the calibrated
/// hyperbola (SPEC section 3) on the dynamic car, both scaled by `limit_speed_factor`, and
/// never plan above the controllers' speed cap (`min(command_speed_max_mps,
/// speed_max_mps)` of the vehicle).
///
/// Why a margin: the calibrated limit is the speed at which the car *just* holds a steady arc.
/// This car is neutral at the limit (both axles saturate together) and a reference that brakes
/// into a bend at exactly that limit shifts load forward and spins the car with any controller
/// (measured: with a factor of 1, no controller, NMPC included, completes the feasible Table I
/// cells of Monza, Silverstone and Oschersleben).
///
/// # Errors
/// [`StackError`] for a spec out of range, a missing file or a reference that cannot be built.
pub fn reference(
    spec: &ReferenceSpec,
    track: &Track,
    plant: PlantKind,
    config: &StackConfig,
) -> Result<Trajectory, StackError> {
    spec.validate()?;
    let file = || spec.reference.as_deref().ok_or(SpecError::NoFile(spec.kind));
    Ok(match spec.kind {
        Kind::Infeasible => Trajectory::infeasible(track, spec.speed_mps)?,
        Kind::Raceline => {
            let line = Track::resolve_raceline(&file()?.to_string_lossy(), None)?;
            Trajectory::raceline(&line, &track.name, spec.speed_scale)?
        }
        Kind::Samples => Trajectory::from_samples(&track.name, &Samples::load_csv(file()?)?)?,
        Kind::Feasible => {
            // V_max below the planner's top first: the cap below must not turn a typo into a lap
            // (`validate` refused a NaN; the planner itself refuses a V_max below its range).
            let hi = kfc_trajectory::SPEED_RANGE_MPS.1;
            if spec.speed_mps > hi {
                let range = "0.01 to 100 m/s (V_max; the planner caps it at the controllers' speed cap)";
                return Err(SpecError::OutOfRange { field: "speed_mps", value: spec.speed_mps, range }.into());
            }
            let params = config.params();
            let settings = FeasibleSettings {
                v_max_mps: spec.speed_mps.min(params.speed_max_mps),
                a_max_mps2: spec.a_max_mps2,
                u_min_mps: spec.u_min_mps,
                kappa_max_radpm: params.full_lock_curvature_radpm(),
                ..FeasibleSettings::default()
            };
            Trajectory::feasible(track, &settings, feasible_limit(plant, config)?.as_ref())?
        }
    })
}

/// The curvature speed limit of feasible references, the one place that decides it for `kfc
/// run`/`grid`/`compare`, `kfc traj` (by default), `kfc-car` and Python: on the dynamic car the
/// calibrated hyperbola (`config.calibrated_limit`, else the committed fit of the default car),
/// on the kinematic plant the friction bound `sqrt(μ g / |κ|)`, both scaled by
/// `config.limit_speed_factor` (default 0.9). The reference records it
/// ([`Trajectory::limit`]).
///
/// # Errors
/// [`StackError::LimitSpeedFactor`], or [`StackError::NoCalibratedLimit`] for a car other
/// than the default without a `calibrated_limit`.
pub fn feasible_limit(plant: PlantKind, config: &StackConfig) -> Result<Box<dyn CurvatureSpeedLimit>, StackError> {
    let factor = check_limit_speed_factor(config.limit_speed_factor)?;
    Ok(match plant {
        PlantKind::Kinematic => Box::new(Scaled { inner: FrictionLimit { mu: config.vehicle.mu }, factor }),
        PlantKind::Dynamic => {
            let fit = config
                .calibrated_limit
                .or_else(|| crate::calibration::known_fit(&config.vehicle))
                .ok_or(StackError::NoCalibratedLimit)?;
            fit.validate()?;
            Box::new(Scaled { inner: fit, factor })
        }
    })
}

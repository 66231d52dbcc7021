//! The speed governor of `kfc-path` (item 9 of the module doc of [`super`]): the highest speed
//! at the car's point of the path from which it can still slow down, braking no harder than its
//! tyres allow while they turn, to what it may drive at every point of a preview.
//!
//! # The preview's grid (stop 28)
//!
//! Before, the preview was 24 samples laid from the car's point at every run (every fifth
//! step): those samples were half of the reference samples of the step (9.8 per step on the
//! bench's IMS lap with this stop's two-sample curvature window; 14.3 at stop 27) and the whole
//! of its tail (p99 7 µs against a 1.6 µs median), and the cap jumped as the grid, moving with
//! the car, crossed a bend's apex. Now the grid is fixed in the
//! reference's time and its points are kept ([`PreviewCache`]): a run samples the reference
//! about twice (5.4 samples per step), and the backward pass keeps its values too, stopping
//! where they come out as the last run's. The cap is the same to the bit as from an empty cache
//! (tested). Measured with `kfc grid --tables X --runs 5 --controllers kfc-path --json` (Table
//! X: feasible mean rmse_t in m, infeasible runs completed and mean rmse_t; "real":
//! `--sensing realistic --runs 20 --seed 101`, the 8 feasible references; Tables R and I as
//! in the parent module):
//!
//! | preview | X feasible | X infeasible | X feasible, real: runs, rmse_t |
//! | --- | --- | --- | --- |
//! | 24 samples from the car, `governor_combined_grip` 0.83 (before) | 0.232 | 40/40, 8.59 | 159/160, 0.383 |
//! | grid of 16-32 points within the preview, 0.83 | 0.246 | 38/40, 10.56 | 156/160, 1.25 |
//! | grid of 24-48 points, 0.83 | 0.192 | 40/40, 7.86 | 153/160 (IMS 12: 7 of 20 spun), 2.00 |
//! | grid of 24-48 points, 0.815 | 0.210 | 40/40, 7.91 | 158/160, 0.68 |
//! | **grid of 24-48 points, 0.8 (the default)** | 0.230 | 40/40, 7.97 | 160/160, 0.238 |
//! | grid of 24-48 points, 0.77 | 0.276 | 40/40, 8.11 | 160/160, 0.280 |
//!
//! The sparser grid misses tight bends between its points, as issue 7 found. The dense fixed
//! grid tracks the feasible references' time law better at the old margin, but brakes for IMS's
//! first bend at 12 m/s a little later (the old moving grid's jumps had braked earlier), and with
//! realistic sensing 7 of 20 cars spun there: the margin for braking while turning,
//! `governor_combined_grip`, went from 0.83 to 0.8, which keeps every run and the feasible
//! references' mean rmse_t where it was, and the infeasible ones' 7 % lower (their laps 25.2 %
//! slower than the reference against 26.5 %). Tables R and I (a_max 2 and 5, both sensings) are
//! unchanged to the millimetre.
//!
//! Also tried: letting the governor brake harder than the reference where the reference brakes
//! (1.1 to 1.4 times its braking, up to the tyres' limit while turning) gave a feasible mean of
//! 0.143-0.158 m with default sensing, but with realistic sensing spun Silverstone at 12 m/s in 9
//! of 20 runs: the reference brakes into bends beyond what the rear axle holds (for 0.8-2.7 s of
//! each lap on seven of the eight feasible references, against the car's own
//! [`Params::braking_grip_mps2`]), and a later, harder braking leaves less margin there.
//!
//! # A reserve for the steering's error that grows with the speed (stop 33)
//!
//! With one share of the grip at every speed, the margin for braking while turning had to be
//! the one IMS at 12 m/s needs: its reference brakes at 5 m/s² inside bends it takes at
//! 0.8 μ g, beyond the rear axle's 4.2 m/s² there, and with realistic sensing (seed 1) the car
//! slid at the first bend even at 0.8 (rear slip to 0.6 rad). At that share the governor lets
//! the car brake at nothing at 0.8 μ g (at 0.7 μ g, 2.1 m/s²), so on the slow, twisty
//! references the car was held below the plan in half the steps (Oschersleben at 8 m/s: the lag
//! grew by 0.15-0.2 m in each braking zone and stayed 0.4-0.55 m through the bends after it). A
//! single larger share completes the slow references but spins IMS 12 (0.9: 0 of 5 with
//! realistic sensing).
//!
//! What grows with the speed is the lateral acceleration a steering error `σ` makes, `V² σ / L`
//! (at 12 m/s, 0.0025 rad is 1.1 m/s²), so that part of the margin is now kept as such: the
//! share on a segment is `governor_combined_grip − σ W / (L μ g)`, `W` the speed² the governor
//! allows at its end, `σ` = `governor_steer_error_rad`; the rest of the margin (the
//! localisation's noise, the road's μ) stays one share. Measured with `kfc grid --tables X
//! --references ../shared/references --runs 5 --controllers kfc-path --json` (the 8 feasible
//! references: runs completed, mean rmse_t in m, worst reference in brackets; "μ × 0.95":
//! `--plant-mu-scale 0.95 --sensing realistic`; "seed 11": `--sensing realistic --seed 11
//! --runs 10`; "delay": `--delay-steps 3`):
//!
//! | share at standstill, `σ` | X default | X realistic | μ × 0.95 | delay | seed 11 |
//! | --- | --- | --- | --- | --- | --- |
//! | 0.8, 0 (before) | 40/40, 0.201 (0.365) | 40/40, 0.212 (0.361) | 36/40, 3.81 | 40/40, 0.200 | 80/80, 0.204 |
//! | 0.9, 0 | 40/40, 0.125 (0.194) | **31/40** (IMS 12 0 of 5, Silverstone 12 2, Monza 12 4) | | | |
//! | 1, 0.0047 rad (the V² part alone: 0.8 at 12 m/s) | 40/40, 0.100 (0.134) | **26/40** (Monza, Oschersleben, Silverstone) | | | |
//! | 0.85, 0.002 | 40/40, 0.172 (0.290) | 40/40, 0.179 (0.297) | 40/40, 0.715 (one run slid) | 40/40, 0.167 | 80/80, 0.176 |
//! | **0.85, 0.0025 (the default)** | 40/40, **0.177 (0.296)** | 40/40, 0.184 (0.301) | 40/40, 0.214 | 40/40, 0.173 | 80/80, 0.181 |
//! | 0.85, 0.003 | 40/40, 0.184 (0.303) | 40/40, 0.189 (0.307) | 40/40, 0.221 | 40/40, 0.179 | 80/80, 0.186 |
//! | 0.86, 0.003 | 40/40, 0.173 (0.285) | 40/40, 0.388 (1.79) | 40/40, 0.243 | 40/40, 0.168 | 80/80, 0.181 |
//! | 0.87, 0.004 | 40/40, 0.176 (0.281) | 40/40, 0.924 (6.06) | 40/40, 0.252 | 40/40, 0.170 | 80/80, 0.181 |
//!
//! The V² part alone leaves too little at low speed for realistic sensing's noise; the constant
//! part above 0.85 starts to slide cars with realistic sensing. At the default the share is 0.74
//! at 12 m/s (0.8 before), 0.80 at 8 m/s and 0.83 at 5 m/s: IMS 12 is a little slower than before
//! (rmse_t 0.114 → 0.131 m), the slow references faster (Oschersleben 8 0.277 → 0.229 m). Also
//! at the default: 160 of 160 feasible runs with realistic sensing over 20 runs of seed 101
//! (159 before; mean rmse_t 0.304 → 0.182 m); the infeasible references all completed with both
//! sensings; Table II of the paper grid with realistic sensing, 20 runs, 259 of 280 laps against
//! 257, and with default sensing all 280 (rmse_t 11.975 → 11.799 m). Tables R and I (a_max 2
//! and 5, both sensings, 5 runs): every run kept, per cell rmse_t and rmse_p within 0.3 mm and
//! the lap time within 1 ms; ε up by 3.4 mm (default sensing) and 4.6 mm (realistic) on one
//! cell, Table I at a_max 5 on Silverstone at 8 m/s (0.163 → 0.166 m, the same bend at 46.5 s,
//! the same with seeds 1, 11 and 21), by at most 1.3 mm elsewhere.
//!
//! Also tried and not kept: never commanding a speed that falls faster than the tyres allow
//! while they turn (`B(v² κ)` at the car's point, a floor under the command's descent), with
//! the share 0.9: 22 of 40 feasible runs with realistic sensing with the floor at the tyres'
//! whole grip, 30 of 40 with default sensing with the floor at 0.9 of it; a car that may not
//! brake in a bend reaches the next one too fast. And dropping the catch-up's allowance
//! (`governor_catch_up_grip`) at the points the reference brakes into beyond the tyres: slower
//! everywhere (0.431 m at the share 0.8), and IMS 12 still spun in 2 of 5 runs with realistic
//! sensing.
//!
//! Open (stop 33): references of this project's planner at 14 m/s and a_max 7 m/s² still lose
//! laps with realistic sensing (IMS, Monza and Silverstone, 2 of 3 runs or more; before this stop
//! too). There the car follows the reference's own braking, about 6.5 m/s² from 14 m/s, below a
//! cap that does not bind, and the rear steps out before the steering turns. The car model
//! explains it: braking moves load off the rear axle, and beyond 1.6 m/s² of braking the
//! understeer gradient `(lr / (μ C_Sf zf) − lf / (μ C_Sr zr)) / L` of the f1tenth_gym car is
//! negative, so its yaw mode is unstable above the critical speed `sqrt(L / −K)`: 11.3 m/s at
//! 3 m/s² of braking, 7.1 m/s at 5, 5.8 m/s at 6.5. A braking limit from that bound would have
//! to be planned by the governor and kept by the command alike (the command's floor alone, above,
//! fails).

// sqrt and abs without std; when std is linked (tests), its inherent f64 methods shadow the trait.
#[allow(unused_imports)]
use num_traits::Float;

use kfc_bicycle::{FlatSample, Params, Reference};

use crate::StepError;
use crate::controller::check_reference;

/// Points of the governor's preview beyond the car's own (the preview's time grid), at most.
const GOVERNOR_SAMPLES: usize = 48;
/// The preview has at least this many points of its grid within its distance: as dense as the
/// 24 samples of the grid laid from the car before, which a sweep of issue 7 chose (sparser
/// previews missed the tight bends between their samples).
const GOVERNOR_SAMPLES_MIN: f64 = 24.0;
/// The finest spacing of the preview's time grid, s; coarser ones double it.
const GRID_BASE_S: f64 = 0.05;
/// Bound of the preview grid's indices, `2^52`: every index of a run and its sums with the
/// preview's point count stay exact in `f64` and far from `i64`'s overflow.
const GRID_INDEX_MAX: f64 = 4_503_599_627_370_496.0;
/// Points the cache holds: the grid point at or before the foot and the whole preview after it,
/// with one to spare for the next run.
const CACHE_POINTS: usize = GOVERNOR_SAMPLES + 2;
/// Levels of the grid: spacings [`GRID_BASE_S`] to `GRID_BASE_S · 2^(GRID_LEVELS − 1)` (3.2 s:
/// a preview of 77-154 s, a car at 0.1-0.2 m/s looking 15 m ahead).
const GRID_LEVELS: u8 = 7;
/// The governor runs every this many steps (20 Hz at 100 Hz) and its cap holds in between: its
/// preview spans more than a second of driving, so 40 ms of hold moves the braking point by
/// centimetres, and run every step it was about two thirds of the step's cost (a median step of
/// 1.6 µs against 0.6 µs). The first step after a reset runs it.
pub const GOVERNOR_PERIOD: u8 = 5;

/// The reference's speed and curvature at the points of the preview's time grid, kept from one
/// run of the governor to the next. The grid is fixed in the reference's time (point `k` at
/// `k h`), not laid from the car's point, so the next run, a few centimetres further, finds all
/// but the farthest point already sampled: a run samples the reference about once instead of
/// 24 times (the tail of the step's cost, every fifth step, was those samples), and the cap moves
/// smoothly with the car instead of jumping as a moving grid crosses a bend's apex.
#[derive(Clone, Copy, Debug)]
pub(super) struct PreviewCache {
    /// Grid level: spacing `GRID_BASE_S · 2^level`; `None` when empty.
    level: Option<u8>,
    /// Grid index of the first point held.
    first: i64,
    /// Slot of the first point held (a ring of [`CACHE_POINTS`] slots).
    head: usize,
    /// Points held, from `first`.
    len: usize,
    /// Speed, m/s, and |curvature|, rad/m, of the points held, by slot.
    v_mps: [f64; CACHE_POINTS],
    kappa_radpm: [f64; CACHE_POINTS],
    /// The backward pass's `W` (speed², m²/s²) of the points held from `w_low` to `w_far`, by
    /// slot: the pass of the last run, from its farthest point `w_far` (`None`: none kept).
    w_m2ps2: [f64; CACHE_POINTS],
    w_low: i64,
    w_far: Option<i64>,
}

impl Default for PreviewCache {
    fn default() -> Self {
        Self {
            level: None,
            first: 0,
            head: 0,
            len: 0,
            v_mps: [0.0; CACHE_POINTS],
            kappa_radpm: [0.0; CACHE_POINTS],
            w_m2ps2: [0.0; CACHE_POINTS],
            w_low: 0,
            w_far: None,
        }
    }
}

impl PreviewCache {
    /// Forget every point (a new reference, a reset).
    pub(super) fn clear(&mut self) {
        self.level = None;
        self.len = 0;
        self.w_far = None;
    }

    /// The slot of grid point `k` if it is held.
    fn slot(&self, k: i64) -> Option<usize> {
        let offset = k.checked_sub(self.first)?;
        if offset < 0 || offset >= self.len as i64 {
            return None;
        }
        Some(ring(self.head + offset as usize))
    }

    /// Sample grid point `k` again if it is held, and forget every point if the reference no
    /// longer gives what was kept (a reference swapped without a reset): one sample per run.
    fn check(&mut self, reference: &mut dyn Reference, k: i64, h: f64) -> Result<(), StepError> {
        let Some(slot) = self.slot(k) else { return Ok(()) };
        if sample_point(reference, k, h)? != (self.v_mps[slot], self.kappa_radpm[slot]) {
            self.len = 0;
            self.w_far = None;
        }
        Ok(())
    }

    /// Speed and |curvature| of grid point `k` at spacing `h`, from the cache or sampled (and
    /// kept). The points are asked for in increasing `k` from the first one needed.
    fn point(&mut self, reference: &mut dyn Reference, k: i64, h: f64) -> Result<(f64, f64), StepError> {
        if let Some(slot) = self.slot(k) {
            return Ok((self.v_mps[slot], self.kappa_radpm[slot]));
        }
        let (v, kappa) = sample_point(reference, k, h)?;
        if self.len == 0 || Some(k) != self.first.checked_add(self.len as i64) {
            // Not the next point after those held: start again from this one.
            (self.first, self.head, self.len, self.w_far) = (k, 0, 0, None);
        } else if self.len == CACHE_POINTS {
            self.first += 1;
            self.w_low = self.w_low.max(self.first);
            self.head = ring(self.head + 1);
            self.len -= 1;
        }
        let slot = ring(self.head + self.len);
        self.v_mps[slot] = v;
        self.kappa_radpm[slot] = kappa;
        self.len += 1;
        Ok((v, kappa))
    }
}

/// The spacing of the preview's time grid at a level, s.
fn spacing(level: u8) -> f64 {
    GRID_BASE_S * f64::from(1u16 << level)
}

/// A slot index past the ring's end, wrapped (below `2 CACHE_POINTS`; no integer division: it is
/// on the run's path).
fn ring(slot: usize) -> usize {
    if slot >= CACHE_POINTS { slot - CACHE_POINTS } else { slot }
}

/// The reference's speed and |curvature| at grid point `k` of spacing `h`.
fn sample_point(reference: &mut dyn Reference, k: i64, h: f64) -> Result<(f64, f64), StepError> {
    let r = reference.sample(k as f64 * h);
    check_reference(&r)?;
    Ok((r.speed_mps(), r.curvature_radpm().abs()))
}

/// The governor's shares of the car's grip `μ g` and its preview: the `governor_*` fields of
/// [`PathSettings`](crate::PathSettings), which documents each; `Default` is the one place their
/// defaults live.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GovernorGrip {
    /// Lateral acceleration where the reference asks more than the tyres have (default 0.83).
    pub lateral: f64,
    /// Deceleration planned to slow down for a bend taken too fast (default 0.2).
    pub brake: f64,
    /// Distance of path looked ahead, m (default 15).
    pub preview_m: f64,
    /// Share of the grip braking and turning may use together at standstill (default 0.85).
    pub combined: f64,
    /// The steering error whose lateral acceleration `V² σ / L` is kept in reserve as well,
    /// rad (default 0.0025; 0: the share `combined` at every speed).
    pub steer_error_rad: f64,
    /// Lateral acceleration up to which a late car may catch up (default 0.9).
    pub catch_up: f64,
    /// The braking at which the car turns neutral-steer (the load moved off the rear axle takes
    /// its understeer away), m/s² (default 1.6; 0: off): with `understeer_radpmps2` it sets the
    /// braking the governor may plan where the reference does not brake (stop 34).
    pub neutral_brake_mps2: f64,
    /// The car's understeer gradient `K_us` without braking, rad per m/s² (default 0.0028; 0:
    /// the neutral-steer term off).
    pub understeer_radpmps2: f64,
}

impl Default for GovernorGrip {
    fn default() -> Self {
        Self {
            lateral: 0.83,
            brake: 0.2,
            preview_m: 15.0,
            combined: 0.85,
            steer_error_rad: 0.0025,
            catch_up: 0.9,
            neutral_brake_mps2: 1.6,
            understeer_radpmps2: 0.0028,
        }
    }
}

/// The speed governor of `kfc-path` for any controller: the highest speed at a point of the
/// reference from which the car can still slow down to what its tyres allow at every point of a
/// preview, braking no harder than they allow while they turn ([`SpeedGovernor::cap_mps`]).
/// Holds the preview's samples between calls (no allocation; a few hundred bytes).
#[derive(Clone, Copy, Debug, Default)]
pub struct SpeedGovernor {
    cache: PreviewCache,
}

impl SpeedGovernor {
    /// Forget the preview (a new reference, a reset).
    pub fn reset(&mut self) {
        self.cache.clear();
    }

    /// The cap at the reference's sample `foot` (`foot.t_s` its time), m/s: never below the
    /// reference's own speed where the reference stays within the tyres, turning and braking
    /// together; lower before a bend it takes faster than they hold. Calls at increasing
    /// `foot.t_s` reuse the preview (about one new reference sample per call).
    ///
    /// # Errors
    /// [`StepError::NonFiniteReference`] for a non-finite `foot` or preview sample.
    pub fn cap_mps(
        &mut self,
        reference: &mut dyn Reference,
        foot: &FlatSample,
        grip: &GovernorGrip,
        params: &Params,
    ) -> Result<f64, StepError> {
        check_reference(foot)?;
        speed_governor(reference, &mut self.cache, foot, grip, params)
    }

    /// The last [`SpeedGovernor::cap_mps`]'s speed envelope at the reference's time `t_s`, m/s:
    /// the cap its backward pass found at the preview's points, interpolated (its square) between
    /// them; infinite beyond the preview's last point (no bend it knows of; the preview reaches
    /// at least the distance to stop in). `None` before the first preview point after that call's
    /// foot, or before any call.
    pub fn envelope_mps(&self, t_s: f64) -> Option<f64> {
        let c = &self.cache;
        let (level, far) = (c.level?, c.w_far?);
        let x = t_s / spacing(level);
        if !x.is_finite() {
            return None;
        }
        let k = x.floor() as i64;
        if k < c.w_low {
            return None;
        }
        if k >= far {
            return Some(f64::INFINITY);
        }
        let (a, b) = (c.w_m2ps2[c.slot(k)?], c.w_m2ps2[c.slot(k + 1)?]);
        // Both weights positive inside the segment, so an infinite W (a straight) stays infinite.
        let f = x - k as f64;
        let w = if f <= 0.0 { a } else { (1.0 - f) * a + f * b };
        Some(w.sqrt())
    }
}

/// The speed governor: the highest speed at the car's point `foot` of the path from which the
/// car can still slow down to what it may drive at every preview point `j` up to
/// `preview_m` ahead:
///
/// ```text
/// W_n = w_n,   W_j = min( w_j, W_{j+1} + 2 b_j Δd_j ),   cap² = W_0,
/// w_j = max(v_j², a_c / |κ_j|)   where the reference's own v_j² |κ_j| ≤ μ g (the car can give it),
/// w_j = a_y / |κ_j|              where it asks more than the tyres have,
/// b_j = min( max(b, β_j), B(W_{j+1} max(|κ_j|, |κ_{j+1}|)) ),
/// ```
///
/// a backward pass over the preview, with `a_y = lateral · μ g`,
/// `a_c = catch_up · μ g` (how fast a late car may catch up in a bend the
/// reference itself takes within the tyres),
/// `b = brake · μ g` ([`GovernorGrip`]), `v_j` and `κ_j` the reference's speed and curvature at
/// preview point `j`, `Δd_j` the arc length of the segment to point `j + 1` (trapezoid over
/// the reference's speed), `β_j` the reference's own braking on it, and `B(a_lat)` the braking
/// the car's tyres allow while they hold the segment's lateral acceleration
/// ([`Params::braking_grip_mps2`] on tyres with `combined` of the grip: the rear
/// axle unloads as the car brakes). Point 0 is the foot itself; points 1 to n are those of a grid
/// fixed in the reference's time ([`PreviewCache`]) after it, 48 at most, the grid's spacing
/// `0.05 · 2^m` s the one that puts 24 to 48 points within the preview's distance at the
/// reference's speed at the foot (kept while it puts 20 to 48 there, so the grid is not remade
/// at every change of speed). The preview reaches at least the
/// distance `v_0² / (2 b)` the car needs to stop from the reference's speed `v_0` at the foot.
/// Where the reference stays within the tyres, braking and turning together, `W_j ≥ v_j²` at
/// every point: the cap never falls below the reference's own plan, however hard the reference
/// brakes, and only bounds how fast a late car may catch up. Where it asks more (an infeasible
/// reference, a race line faster than the car, a reference that brakes at its lateral limit),
/// the car is slowed before the bend, on the straight, where braking costs no lateral grip.
///
/// # Errors
/// [`StepError::NonFiniteReference`] for a non-finite preview sample.
pub(super) fn speed_governor(
    reference: &mut dyn Reference,
    cache: &mut PreviewCache,
    foot: &FlatSample,
    k: &GovernorGrip,
    p: &Params,
) -> Result<f64, StepError> {
    let grip = p.grip_mps2();
    let (a_y, b) = (k.lateral * grip, k.brake * grip);
    let a_c = k.catch_up * grip;
    let allowed = |v: f64, kappa: f64| {
        if kappa == 0.0 {
            return f64::INFINITY;
        }
        if v * v * kappa <= grip { (a_c / kappa).max(v * v) } else { a_y / kappa }
    };
    let v0 = foot.speed_mps();
    // At least the distance the car needs to slow from the reference's speed to rest at the
    // governor's braking rate: a bend beyond the preview is one the car can still brake for.
    let preview = k.preview_m.max(v0 * v0 / (2.0 * b));
    let span = preview / v0.max(1.0);
    // The grid's spacing at a level, s. The level is the one whose grid puts 24 to 48 points
    // within the preview (spacing span / 48 to span / 24), kept until its spacing leaves span /
    // 48 to span / 20, so the grid is not remade at every small change of speed.
    let points = GOVERNOR_SAMPLES as f64;
    let level = match cache.level {
        Some(l) if spacing(l) * points >= span && (l == 0 || spacing(l) * 20.0 <= span) => l,
        _ => {
            let l = (0..GRID_LEVELS).rev().find(|&l| spacing(l) * GOVERNOR_SAMPLES_MIN <= span).unwrap_or(0);
            cache.clear();
            cache.level = Some(l);
            l
        }
    };
    let h = spacing(level);
    let k0 = (foot.t_s / h).floor();
    // A time beyond 2^52 grid points (7 million years at the finest spacing) has no grid index
    // that can be counted on from: as unusable as a non-finite one (and never an overflow).
    if !(k0.is_finite() && k0.abs() < GRID_INDEX_MAX) {
        return Err(StepError::NonFiniteReference);
    }
    let k0 = k0 as i64;
    cache.check(reference, k0, h)?;
    // The reference's braking on the grid's segment the foot is on, as on every other one.
    let (v_before, _) = cache.point(reference, k0, h)?;
    // The farthest grid point within the preview's distance (trapezoid over the speeds).
    let (mut far, mut d, mut v_prev, mut t_prev) = (k0, 0.0, v0, foot.t_s);
    for j in 1..=GOVERNOR_SAMPLES as i64 {
        let (v, _) = cache.point(reference, k0 + j, h)?;
        let t = (k0 + j) as f64 * h;
        d += 0.5 * (v + v_prev) * (t - t_prev);
        if d > preview {
            break;
        }
        (far, v_prev, t_prev) = (k0 + j, v, t);
    }
    let kappa0 = foot.curvature_radpm().abs();
    let w0 = allowed(v0, kappa0);
    if far == k0 {
        return Ok(w0.sqrt());
    }
    let tyres = p.braking_grip(k.combined);
    // The lateral acceleration a steering error `σ` makes per m²/s² of speed², `σ / L`.
    let reserve_per_w = k.steer_error_rad / p.wheelbase_m();
    // Braking allowed on the grid's segment from point `j` to `j + 1` (speeds `vj`, `vn`, the
    // larger |κ| of the two) for the speed² `w_next` at `j + 1`, and the segment's length: the
    // governor's own rate or the reference's (the larger), never harder than the tyres allow
    // while they also hold the segment's lateral acceleration (`Params::braking_grip`, with the
    // share `combined` of the grip, less the reserve `σ w_next / L` for the steering's error;
    // an infinite `w_next`, a straight ahead, leaves no braking to count on, as before).
    //
    // The governor's own rate is `b`, or more at low speed: the braking `a` at which the braked
    // car's yaw mode is still stable up to `√3` times the segment's end speed. Braking moves load
    // off the rear axle and takes the understeer away, `K(a) ≈ K_us (1 − a / a_n)` (`a_n` =
    // `neutral_brake_mps2`), and beyond `a_n` the yaw mode is unstable above the critical speed
    // `sqrt(L / −K(a))`; that speed is `√3 V` at `a = a_n (1 + L / (3 K_us V²))` (on the
    // f1tenth_gym car 2.0 m/s² at 12 m/s, below `b`; 2.6 at 8, 4.1 at 5, 5.5 at 4). With `√2 V`
    // the car slid in the stress sets (the parent module's doc, stop 34).
    let stable_per_w = if k.neutral_brake_mps2 > 0.0 && k.understeer_radpmps2 > 0.0 {
        k.neutral_brake_mps2 * p.wheelbase_m() / (3.0 * k.understeer_radpmps2)
    } else {
        0.0
    };
    let braking = |vj: f64, vn: f64, kappa: f64, w_next: f64, ds: f64| {
        let brake_ref = if ds > 0.0 { ((vj * vj - vn * vn) / (2.0 * ds)).max(0.0) } else { 0.0 };
        let own = if stable_per_w > 0.0 { b.max(k.neutral_brake_mps2 + stable_per_w / w_next) } else { b };
        own.max(brake_ref).min(tyres.at_speed(w_next, kappa, reserve_per_w))
    };
    // Backward from the farthest point over the grid: `W_far = w_far`, then `W_j = min(w_j,
    // W_{j+1} + 2 b_j Δd_j)`. The grid's `W` depend on the grid's points and the farthest one
    // only, so the last run's are kept: where the farthest point moved on (or stayed) and the
    // pass reaches a point whose `W` comes out as the last run's, every nearer one is unchanged
    // and the pass stops there; usually a few points instead of all of them.
    let reuse = cache.w_far.filter(|&f| f <= far && cache.w_low <= k0 + 1);
    let slot = |cache: &PreviewCache, k: i64| cache.slot(k).ok_or(StepError::NonFiniteReference);
    let mut at = slot(cache, far)?;
    let mut w_next = allowed(cache.v_mps[at], cache.kappa_radpm[at]);
    let mut stopped = reuse == Some(far) && cache.w_m2ps2[at] == w_next;
    cache.w_m2ps2[at] = w_next;
    let mut j = far - 1;
    while j > k0 && !stopped {
        let (next, here) = (at, slot(cache, j)?);
        let (vj, vn) = (cache.v_mps[here], cache.v_mps[next]);
        let kappa = cache.kappa_radpm[here].max(cache.kappa_radpm[next]);
        let ds = 0.5 * (vj + vn) * h;
        let wj = allowed(vj, cache.kappa_radpm[here]).min(w_next + 2.0 * braking(vj, vn, kappa, w_next, ds) * ds);
        stopped = reuse.is_some_and(|f| j <= f) && cache.w_m2ps2[here] == wj;
        cache.w_m2ps2[here] = wj;
        (w_next, at) = (wj, here);
        j -= 1;
    }
    cache.w_low = k0 + 1;
    cache.w_far = Some(far);
    // The first point after the foot, then the partial segment from the foot to it (the
    // reference's braking on it: on the grid's whole segment from point k0).
    let first = slot(cache, k0 + 1)?;
    let (v1, w1) = (cache.v_mps[first], cache.w_m2ps2[first]);
    let kappa = kappa0.max(cache.kappa_radpm[first]);
    let brake = braking(v_before, v1, kappa, w1, 0.5 * (v_before + v1) * h);
    let seg = 0.5 * (v0 + v1) * ((k0 + 1) as f64 * h - foot.t_s);
    let cap2 = w0.min(w1 + 2.0 * brake * seg);
    Ok(cap2.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use kfc_bicycle::Circle;

    /// A reference that counts its samples: a circle of `radius_m` at 6 m/s.
    struct Counted {
        samples: usize,
        radius_m: f64,
    }

    impl Reference for Counted {
        fn sample(&mut self, t_s: f64) -> FlatSample {
            self.samples += 1;
            Circle { radius_m: self.radius_m, speed_mps: 6.0 }.sample(t_s)
        }
    }

    fn foot(reference: &mut dyn Reference, t_s: f64) -> FlatSample {
        reference.sample(t_s)
    }

    #[test]
    fn the_next_run_reuses_the_preview_and_gives_the_cap_of_a_fresh_one() {
        let (k, p) = (GovernorGrip::default(), Params::default());
        let mut reference = Counted { samples: 0, radius_m: 4.0 };
        let mut cache = PreviewCache::default();
        let f = foot(&mut reference, 1.0);
        reference.samples = 0;
        let first = speed_governor(&mut reference, &mut cache, &f, &k, &p).unwrap();
        let full = reference.samples;
        assert!(full >= 24, "{full} samples for a new preview");
        // 50 ms later (one run of the governor): the check of one held point and the points
        // that came into the preview.
        let f = foot(&mut reference, 1.05);
        reference.samples = 0;
        let next = speed_governor(&mut reference, &mut cache, &f, &k, &p).unwrap();
        assert!(reference.samples <= 3, "{} samples for the next run", reference.samples);
        let fresh = speed_governor(&mut reference, &mut PreviewCache::default(), &f, &k, &p).unwrap();
        assert_eq!(next, fresh, "held points give the cap that new ones give");
        // A 4 m circle at 6 m/s (9 m/s², within the tyres): a late car may catch up to
        // `governor_catch_up_grip` of the grip.
        let cap = (k.catch_up * p.grip_mps2() * 4.0).sqrt();
        assert!((first - cap).abs() < 1e-9 && (next - cap).abs() < 1e-9, "{first} {next} vs {cap}");
    }

    #[test]
    fn a_foot_at_a_time_beyond_the_grid_is_an_error_not_an_overflow() {
        let (k, p) = (GovernorGrip::default(), Params::default());
        let mut reference = Counted { samples: 0, radius_m: 4.0 };
        for t_s in [1e300, -1e300, f64::MAX, 4e15] {
            let f = FlatSample { t_s, ..foot(&mut reference, 1.0) };
            let r = speed_governor(&mut reference, &mut PreviewCache::default(), &f, &k, &p);
            assert_eq!(r, Err(StepError::NonFiniteReference), "{t_s}");
        }
    }

    #[test]
    fn a_reference_swapped_without_a_reset_is_not_judged_by_the_old_one() {
        let (k, p) = (GovernorGrip::default(), Params::default());
        let mut reference = Counted { samples: 0, radius_m: 4.0 };
        let mut cache = PreviewCache::default();
        let f = foot(&mut reference, 1.0);
        speed_governor(&mut reference, &mut cache, &f, &k, &p).unwrap();
        // The same times, a gentler bend: the cap is the new bend's, as from an empty cache.
        let mut gentle = Counted { samples: 0, radius_m: 40.0 };
        let f = foot(&mut gentle, 1.05);
        let swapped = speed_governor(&mut gentle, &mut cache, &f, &k, &p).unwrap();
        let fresh = speed_governor(&mut gentle, &mut PreviewCache::default(), &f, &k, &p).unwrap();
        assert_eq!(swapped, fresh);
    }

    /// A straight at constant speed `speed_mps` that from `from_s` on tightens to the curvature
    /// `kappa_radpm` over `ramp_s` (0: at once), and stays so. Only the speed and curvature
    /// count for the governor: the heading is kept at 0 (the velocity along x, the centripetal
    /// acceleration along y).
    struct Tightening {
        speed_mps: f64,
        kappa_radpm: f64,
        from_s: f64,
        ramp_s: f64,
    }

    impl Reference for Tightening {
        fn sample(&mut self, t_s: f64) -> FlatSample {
            let v = self.speed_mps;
            let into = t_s - self.from_s;
            let share = if self.ramp_s > 0.0 { (into / self.ramp_s).clamp(0.0, 1.0) } else { f64::from(into >= 0.0) };
            let kappa = self.kappa_radpm * share;
            FlatSample { t_s, x_m: v * t_s, y_m: 0.0, vx_mps: v, vy_mps: 0.0, ax_mps2: 0.0, ay_mps2: v * v * kappa }
        }
    }

    #[test]
    fn the_reserve_for_the_steering_error_grows_with_the_square_of_the_speed() {
        let p = Params::default();
        let with = GovernorGrip::default();
        let without = GovernorGrip { steer_error_rad: 0.0, ..with };
        let cap = |reference: &mut Tightening, k: &GovernorGrip| {
            let f = reference.sample(0.0);
            speed_governor(reference, &mut PreviewCache::default(), &f, k, &p).unwrap()
        };
        // The same bend scaled to 12 and to 4 m/s (its length as the speed squared, so the
        // lateral acceleration at every point of the path is the same): 1.1 μ g at its end, so
        // the car brakes into it while it turns.
        let mut cut = [0.0; 2];
        for (i, v) in [12.0, 4.0].into_iter().enumerate() {
            let mut reference =
                Tightening { speed_mps: v, kappa_radpm: 1.1 * p.grip_mps2() / (v * v), from_s: 0.0, ramp_s: v / 12.0 };
            let (reserved, shared) = (cap(&mut reference, &with), cap(&mut reference, &without));
            assert!(reserved <= shared, "{v} m/s: {reserved} > {shared}");
            cut[i] = 1.0 - reserved / shared;
        }
        assert!(cut[0] > 0.01, "12 m/s: the reserve lowers the cap by {}", cut[0]);
        // 1.5 % at 12 m/s, 0.4 % at 4 m/s: a reserve of one share at every speed would cut both
        // about alike.
        assert!(cut[1] > 0.0 && cut[0] > 3.0 * cut[1], "the cut at 12 m/s ({}) against 4 m/s ({})", cut[0], cut[1]);
        // The share at standstill still counts: a smaller one, a lower cap.
        let mut reference =
            Tightening { speed_mps: 12.0, kappa_radpm: 1.1 * p.grip_mps2() / 144.0, from_s: 0.0, ramp_s: 1.0 };
        let lower = GovernorGrip { combined: without.combined - 0.05, ..without };
        assert!(cap(&mut reference, &lower) < cap(&mut reference, &without), "a smaller share, a lower cap");
    }

    #[test]
    fn slow_the_governor_plans_the_braking_the_yaw_mode_holds_and_fast_its_own_rate() {
        let p = Params::default();
        let with = GovernorGrip::default();
        let without = GovernorGrip { neutral_brake_mps2: 0.0, ..with };
        let cap = |reference: &mut Tightening, k: &GovernorGrip| {
            let f = reference.sample(0.0);
            speed_governor(reference, &mut PreviewCache::default(), &f, k, &p).unwrap()
        };
        // A bend that asks twice the grip, 2.5 m ahead at 5 m/s; the same scaled to 12 m/s (its
        // distance as the speed squared). Slow, the braked car's yaw mode holds more than the
        // governor's own `b` (about 5 m/s² near 3 m/s against 2.1): the cap is higher, the car
        // brakes later. At 12 m/s the bound is close to `b`: the cap hardly moves.
        let mut gain = [0.0; 2];
        for (i, v) in [5.0, 12.0].into_iter().enumerate() {
            let scale = (v / 5.0) * (v / 5.0);
            let mut reference = Tightening {
                speed_mps: v,
                kappa_radpm: 2.0 * p.grip_mps2() / (v * v),
                from_s: 0.5 * scale * 5.0 / v,
                ramp_s: 0.0,
            };
            let (planned, own) = (cap(&mut reference, &with), cap(&mut reference, &without));
            assert!(planned >= own, "{v} m/s: {planned} < {own}");
            gain[i] = planned / own - 1.0;
        }
        assert!(gain[0] > 0.15, "5 m/s: the cap rises by {}", gain[0]);
        assert!(gain[1] < 0.5 * gain[0], "12 m/s: {} against {} at 5 m/s", gain[1], gain[0]);
        // Off without an understeer gradient (the kinematic plant's car): the governor's own rate.
        let kinematic = GovernorGrip { understeer_radpmps2: 0.0, ..with };
        let mut reference =
            Tightening { speed_mps: 5.0, kappa_radpm: 2.0 * p.grip_mps2() / 25.0, from_s: 0.5, ramp_s: 0.0 };
        assert_eq!(cap(&mut reference, &kinematic), cap(&mut reference, &without));
    }

    /// An opening spiral `r(t) (cos t, sin t)`, `r = 2 + t`: its speed and curvature change
    /// along it.
    struct Spiral;

    impl Reference for Spiral {
        fn sample(&mut self, t_s: f64) -> FlatSample {
            let (s, c) = t_s.sin_cos();
            let r = 2.0 + t_s;
            FlatSample {
                t_s,
                x_m: r * c,
                y_m: r * s,
                vx_mps: c - r * s,
                vy_mps: s + r * c,
                ax_mps2: -2.0 * s - r * c,
                ay_mps2: 2.0 * c - r * s,
            }
        }
    }

    #[test]
    fn the_envelope_at_a_preview_point_is_the_cap_a_car_there_would_get() {
        let (k, p) = (GovernorGrip::default(), Params::default());
        let mut governor = SpeedGovernor::default();
        assert_eq!(governor.envelope_mps(1.0), None, "no preview yet");
        let f = Spiral.sample(1.0);
        governor.cap_mps(&mut Spiral, &f, &k, &p).unwrap();
        let (level, far) = (governor.cache.level.unwrap(), governor.cache.w_far.unwrap());
        let h = spacing(level);
        assert_eq!(governor.envelope_mps(0.5), None, "before the preview");
        assert_eq!(governor.envelope_mps((far + 1) as f64 * h), Some(f64::INFINITY), "beyond it");
        let first = (1.0 / h).floor() as i64 + 1;
        let mut checked = 0;
        for j in first..far {
            let t = j as f64 * h;
            let foot = Spiral.sample(t);
            let fresh = speed_governor(&mut Spiral, &mut PreviewCache::default(), &foot, &k, &p).unwrap();
            let envelope = governor.envelope_mps(t).unwrap();
            // The fresh preview from the later point reaches further: the same where the bends
            // beyond the first preview do not limit the cap, never more.
            assert!(envelope >= fresh - 1e-9 || envelope.is_infinite(), "{t}: {envelope} against {fresh}");
            if (envelope - fresh).abs() < 1e-9 {
                checked += 1;
            }
            // Between two points: between their values.
            let mid = governor.envelope_mps(t + 0.5 * h).unwrap();
            let next = governor.envelope_mps(t + h).unwrap();
            assert!(mid >= envelope.min(next) - 1e-12 && mid <= envelope.max(next) + 1e-12, "{t}");
        }
        assert!(checked >= 10, "{checked} preview points matched a fresh cap");
    }
}

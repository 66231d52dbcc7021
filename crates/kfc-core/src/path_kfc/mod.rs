//! `kfc-path`: the flatness controller in the path frame, made for racing speed.
//!
//! The faithful [`Kfc`](crate::Kfc) stays exactly as SPEC section 4. This controller keeps what
//! makes it attractive (a closed-form law through the same flatness inverse
//! [`flatness::inverse`], about a microsecond of CPU (`kfc_path_step` on a shared 2.0 GHz Xeon
//! core: 1.28 µs criterion mean, 1.15 µs median step, 3.9 µs p99, the p99 being the governor's
//! steps; `kfc_step` 0.21, 0.25 and 0.33 µs in the same run),
//! no allocation, no solver) and adds what the measurements on the dynamic single-track plant
//! showed missing at 8-12 m/s:
//!
//! 1. **Delay compensation.** The car acts on a command one control period later (the loop's
//!    delay) and its steering and speed loops lag behind the set points. The controller predicts
//!    its state `τ = delay_s` ahead with the kinematic bicycle ([`model::rk4_step`]) under the last
//!    command, and tracks the reference at `t + τ` from there.
//! 2. **Path-frame feedback.** Errors are split along the reference's unit tangent `T` and normal
//!    `N`: `e_s = (f_d − f̂)·T`, `e_n = (f_d − f̂)·N` and their rates from `ḟ_d − ḟ̂`. The
//!    cross-track error, which is what rmse_p and ε measure, gets the stiff gains (`ω_n`); the
//!    along-track error, which only shifts time, gets soft ones (`ω_s`), so a late car does not
//!    cut the corner to catch up.
//! 3. **Rear-axle slip.** The kinematic model says the rear axle moves along the heading. On a
//!    car with tyres it slides outward in a turn by the rear slip angle `α_r = K_r a_y`
//!    (`K_r = 1 / (μ g C_Sr)`: 0.09 rad at 5 m/s², enough for a derivative gain `2 ω_n V α_r` of
//!    several m/s² of false correction). The controller takes the velocity direction as
//!    `θ_v = θ − K_r V² κ` (κ the reference curvature) for the error rates and the inverse of `A`.
//! 4. **Decoupled speed channel.** The flatness inverse gives `V̇ = U·(cos θ, sin θ)`: a car
//!    pointing into the turn to correct an outward error is told to accelerate, at the tyre limit
//!    the wrong way. `V̇ = u_s` (the along-track component) instead.
//! 5. **Integral cross-track action and understeer feed-forward.** A tyre that slips needs more
//!    steering than `atan(L κ)` for the same curvature; the steering adds `K_us a_y`
//!    (`a_y = V² tan δ / L`, `K_us` the understeer gradient) and a bounded integral of `e_n`
//!    removes what remains.
//! 6. **Yaw damping.** Near the tyre limit the car's yaw is lightly damped: in Silverstone's and
//!    Oschersleben's S-bends it kept rotating after the steering had reversed and spun. The
//!    yaw rate `ψ̇` is the least-squares slope of the last six measured headings (less the
//!    kinematic yaw rate; the private module `yaw`, whose doc has the measurements that chose it); against the steady yaw
//!    rate of the tracking law's own steering, `r_d = V tan δ_track / (L + K_us V²)`, the steering adds
//!    `−K_ψ (ψ̇ − r_d) L / V`, a counter-steer that cancels a fraction `K_ψ` of the excess yaw
//!    rate. Comparing with `δ_track` (not with the final command) keeps the counter-steer out
//!    of its own reference; comparing with the command made an algebraic loop that went unstable
//!    from `K_ψ ≈ 1.4`. The excess `e = ψ̇ − r_d` is first shrunk by the fit's own noise `σ`
//!    (measured from its residuals): the damping acts on `e · e² / (e² + (n σ)²)`, `n =
//!    yaw_shrink_sigmas`, so the heading noise is not counter-steered (the steering's chatter)
//!    and a slide is. The counter-steer applied is the mean of this step's and the last step's
//!    (a zero at the Nyquist frequency, where the fit's noise changes most from one step to the
//!    next and the car's yaw cannot follow), faded in from 1 m/s to `yaw_damping_full_mps`.
//! 7. **Rate limits.** The steering command moves at most `steer_rate_max · dt` per step (the
//!    actuator cannot follow faster, and a saturated steering loop adds lag), and `V̇` at most
//!    `jerk_max · dt`.
//! 8. **Path projection.** On an infeasible reference the car falls metres behind the time law;
//!    errors at the time-indexed point then point across the bend and the car cuts it. The
//!    cross-track error is taken instead at the foot of the perpendicular (Newton's method on the
//!    reference time, [`nearest_sample`], warm-started from the last step), with its rate the
//!    car's velocity across the path and the feed-forward the car's own centripetal acceleration
//!    `V_s² κ / (1 + κ e_n)` on the parallel curve it drives (κ averaged over
//!    `curvature_window_s` against the waypoints' curvature ripple). The along-track channel
//!    follows the path's own speed profile where the car is, plus a catch-up on the time law's
//!    lag bounded by `catch_up_mps`.
//! 9. **Speed governor with curvature preview** ([`governor::speed_governor`]). The speed command stays
//!    below what the car may drive at every point of the next `governor_preview_m`: where the
//!    reference's own plan stays within the tyres (`v² |κ| ≤ μ g`, μ of the vehicle
//!    [`Params`]), at least the reference's speed, however hard the reference brakes, and a late
//!    car may catch up to `governor_catch_up_grip · μ g` of lateral acceleration; where it
//!    asks more, `a_y = governor_lateral_grip · μ g`, braking for it at
//!    `governor_brake_grip · μ g` (or the reference's own braking where that is harder). So on a
//!    feasible reference, planned with any a_max, or on a race line, the governor only bounds
//!    how fast a late car catches up, and an infeasible one is slowed before the bends it cannot
//!    take and made up on the straights.
//! 10. **Speed-loop lead.** A car's own speed loop lags its set point (the f1tenth_gym's P loop,
//!     `a = k (v_cmd − v)`, by `V̇ / k`: 1 m/s at 5 m/s² when speeding up, `k = 10 a_max / v_max`).
//!     The speed command is the along-track speed the law asks now, `v_p + c` (the path's speed
//!     where the car is plus the catch-up), led by `τ a_p` with `τ = 1 / k` (`speed_lead_up_s`,
//!     `speed_lead_down_s`) and `a_p` the reference's own planned acceleration: on that loop the
//!     car's speed is then `v_p + c` itself. Issue 20: the speed command used to be the
//!     integrated `V̇` (as in the KFC), which on references with acceleration steps (infinite
//!     jerk at the switches) fell behind the car's own speed by up to 0.3 m/s after each switch,
//!     so the car ran 0.2-0.4 m/s slow while the reference accelerated. The catch-up is not led,
//!     so a late car is not pushed harder. `a_p` is the mean planned acceleration over the next
//!     `speed_lead_up_s / 2` (`PathKfc::speed_lead`): a reference planned elsewhere has bumps of
//!     9-10 m/s² at its acceleration switches, and the lead of the acceleration at the point
//!     spun the car. Where the governor's cap holds the car, the lead is the cap's own (its
//!     rate between two runs times `τ`; rising, at most the plan's lead). Before, the lead was
//!     added below the cap and the cap clipped it: out of every bend, where the cap sits just
//!     above the reference's speed, the car lost the lead and ran 0.3 m/s slow (Oschersleben
//!     at 12 m/s: 2.5 m rmse_t).
//! 11. **Braking floor** (stop 34). The speed command never asks the speed loop to brake
//!     faster than the tyres allow while they turn: it stays at least `(speed_lead_down_s + dt)
//!     B` below the car's speed (the predicted one, or the measured one where that is lower),
//!     `B` the braking [`Params::braking_grip_mps2`] of tyres with `command_brake_grip` (1: the
//!     whole grip) less the steering error's reserve allows at the car's `V² κ`, and at least the
//!     governor's `governor_brake_grip · μ g`. It holds the set point up to the governor's cap
//!     at most (not the cap's lead): the governor plans within its share and still slows a car
//!     its tyres cannot hold. What it removes is a car following a reference's own braking, or
//!     the cap's lead, beyond what the rear axle holds in a bend (measured below, stop 34).
//!
//! With `U = u_s T + u_n N`, `u_s = a_p + 2 ω_s (v_p + c − V_s)` (`a_p`, `v_p` the path profile's
//! acceleration and speed at the foot, `c = clamp(g e_s + (g_far − g) f sgn(e_s) max(|e_s| − e_0, 0), ±catch_up_mps)`
//! the catch-up, `g = catch_up_gain_per_s`, `g_far = catch_up_far_gain_per_s` beyond `e_0 =
//! catch_up_near_m`, `f = clamp(1 − v_p² |κ| / (catch_up_far_lateral_grip · μ g), 0, 1)`),
//! `u_n = V_s² κ/(1 + κ e_n) + 2 ω_n ė_n + ω_n² e_n + K_n,i ∫e_n`, the flatness inverse at `θ_v` and
//! the predicted speed gives `δ_kin`; then `δ_track = δ_kin + K_us V² tan δ_kin / L`,
//! `δ = δ_track − K_ψ (ψ̇ − r_d) L / V` (the mean of two steps', faded in between 1 and
//! `yaw_damping_full_mps` 4 m/s), `V̇ = u_s` (the
//! acceleration of the command and the predictor's). Gains are critically damped (`K_d = 2 ω`,
//! `K_p = ω²`). The speed command is `v_p + c`, held within `speed_window_mps` of the measured
//! speed and below the governor's cap, plus the lead `τ a_p` of item 10. With `projection =
//! false` the errors are those of item 2 at the time-indexed point (the feed-forward `a_d·N`).
//!
//! # What the measurements showed
//!
//! Issue 11 (references planned with any a_max, race lines, realistic sensing) chose the
//! governor of item 9, the lead of item 10 and `delay_s`; `scripts/kfc-path-ablation` measures
//! each against the defaults on all those tables at once, with its configurations in
//! `docs/kfc-path-ablation/`, and writes the table of `docs/kfc-path-ablation.md`. In short
//! (Table I at a_max 5 m/s², 3 runs per cell, mean over the 12 cells): the governor of issue 7,
//! which planned its own braking at 2 m/s² and a_y 8.5 m/s² everywhere, gave rmse_t 0.25-0.67 m
//! (1.38 m on Monza at 12 m/s before the friction ellipse of the feasible law); the governor of
//! item 9 brought it to 0.18-0.32 m; the lead of item 10 to 0.02-0.10 m. Leading the whole `V̇`
//! instead of the planned acceleration pushed a late car into the bends of the infeasible Monza
//! at 10 m/s (ε 1.9 m). `delay_s` 0.02 is best with one period of delay and spins the car with
//! three (`--sensing realistic`: 10 of 12 Table I cells, 7 of 12 race lines); 0.04 costs Table
//! II a cell; 0.03 completes them all.
//!
//! Issue 20 chose the yaw-rate estimate of item 6; its measurements are in the doc of the
//! private module `yaw` (`src/path_kfc/yaw.rs`). It also chose the lead of item 10 (its mean
//! planned acceleration, and the cap's own lead) and `governor_catch_up_grip`, on the 16
//! references of `../shared/references/` that another tool planned (Table X: the paper's
//! forward-backward law at a_max 5 m/s² and 0.8 μ g, and constant time per waypoint). Measured
//! with `kfc grid --tables X --runs 5 --controllers kfc-path --json` (seed 1 unless said;
//! feasible: the 8 `*_feasible_*` references, runs completed and mean rmse_t in m, the worst
//! reference in brackets; infeasible: runs completed):
//!
//! | version | feasible | infeasible | realistic sensing: feasible, infeasible | μ × 0.95: feasible | realistic, μ × 0.95: feasible |
//! | --- | --- | --- | --- | --- | --- |
//! | before (lead of the acceleration at the point, below the cap) | 40/40, 0.77 (Oschersleben 12: 2.49) | 40/40 | 38/40, 40/40 | | |
//! | mean lead, not clipped by the cap | 40/40, 0.43 (1.00) | 40/40 | 37/40, 40/40 | 35/40 | 34/40 |
//! | and `governor_catch_up_grip` 0.88 | 40/40, 0.27 (0.51) | 40/40 | 40/40, 40/40 | | |
//! | 0.9 (the default) | 40/40, 0.23 (0.43) | 40/40 | 40/40, 40/40 (seed 11 too) | 40/40 | 38/40 |
//! | 0.93 | 40/40, 0.19 (0.32) | 40/40 | 40/40, 40/40; seed 11: 39/40 | 40/40 | 35/40 |
//! | 0.97 | 40/40, 0.16 (0.26) | 40/40 | 35/40, 40/40 | 40/40 | |
//! | 1.0 | 40/40, 0.14 (0.23) | 40/40 | 32/40, 39/40 | 35/40 | |
//!
//! The lead of the acceleration at the point, not clipped by the cap, spun the car on IMS at
//! 12 m/s in 3 of 3 runs, and the lead over the whole `speed_lead_up_s` cost Table I at a_max
//! 5 m/s² 12 mm of rmse_t (the half window 4 mm). The more a late car may use of the grip, the
//! closer it keeps to the time law, up to a cliff between 0.93 and 0.97 where the realistic
//! sensing spins it; 0.9 is the one that completed every run of every column. Tables I and R
//! (a_max 2 and 5, both sensings) and the paper grid's Tables I-IV stay within 1 mm of rmse_p
//! and 4 mm of rmse_t per table mean. With a braking bound in the bend instead (the speed
//! command never below `v − τ_down B(v² κ)`, `B` the braking the tyres allow while they turn)
//! the feasible mean was 0.18-0.20 m, but it held cars in chicanes they could not take
//! (Monza at 8 m/s, constant time per waypoint) and lost 26 of 40 feasible runs with realistic
//! sensing: not kept.
//!
//! Stop 28 (issue 20) added the shrinkage of the yaw damping by the yaw-rate fit's own noise
//! (item 6, `yaw_shrink_sigmas`: race-line steps at the steering rate limit 19 % → 5 %, and
//! realistic sensing's feasible Table X mean rmse_t 0.85 → 0.24 m; measurements in the doc of
//! the private module `yaw`) and the governor's preview grid fixed in the reference's time with
//! `governor_combined_grip` 0.8 (Table X feasible 0.232 → 0.230 m, infeasible 8.63 → 7.97 m, 160
//! of 160 feasible runs with realistic sensing over 20 seeds; measurements in the doc of the
//! private module `governor`).
//!
//! Stop 32 (issue 20) made the counter-steer the mean of two steps' and faded it in up to 4 m/s
//! instead of 3 (`yaw_damping_full_mps`): the steps at the steering rate limit on Tables R and I
//! with default sensing 4.7-7.9 % → 0.5-2.0 % of a table's steps (worst cell 12.4 % → 3.5 %),
//! with realistic sensing 22-27 % → 11-16 %, every run kept and no table's rmse_p up by more
//! than 0.1 mm (measurements in the doc of the private module `yaw`).
//!
//! Stop 32 also made the catch-up close a real lag faster. On Table X the car loses 0.2-0.4 m
//! in each braking zone where the reference brakes harder than the governor lets it while
//! turning, and, with the one gain of 1.5 /s, made it up only over the following bends: on
//! Oschersleben at 12 m/s it ran 0.2-0.8 m behind the whole lap (along-track RMS 0.47 m; the
//! lag grew by 1.63 m in total while the reference braked and shrank by 1.62 m while it
//! accelerated). The lag beyond `catch_up_near_m` (0.1 m) now gets `catch_up_far_gain_per_s`
//! (4 /s) where the path is straight, faded out as the plan's lateral acceleration at the car's
//! point reaches `catch_up_far_lateral_grip` (half the grip); within the band, and in bends, the
//! gentle gain alone, so the race lines and the paper's references, whose along-track errors
//! stay within a few centimetres, are tracked as before. Measured with `kfc grid --tables X
//! --references ../shared/references --runs 5 --controllers kfc-path --json` (the 8 feasible
//! references: runs completed, mean rmse_t in m, worst in brackets; Tables R and I at a_max 2
//! and 5 with both sensings, 3 runs; "μ × 0.95": `--plant-mu-scale 0.95 --sensing realistic`):
//!
//! | catch-up | X default | X realistic | X realistic, seed 11, 10 runs | X, three periods of delay | X μ × 0.95 | Tables R, I |
//! | --- | --- | --- | --- | --- | --- | --- |
//! | one gain 1.5 /s (before) | 40/40, 0.230 (0.463) | 40/40, 0.244 (0.468) | 80/80, 0.237 (0.472) | 40/40, 0.234 | 36/40 | |
//! | one gain 2.4 /s | 40/40, 0.192 (0.350) | 40/40, 0.203 | | | | rmse_p +0.1-0.3 mm per table (5 runs), in a cell +1.3 mm and ε +12 mm |
//! | one gain 3 /s | 40/40, 0.180 (0.318) | 40/40, 0.186 | | 40/40, 0.176 | | rmse_p +0.2-0.4 mm per table |
//! | 4 /s beyond 0.1 m, everywhere | 40/40, 0.182 (0.317) | 40/40, 0.187 | 80/80, 0.183 | 40/40, 0.177 | **31/40** (Monza 12: 0 of 5) | unchanged |
//! | **4 /s beyond 0.1 m on straights (the default)** | 40/40, **0.201 (0.365)** | 40/40, 0.212 (0.361) | 80/80, 0.204 (0.356) | 40/40, 0.200 | 36/40 | unchanged (per cell within 0.06 mm of rmse_p, 0.1 ms of lap time) |
//!
//! Everywhere, the far gain sped a late car with 5 % less grip than the controller assumes out
//! of Monza's chicane at 12 m/s faster than the reference while it still turned, and it ran
//! wide; on straights only it completes what the one gain completed. The paper grid's Tables
//! I-IV keep every run they completed, with both sensings (Table II with realistic sensing,
//! seeds 1 and 11, 10 runs: 257 of 280 against 254). On Table X the NMPC is now ahead of `kfc-path` on
//! Oschersleben 8 (0.227 against 0.277 m) and Silverstone 8 (0.197 against 0.200 m) only, of
//! the eight feasible references (before: also on Monza 8 and Oschersleben 12). `kfc-path` is
//! still above the 0.20 m on four of the eight (Monza 12 0.218, Oschersleben 8 and 12
//! 0.277 and 0.365, Silverstone 12 0.286; Silverstone 8 0.1996): the braking zones' loss
//! itself, which `governor_combined_grip` sets (module doc of `governor`).
//!
//! Stop 33 (issue 20) split that margin in two: the share `governor_combined_grip` 0.85 at
//! standstill, less the lateral acceleration `V² σ / L` of a steering error `σ` =
//! `governor_steer_error_rad` (0.0025 rad) at the speed the governor allows: 0.74 of the grip at
//! 12 m/s, where IMS's bends need the margin, 0.80-0.83 at 8-5 m/s, where the slow references
//! lost their time. Table X's feasible mean rmse_t 0.201 → 0.177 m with default sensing (worst
//! 0.365 → 0.296), 0.212 → 0.184 with realistic, 0.200 → 0.173 with three periods of delay;
//! with the road's μ 5 % low and realistic sensing every run completes (40 of 40, 36 before);
//! Tables R and I within 0.3 mm of rmse_t and rmse_p per cell (module doc of `governor`). Per
//! reference (5 runs, default sensing) IMS 12 0.114 → 0.131 m, the seven others 2-18 % lower;
//! the NMPC is ahead on one of the eight only (Oschersleben 8, 0.227 against 0.229 m), and
//! `kfc-path` is still above 0.20 m on three (Oschersleben 8 and 12 0.229 and 0.296,
//! Silverstone 12 0.261).
//!
//! Stop 34 (issue 20) added the braking floor of item 11, and the governor plans its own braking
//! (where the reference does not brake) up to what the braked car's yaw mode holds at low speed
//! (`governor_neutral_brake_mps2`, module doc of `governor`): 2.6 m/s² at 8 m/s, 4.1 at 5,
//! where it was 2.1 at every speed, so the cap falls later and steeper before a bend the
//! reference brakes into beyond the tyres. References planned the way `../shared/references/`
//! says, on tracks this project had not driven (the four paper tracks reversed, reversed and
//! 1.3 times larger, and 0.75 times smaller; V_max 8 and 12 m/s, 24 references), showed cars
//! that slid with realistic sensing where the reference brakes into a bend. Measured with
//! `kfc grid --tables X --references DIR --runs N --controllers kfc-path --json` (before → now;
//! "real": `--sensing realistic`):
//!
//! | set | before | now |
//! | --- | --- | --- |
//! | X feasible, 5 runs: mean rmse_t (worst) | 0.177 (0.296) | **0.164 (0.276)** |
//! | the same, real | 0.184 (0.301) | 0.167 (0.271) |
//! | the same, real, seed 11, 10 runs | 80/80, 0.181 | 80/80, 0.169 |
//! | the same, `--delay-steps 3` | 0.173 | 0.158 |
//! | the same, `--plant-mu-scale 0.95`, real / default | 0.214 / 0.198 | 0.192 / 0.184 |
//! | X infeasible, 5 runs, default / real: mean rmse_t | 7.82 / 7.97 | 5.72 / 5.83 (all complete) |
//! | the 24 new references, real, seeds 1, 101, 201, 301 × 10 runs | 947/960 completed, 45 left the track | 948/960, **27** |
//! | the same, default sensing, 10 runs: mean rmse_t | 240/240, 0.185 | 240/240, 0.171 |
//! | paper Table II, 3 runs: rmse_t default; laps real | 11.80; 37/42 | 8.79; 40/42 |
//!
//! Tables R and I (a_max 2 and 5, both sensings, 3 runs) per cell: rmse_t within 0.05 mm,
//! rmse_p within 0.18 mm, ε within 0.43 mm (Table R with realistic sensing, Silverstone 1.0), the
//! lap time within 0.01 ms. Per reference (5 runs, default sensing) Oschersleben 8 0.229 →
//! 0.204 m, Oschersleben 12 0.296 → 0.276, Silverstone 12 0.261 → 0.241, Silverstone 8 0.170
//! → 0.149, Monza 12 0.193 → 0.180, Monza 8 0.111 → 0.101, IMS 12 and 8 unchanged (0.131,
//! 0.027): three of the eight still above 0.20 m. Tried and not kept:
//! the yaw bound at `√2 V` (X 0.147 m, but with realistic sensing of seed 11 78 of 80 runs, and
//! with three periods of delay Silverstone 12 spun in one of five, rmse_t 0.303); at `2 V`
//! 0.169 m; the governor's planned braking at 0.5 μ g at every speed (0.145 m, but 29 of 480
//! runs of the new references left the track, 21 before), at 0.6 μ g 38 of 40 Table X runs with
//! realistic sensing; the braking floor over the governor's cap too (Table II with realistic
//! sensing 42 of 42, but a car at 8 m/s in a bend the tyres cannot hold was no longer capped at
//! once); the governor's share (0.85) for the floor, where the car may not brake at all in a
//! bend taken at 0.85 μ g (3 of 72 runs of the new references lost with realistic sensing, 1
//! without the floor); and a floor from the measured speed alone, which with three periods of
//! delay is 30 ms old: from 14 m/s the car braked at about 6.2 m/s² where the reference asked
//! 7 and passed it. Still open: a reference whose centre line has a kink (the 1.3 times larger
//! reversed Silverstone at 8 m/s) excites a steering oscillation with realistic sensing that
//! slides 7 of 20 runs (seeds 1 and 101); a curvature window of 0.3 s (`curvature_window_s`)
//! removes it but costs Tables R and I about 1 mm of rmse_t and rmse_p, and a smaller
//! `yaw_damping` slides the 12 m/s references instead.
//!
//! Issue 7's measurements, with the law of that version (no lead, the older governor, settings
//! since renamed: its `lateral_accel_max_mps2` 8.5 is `governor_lateral_grip` 0.83 here):
//!
//! On the dynamic plant (friction-limited tyres, 10 ms actuator delay, estimator noise), Tables I
//! (feasible, V_max 8/10/12 on IMS, Monza, Silverstone, Oschersleben) and II (infeasible, 5-12
//! m/s) of the paper grid, 3 runs per cell, one setting changed from the defaults at a time
//! (`kfc grid --paper --tables I --runs 3 --controllers kfc-path --config p.toml` with the change
//! in `[kfc_path]`; rmse in m):
//!
//! | variant | I: runs completed | I: cells with ε < 0.8 m | I: mean rmse_p | I: mean rmse_t | II: runs completed | II: cells with ε < 0.8 m | II: mean rmse_p | II: mean rmse_t |
//! | --- | --- | --- | --- | --- | --- | --- | --- | --- |
//! | defaults | 36/36 | 12/12 | 0.038 | 0.09 | 42/42 | 14/14 | 0.048 | 10.23 |
//! | `yaw_damping = 0` | 28/36 | 7/12 | 0.337 | 4.02 | 35/42 | 6/14 | 0.330 | 15.04 |
//! | `rear_slip_radpmps2 = 0` | 36/36 | 11/12 | 0.189 | 0.27 | 40/42 | 12/14 | 0.213 | 11.53 |
//! | `delay_s = 0` | 18/36 | 2/12 | 0.802 | 13.80 | 19/42 | 3/14 | 0.794 | 28.22 |
//! | `understeer_radpmps2 = 0` | 36/36 | 12/12 | 0.052 | 0.11 | 42/42 | 14/14 | 0.061 | 10.29 |
//! | `decouple_speed = false` | 36/36 | 12/12 | 0.038 | 0.09 | 42/42 | 14/14 | 0.047 | 10.23 |
//! | `k_i = 0` | 36/36 | 12/12 | 0.038 | 0.10 | 42/42 | 14/14 | 0.049 | 10.23 |
//! | ω_n 3 | 36/36 | 12/12 | 0.060 | 0.11 | 42/42 | 14/14 | 0.069 | 10.28 |
//! | ω_n 4 | 36/36 | 12/12 | 0.043 | 0.10 | 42/42 | 14/14 | 0.052 | 10.23 |
//! | ω_n 5 | 36/36 | 12/12 | 0.034 | 0.09 | 42/42 | 14/14 | 0.047 | 10.23 |
//! | ω_n 6 | 36/36 | 12/12 | 0.029 | 0.09 | 41/42 | 12/14 | 0.097 | 10.04 |
//! | `projection = false` | 36/36 | 12/12 | 0.040 | 0.10 | 18/42 | 4/14 | 0.935 | 10.91 |
//! | governor off (`lateral_accel_max_mps2 = 0`) | 36/36 | 12/12 | 0.039 | 0.10 | 20/42 | 4/14 | 0.611 | 1.76 |
//! | `catch_up_mps = 0.5` | 36/36 | 12/12 | 0.038 | 0.09 | 42/42 | 14/14 | 0.044 | 13.83 |
//! | `catch_up_gain_per_s = 0.5` | 36/36 | 12/12 | 0.037 | 0.13 | 42/42 | 14/14 | 0.048 | 10.34 |
//! | the previous version (no yaw damping, slip, decoupling, projection or governor; ω_n 3) | 33/36 | 3/12 | 0.389 | 1.97 | 20/42 | 3/14 | 0.744 | 12.45 |
//!
//! (The governor runs every fifth step, see `GOVERNOR_PERIOD`; every step gave the same table
//! within 0.01 m.) Yaw damping is what completes every feasible cell: without it the car spins
//! in the S-bends of Silverstone and Oschersleben, whatever the other gains (sweeps of ω_n, K_r,
//! braking and lateral-acceleration limits and a curvature-smoothing window each left 1 to 3
//! cells failing).
//! `K_ψ` works from about 2.4 to 4 and fails from 6 (the loop through the 20 ms heading filter
//! and the actuator delay); 3 sits in the middle. The slip direction then cuts rmse_p by five,
//! and the delay compensation is essential. The projection and the governor together complete
//! every infeasible run; either alone leaves more than half of them spun off. The governor's
//! `a_y,max` 8.5 with a gentle 2 m/s² planned braking and a dense preview (24 samples over 15 m)
//! was the best of a sweep over 7-8.5 m/s², 1.5-6 m/s² and 15-30 m (sparser previews miss the
//! tight bends between their samples). The speed decoupling and the integral no longer change
//! these grids (before yaw damping, `decouple_speed = false` lost a third of the cells); the
//! integral stays for what the simulator does not have, a steady bias such as a steering trim
//! offset. ω_n tracks tighter as it rises, but at 5 one infeasible cell of the 5-run grid averaged
//! ε above 0.8 m (seed 1 and seed 21) and at 6 two cells; the default is 4.5. A catch-up gain of
//! 1.5 /s (against 0.5) cuts Table I's rmse_t from 0.13 to 0.09 m and the infeasible IMS lap's at
//! 12 m/s from 0.84 to 0.46 m, below the paper's best 0.79 m; 2 /s spun one Monza run at 12 m/s
//! (seed 21). The defaults were checked with seeds 1, 11 and 21: all 130 runs of Tables I and II
//! complete each time, with a cell-mean ε of at most 0.66 m. The infeasible rmse_t is the time
//! law's own: the car keeps to the track and arrives late (rmse_t about 70 m at 12 m/s on Monza,
//! whose reference lap is far faster than the car can drive).

// Trig without std; when std is linked (tests), its inherent f64 methods shadow the trait.
#[allow(unused_imports)]
use num_traits::Float;

use kfc_bicycle::{FlatSample, Input, Params, Reference, State, model, nearest_sample};

use crate::controller::{check_inputs, check_reference, step_dt};
use crate::{Controller, Output, SettingsError, StepError, flatness};

mod command;
mod governor;
mod settings;
mod yaw;
pub use governor::GOVERNOR_PERIOD;
pub use governor::{GovernorGrip, SpeedGovernor};
use governor::{PreviewCache, speed_governor};
pub use settings::PathSettings;
use yaw::YawSlope;

/// Half width of the time window searched for the projection around its last value, s.
const PROJECTION_WINDOW_S: f64 = 2.0;
/// Newton steps of the projection per control step (warm-started, one or two suffice).
const PROJECTION_ITERATIONS: usize = 3;
/// Along-path step below which the projection stops refining, m: a tenth of a millimetre, fifty
/// times below the position noise of the simulator's estimator, and it saves the projection's
/// last sample in most steps (warm-started, Newton's first step leaves about that).
const PROJECTION_TOLERANCE_M: f64 = 1e-4;

/// Time constant of the filter on the yaw-rate fit's noise, s: the estimator's noise level
/// changes with the localisation, not from step to step, and a slow filter keeps the residuals
/// of a car whose yaw accelerates (a slide starting) from widening the shrinkage at once.
const YAW_NOISE_FILTER_S: f64 = 1.0;

/// Shortest arc over which the curvature window takes the heading change (below it, a reference
/// nearly standing still, the curvature at the projection), m.
const CURVATURE_ARC_MIN_M: f64 = 1e-3;
/// Slowest speed at an end of the curvature window whose direction is the path's heading, m/s.
const CURVATURE_SPEED_MIN_MPS: f64 = 1e-3;

/// The path-frame flatness controller (`kfc-path`); see the module doc for the law.
///
/// # Allocation
/// None.
#[derive(Clone, Debug)]
pub struct PathKfc {
    params: Params,
    settings: PathSettings,
    v_cmd_mps: f64,
    v_dot_mps2: f64,
    steer_rad: f64,
    integral_m_s: f64,
    last_t_s: Option<f64>,
    /// Last measured position, for the lateral-velocity estimate.
    last_p: Option<[f64; 2]>,
    /// Filtered body-frame lateral velocity, m/s.
    v_lat_mps: f64,
    /// Reference time of the last projection, s.
    t_proj_s: Option<f64>,
    /// Last measured heading, for the yaw-rate estimate, rad.
    last_theta_rad: Option<f64>,
    /// The residual headings (measured minus kinematic) the yaw rate is fitted to.
    yaw_slope: YawSlope,
    /// Filtered yaw rate minus the kinematic yaw rate of the last command, rad/s.
    yaw_excess_radps: f64,
    /// The variance of the yaw-rate fit from its residuals, filtered over
    /// [`YAW_NOISE_FILTER_S`], (rad/s)².
    yaw_noise_var: f64,
    /// The last steering of the tracking law alone (before the yaw damping and the limits), rad.
    steer_track_rad: f64,
    /// The yaw damping's counter-steer of the last step (before the mean of item 6), rad.
    counter_steer_rad: f64,
    /// The governor's last speed cap, m/s.
    governor_cap_mps: f64,
    /// Rate of change of the governor's cap between its last two runs (bounded by the car's
    /// `accel_max_mps2`; 0 when either was infinite), m/s².
    governor_rate_mps2: f64,
    /// Steps until the governor runs again.
    governor_countdown: u8,
    /// The governor's preview samples, kept between its runs.
    preview: PreviewCache,
}

impl PathKfc {
    /// A controller for vehicle `params` with tuning `settings`.
    ///
    /// # Errors
    /// [`SettingsError`] naming the bad field of either.
    pub fn new(params: Params, settings: PathSettings) -> Result<Self, SettingsError> {
        params.validate()?;
        settings.validate()?;
        Ok(Self {
            params,
            settings,
            v_cmd_mps: 0.0,
            v_dot_mps2: 0.0,
            steer_rad: 0.0,
            integral_m_s: 0.0,
            last_t_s: None,
            last_p: None,
            v_lat_mps: 0.0,
            t_proj_s: None,
            last_theta_rad: None,
            yaw_slope: YawSlope::default(),
            yaw_excess_radps: 0.0,
            yaw_noise_var: 0.0,
            steer_track_rad: 0.0,
            counter_steer_rad: 0.0,
            governor_cap_mps: f64::INFINITY,
            governor_rate_mps2: 0.0,
            governor_countdown: 0,
            preview: PreviewCache::default(),
        })
    }

    /// The tuning in use.
    pub fn settings(&self) -> &PathSettings {
        &self.settings
    }

    /// Retune live; rejected (and nothing changed) when invalid.
    ///
    /// # Errors
    /// [`SettingsError`] naming the bad field.
    pub fn set_settings(&mut self, settings: PathSettings) -> Result<(), SettingsError> {
        settings.validate()?;
        self.settings = settings;
        Ok(())
    }

    /// The state `delay_s` ahead under the last command ([`model::predict`]: the kinematic
    /// bicycle, RK4 in steps of at most [`model::PREDICT_STEP_MAX_S`]).
    fn predict(&self, state: &State) -> State {
        if self.last_t_s.is_none() {
            return *state;
        }
        let u = Input { a_mps2: self.v_dot_mps2, delta_rad: self.steer_rad };
        model::predict(&self.params, state, &u, self.settings.delay_s)
    }
}

impl Controller for PathKfc {
    fn name(&self) -> &'static str {
        "kfc-path"
    }

    fn reset(&mut self, t_s: f64, state: &State) {
        self.v_cmd_mps = if state.v_mps.is_finite() { state.v_mps } else { 0.0 };
        self.v_dot_mps2 = 0.0;
        self.steer_rad = 0.0;
        self.integral_m_s = 0.0;
        self.last_t_s = if t_s.is_finite() { Some(t_s) } else { None };
        self.last_p = None;
        self.v_lat_mps = 0.0;
        self.t_proj_s = None;
        self.last_theta_rad = None;
        self.yaw_slope.clear();
        self.yaw_excess_radps = 0.0;
        self.yaw_noise_var = 0.0;
        self.steer_track_rad = 0.0;
        self.counter_steer_rad = 0.0;
        self.governor_cap_mps = f64::INFINITY;
        self.governor_rate_mps2 = 0.0;
        self.governor_countdown = 0;
        self.preview.clear();
    }

    fn step(&mut self, t_s: f64, state: &State, reference: &mut dyn Reference) -> Result<Output, StepError> {
        // A failed step leaves the controller as it was (its filters, projection and governor
        // included): the state is a few hundred bytes, copied, not allocated.
        let before = self.clone();
        let out = self.advance(t_s, state, reference);
        if out.is_err() {
            *self = before;
        }
        out
    }
}

/// The path-frame virtual input of one step: along-track `u_s` and cross-track `u_n` parts.
struct PathInput {
    /// Along-track virtual acceleration, m/s².
    u_s: f64,
    /// The along-track speed the law asks of the car now (the path's speed where the car is,
    /// plus the catch-up), m/s.
    v_des: f64,
    /// Cross-track feed-forward acceleration, m/s².
    u_n_ff: f64,
    /// Rate of the cross-track error, m/s.
    de_n: f64,
}

impl PathKfc {
    /// One step of the law (module doc); on error the caller restores the state.
    fn advance(&mut self, t_s: f64, state: &State, reference: &mut dyn Reference) -> Result<Output, StepError> {
        check_inputs(t_s, state)?;
        let k = self.settings;
        let p = self.params;
        let dt = step_dt(self.last_t_s, t_s, k.dt_s);
        self.update_estimates(state, dt);
        let x = self.predict(state);
        let t_ref = t_s + k.delay_s;
        let r = reference.sample(t_ref);
        check_reference(&r)?;
        let vr = r.speed_mps();
        let v = x.v_mps.max(k.v_threshold_mps);
        let threshold_active = x.v_mps < k.v_threshold_mps;
        let (rp, speed_cap) = self.error_point(reference, &x, r, t_ref, dt)?;

        let vp = rp.speed_mps();
        let (tx, ty) =
            if vp > 1e-6 { (rp.vx_mps / vp, rp.vy_mps / vp) } else { (x.theta_rad.cos(), x.theta_rad.sin()) };
        let (nx, ny) = (-ty, tx);
        let e_n = (rp.x_m - x.x_m) * nx + (rp.y_m - x.y_m) * ny;
        let kappa = self.feedforward_curvature(reference, &rp)?;

        // Direction of the car's velocity: its heading turned outward by the rear-axle slip of
        // the turn it drives (lateral acceleration V² κ of the path), plus any measured slip.
        let theta_v = x.theta_rad - k.rear_slip_radpmps2 * v * v * kappa;
        let (sin, cos) = theta_v.sin_cos();
        let vl = self.v_lat_mps;
        let car_v = [x.v_mps * cos - vl * sin, x.v_mps * sin + vl * cos];
        let input = self.path_input(&x, &r, &rp, t_ref, car_v, [tx, ty], kappa, e_n);
        let lead = self.speed_lead(reference, if k.projection { &rp } else { &r }, car_v[0] * tx + car_v[1] * ty)?;

        let span = (k.schedule_high_mps - k.schedule_low_mps).max(1e-6);
        let w = ((vr - k.schedule_low_mps) / span).clamp(0.0, 1.0);
        let wn = k.omega_n_radps + w * (k.omega_n_high_radps - k.omega_n_radps);
        // Bounded integral of the cross-track error (anti-windup by clamping the integral state).
        if k.k_i > 0.0 {
            let bound = k.integral_max_mps2 / k.k_i;
            self.integral_m_s = (self.integral_m_s + e_n * dt).clamp(-bound, bound);
        }
        let u_n = input.u_n_ff + 2.0 * wn * input.de_n + wn * wn * e_n + k.k_i * self.integral_m_s;
        let (u1, u2) = (input.u_s * tx + u_n * nx, input.u_s * ty + u_n * ny);

        let l = p.wheelbase_m();
        let (v_dot_flat, delta_kin) = flatness::inverse(u1, u2, theta_v, v, l);
        let v_dot_raw = if k.decouple_speed { input.u_s } else { v_dot_flat };
        let delta_track = self.params.understeer_steering_rad(delta_kin, v, k.understeer_radpmps2);
        // Faded in between 1 m/s and `yaw_damping_full_mps`: slow, the car does not slide, and
        // the heading noise differentiated into a yaw rate would only shake the steering (the
        // counter-steer per rad/s of excess grows as 1 / V).
        let fade = ((x.v_mps - 1.0) / (k.yaw_damping_full_mps - 1.0).max(1e-6)).clamp(0.0, 1.0);
        let counter = fade * k.yaw_damping * self.damped_yaw_excess() * l / v;
        // The mean of this step's counter-steer and the last one's: a zero at the Nyquist
        // frequency, where the yaw-rate fit's noise changes most from step to step and the car's
        // yaw cannot follow (module `yaw`, stop 32), for half a period of delay.
        let delta_raw = delta_track - 0.5 * (counter + self.counter_steer_rad);
        self.counter_steer_rad = counter;
        // Never a set point the speed loop would brake to faster than the tyres allow while
        // they turn: the loop's time constant `τ_down` and one period of that braking below the
        // car's speed, the predicted one where it is the lower (the measured one is the delay
        // old: on a car braking at 7 m/s² with three periods of delay, 0.2 m/s too high), never
        // above the measured one (a floor that follows the prediction of a car speeding up
        // would speed it up further).
        let speed_floor =
            x.v_mps.min(state.v_mps) - self.command_braking_mps2(x.v_mps, kappa) * (k.speed_lead_down_s + dt);
        self.limit_and_commit(
            t_s,
            state,
            dt,
            [v_dot_raw, delta_raw, delta_track],
            [input.v_des, lead],
            [speed_cap, speed_floor],
            threshold_active,
        )
    }

    /// The filters fed by the measurements: the body-frame lateral velocity (from the position
    /// change) and the yaw rate in excess of the kinematic one (from the heading change).
    fn update_estimates(&mut self, state: &State, dt: f64) {
        let k = self.settings;
        if k.slip_filter_s > 0.0 {
            if let Some([px, py]) = self.last_p {
                let (s0, c0) = state.theta_rad.sin_cos();
                let raw = (-(state.x_m - px) * s0 + (state.y_m - py) * c0) / dt;
                let alpha = dt / (k.slip_filter_s + dt);
                // A slip beyond half the speed is a spin or a glitch, not something to feed back.
                let bound = 0.5 * state.v_mps.abs();
                self.v_lat_mps = (self.v_lat_mps + alpha * (raw - self.v_lat_mps)).clamp(-bound, bound);
            }
            self.last_p = Some([state.x_m, state.y_m]);
        }
        if k.yaw_damping > 0.0 {
            if let Some(th) = self.last_theta_rad {
                let d = kfc_bicycle::geometry::wrap_pi(state.theta_rad - th);
                // The steady yaw rate of the understeering car at the last steering command.
                let v = state.v_mps;
                let r_kin =
                    v * self.steer_track_rad.tan() / (self.params.wheelbase_m() + k.understeer_radpmps2 * v * v);
                self.yaw_slope.push(d - r_kin * dt, dt, k.yaw_increments());
                let (slope, variance) = self.yaw_slope.fit();
                let alpha = dt / (k.yaw_filter_s + dt);
                self.yaw_excess_radps += alpha * (slope - self.yaw_excess_radps);
                let beta = dt / (YAW_NOISE_FILTER_S + dt);
                self.yaw_noise_var += beta * (variance - self.yaw_noise_var);
            }
            self.last_theta_rad = Some(state.theta_rad);
        }
    }

    /// The excess yaw rate the yaw damping acts on, rad/s: the estimate `e` shrunk towards 0 by
    /// `e² / (e² + d²)`, `d` being `yaw_shrink_sigmas` standard deviations of the estimate's own
    /// noise (measured from the fit's residuals). An excess within the heading noise is mostly
    /// noise, and counter-steering it was the steering's chatter; one well beyond it (a car
    /// starting to slide) is damped in full.
    fn damped_yaw_excess(&self) -> f64 {
        let e = self.yaw_excess_radps;
        let d2 = self.settings.yaw_shrink_sigmas * self.settings.yaw_shrink_sigmas * self.yaw_noise_var;
        let e2 = e * e;
        if e2 + d2 > 0.0 { e * e2 / (e2 + d2) } else { 0.0 }
    }

    /// The point the errors are taken at (the projection of the predicted car `x` on the path,
    /// or the time-indexed reference `r`) and the governor's speed cap (infinite when off).
    fn error_point(
        &mut self,
        reference: &mut dyn Reference,
        x: &State,
        r: FlatSample,
        t_ref: f64,
        dt: f64,
    ) -> Result<(FlatSample, f64), StepError> {
        let k = self.settings;
        let governed = k.governor_lateral_grip > 0.0;
        if !(k.projection || governed) {
            return Ok((r, f64::INFINITY));
        }
        let guess = self.t_proj_s.map_or(t_ref, |tp| tp + dt);
        let foot = nearest_sample(
            reference,
            x.x_m,
            x.y_m,
            guess,
            PROJECTION_WINDOW_S,
            PROJECTION_ITERATIONS,
            PROJECTION_TOLERANCE_M,
        );
        check_reference(&foot)?;
        self.t_proj_s = Some(foot.t_s);
        let cap = if governed {
            if self.governor_countdown == 0 {
                let cap = speed_governor(reference, &mut self.preview, &foot, &k.governor_grip(), &self.params)?;
                let a_max = self.params.accel_max_mps2;
                let rate = (cap - self.governor_cap_mps) / (f64::from(GOVERNOR_PERIOD) * dt);
                self.governor_rate_mps2 = if rate.is_finite() { rate.clamp(-a_max, a_max) } else { 0.0 };
                self.governor_cap_mps = cap;
                self.governor_countdown = GOVERNOR_PERIOD - 1;
            } else {
                self.governor_countdown -= 1;
            }
            self.governor_cap_mps
        } else {
            f64::INFINITY
        };
        Ok((if k.projection { foot } else { r }, cap))
    }

    /// The curvature the feed-forward uses at `rp`.
    fn feedforward_curvature(&self, reference: &mut dyn Reference, rp: &FlatSample) -> Result<f64, StepError> {
        let k = self.settings;
        let kappa = if k.projection && k.curvature_window_s > 0.0 {
            // Mean curvature over a window centred on the projection: the spline through a
            // measured centre line has curvature ripple from the waypoints' noise, which the
            // feed-forward would otherwise turn into steering ripple. The mean over arc length
            // is exact from the window's ends: the change of the path's heading over the arc
            // length between them (Simpson's rule on the speeds), two samples where five
            // point curvatures were.
            let half = 0.5 * k.curvature_window_s;
            let (a, b) = (reference.sample(rp.t_s - half), reference.sample(rp.t_s + half));
            let (va, vb) = (a.speed_mps(), b.speed_mps());
            let arc = k.curvature_window_s * (va + 4.0 * rp.speed_mps() + vb) / 6.0;
            // Both ends moving (an open reference stands still beyond its ends, with no heading).
            if arc > CURVATURE_ARC_MIN_M && va > CURVATURE_SPEED_MIN_MPS && vb > CURVATURE_SPEED_MIN_MPS {
                let turn = kfc_bicycle::geometry::wrap_pi(b.heading_rad() - a.heading_rad());
                turn / arc
            } else {
                rp.curvature_radpm()
            }
        } else {
            rp.curvature_radpm()
        };
        if kappa.is_finite() { Ok(kappa) } else { Err(StepError::NonFiniteReference) }
    }

    /// The path-frame law at the error point `rp` (tangent `t`), for the car moving at `car_v`
    /// (world frame) with cross-track error `e_n`; `r` is the time-indexed reference.
    #[allow(clippy::too_many_arguments)]
    fn path_input(
        &self,
        x: &State,
        r: &FlatSample,
        rp: &FlatSample,
        t_ref: f64,
        car_v: [f64; 2],
        t: [f64; 2],
        kappa: f64,
        e_n: f64,
    ) -> PathInput {
        let k = self.settings;
        let ws = k.omega_s_radps;
        let ([tx, ty], [cvx, cvy]) = (t, car_v);
        let (nx, ny) = (-ty, tx);
        let (vr, vp) = (r.speed_mps(), rp.speed_mps());
        let v_along = cvx * tx + cvy * ty;
        if k.projection {
            // Along-track: the path's own speed profile where the car is (its speed `v_p` and
            // its acceleration `dv/ds · V`), plus a catch-up on the time law's lag `e_s` (arc
            // length, trapezoid over the time gap) bounded by `catch_up_mps`, so a late car
            // never enters a bend faster than the bend allows. Cross-track: the error is at the
            // foot of the perpendicular, so its rate is the car's velocity across the path, and
            // the feed-forward is the car's own centripetal acceleration on the parallel curve
            // it drives (curvature κ / (1 + κ e_n)).
            let e_s = (t_ref - rp.t_s) * 0.5 * (vr + vp);
            let catch_up = self.catch_up_mps(e_s, vp, kappa);
            let a_p = if vp > 1e-6 { rp.tangential_accel_mps2() * v_along / vp } else { 0.0 };
            let kappa_car = kappa / (1.0 + kappa * e_n).max(0.5);
            PathInput {
                u_s: a_p + 2.0 * ws * (vp + catch_up - v_along),
                v_des: vp + catch_up,
                u_n_ff: v_along * v_along * kappa_car,
                de_n: -(cvx * nx + cvy * ny),
            }
        } else {
            let (dx, dy) = (r.x_m - x.x_m, r.y_m - x.y_m);
            let (dvx, dvy) = (r.vx_mps - cvx, r.vy_mps - cvy);
            let (e_s, de_s) = (dx * tx + dy * ty, dvx * tx + dvy * ty);
            let a_t = r.ax_mps2 * tx + r.ay_mps2 * ty;
            let catch_up = self.catch_up_mps(e_s, vr, kappa);
            PathInput {
                u_s: a_t + 2.0 * ws * de_s + ws * ws * e_s,
                v_des: vr + catch_up,
                u_n_ff: r.ax_mps2 * nx + r.ay_mps2 * ny,
                de_n: dvx * nx + dvy * ny,
            }
        }
    }
}

#[cfg(test)]
mod tests;

//! Periodic cubic spline through the waypoints of a closed track.
//!
//! Each coordinate is an interpolating cubic spline in the cumulative chord length `q`, with
//! periodic end conditions: value, first and second derivative agree across the seam, so the
//! closed path is C2 everywhere. On segment `i` (knots `q_i`, `q_{i+1} = q_i + h_i`), with local
//! parameter `u = q − q_i`:
//!
//! ```text
//! c(u) = c0 + c1 u + c2 u² + c3 u³,    c2 = M_i / 2,    c3 = (M_{i+1} − M_i) / (6 h_i),
//! c1 = (p_{i+1} − p_i) / h_i − h_i (2 M_i + M_{i+1}) / 6
//! ```
//!
//! where the second derivatives `M_i` solve the cyclic tridiagonal system
//! `h_{i−1} M_{i−1} + 2 (h_{i−1} + h_i) M_i + h_i M_{i+1} = 6 (Δ_i − Δ_{i−1})`, `Δ_i` the
//! chord slopes. The curvature is SPEC section 3's `κ = (x' y'' − y' x'') / (x'² + y'²)^(3/2)`,
//! which does not depend on the parameterization.

/// Position and derivatives of the path at one parameter value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PathPoint {
    /// Position `(x, y)`, m.
    pub p: [f64; 2],
    /// First derivative with respect to the spline parameter (dimensionless).
    pub d1: [f64; 2],
    /// Second derivative with respect to the spline parameter, 1/m.
    pub d2: [f64; 2],
}

impl PathPoint {
    /// Signed curvature `κ = (x' y'' − y' x'') / (x'² + y'²)^(3/2)`, rad/m.
    #[inline]
    pub fn curvature_radpm(&self) -> f64 {
        self.tangent_and_curvature().1
    }

    /// Unit tangent `p' / |p'|` and signed curvature `κ`, sharing one square root.
    #[inline]
    pub fn tangent_and_curvature(&self) -> ([f64; 2], f64) {
        kfc_bicycle::geometry::tangent_and_curvature(self.d1, self.d2)
    }
}

/// A closed, C2 periodic cubic spline through `n` points, parameterized by chord length; or,
/// made by [`PeriodicSpline::open_through`], an open one (a path with two ends, natural end
/// conditions `M = 0` there), whose parameter is clamped to `[0, length]` instead of wrapped.
#[derive(Clone, Debug)]
pub struct PeriodicSpline {
    /// Knots `q_0 = 0 < q_1 < … < q_n` (length `n + 1`; `q_n` closes the loop), m.
    knots: Vec<f64>,
    /// Per segment, the cubic coefficients `[c0, c1, c2, c3]` of x and of y.
    coeffs: Vec<[[f64; 4]; 2]>,
    /// A closed loop (the default) or an open path.
    closed: bool,
}

impl PeriodicSpline {
    /// The spline through `points` (a closed loop: the last point connects to the first).
    ///
    /// The caller guarantees at least 3 points and no two consecutive equal points (the track
    /// loader checks both).
    pub fn through(points: &[[f64; 2]]) -> Self {
        let n = points.len();
        let mut knots = Vec::with_capacity(n + 1);
        let mut h = Vec::with_capacity(n);
        knots.push(0.0);
        for i in 0..n {
            let a = points[i];
            let b = points[(i + 1) % n];
            let hi = (b[0] - a[0]).hypot(b[1] - a[1]);
            h.push(hi);
            knots.push(knots[i] + hi);
        }
        let mut coeffs = vec![[[0.0; 4]; 2]; n];
        for dim in 0..2 {
            let y: Vec<f64> = points.iter().map(|p| p[dim]).collect();
            let slope: Vec<f64> = (0..n).map(|i| (y[(i + 1) % n] - y[i]) / h[i]).collect();
            let sub: Vec<f64> = (0..n).map(|i| h[(i + n - 1) % n]).collect();
            let diag: Vec<f64> = (0..n).map(|i| 2.0 * (h[(i + n - 1) % n] + h[i])).collect();
            let sup: Vec<f64> = h.clone();
            let rhs: Vec<f64> = (0..n).map(|i| 6.0 * (slope[i] - slope[(i + n - 1) % n])).collect();
            let m = solve_cyclic_tridiagonal(&sub, &diag, &sup, &rhs);
            for i in 0..n {
                coeffs[i][dim] = segment_coeffs(y[i], slope[i], m[i], m[(i + 1) % n], h[i]);
            }
        }
        Self { knots, coeffs, closed: true }
    }

    /// The open spline through `points` (`n` points, `n − 1` segments, natural ends: no
    /// curvature at the first and the last point).
    ///
    /// The caller guarantees at least 3 points and no two consecutive equal points.
    pub fn open_through(points: &[[f64; 2]]) -> Self {
        let n = points.len() - 1;
        let h: Vec<f64> =
            (0..n).map(|i| (points[i + 1][0] - points[i][0]).hypot(points[i + 1][1] - points[i][1])).collect();
        let mut knots = Vec::with_capacity(n + 1);
        knots.push(0.0);
        for i in 0..n {
            knots.push(knots[i] + h[i]);
        }
        let mut coeffs = vec![[[0.0; 4]; 2]; n];
        for dim in 0..2 {
            let y: Vec<f64> = points.iter().map(|p| p[dim]).collect();
            let slope: Vec<f64> = (0..n).map(|i| (y[i + 1] - y[i]) / h[i]).collect();
            // Interior second derivatives M_1 .. M_{n−1}; M_0 = M_n = 0.
            let mut m = vec![0.0; n + 1];
            if n >= 2 {
                let k = n - 1;
                let sub: Vec<f64> = (0..k).map(|j| if j == 0 { 0.0 } else { h[j] }).collect();
                let diag: Vec<f64> = (0..k).map(|j| 2.0 * (h[j] + h[j + 1])).collect();
                let sup: Vec<f64> = (0..k).map(|j| if j + 1 == k { 0.0 } else { h[j + 1] }).collect();
                let rhs: Vec<f64> = (0..k).map(|j| 6.0 * (slope[j + 1] - slope[j])).collect();
                let inner = thomas(&sub, &diag, &sup, &rhs);
                m[1..n].copy_from_slice(&inner);
            }
            for i in 0..n {
                coeffs[i][dim] = segment_coeffs(y[i], slope[i], m[i], m[i + 1], h[i]);
            }
        }
        Self { knots, coeffs, closed: false }
    }

    /// The points the spline passes through (an open path's last point included).
    pub fn waypoints(&self) -> Vec<[f64; 2]> {
        let mut out: Vec<[f64; 2]> = self.coeffs.iter().map(|c| [c[0][0], c[1][0]]).collect();
        if !self.closed {
            out.push(
                self.eval_local(
                    self.coeffs.len() - 1,
                    self.knots[self.coeffs.len()] - self.knots[self.coeffs.len() - 1],
                )
                .p,
            );
        }
        out
    }

    /// A closed loop (`false` for a path with two ends).
    #[inline]
    pub fn is_closed(&self) -> bool {
        self.closed
    }

    /// Number of segments (= number of waypoints).
    #[inline]
    pub fn segments(&self) -> usize {
        self.coeffs.len()
    }

    /// Parameter range `[0, period)`: the total chord length of the loop, m.
    #[inline]
    pub fn period(&self) -> f64 {
        self.knots[self.coeffs.len()]
    }

    /// Knots `q_0 .. q_n` (the last closes the loop).
    #[inline]
    pub fn knots(&self) -> &[f64] {
        &self.knots
    }

    /// Segment index containing parameter `q` (wrapped into `[0, period)`), by binary search.
    #[inline]
    pub fn segment_of(&self, q: f64) -> usize {
        let q = self.wrap(q);
        let n = self.coeffs.len();
        // partition_point gives the first knot > q; the segment starts one before.
        let i = self.knots[..n].partition_point(|&k| k <= q);
        i.saturating_sub(1).min(n - 1)
    }

    /// `q` wrapped into `[0, period)` (clamped to `[0, length]` on an open path).
    #[inline]
    pub fn wrap(&self, q: f64) -> f64 {
        let p = self.period();
        if !self.closed {
            return if q.is_nan() { 0.0 } else { q.clamp(0.0, p) };
        }
        let w = q.rem_euclid(p);
        if w >= p { 0.0 } else { w }
    }

    /// Evaluate at parameter `q` (any real; wrapped).
    #[inline]
    pub fn eval(&self, q: f64) -> PathPoint {
        let q = self.wrap(q);
        let i = self.segment_of(q);
        self.eval_local(i, q - self.knots[i])
    }

    /// The largest |κ| on segment `i`, rad/m, from 9 evenly spaced samples including both ends
    /// (the speed limits of the time law and `kfc track info` read the same number).
    pub fn segment_max_abs_curvature_radpm(&self, i: usize) -> f64 {
        let h = self.knots[i + 1] - self.knots[i];
        (0..=8).map(|k| self.eval_local(i, h * f64::from(k) / 8.0).curvature_radpm().abs()).fold(0.0, f64::max)
    }

    /// Evaluate on segment `i` at local parameter `u` (`0 ≤ u ≤ h_i`).
    #[inline]
    pub fn eval_local(&self, i: usize, u: f64) -> PathPoint {
        let mut out = PathPoint { p: [0.0; 2], d1: [0.0; 2], d2: [0.0; 2] };
        for (dim, &[c0, c1, c2, c3]) in self.coeffs[i].iter().enumerate() {
            out.p[dim] = c0 + u * (c1 + u * (c2 + u * c3));
            out.d1[dim] = c1 + u * (2.0 * c2 + u * 3.0 * c3);
            out.d2[dim] = 2.0 * c2 + 6.0 * c3 * u;
        }
        out
    }

    /// Length of segment `i` of the spline, m (Gauss-Legendre, 5 nodes on each half).
    pub fn segment_length(&self, i: usize) -> f64 {
        const X: [f64; 5] =
            [0.0, -0.538_469_310_105_683_1, 0.538_469_310_105_683_1, -0.906_179_845_938_664, 0.906_179_845_938_664];
        const W: [f64; 5] = [
            0.568_888_888_888_888_9,
            0.478_628_670_499_366_5,
            0.478_628_670_499_366_5,
            0.236_926_885_056_189_1,
            0.236_926_885_056_189_1,
        ];
        let h = self.knots[i + 1] - self.knots[i];
        let mut total = 0.0;
        for half in 0..2 {
            let (a, b) = (half as f64 * 0.5 * h, (half as f64 + 1.0) * 0.5 * h);
            let (mid, rad) = (0.5 * (a + b), 0.5 * (b - a));
            for k in 0..5 {
                let d = self.eval_local(i, mid + rad * X[k]).d1;
                total += W[k] * rad * d[0].hypot(d[1]);
            }
        }
        total
    }

    /// Nearest point of the path to `p`: returns `(q, distance_m)`.
    ///
    /// Searches the segments `hint − window ..= hint + window` (all of them when `hint` is
    /// `None`), then refines with Newton's method on the squared distance, so the distance is
    /// exact to the spline, not to a polyline.
    pub fn project(&self, p: [f64; 2], hint: Option<usize>, window: usize) -> (f64, f64) {
        let n = self.coeffs.len();
        let (start, count) = match hint {
            Some(h) if !self.closed && 2 * window + 1 < n => {
                let lo = (h % n).saturating_sub(window);
                (lo, (2 * window + 1).min(n - lo))
            }
            Some(h) if 2 * window + 1 < n => ((h % n + n - window) % n, 2 * window + 1),
            _ => (0, n),
        };
        let mut best = (0.0, f64::INFINITY);
        for k in 0..count {
            let i = (start + k) % n;
            let h = self.knots[i + 1] - self.knots[i];
            // Coarse: the best of a few samples on the segment, then Newton from there.
            let mut u = 0.0;
            let mut d2best = f64::INFINITY;
            for k in 0..=4 {
                let uk = h * k as f64 / 4.0;
                let e = self.eval_local(i, uk).p;
                let d2 = (e[0] - p[0]).powi(2) + (e[1] - p[1]).powi(2);
                if d2 < d2best {
                    d2best = d2;
                    u = uk;
                }
            }
            for _ in 0..6 {
                let e = self.eval_local(i, u);
                let r = [e.p[0] - p[0], e.p[1] - p[1]];
                let g = r[0] * e.d1[0] + r[1] * e.d1[1];
                let hess = e.d1[0] * e.d1[0] + e.d1[1] * e.d1[1] + r[0] * e.d2[0] + r[1] * e.d2[1];
                if hess <= 0.0 {
                    break;
                }
                u = (u - g / hess).clamp(0.0, h);
            }
            let e = self.eval_local(i, u).p;
            let d = (e[0] - p[0]).hypot(e[1] - p[1]);
            if d < best.1 {
                best = (self.knots[i] + u, d);
            }
        }
        best
    }
}

/// The cubic `[c0, c1, c2, c3]` of one segment (module doc) from its start value `y0`, chord
/// slope, end second derivatives `m0`, `m1` and length `h`.
#[inline]
fn segment_coeffs(y0: f64, slope: f64, m0: f64, m1: f64, h: f64) -> [f64; 4] {
    [y0, slope - h * (2.0 * m0 + m1) / 6.0, 0.5 * m0, (m1 - m0) / (6.0 * h)]
}

/// Solve a cyclic tridiagonal system `sub_i x_{i−1} + diag_i x_i + sup_i x_{i+1} = rhs_i`
/// (indices modulo n) by the Sherman-Morrison correction of the Thomas algorithm.
/// The spline's matrix is strictly diagonally dominant, so no pivoting is needed.
fn solve_cyclic_tridiagonal(sub: &[f64], diag: &[f64], sup: &[f64], rhs: &[f64]) -> Vec<f64> {
    let n = diag.len();
    let alpha = sup[n - 1]; // A[n-1][0]
    let beta = sub[0]; // A[0][n-1]
    let gamma = -diag[0];
    let mut d = diag.to_vec();
    d[0] -= gamma;
    d[n - 1] -= alpha * beta / gamma;
    let x = thomas(sub, &d, sup, rhs);
    let mut u = vec![0.0; n];
    u[0] = gamma;
    u[n - 1] = alpha;
    let z = thomas(sub, &d, sup, &u);
    let fact = (x[0] + beta * x[n - 1] / gamma) / (1.0 + z[0] + beta * z[n - 1] / gamma);
    x.iter().zip(&z).map(|(xi, zi)| xi - fact * zi).collect()
}

fn thomas(sub: &[f64], diag: &[f64], sup: &[f64], rhs: &[f64]) -> Vec<f64> {
    let n = diag.len();
    let mut c = vec![0.0; n];
    let mut d = vec![0.0; n];
    c[0] = sup[0] / diag[0];
    d[0] = rhs[0] / diag[0];
    for i in 1..n {
        let m = diag[i] - sub[i] * c[i - 1];
        c[i] = sup[i] / m;
        d[i] = (rhs[i] - sub[i] * d[i - 1]) / m;
    }
    let mut x = vec![0.0; n];
    x[n - 1] = d[n - 1];
    for i in (0..n - 1).rev() {
        x[i] = d[i] - c[i] * x[i + 1];
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    fn circle(r: f64, n: usize) -> Vec<[f64; 2]> {
        (0..n)
            .map(|i| {
                let a = 2.0 * std::f64::consts::PI * i as f64 / n as f64;
                [r * a.cos(), r * a.sin()]
            })
            .collect()
    }

    fn wobbly() -> Vec<[f64; 2]> {
        (0..37)
            .map(|i| {
                let a = 2.0 * std::f64::consts::PI * i as f64 / 37.0;
                let r = 5.0 + 0.7 * (3.0 * a).sin() + 0.2 * (i as f64 * 1.3).cos();
                [r * a.cos(), 0.6 * r * a.sin()]
            })
            .collect()
    }

    #[test]
    fn passes_through_every_waypoint() {
        let pts = wobbly();
        let s = PeriodicSpline::through(&pts);
        for (i, p) in pts.iter().enumerate() {
            let e = s.eval(s.knots()[i]).p;
            assert!((e[0] - p[0]).abs() < 1e-12 && (e[1] - p[1]).abs() < 1e-12, "waypoint {i}");
        }
    }

    #[test]
    fn is_c2_at_every_knot_and_across_the_seam() {
        let s = PeriodicSpline::through(&wobbly());
        let n = s.segments();
        for i in 0..n {
            let j = (i + 1) % n;
            let h = s.knots()[i + 1] - s.knots()[i];
            let end = s.eval_local(i, h);
            let start = s.eval_local(j, 0.0);
            for dim in 0..2 {
                assert!((end.p[dim] - start.p[dim]).abs() < 1e-9, "value at knot {j}");
                assert!((end.d1[dim] - start.d1[dim]).abs() < 1e-9, "first derivative at knot {j}");
                assert!((end.d2[dim] - start.d2[dim]).abs() < 1e-9, "second derivative at knot {j}");
            }
        }
    }

    #[test]
    fn sampled_circle_has_curvature_one_over_radius() {
        let r = 3.0;
        let s = PeriodicSpline::through(&circle(r, 200));
        for k in 0..1000 {
            let q = s.period() * k as f64 / 1000.0;
            assert!((s.eval(q).curvature_radpm() - 1.0 / r).abs() < 1e-4, "q = {q}");
        }
        let len: f64 = (0..s.segments()).map(|i| s.segment_length(i)).sum();
        assert!((len - 2.0 * std::f64::consts::PI * r).abs() < 1e-6);
    }

    #[test]
    fn projection_is_exact_on_a_circle() {
        let r = 3.0;
        let s = PeriodicSpline::through(&circle(r, 100));
        for k in 0..50 {
            let a = 0.123 + k as f64 * 0.1;
            let rr = r + 0.5 * (k as f64 * 0.7).sin();
            let (_, d) = s.project([rr * a.cos(), rr * a.sin()], None, 0);
            assert!((d - (rr - r).abs()).abs() < 1e-6, "{d} vs {}", (rr - r).abs());
            let (_, d2) = s.project([rr * a.cos(), rr * a.sin()], Some(s.segment_of(a * r)), 3);
            assert!((d2 - d).abs() < 1e-9);
        }
    }
}

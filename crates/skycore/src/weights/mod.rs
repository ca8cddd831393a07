//! Fourier weights in the shared frame (METHOD.md section 9):
//!
//! ```text
//! c_lm = ∫∫ f(a, d) sin(l a) cos(m d) da dd / (||sin l||^2 ||cos m||^2),   l = 1..N, m = 0..N
//! f(a, d) = rho(s, v) L(s) (n·s) sin a
//! ||sin l||^2 = pi / 2,  ||cos m||^2 = pi (m = 0), pi / 2 (m >= 1)
//! ```
//!
//! where `s(a, d)` is the direction of the shared frame (east, north, up) and `(a, d) ∈ [0, pi]^2`
//! is exactly the sky, so the sky is sampled once for every normal. `n·s` is not clamped: the
//! visibility holds the tangent-plane cut ([`crate::basis::tangent_section`]), and behind the
//! tangent plane the BRDF is continued by its constant part (`rho := rho_0`,
//! [`Brdf::lambertian`]), so `f` changes sign through the plane instead of having a kink
//! (exactly smooth for Lambert; for a glossy BRDF the slope jumps by its lobe at grazing light,
//! which is small). That continuation was measured against the mirror image (`rho(s') `, `s'`
//! reflected in the tangent plane) on the demo's glossy facade: lower error (max 1.98% against
//! 2.28% at N = 10) and half the BRDF evaluations behind a wall. The index is `(l-1)(N+1) + m`,
//! as [`crate::basis::basis_vector`]'s.
//!
//! ## Parts
//!
//! * [`Part::Whole`]: the whole BRDF, one entry per (normal, view).
//! * [`Part::Lambert`]`(c)`: `f = rho_0 s_c L sin a` with `rho_0` the BRDF's constant part
//!   ([`Brdf::lambertian`]). For a constant BRDF `f` is linear in the normal, so three entries
//!   (`c` = east, north, up) per sky and term serve the whole scene:
//!   `I = Σ_c n_c (c^(c) · g)`.
//! * [`Part::Cosine`]`(c)`: a view-dependent BRDF `rho(s; n, v)` times `s_c` (not `n·s`), for
//!   one (normal, view): a pixel applies its own normal, `I = Σ_c n_c (w_c · g)`, so only
//!   `rho`'s own dependence on the normal and view is taken from the entry's.
//!
//! ## Quadrature rule
//!
//! * **Grid**: midpoint rule on an `M x M` grid of `(a, d)`, evaluated as a separable transform
//!   in `M^2 N + M N^2` operations after `M^2` evaluations of `f`, with the Euler–Maclaurin end
//!   correction in `d` (the integrand does not vanish at the horizon; [`transform`]). The
//!   three components of a cosine part share one row of `f` ([`transform_cosines`]).
//! * **M** (unless overridden): `max(4 N, 64, M_lobe)`, where `M_lobe = ceil(2 pi / width)`
//!   puts two grid steps across a specular lobe of microfacet width `width` (GGX alpha or
//!   Beckmann m) — but only while `M_lobe <= 256`.
//! * **Narrow lobes**: when the grid cannot resolve the lobe (`M_lobe > M`), the lobe's core —
//!   half vectors within [`core_angle`] `= max(8 width, 4 pi / M)` of the normal — is integrated
//!   with `Q x Q` stratified samples of its own microfacet distribution, `Q = max(32, 2 N)`,
//!   and the grid
//!   takes the smooth part plus the lobe's tail outside the core. This keeps mirrors (roughness
//!   0.001) exact instead of missing the lobe between grid points.
//! * An override `M < 2 N` is rejected: the grid could not tell `sin(N a)` from lower terms.

use glam::DVec3;
use std::f64::consts::{FRAC_PI_2, PI};

use crate::basis::{coefficients, cos_multiples};
use crate::brdf::{Brdf, CookTorrance, FresnelBank};
use crate::frame::{LocalFrame, SHARED};
use crate::kernels::{PROJECTION_LANES, row_projection};
use crate::material::{BareConductor, Resolved};
use crate::sky::Sky;
use crate::spectrum::Sampling;
use crate::{Error, MAX_DEGREE, Result};

pub mod nodes;

/// Grid size below which the default rule never goes.
pub const MIN_GRID: usize = 64;
/// Largest grid the default rule uses to resolve a lobe; narrower lobes are sampled.
pub const MAX_LOBE_GRID: usize = 256;

/// Which part of a BRDF an entry's weights hold (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Part {
    /// The whole BRDF.
    Whole,
    /// The constant part times the shared-frame component `c` (0 east, 1 north, 2 up) of `s`.
    Lambert(usize),
    /// The whole BRDF (for the entry's normal and view, continued below its tangent plane)
    /// times `s_c` instead of `n·s`: `Σ_c n_c Cosine(c) = Whole` for the entry's own normal,
    /// and a pixel of a nearby normal applies its own `n_c`, so its cosine is exact.
    Cosine(usize),
}

/// The normal's local frame with its axes in shared-frame components, so that
/// `local.to_local(s)` turns a shared-frame direction into the BRDF's local one.
#[inline]
pub fn shared_local(frame: &LocalFrame) -> LocalFrame {
    LocalFrame {
        x: SHARED.to_local(frame.x),
        y: SHARED.to_local(frame.y),
        z: SHARED.to_local(frame.z),
    }
}

/// The integrand of one calculation point: its normal's frame (for the BRDF), view, sky and one
/// channel's BRDF.
#[derive(Clone, Debug)]
pub struct Integrand<'a> {
    pub frame: LocalFrame,
    /// Unit view direction (from the point towards the eye), local frame.
    pub view: DVec3,
    pub sky: &'a Sky,
    pub brdf: &'a Brdf,
}

impl<'a> Integrand<'a> {
    /// `view_world`: direction from the point towards the eye, world frame (any length > 0).
    pub fn new(frame: LocalFrame, view_world: DVec3, sky: &'a Sky, brdf: &'a Brdf) -> Self {
        let view = frame.to_local(view_world.normalize_or(frame.z));
        Self {
            frame,
            view,
            sky,
            brdf,
        }
    }

    /// `f(a, d) = rho L (n·s) sin a` (the whole BRDF, continued behind the tangent plane as
    /// the weights continue it).
    pub fn f(&self, a: f64, d: f64) -> f64 {
        let s = SHARED.direction(a, d);
        let lum = self.sky.luminance(s);
        if lum == 0.0 {
            return 0.0;
        }
        let l = self.frame.to_local(s);
        rho_continued(self.brdf, l, self.view, true, 1.0) * lum * l.z * a.sin()
    }

    /// `f` without the lobe core `theta_h < theta_core` (the part that is sampled instead).
    pub fn f_outside_core(&self, a: f64, d: f64, cos_core: f64) -> f64 {
        let s = SHARED.direction(a, d);
        let lum = self.sky.luminance(s);
        if lum == 0.0 {
            return 0.0;
        }
        let l = self.frame.to_local(s);
        rho_continued(self.brdf, l, self.view, false, cos_core) * lum * l.z * a.sin()
    }

    /// Samples of the lobe core `theta_h < theta_core` that lie in the sky, as
    /// `(a, d, value)` in shared angles, such that `∫∫ H f_core g da dd ≈ Σ H value g(a, d)`
    /// (the true integrand: no continuation below the tangent plane).
    pub fn lobe_samples(&self, q: usize, theta_core: f64) -> Vec<(f64, f64, f64)> {
        self.brdf
            .sample_lobe(self.view, q, theta_core)
            .into_iter()
            .filter_map(|s| {
                let world = self.frame.to_world(s.dir);
                let (a, d) = SHARED.angles(world)?;
                let lum = self.sky.luminance(world);
                (lum != 0.0 && s.weight != 0.0).then_some((a, d, s.weight * lum))
            })
            .collect()
    }
}

/// How a weight entry is integrated.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Quadrature {
    /// Grid size M (M x M midpoints).
    pub m: usize,
    /// `Some(Q)`: the lobe is sampled with `Q x Q` samples, the grid takes the smooth part.
    pub lobe_q: Option<usize>,
}

/// Half-vector angle of the sampled lobe core: `max(8 width, 4 step)`, at most pi/2, where
/// `step` is the angular step of the rule that integrates the tail (the grid's `pi / M`, the
/// reference's panel). Beyond eight widths the lobe has fallen below 1/4000 of its peak and
/// varies on the scale of the angle itself, which that rule (its step doubled in
/// light-direction space) resolves.
pub fn core_angle(width: f64, step: f64) -> f64 {
    (8.0 * width)
        .max(4.0 * step)
        .min(std::f64::consts::FRAC_PI_2)
}

/// `ceil(2 pi / width)`: the grid that puts two steps across a lobe of this width.
fn lobe_grid(width: f64) -> usize {
    (2.0 * PI / width).ceil().min(1e9) as usize
}

/// The quadrature for degree `n`, BRDF `brdf` and an optional grid override (module docs).
pub fn quadrature(n: usize, brdf: &Brdf, m_override: Option<usize>) -> Result<Quadrature> {
    if n == 0 || n > MAX_DEGREE {
        return Err(Error::Degree(n));
    }
    let m_lobe = brdf.lobe_width().map(lobe_grid);
    let default = {
        let base = (4 * n).max(MIN_GRID);
        match m_lobe {
            Some(ml) if ml <= MAX_LOBE_GRID => base.max(ml),
            _ => base,
        }
    };
    let m = match m_override {
        Some(m) if m < 2 * n => {
            return Err(Error::GridTooSmall {
                m,
                n,
                min: 2 * n,
                default,
            });
        }
        Some(m) if m > 8192 => {
            return Err(Error::Parameter {
                name: "weight grid M",
                value: m as f64,
                reason: "must be at most 8192",
            });
        }
        Some(m) => m,
        None => default,
    };
    let lobe_q = match m_lobe {
        Some(ml) if ml > m => Some((2 * n).max(32)),
        _ => None,
    };
    Ok(Quadrature { m, lobe_q })
}

/// The weights of one (normal, view, sky, BRDF part) entry: [`coefficients`]`(N)` values.
#[derive(Clone, Debug, PartialEq)]
pub struct Weights {
    pub n: usize,
    /// Index `(l-1)(N+1) + m`, as [`crate::basis::basis_vector`].
    pub values: Vec<f64>,
    pub quadrature: Quadrature,
}

/// `sin(l x)` for `l = 1..=n` into `out[0..n]` by the recurrence `s_{l+1} = 2 cos x s_l - s_{l-1}`.
#[inline]
fn sin_multiples(x: f64, n: usize, out: &mut [f64]) {
    let (s1, c1) = x.sin_cos();
    let (mut prev, mut cur) = (0.0, s1);
    for o in out.iter_mut().take(n) {
        *o = cur;
        let next = 2.0 * c1 * cur - prev;
        prev = cur;
        cur = next;
    }
}

/// The `M x M` midpoints of the shared frame: `(sin, cos)` of `(j + 1/2) pi / M` and the
/// direction `s` of every point (shared-frame components, `[k * m + j]` for `d_k`, `a_j`).
#[derive(Clone, Debug, PartialEq)]
struct Midpoints {
    trig: Vec<(f64, f64)>,
    dirs: Vec<DVec3>,
}

impl Midpoints {
    fn new(m: usize) -> Self {
        let h = PI / m as f64;
        let trig: Vec<(f64, f64)> = (0..m).map(|j| ((j as f64 + 0.5) * h).sin_cos()).collect();
        let mut dirs = Vec::with_capacity(m * m);
        for &(sd, cd) in &trig {
            for &(sa, ca) in &trig {
                dirs.push(DVec3::new(ca, sa * cd, sa * sd));
            }
        }
        Self { trig, dirs }
    }
}

/// The sky side of a weight grid: `L(s) sin a` at the `M x M` midpoints of the shared frame.
/// It depends on the sky and M only, so one grid serves every normal, view and material.
#[derive(Clone, Debug, PartialEq)]
pub struct SkyGrid {
    pub m: usize,
    points: Midpoints,
    /// `[k * m + j]` for `d_k`, `a_j`.
    values: Vec<f64>,
}

impl SkyGrid {
    pub fn new(sky: &Sky, m: usize) -> Self {
        let points = Midpoints::new(m);
        let values = points
            .dirs
            .iter()
            .enumerate()
            .map(|(i, &s)| sky.luminance(SHARED.to_world(s)) * points.trig[i % m].0)
            .collect();
        Self { m, points, values }
    }
}

/// Computes the whole-BRDF weights of one entry at degree `n` (grid override `m_override`,
/// see [`quadrature`]).
pub fn compute(integrand: &Integrand<'_>, n: usize, m_override: Option<usize>) -> Result<Weights> {
    let q = quadrature(n, integrand.brdf, m_override)?;
    let grid = SkyGrid::new(integrand.sky, q.m);
    compute_on(&grid, integrand, n, q)
}

/// The three Lambertian weight vectors (east, north, up) of a white Lambertian reflector
/// (albedo 1) under the sky's luminance at degree `n`: a surface of unit normal `n` (shared
/// components, [`crate::frame::shared`]) and albedo `rho` reflects
/// `I = rho Σ_c n_c (w_c · g)`, whatever the normal.
pub fn lambert_luminance(sky: &Sky, n: usize) -> Result<[Vec<f64>; 3]> {
    let white = Brdf::lambert(1.0)?;
    let q = quadrature(n, &white, None)?;
    let grid = SkyGrid::new(sky, q.m);
    let local = shared_local(&LocalFrame::new(crate::frame::UP)?);
    Ok(std::array::from_fn(|c| {
        let fill = grey_fill(
            &grid.points,
            &grid.values,
            &white,
            &local,
            DVec3::Z,
            Part::Lambert(c),
            true,
            1.0,
        );
        let [w] = transform(q.m, n, fill, &[]);
        w
    }))
}

/// The degree is in range and a sky grid of size `grid_m` fits the quadrature.
fn check_degree_and_grid(n: usize, grid_m: usize, q: Quadrature) -> Result<()> {
    if n == 0 || n > MAX_DEGREE {
        return Err(Error::Degree(n));
    }
    if grid_m != q.m {
        return Err(Error::Parameter {
            name: "sky grid size",
            value: grid_m as f64,
            reason: "differs from the quadrature's M",
        });
    }
    Ok(())
}

/// Computes the whole-BRDF weights of one entry on a precomputed [`SkyGrid`] of the
/// integrand's sky (with `grid.m == q.m`).
pub fn compute_on(
    grid: &SkyGrid,
    integrand: &Integrand<'_>,
    n: usize,
    q: Quadrature,
) -> Result<Weights> {
    check_degree_and_grid(n, grid.m, q)?;
    let m = q.m;
    let h = PI / m as f64;
    let full = q.lobe_q.is_none();
    let v = integrand.view;
    let theta_core = core_angle(integrand.brdf.lobe_width().unwrap_or(PI), h);
    let cos_core = theta_core.cos();
    let local = shared_local(&integrand.frame);
    let fill = grey_fill(
        &grid.points,
        &grid.values,
        integrand.brdf,
        &local,
        v,
        Part::Whole,
        full,
        cos_core,
    );
    let samples: Vec<(f64, f64, [f64; 1])> = match q.lobe_q {
        Some(qn) => lobe_points(integrand.brdf, &integrand.frame, v, qn, theta_core)
            .filter_map(|p| {
                let y = integrand.sky.luminance(p.world);
                (y != 0.0).then_some((p.a, p.d, [p.weight(Part::Whole) * y]))
            })
            .collect(),
        None => Vec::new(),
    };
    let [values] = transform(m, n, fill, &samples);
    Ok(Weights {
        n,
        values,
        quadrature: q,
    })
}

/// The BRDF at local light direction `l`, view `v`: the whole BRDF, or without the lobe core
/// when that is sampled (`full` false); behind the tangent plane its constant part (the
/// continuation, module docs).
#[inline]
fn rho_continued(brdf: &Brdf, l: DVec3, v: DVec3, full: bool, cos_core: f64) -> f64 {
    if l.z < 0.0 {
        return brdf.lambertian();
    }
    if full {
        brdf.eval(l, v)
    } else {
        brdf.smooth(l, v) + brdf.lobe_tail(l, v, cos_core)
    }
}

/// The factor that multiplies `rho L sin a` in part `part` at shared direction `s` (local `l`).
#[inline]
fn part_factor(part: Part, s: DVec3, l: DVec3) -> f64 {
    match part {
        Part::Whole => l.z,
        Part::Lambert(c) | Part::Cosine(c) => s[c],
    }
}

/// The grid rows of a grey BRDF part on sky values `values` (`[k * m + j]`, already times
/// `sin a`).
#[allow(clippy::too_many_arguments)]
fn grey_fill<'a>(
    points: &'a Midpoints,
    values: &'a [f64],
    brdf: &'a Brdf,
    local: &'a LocalFrame,
    v: DVec3,
    part: Part,
    full: bool,
    cos_core: f64,
) -> impl FnMut(usize, &mut [[f64; 1]]) + 'a {
    let m = points.trig.len();
    let rho0 = brdf.lambertian();
    move |k: usize, row: &mut [[f64; 1]]| {
        let sky_row = &values[k * m..(k + 1) * m];
        let dirs = &points.dirs[k * m..(k + 1) * m];
        match part {
            Part::Lambert(c) => row
                .iter_mut()
                .zip(sky_row.iter().zip(dirs))
                .for_each(|(r, (y, s))| r[0] = rho0 * s[c] * y),
            _ => {
                for ((r, &y), s) in row.iter_mut().zip(sky_row).zip(dirs) {
                    r[0] = if y == 0.0 {
                        0.0
                    } else {
                        let l = local.to_local(*s);
                        rho_continued(brdf, l, v, full, cos_core) * part_factor(part, *s, l) * y
                    };
                }
            }
        }
    }
}

/// `sin(l x_j)` (`l = 1..=n`, at `[j * n + l - 1]`) and `cos(m x_j)` (`m = 0..=n`, at
/// `[j * (n + 1) + m]`) at the `m` midpoints `x_j = (j + 1/2) pi / m` of the weight grid.
fn midpoint_multiples(m: usize, n: usize) -> (Vec<f64>, Vec<f64>) {
    let h = PI / m as f64;
    let mut sines = vec![0.0; m * n];
    let mut cosines = vec![0.0; m * (n + 1)];
    for j in 0..m {
        let x = (j as f64 + 0.5) * h;
        sin_multiples(x, n, &mut sines[j * n..(j + 1) * n]);
        cos_multiples(x, n, &mut cosines[j * (n + 1)..(j + 1) * (n + 1)]);
    }
    (sines, cosines)
}

/// `||sin l||^2 ||cos m||^2`, the divisor of the L2 projection (module docs): `pi^2 / 2` for
/// `m = 0`, `pi^2 / 4` otherwise.
#[inline]
fn projection_norm(m: usize) -> f64 {
    FRAC_PI_2 * if m == 0 { PI } else { FRAC_PI_2 }
}

/// The value and `h` times the slope of a function at the start of its midpoint samples `t`
/// (at `h / 2`, `3 h / 2`, `5 h / 2`: the quadratic through the first three), or at their end
/// when `at_end` (the slope still along increasing `x`). `t` holds at least three samples.
#[inline]
fn end_estimate(t: &[f64], at_end: bool) -> (f64, f64) {
    let m = t.len();
    let (t0, t1, t2) = if at_end {
        (t[m - 1], t[m - 2], t[m - 3])
    } else {
        (t[0], t[1], t[2])
    };
    let value = 1.875 * t0 - 1.25 * t1 + 0.375 * t2;
    let slope = -2.0 * t0 + 3.0 * t1 - t2;
    (value, if at_end { -slope } else { slope })
}

/// [`transform`]'s tables for one `(M, N)`: `sin(l a_j)` at `[j * nl + l - 1]` (`l = 1..=N`)
/// and `cos(mm d_k)` at `[k * wl + mm]` (`mm = 0..=N`), each row padded with zeros to `nl`
/// and `wl`, multiples of [`PROJECTION_LANES`].
///
/// For [`transform_cosines`] also `sin(l a_j)` (`l = 1..=N+1`) followed by `cos(l a_j)`
/// (`l = 0..=N+1`) at `[j * sl ..]` (padded to `sl`), and `(sin d_k, cos d_k)`.
struct TransformTables {
    m: usize,
    n: usize,
    nl: usize,
    wl: usize,
    sl: usize,
    sines: Vec<f64>,
    cosines: Vec<f64>,
    shifted: Vec<f64>,
    trig: Vec<(f64, f64)>,
}

impl TransformTables {
    fn new(m: usize, n: usize) -> Self {
        let (st, ct) = midpoint_multiples(m, n);
        let pad = |x: usize| x.div_ceil(PROJECTION_LANES).max(1) * PROJECTION_LANES;
        let (nl, w) = (pad(n), n + 1);
        let wl = pad(w);
        let sl = pad(2 * n + 3);
        let h = PI / m as f64;
        let mut sines = vec![0.0; m * nl];
        let mut cosines = vec![0.0; m * wl];
        let mut shifted = vec![0.0; m * sl];
        let mut trig = Vec::with_capacity(m);
        for j in 0..m {
            sines[j * nl..j * nl + n].copy_from_slice(&st[j * n..(j + 1) * n]);
            cosines[j * wl..j * wl + w].copy_from_slice(&ct[j * w..(j + 1) * w]);
            let x = (j as f64 + 0.5) * h;
            let row = &mut shifted[j * sl..(j + 1) * sl];
            sin_multiples(x, n + 1, &mut row[..n + 1]);
            cos_multiples(x, n + 1, &mut row[n + 1..2 * n + 3]);
            trig.push(x.sin_cos());
        }
        Self {
            m,
            n,
            nl,
            wl,
            sl,
            sines,
            cosines,
            shifted,
            trig,
        }
    }
}

thread_local! {
    /// [`transform`]'s tables of the sizes this thread used last (a relight calls it per
    /// entry with one or two sizes), and its row of integrand values.
    static TRANSFORM_TABLES: std::cell::RefCell<Vec<std::rc::Rc<TransformTables>>> =
        const { std::cell::RefCell::new(Vec::new()) };
    static TRANSFORM_ROW: std::cell::RefCell<Vec<f64>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// The tables of `(m, n)`, from this thread's cache of the last four sizes.
fn transform_tables(m: usize, n: usize) -> std::rc::Rc<TransformTables> {
    TRANSFORM_TABLES.with(|cache| {
        let mut cache = cache.borrow_mut();
        if let Some(i) = cache.iter().position(|t| t.m == m && t.n == n) {
            let t = cache.remove(i);
            cache.push(t.clone());
            return t;
        }
        let t = std::rc::Rc::new(TransformTables::new(m, n));
        if cache.len() >= 4 {
            cache.remove(0);
        }
        cache.push(t.clone());
        t
    })
}

/// The transform that turns integrand values into weights (module docs), for `C` channels
/// at once: `fill(k, row)` writes `f_c(a_j, d_k)` into `row[j][c]` on the `M x M` midpoints,
/// and `samples` holds point samples `(a, d, value_c)` (the lobe core). Returns the
/// [`coefficients`]`(n)` weights of each channel.
pub fn transform<const C: usize>(
    m: usize,
    n: usize,
    mut fill: impl FnMut(usize, &mut [[f64; C]]),
    samples: &[(f64, f64, [f64; C])],
) -> [Vec<f64>; C] {
    let tables = transform_tables(m, n);
    let nl = tables.nl;
    // T[l][k] = Σ_j sin((l+1) a_j) f(a_j, d_k), one row k at a time as it is filled (the
    // row stays in the first-level cache; `row_projection` keeps the sums in registers).
    let mut t: [Vec<f64>; C] = std::array::from_fn(|_| vec![0.0; n * m]);
    TRANSFORM_ROW.with(|buf| {
        let mut buf = buf.borrow_mut();
        buf.resize(m * C + C * nl, 0.0);
        let (row, sums) = buf.split_at_mut(m * C);
        let (row, _) = row.as_chunks_mut::<C>();
        for k in 0..m {
            fill(k, row);
            row_projection(row, &tables.sines, nl, sums);
            for (c, tc) in t.iter_mut().enumerate() {
                for l in 0..n {
                    tc[l * m + k] = sums[c * nl + l];
                }
            }
        }
    });
    finish_transform(&tables, t, samples)
}

/// [`transform`] of the three products `f(a, d) s_c(a, d)` of one integrand with the
/// shared-frame components of the direction, `s = (cos a, sin a cos d, sin a sin d)`, from
/// `f` alone (`fill(k, row)` writes `f(a_j, d_k)`): per row,
/// `Σ_j sin(l a_j) cos a_j f = (U_{l+1} + U_{l-1}) / 2` and
/// `Σ_j sin(l a_j) sin a_j f = (V_{l-1} - V_{l+1}) / 2` with `U_l = Σ_j sin(l a_j) f`,
/// `V_l = Σ_j cos(l a_j) f` (`U_0 = 0`), the latter times `cos d_k` or `sin d_k`: the
/// product-to-sum identities hold at every midpoint, so this is the same rule as the three
/// products' own transform (to rounding), with one integrand row instead of three.
pub fn transform_cosines(
    m: usize,
    n: usize,
    mut fill: impl FnMut(usize, &mut [[f64; 1]]),
    samples: &[(f64, f64, [f64; 3])],
) -> [Vec<f64>; 3] {
    let tables = transform_tables(m, n);
    let sl = tables.sl;
    let mut t: [Vec<f64>; 3] = std::array::from_fn(|_| vec![0.0; n * m]);
    TRANSFORM_ROW.with(|buf| {
        let mut buf = buf.borrow_mut();
        buf.resize(m + sl, 0.0);
        let (row, sums) = buf.split_at_mut(m);
        let (row, _) = row.as_chunks_mut::<1>();
        for k in 0..m {
            fill(k, row);
            row_projection(row, &tables.shifted, sl, sums);
            // U_l at [l - 1] (l = 1..=n+1), V_l at [n + 1 + l] (l = 0..=n+1).
            let (u, v) = sums.split_at(n + 1);
            let (sd, cd) = tables.trig[k];
            for l in 1..=n {
                let u_below = if l == 1 { 0.0 } else { u[l - 2] };
                t[0][(l - 1) * m + k] = 0.5 * (u[l] + u_below);
                let sa = 0.5 * (v[l - 1] - v[l + 1]);
                t[1][(l - 1) * m + k] = sa * cd;
                t[2][(l - 1) * m + k] = sa * sd;
            }
        }
    });
    finish_transform(&tables, t, samples)
}

/// What [`transform`] and [`transform_cosines`] share after the sums over `a`
/// (`t[c][l * m + k] = Σ_j sin((l+1) a_j) f_c(a_j, d_k)`): the sums over `d` with their end
/// correction, the point samples, and the projection's norms.
fn finish_transform<const C: usize>(
    tables: &TransformTables,
    t: [Vec<f64>; C],
    samples: &[(f64, f64, [f64; C])],
) -> [Vec<f64>; C] {
    let (m, n) = (tables.m, tables.n);
    let h = PI / m as f64;
    let w = n + 1;
    // The integrand does not vanish at the horizon (d = 0, pi) and its even continuation has a
    // kink there, so the plain midpoint rule in d errs by O(h^2): add the Euler–Maclaurin end
    // term (h^2 / 24)(F'(pi) - F'(0)), F = T_l(d) cos(m d), with T_l' at the ends from the
    // three nearest rows (quadratic fit), which leaves O(h^4). In a the integrand vanishes at
    // both ends with a zero slope (f ~ sin a, times sin(l a)), so the midpoint rule is O(h^4)
    // already.
    let ends = m >= 3;
    let wl = tables.wl;
    let mut sums = vec![0.0; wl];
    let mut out: [Vec<f64>; C] = std::array::from_fn(|_| vec![0.0; coefficients(n)]);
    for c in 0..C {
        let values = &mut out[c];
        for l in 0..n {
            let tl = &t[c][l * m..(l + 1) * m];
            // h T_l'(0) and h T_l'(pi).
            let (d0, dpi) = if ends {
                (end_estimate(tl, false).1, end_estimate(tl, true).1)
            } else {
                (0.0, 0.0)
            };
            // Σ_k T_l(d_k) cos(mm d_k) for every mm at once (in the order of k).
            row_projection(tl.as_chunks::<1>().0, &tables.cosines, wl, &mut sums);
            for (mm, (v, s)) in values[l * w..(l + 1) * w].iter_mut().zip(&sums).enumerate() {
                let sign = if mm % 2 == 0 { 1.0 } else { -1.0 };
                *v = (s + (sign * dpi - d0) / 24.0) * h * h;
            }
        }
    }
    if !samples.is_empty() {
        let mut sa = vec![0.0; n];
        let mut cd = vec![0.0; w];
        for (a, d, val) in samples {
            sin_multiples(*a, n, &mut sa);
            cos_multiples(*d, n, &mut cd);
            for c in 0..C {
                let values = &mut out[c];
                for l in 0..n {
                    let x = val[c] * sa[l];
                    let o = &mut values[l * w..(l + 1) * w];
                    for mm in 0..w {
                        o[mm] += x * cd[mm];
                    }
                }
            }
        }
    }
    for values in &mut out {
        for l in 0..n {
            for mm in 0..w {
                values[l * w + mm] /= projection_norm(mm);
            }
        }
    }
    out
}

/// The sky side of a colour weight grid (the colour counterpart of [`SkyGrid`]): at the
/// `M x M` midpoints of the shared frame, the sky's linear sRGB — or only its luminance when
/// the sky is achromatic — and, when a spectral term needs them, its spectral samples, each
/// times `sin a`. One grid serves every entry of a relight.
#[derive(Clone, Debug)]
pub struct ColourGrid {
    pub m: usize,
    points: Midpoints,
    /// `Some`: achromatic sky, luminance per point (`rgb` then empty).
    luminance: Option<Vec<f64>>,
    rgb: Vec<[f64; 3]>,
    /// `K` per point, or empty.
    samples: Vec<f64>,
    /// `3 K` per point when spectral: the samples times each one's linear-sRGB weights,
    /// `[(3 i + c) K + k] = samples[i K + k] to_rgb[k][c]` (a bare conductor's kept values
    /// then give its channels by three dot products, [`kernels::conductor_channels`]).
    tinted: Vec<f64>,
}

impl ColourGrid {
    pub fn new(sky: &Sky, sampling: &Sampling, m: usize, spectral: bool) -> Self {
        let points = Midpoints::new(m);
        let achromatic = sky.is_achromatic();
        let kk = sampling.len();
        let mut luminance = achromatic.then(|| vec![0.0; m * m]);
        let mut rgb = if achromatic {
            Vec::new()
        } else {
            vec![[0.0; 3]; m * m]
        };
        let mut samples = if spectral {
            vec![0.0; m * m * kk]
        } else {
            Vec::new()
        };
        for (i, &s) in points.dirs.iter().enumerate() {
            let dir = SHARED.to_world(s);
            let f = points.trig[i % m].0;
            let y = match &mut luminance {
                Some(lum) => {
                    let y = sky.luminance(dir);
                    lum[i] = y * f;
                    y
                }
                None => {
                    let c = sky.rgb(dir, sampling);
                    rgb[i] = c.map(|x| x * f);
                    c[0] + c[1] + c[2]
                }
            };
            if spectral && y != 0.0 {
                let out = &mut samples[i * kk..(i + 1) * kk];
                sky.samples(dir, sampling, out);
                out.iter_mut().for_each(|x| *x *= f);
            }
        }
        let mut tinted = vec![0.0; samples.len() * 3];
        for (t, l) in tinted
            .chunks_exact_mut(3 * kk)
            .zip(samples.chunks_exact(kk))
        {
            for (c, tc) in t.chunks_exact_mut(kk).enumerate() {
                for ((x, &y), w) in tc.iter_mut().zip(l).zip(&sampling.to_rgb) {
                    *x = y * w[c];
                }
            }
        }
        Self {
            m,
            points,
            luminance,
            rgb,
            samples,
            tinted,
        }
    }

    /// A bare conductor's channels at the `m` points of row `k` from its kept pairs `kernel`
    /// over the whole grid ([`kernel_len`], [`kernels::conductor_channels`]).
    fn kernel_row(&self, c: &BareConductor, kernel: &[f32], k: usize, out: &mut [[f64; 3]]) {
        let (m, kk) = (self.m, c.bank.len());
        crate::kernels::conductor_channels(
            &kernel[k * m * 2..(k + 1) * m * 2],
            &c.bank,
            &self.tinted[k * m * 3 * kk..(k + 1) * m * 3 * kk],
            out,
        );
    }

    /// Whether the grid holds spectral samples.
    pub fn is_spectral(&self) -> bool {
        !self.samples.is_empty()
    }

    /// Light (times the grid factor) at point `i`: linear sRGB and spectral samples.
    #[inline]
    fn light(&self, i: usize, kk: usize) -> ([f64; 3], &[f64]) {
        let rgb = match &self.luminance {
            Some(l) => [l[i]; 3],
            None => self.rgb[i],
        };
        let s = if self.samples.is_empty() {
            &[][..]
        } else {
            &self.samples[i * kk..(i + 1) * kk]
        };
        (rgb, s)
    }
}

/// What every colour entry of one term needs, checked: the grid size, whether the BRDF is
/// evaluated whole (`full`) or without its sampled lobe core, that core's angle, and the
/// normal's frame in shared-frame components.
struct EntryRule {
    m: usize,
    full: bool,
    theta_core: f64,
    cos_core: f64,
    local: LocalFrame,
}

impl EntryRule {
    fn new(
        grid: &ColourGrid,
        term: &Resolved,
        frame: &LocalFrame,
        n: usize,
        q: Quadrature,
    ) -> Result<Self> {
        check_degree_and_grid(n, grid.m, q)?;
        if !term.is_grey() && grid.samples.is_empty() {
            return Err(Error::Mismatch(
                "a spectral term needs a sky grid with spectral samples".into(),
            ));
        }
        Ok(Self::of(term, frame, q))
    }

    /// The rule's values without the checks against a grid.
    fn of(term: &Resolved, frame: &LocalFrame, q: Quadrature) -> Self {
        let h = PI / q.m as f64;
        let theta_core = core_angle(term.reference().lobe_width().unwrap_or(PI), h);
        Self {
            m: q.m,
            full: q.lobe_q.is_none(),
            theta_core,
            cos_core: theta_core.cos(),
            local: shared_local(frame),
        }
    }
}

/// The colour weights of one entry (part `part` of `term`, for the normal of `frame` and the
/// local view `view`): [`coefficients`]`(n)` weights per channel, and whether the three
/// channels are equal (an achromatic sky and a grey term: computed once).
#[allow(clippy::too_many_arguments)]
pub fn compute_colour(
    grid: &ColourGrid,
    sky: &Sky,
    sampling: &Sampling,
    term: &Resolved,
    part: Part,
    frame: &LocalFrame,
    view: DVec3,
    n: usize,
    q: Quadrature,
) -> Result<([Vec<f64>; 3], bool)> {
    compute_colour_with(grid, sky, sampling, term, part, frame, view, n, q, None)
}

/// Whether a direct-rule entry has a sky-independent BRDF side to keep ([`colour_kernel`],
/// [`cosine_kernel`]): the view-dependent parts of a grey term or of a bare conductor
/// (aluminium: two values a grid point, [`kernel_len`]); Lambertian parts cost no BRDF, and
/// other spectral terms (a glTF material with a spectral base colour) evaluate theirs.
pub fn has_kernel(term: &Resolved, part: Part) -> bool {
    matches!(
        term,
        Resolved::Grey(_)
            | Resolved::PerSample {
                conductor: Some(_),
                ..
            }
    ) && !matches!(part, Part::Lambert(_))
}

/// Values in the kernel of `term` on an `m x m` grid: one per grid point, or two for a bare
/// conductor (the lobe geometry and the position of `v·h` on its Fresnel bank).
pub fn kernel_len(term: &Resolved, m: usize) -> usize {
    m * m
        * match term {
            Resolved::PerSample {
                conductor: Some(_), ..
            } => 2,
            _ => 1,
        }
}

/// `kernel` and the conductor when it is a bare conductor's kept pairs on this grid (a
/// spectral grid), for an entry that is not Lambertian.
fn spectral_kernel<'k, 't>(
    kernel: Option<&'k [f32]>,
    term: &'t Resolved,
    grid: &ColourGrid,
    m: usize,
) -> Option<(&'k [f32], &'t BareConductor)> {
    let Resolved::PerSample {
        conductor: Some(c), ..
    } = term
    else {
        return None;
    };
    kernel
        .filter(|k| grid.is_spectral() && k.len() == kernel_len(term, m))
        .map(|k| (k, c))
}

/// The BRDF side of an entry's grid ([`compute_colour`]'s integrand without the sky):
/// `rho (l, v) x part factor` at the midpoints of `grid` (of `q`'s size; a bare conductor's
/// pairs, [`kernel_len`]), which no sky changes. A relight that keeps it per entry
/// ([`compute_colour_with`]) evaluates no BRDF on the grid again.
pub fn colour_kernel(
    grid: &ColourGrid,
    term: &Resolved,
    part: Part,
    frame: &LocalFrame,
    view: DVec3,
    q: Quadrature,
) -> Option<Vec<f32>> {
    brdf_kernel(grid, term, part, frame, view, q, |s, l| {
        part_factor(part, s, l)
    })
}

/// What [`colour_kernel`] and [`cosine_kernel`] share: `rho (l, v) x factor (s, l)` at the
/// midpoints of `grid` for a term with a kernel ([`has_kernel`]) on `q`'s grid, one value a
/// point ([`conductor_kernel`]'s pairs for a bare conductor; `None` without a kernel).
fn brdf_kernel(
    grid: &ColourGrid,
    term: &Resolved,
    part: Part,
    frame: &LocalFrame,
    view: DVec3,
    q: Quadrature,
    factor: impl Fn(DVec3, DVec3) -> f64,
) -> Option<Vec<f32>> {
    if !has_kernel(term, part) || grid.m != q.m {
        return None;
    }
    let rule = EntryRule::of(term, frame, q);
    match term {
        Resolved::Grey(brdf) => Some(
            grid.points
                .dirs
                .iter()
                .map(|&s| {
                    let l = rule.local.to_local(s);
                    (rho_continued(brdf, l, view, rule.full, rule.cos_core) * factor(s, l)) as f32
                })
                .collect(),
        ),
        Resolved::PerSample {
            conductor: Some(c), ..
        } => Some(conductor_kernel(grid, c.slope, &rule, view, factor)),
        _ => None,
    }
}

/// [`brdf_kernel`] of a bare conductor of slope `slope` (no diffuse part): at each midpoint
/// its lobe geometry times the factor and the position of `v·h` on its Fresnel bank, where
/// [`rho_continued`] has a lobe (zero geometry elsewhere: behind the tangent plane, in the
/// sampled core, where the lobe vanishes).
fn conductor_kernel(
    grid: &ColourGrid,
    slope: f64,
    rule: &EntryRule,
    view: DVec3,
    factor: impl Fn(DVec3, DVec3) -> f64,
) -> Vec<f32> {
    let mut out = Vec::with_capacity(2 * grid.points.dirs.len());
    for &s in &grid.points.dirs {
        let l = rule.local.to_local(s);
        let lobe = if l.z < 0.0 {
            None
        } else if rule.full {
            CookTorrance::lobe_geometry(slope, l, view, true)
        } else if (l + view).normalize_or_zero().z > rule.cos_core {
            None
        } else {
            CookTorrance::lobe_geometry(slope, l, view, false)
        };
        let (a, x) = lobe.map_or((0.0, 0.0), |(g, vh)| {
            (g * factor(s, l), FresnelBank::position(vh))
        });
        out.extend([a as f32, x as f32]);
    }
    out
}

/// [`compute_colour`] with the entry's [`colour_kernel`] when given (of the same `q`: an
/// achromatic sky and a grey term then skip every BRDF evaluation on the grid); the same
/// weights to the bit.
#[allow(clippy::too_many_arguments)]
pub fn compute_colour_with(
    grid: &ColourGrid,
    sky: &Sky,
    sampling: &Sampling,
    term: &Resolved,
    part: Part,
    frame: &LocalFrame,
    view: DVec3,
    n: usize,
    q: Quadrature,
    kernel: Option<&[f32]>,
) -> Result<([Vec<f64>; 3], bool)> {
    let EntryRule {
        m,
        full,
        theta_core,
        cos_core,
        local,
    } = EntryRule::new(grid, term, frame, n, q)?;
    let lambert = matches!(part, Part::Lambert(_));
    let full = full || lambert;
    let reference = term.reference();
    let kk = sampling.len();
    let lobe = if lambert { None } else { q.lobe_q };
    if let (Some(lum), Resolved::Grey(brdf)) = (&grid.luminance, term) {
        // Achromatic sky, grey term: one channel serves all three.
        let mut direct = grey_fill(&grid.points, lum, brdf, &local, view, part, full, cos_core);
        let kernel = kernel.filter(|k| k.len() == m * m && !lambert);
        let fill = |k: usize, row: &mut [[f64; 1]]| match kernel {
            Some(kern) => {
                let (sky_row, kern_row) = (&lum[k * m..(k + 1) * m], &kern[k * m..(k + 1) * m]);
                for ((r, &y), &b) in row.iter_mut().zip(sky_row).zip(kern_row) {
                    r[0] = f64::from(b) * y;
                }
            }
            None => direct(k, row),
        };
        let samples: Vec<(f64, f64, [f64; 1])> = match lobe {
            Some(qn) => lobe_points(brdf, frame, view, qn, theta_core)
                .filter_map(|p| {
                    let y = sky.luminance(p.world);
                    (y != 0.0).then_some((p.a, p.d, [p.weight(part) * y]))
                })
                .collect(),
            None => Vec::new(),
        };
        let [w] = transform(m, n, fill, &samples);
        return Ok(([w.clone(), w.clone(), w], true));
    }
    // A per-sample term's kept values (the same integrand as evaluating its BRDFs here).
    let spectral = spectral_kernel(kernel, term, grid, m).filter(|_| !lambert);
    let fill = |k: usize, row: &mut [[f64; 3]]| {
        if let Some((kern, c)) = spectral {
            // The kept values times the tinted sky (zero where the sky is dark).
            return grid.kernel_row(c, kern, k, row);
        }
        for (j, r) in row.iter_mut().enumerate() {
            let i = k * m + j;
            let (rgb, samples) = grid.light(i, kk);
            let s = grid.points.dirs[i];
            *r = if rgb == [0.0; 3] {
                [0.0; 3]
            } else if let Part::Lambert(c) = part {
                term.channels(rgb, samples, sampling, |b| b.lambertian() * s[c])
            } else {
                let l = local.to_local(s);
                let k = part_factor(part, s, l);
                term.channels(rgb, samples, sampling, |b| {
                    rho_continued(b, l, view, full, cos_core) * k
                })
            };
        }
    };
    let mut buf = vec![0.0; kk];
    let samples: Vec<(f64, f64, [f64; 3])> = match lobe {
        Some(qn) => lobe_points(reference, frame, view, qn, theta_core)
            .filter_map(|p| {
                let rgb = sky.rgb(p.world, sampling);
                if rgb == [0.0; 3] {
                    return None;
                }
                if !term.is_grey() {
                    sky.samples(p.world, sampling, &mut buf);
                }
                let w = p.weight(part);
                Some((
                    p.a,
                    p.d,
                    term.lobe_channels(rgb, &buf, sampling, p.l, view, w),
                ))
            })
            .collect(),
        None => Vec::new(),
    };
    Ok((transform(m, n, fill, &samples), false))
}

/// One lobe-core sample: shared angles, world direction, the BRDF's local direction (above
/// the tangent plane), the sample's shared-frame direction and its estimator weight
/// `lobe (n·l) / pdf`.
struct LobePoint {
    a: f64,
    d: f64,
    world: DVec3,
    l: DVec3,
    s: DVec3,
    /// `n·s` at the sample.
    cos: f64,
    w: f64,
}

impl LobePoint {
    /// The sample's weight in part `part`: `w` times `part_factor / (n·l)`.
    #[inline]
    fn weight(&self, part: Part) -> f64 {
        match part {
            Part::Whole => self.w * self.cos / self.l.z,
            Part::Lambert(c) | Part::Cosine(c) => self.w * self.s[c] / self.l.z,
        }
    }
}

/// The lobe-core samples of `brdf` for the normal of `frame` and local view `view` (above the
/// tangent plane: the continuation behind it has no lobe); samples below the horizon are
/// dropped (no sky there).
fn lobe_points<'a>(
    brdf: &'a Brdf,
    frame: &'a LocalFrame,
    view: DVec3,
    q: usize,
    theta_core: f64,
) -> impl Iterator<Item = LobePoint> + 'a {
    brdf.sample_lobe(view, q, theta_core)
        .into_iter()
        .filter(|s| s.weight != 0.0 && s.dir.z > 0.0)
        .filter_map(move |s| {
            let world = frame.to_world(s.dir);
            let (a, d) = SHARED.angles(world)?;
            Some(LobePoint {
                a,
                d,
                world,
                l: s.dir,
                s: SHARED.to_local(world),
                cos: s.dir.z,
                w: s.weight,
            })
        })
}

/// The three [`Part::Cosine`] entries of one (normal, view) at once (one BRDF evaluation per
/// grid point serves all three): `[component][channel]` weights, and whether the channels
/// are equal.
#[allow(clippy::too_many_arguments)]
pub fn compute_cosines(
    grid: &ColourGrid,
    sky: &Sky,
    sampling: &Sampling,
    term: &Resolved,
    frame: &LocalFrame,
    view: DVec3,
    n: usize,
    q: Quadrature,
) -> Result<([[Vec<f64>; 3]; 3], bool)> {
    compute_cosines_with(grid, sky, sampling, term, frame, view, n, q, None)
}

/// The BRDF side of a grey cosine group's grid ([`compute_cosines`] without the sky and the
/// components): `rho (l, v)` at the midpoints of `grid` (of `q`'s size).
pub fn cosine_kernel(
    grid: &ColourGrid,
    term: &Resolved,
    frame: &LocalFrame,
    view: DVec3,
    q: Quadrature,
) -> Option<Vec<f32>> {
    brdf_kernel(grid, term, Part::Cosine(0), frame, view, q, |_, _| 1.0)
}

/// [`compute_cosines`] with the group's [`cosine_kernel`] when given (of the same `q`); the
/// same weights to the bit.
#[allow(clippy::too_many_arguments)]
pub fn compute_cosines_with(
    grid: &ColourGrid,
    sky: &Sky,
    sampling: &Sampling,
    term: &Resolved,
    frame: &LocalFrame,
    view: DVec3,
    n: usize,
    q: Quadrature,
    kernel: Option<&[f32]>,
) -> Result<([[Vec<f64>; 3]; 3], bool)> {
    let EntryRule {
        m,
        full,
        theta_core,
        cos_core,
        local,
    } = EntryRule::new(grid, term, frame, n, q)?;
    let reference = term.reference();
    let kk = sampling.len();
    let points: Vec<LobePoint> = match q.lobe_q {
        Some(qn) => lobe_points(reference, frame, view, qn, theta_core).collect(),
        None => Vec::new(),
    };
    let spectral = spectral_kernel(kernel, term, grid, m);
    let kernel = kernel.filter(|k| k.len() == m * m);
    if let (Some(lum), Resolved::Grey(brdf)) = (&grid.luminance, term) {
        // `rho L sin a` alone: the transform applies the three components.
        let fill = |k: usize, row: &mut [[f64; 1]]| {
            let sky_row = &lum[k * m..(k + 1) * m];
            if let Some(kern) = kernel {
                // The kept BRDF side times the sky side.
                for ((r, &y), &b) in row.iter_mut().zip(sky_row).zip(&kern[k * m..(k + 1) * m]) {
                    r[0] = f64::from(b) * y;
                }
                return;
            }
            let dirs = &grid.points.dirs[k * m..(k + 1) * m];
            for ((r, &y), s) in row.iter_mut().zip(sky_row).zip(dirs) {
                r[0] = if y == 0.0 {
                    0.0
                } else {
                    rho_continued(brdf, local.to_local(*s), view, full, cos_core) * y
                };
            }
        };
        let samples: Vec<(f64, f64, [f64; 3])> = points
            .iter()
            .filter_map(|p| {
                let y = sky.luminance(p.world);
                (y != 0.0).then(|| {
                    (
                        p.a,
                        p.d,
                        std::array::from_fn(|c| p.weight(Part::Cosine(c)) * y),
                    )
                })
            })
            .collect();
        let w = transform_cosines(m, n, fill, &samples);
        return Ok((w.map(|wc| [wc.clone(), wc.clone(), wc]), true));
    }
    // [component * 3 + channel]
    let mut channels = vec![[0.0; 3]; if spectral.is_some() { m } else { 0 }];
    let fill = |k: usize, row: &mut [[f64; 9]]| {
        let dirs = &grid.points.dirs[k * m..(k + 1) * m];
        if let Some((kern, c)) = spectral {
            // The kept values times the tinted sky (zero where the sky is dark), then the
            // components.
            grid.kernel_row(c, kern, k, &mut channels);
            for ((r, c), s) in row.iter_mut().zip(&channels).zip(dirs) {
                *r = std::array::from_fn(|x| c[x % 3] * s[x / 3]);
            }
            return;
        }
        for (j, (r, &s)) in row.iter_mut().zip(dirs).enumerate() {
            let (rgb, samples) = grid.light(k * m + j, kk);
            *r = if rgb == [0.0; 3] {
                [0.0; 9]
            } else {
                let l = local.to_local(s);
                let c = term.channels(rgb, samples, sampling, |b| {
                    rho_continued(b, l, view, full, cos_core)
                });
                std::array::from_fn(|x| c[x % 3] * s[x / 3])
            };
        }
    };
    let mut buf = vec![0.0; kk];
    let samples: Vec<(f64, f64, [f64; 9])> = points
        .iter()
        .filter_map(|p| {
            let rgb = sky.rgb(p.world, sampling);
            if rgb == [0.0; 3] {
                return None;
            }
            if !term.is_grey() {
                sky.samples(p.world, sampling, &mut buf);
            }
            let c = term.lobe_channels(rgb, &buf, sampling, p.l, view, p.w / p.l.z);
            Some((p.a, p.d, std::array::from_fn(|x| c[x % 3] * p.s[x / 3])))
        })
        .collect();
    let w = transform(m, n, fill, &samples);
    let mut it = w.into_iter();
    let out: [[Vec<f64>; 3]; 3] =
        std::array::from_fn(|_| std::array::from_fn(|_| it.next().expect("nine channels")));
    Ok((out, false))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::brdf::GltfPbr;
    use crate::material::Term;

    /// The CIE clear sky (zenith luminance 1) with the sun at `altitude`, `azimuth` degrees.
    pub(super) fn clear_sky(altitude: f64, azimuth: f64) -> Sky {
        use crate::sky::{SkyModel, Sun};
        Sky::new(
            SkyModel::Cie(12),
            Sun::from_degrees(altitude, azimuth).unwrap(),
            1.0,
        )
        .unwrap()
    }

    #[test]
    fn quadrature_rule() {
        let lam = Brdf::lambert(0.5).unwrap();
        assert_eq!(
            quadrature(10, &lam, None).unwrap(),
            Quadrature {
                m: 64,
                lobe_q: None
            }
        );
        assert_eq!(quadrature(32, &lam, None).unwrap().m, 128);
        let glossy = Brdf::Gltf(GltfPbr::new(0.5, 1.0, 0.3).unwrap()); // alpha 0.09 -> 70
        assert_eq!(
            quadrature(10, &glossy, None).unwrap(),
            Quadrature {
                m: 70,
                lobe_q: None
            }
        );
        let mirror = Brdf::Gltf(GltfPbr::new(0.5, 1.0, 0.0).unwrap());
        assert_eq!(
            quadrature(10, &mirror, None).unwrap(),
            Quadrature {
                m: 64,
                lobe_q: Some(32)
            }
        );
        assert_eq!(quadrature(40, &mirror, Some(80)).unwrap().lobe_q, Some(80));
        match quadrature(16, &lam, Some(20)) {
            Err(Error::GridTooSmall { min: 32, .. }) => {}
            other => panic!("{other:?}"),
        }
        assert!(quadrature(0, &lam, None).is_err());
        assert!(quadrature(MAX_DEGREE + 1, &lam, None).is_err());
    }

    #[test]
    fn cached_sky_grid_gives_the_same_weights() {
        let sky = clear_sky(30.0, 100.0);
        let brdf = Brdf::Gltf(GltfPbr::new(0.5, 0.0, 0.4).unwrap());
        let q = quadrature(12, &brdf, None).unwrap();
        let grid = SkyGrid::new(&sky, q.m);
        for normal in [DVec3::new(0.2, 0.1, 1.0), DVec3::new(-0.3, -0.9, 0.1)] {
            let frame = LocalFrame::new(normal).unwrap();
            for view in [frame.z, DVec3::new(1.0, 0.5, 0.4)] {
                let it = Integrand::new(frame, view, &sky, &brdf);
                assert_eq!(
                    compute_on(&grid, &it, 12, q).unwrap(),
                    compute(&it, 12, None).unwrap()
                );
            }
        }
        let frame = LocalFrame::new(DVec3::Y).unwrap();
        let other = Quadrature { m: q.m + 2, ..q };
        assert!(
            compute_on(
                &grid,
                &Integrand::new(frame, DVec3::Z, &sky, &brdf),
                12,
                other
            )
            .is_err()
        );
    }

    /// The parts add up to the whole: `Σ_c n_c Cosine(c) = Whole` (one pass or three), and
    /// for a Lambertian BRDF also `Σ_c n_c Lambert(c) = Whole`, for a lobe the grid resolves and
    /// one it samples, on a roof, a wall and a surface facing down.
    #[test]
    fn lambert_parts_and_residual_add_up_to_the_whole() {
        use crate::spectrum::Sampling;
        let sky = clear_sky(35.0, 150.0);
        let sampling = crate::pipeline::light::default_sampling();
        let sampling: &Sampling = &sampling;
        for brdf in [
            Brdf::Gltf(GltfPbr::new(0.7, 0.0, 0.6).unwrap()),
            Brdf::Gltf(GltfPbr::new(0.7, 0.5, 0.05).unwrap()),
            Brdf::lambert(0.4).unwrap(),
        ] {
            let term = Resolved::Grey(brdf.clone());
            let n = 10;
            let q = quadrature(n, &brdf, None).unwrap();
            let grid = ColourGrid::new(&sky, sampling, q.m, false);
            for normal in [
                DVec3::Y,
                DVec3::new(0.3, 0.2, 1.0),
                DVec3::new(0.2, -1.0, 0.4),
            ] {
                let frame = LocalFrame::new(normal).unwrap();
                let view = frame.to_local(DVec3::new(0.4, 0.6, 0.7).normalize());
                let get = |part| {
                    compute_colour(&grid, &sky, sampling, &term, part, &frame, view, n, q)
                        .unwrap()
                        .0[0]
                        .clone()
                };
                let whole = get(Part::Whole);
                let ns = crate::frame::shared(frame.z);
                let cos: Vec<Vec<f64>> = (0..3).map(|c| get(Part::Cosine(c))).collect();
                let (joint, _) =
                    compute_cosines(&grid, &sky, sampling, &term, &frame, view, n, q).unwrap();
                let lam: Vec<Vec<f64>> = (0..3).map(|c| get(Part::Lambert(c))).collect();
                let scale = whole.iter().map(|x| x.abs()).fold(0.0, f64::max);
                let lambert = matches!(brdf, Brdf::Lambert { .. });
                for i in 0..whole.len() {
                    let sum: f64 = (0..3).map(|c| ns[c] * cos[c][i]).sum();
                    assert!(
                        (sum - whole[i]).abs() <= 1e-9 * scale,
                        "{brdf:?} n {normal}: coefficient {i}: {sum} vs {}",
                        whole[i]
                    );
                    for c in 0..3 {
                        assert!((joint[c][0][i] - cos[c][i]).abs() <= 1e-12 * scale);
                    }
                    if lambert {
                        let sum: f64 = (0..3).map(|c| ns[c] * lam[c][i]).sum();
                        assert!((sum - whole[i]).abs() <= 1e-9 * scale);
                    }
                }
            }
        }
    }

    /// A bare conductor's kept pairs (lobe geometry and the position of `v·h` on its Fresnel
    /// bank) give the weights of evaluating every sample's BRDF with the exact Fresnel
    /// equations, within 2e-6 of the largest weight (the tables' 1e-6 and f32 rounding; it
    /// passes at 1e-6, and a position off by 0.1% of `v·h` fails it by 5x), for whole-BRDF
    /// entries and cosine groups, on the grid alone and with the lobe core sampled (slope
    /// 0.02), on a roof, a wall and a surface facing down, viewed near the normal and at
    /// grazing.
    #[test]
    fn bare_conductor_kernels_match_every_sample_evaluated() {
        use crate::material::Spectral;
        let sky = clear_sky(25.0, 140.0);
        let sampling = crate::pipeline::light::default_sampling();
        let sampling: &crate::spectrum::Sampling = &sampling;
        // Entries with any light (a narrow lobe facing the ground has none: zero both ways).
        let mut lit = 0;
        for slope in [0.15, 0.02] {
            let term = Term::Spectral(Spectral::Aluminium { slope })
                .resolve(sampling)
                .unwrap();
            assert!(matches!(
                term,
                Resolved::PerSample {
                    conductor: Some(_),
                    ..
                }
            ));
            let n = 10;
            let q = quadrature(n, term.reference(), None).unwrap();
            assert_eq!(
                q.lobe_q.is_some(),
                slope < 0.1,
                "slope {slope}: its core sampled"
            );
            let grid = ColourGrid::new(&sky, sampling, q.m, true);
            for normal in [
                DVec3::Y,
                DVec3::new(0.9, 0.1, 0.2),
                DVec3::new(0.2, -1.0, 0.4),
            ] {
                let frame = LocalFrame::new(normal).unwrap();
                for view in [
                    frame
                        .to_local(normal + DVec3::new(0.1, 0.2, 0.0))
                        .normalize(),
                    DVec3::new(0.95, 0.0, 0.1).normalize(),
                ] {
                    let mut close = |a: &[Vec<f64>], b: &[Vec<f64>], what: &str| {
                        let scale = b.iter().flatten().map(|x| x.abs()).fold(0.0, f64::max);
                        // Light, not the exact side's underflow (f32 kernels round 1e-300 to 0).
                        lit += usize::from(scale > 1e-30);
                        for (x, y) in a.iter().flatten().zip(b.iter().flatten()) {
                            assert!(
                                (x - y).abs() <= 2e-6 * scale + 1e-30,
                                "slope {slope} n {normal} v {view} {what}: {x} vs {y} (scale {scale})"
                            );
                        }
                    };
                    let kernel = colour_kernel(&grid, &term, Part::Whole, &frame, view, q).unwrap();
                    assert_eq!(kernel.len(), 2 * q.m * q.m, "two values a grid point");
                    let (kept, _) = compute_colour_with(
                        &grid,
                        &sky,
                        sampling,
                        &term,
                        Part::Whole,
                        &frame,
                        view,
                        n,
                        q,
                        Some(&kernel),
                    )
                    .unwrap();
                    let (exact, _) = compute_colour(
                        &grid,
                        &sky,
                        sampling,
                        &term,
                        Part::Whole,
                        &frame,
                        view,
                        n,
                        q,
                    )
                    .unwrap();
                    close(&kept, &exact, "whole");
                    let kernel = cosine_kernel(&grid, &term, &frame, view, q).unwrap();
                    let (kept, _) = compute_cosines_with(
                        &grid,
                        &sky,
                        sampling,
                        &term,
                        &frame,
                        view,
                        n,
                        q,
                        Some(&kernel),
                    )
                    .unwrap();
                    let (exact, _) =
                        compute_cosines(&grid, &sky, sampling, &term, &frame, view, n, q).unwrap();
                    close(&kept.concat(), &exact.concat(), "cosines");
                }
            }
        }
        assert!(lit >= 20, "{lit} of 24 entries lit");
    }

    #[test]
    fn sine_recurrence_matches_sin() {
        let mut s = vec![0.0; 64];
        sin_multiples(0.3, 64, &mut s);
        for (l, v) in s.iter().enumerate() {
            assert!((v - ((l + 1) as f64 * 0.3).sin()).abs() < 1e-12);
        }
    }
}

//! Fourier weights `w_lm` (METHOD.md sections 2 and 4):
//!
//! ```text
//! w_lm = 4 / (pi^2 l m) ∫∫ f(a, d) sin(l a) sin(m d) da dd,   f = rho(s, v) L(s) sin^2 a sin d
//! ```
//!
//! (the seed's Eq. 4 integrated by parts twice; its "2/pi" is an OCR loss).
//!
//! ## Quadrature rule
//!
//! * **Grid**: midpoint rule on an `M x M` grid of `(a, d)`, evaluated as a separable sine
//!   transform in `M^2 N + M N^2` operations after `M^2` evaluations of `f`.
//! * **M** (unless overridden): `max(4 N, 64, M_lobe)`, where `M_lobe = ceil(2 pi / width)`
//!   puts two grid steps across a specular lobe of microfacet width `width` (GGX alpha or
//!   Beckmann m) — but only while `M_lobe <= 256`.
//! * **Narrow lobes**: when the grid cannot resolve the lobe (`M_lobe > M`), the lobe's core —
//!   half vectors within [`core_angle`] `= max(8 width, 4 pi / M)` of the normal — is integrated with
//!   `Q x Q` stratified samples of its own microfacet distribution, `Q = max(32, 2 N)`, and the
//!   grid takes the smooth part plus the lobe's tail outside the core (the heavy GGX tail is
//!   smooth on the grid's scale; sampling it instead put 0.16% error into GGX alpha 0.02 at
//!   N = 64). This keeps mirrors (roughness 0.001) exact instead of missing the lobe between
//!   grid points.
//! * An override `M < 2 N` is rejected: the grid could not tell `sin(N a)` from lower terms.

use glam::DVec3;
use std::f64::consts::PI;

use crate::brdf::Brdf;
use crate::frame::LocalFrame;
use crate::pipeline::shading::Resolved;
use crate::sky::Sky;
use crate::spectrum::Sampling;
use crate::{Error, MAX_DEGREE, Result};

/// Grid size below which the default rule never goes.
pub const MIN_GRID: usize = 64;
/// Largest grid the default rule uses to resolve a lobe; narrower lobes are sampled.
pub const MAX_LOBE_GRID: usize = 256;

/// The integrand of one calculation point: frame, view, sky and one channel's BRDF.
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

    /// Local unit direction of `(a, d)`: `(cos a, sin a cos d, sin a sin d)`.
    #[inline]
    pub fn local_dir(a: f64, d: f64) -> DVec3 {
        let (sa, ca) = a.sin_cos();
        let (sd, cd) = d.sin_cos();
        DVec3::new(ca, sa * cd, sa * sd)
    }

    /// `f(a, d) = rho L sin^2 a sin d` (the whole BRDF).
    pub fn f(&self, a: f64, d: f64) -> f64 {
        let l = Self::local_dir(a, d);
        let lum = self.sky.luminance(self.frame.to_world(l));
        if lum == 0.0 {
            return 0.0;
        }
        self.brdf.eval(l, self.view) * lum * l.z * a.sin()
    }

    /// `f` without the lobe core `theta_h < theta_core` (the part that is sampled instead).
    pub fn f_outside_core(&self, a: f64, d: f64, cos_core: f64) -> f64 {
        let l = Self::local_dir(a, d);
        let lum = self.sky.luminance(self.frame.to_world(l));
        if lum == 0.0 {
            return 0.0;
        }
        let rho = self.brdf.smooth(l, self.view) + self.brdf.lobe_tail(l, self.view, cos_core);
        rho * lum * l.z * a.sin()
    }

    /// Samples of the lobe core `theta_h < theta_core` as `(a, d, value)`, such that
    /// `∫∫ f_core g da dd ≈ Σ value g(a, d)`.
    pub fn lobe_samples(&self, q: usize, theta_core: f64) -> Vec<(f64, f64, f64)> {
        let samples = self.brdf.sample_lobe(self.view, q, theta_core);
        samples
            .into_iter()
            .filter_map(|s| {
                let lum = self.sky.luminance(self.frame.to_world(s.dir));
                if lum == 0.0 || s.weight == 0.0 {
                    return None;
                }
                let a = s.dir.x.clamp(-1.0, 1.0).acos();
                let d = s.dir.z.atan2(s.dir.y).clamp(0.0, PI);
                Some((a, d, s.weight * lum))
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

/// The `N^2` weights of one (normal, view, sky, BRDF) entry.
#[derive(Clone, Debug, PartialEq)]
pub struct Weights {
    pub n: usize,
    /// Index `(l-1) N + (m-1)`, as [`crate::basis::basis_vector`].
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

/// The sky side of a weight grid: `L(s) sin^2 a sin d` at the `M x M` midpoints of one normal's
/// local frame. It depends on the normal, the sky and M but not on the view or the material,
/// so a weight table computes it once per normal and reuses it for every view and material
/// ([`compute_on`]); [`compute`] builds it for a single entry.
#[derive(Clone, Debug, PartialEq)]
pub struct SkyGrid {
    pub m: usize,
    pub frame: LocalFrame,
    /// `[k * m + j]` for `d_k`, `a_j`.
    values: Vec<f64>,
    /// `(sin, cos)` of the midpoints `(j + 1/2) pi / m`.
    trig: Vec<(f64, f64)>,
}

impl SkyGrid {
    pub fn new(frame: LocalFrame, sky: &Sky, m: usize) -> Self {
        let h = PI / m as f64;
        let trig: Vec<(f64, f64)> = (0..m).map(|j| ((j as f64 + 0.5) * h).sin_cos()).collect();
        let mut values = vec![0.0; m * m];
        for (k, &(sd, cd)) in trig.iter().enumerate() {
            // World direction = x cos a + (y cos d + z sin d) sin a.
            let yz = frame.y * cd + frame.z * sd;
            for (j, &(sa, ca)) in trig.iter().enumerate() {
                let lum = sky.luminance(frame.x * ca + yz * sa);
                values[k * m + j] = lum * sa * sa * sd;
            }
        }
        Self {
            m,
            frame,
            values,
            trig,
        }
    }
}

/// Computes one weight entry at degree `n` (grid override `m_override`, see [`quadrature`]).
pub fn compute(integrand: &Integrand<'_>, n: usize, m_override: Option<usize>) -> Result<Weights> {
    let q = quadrature(n, integrand.brdf, m_override)?;
    let grid = SkyGrid::new(integrand.frame, integrand.sky, q.m);
    compute_on(&grid, integrand, n, q)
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

/// Computes one weight entry on a precomputed [`SkyGrid`] (of the integrand's normal and sky,
/// with `grid.m == q.m`).
pub fn compute_on(
    grid: &SkyGrid,
    integrand: &Integrand<'_>,
    n: usize,
    q: Quadrature,
) -> Result<Weights> {
    check_degree_and_grid(n, grid.m, q)?;
    let m = q.m;
    if grid.frame != integrand.frame {
        return Err(Error::Parameter {
            name: "sky grid normal (z)",
            value: grid.frame.z.dot(integrand.frame.z),
            reason: "the sky grid was built for another normal (value: cosine between them)",
        });
    }
    let h = PI / m as f64;
    let full = q.lobe_q.is_none();
    let v = integrand.view;
    // Lobe core sampled when the grid cannot resolve it; the grid keeps the tail outside it.
    let theta_core = core_angle(integrand.brdf.lobe_width().unwrap_or(PI), h);
    let cos_core = theta_core.cos();
    let fill = grey_fill(&grid.trig, &grid.values, integrand.brdf, v, full, cos_core);
    let samples: Vec<(f64, f64, [f64; 1])> = match q.lobe_q {
        Some(qn) => integrand
            .lobe_samples(qn, theta_core)
            .into_iter()
            .map(|(a, d, x)| (a, d, [x]))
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

/// The grid rows of a grey BRDF on sky values `values` (`[k * m + j]`, already times
/// `sin^2 a sin d`): the whole BRDF, or without the lobe core when that is sampled.
fn grey_fill<'a>(
    trig: &'a [(f64, f64)],
    values: &'a [f64],
    brdf: &'a Brdf,
    v: DVec3,
    full: bool,
    cos_core: f64,
) -> impl FnMut(usize, &mut [[f64; 1]]) + 'a {
    let m = trig.len();
    let lambert = match brdf {
        Brdf::Lambert { albedo } => Some(albedo / PI),
        _ => None,
    };
    move |k: usize, row: &mut [[f64; 1]]| {
        let (sd, cd) = trig[k];
        let sky_row = &values[k * m..(k + 1) * m];
        match lambert {
            Some(rho) => row
                .iter_mut()
                .zip(sky_row)
                .for_each(|(r, s)| r[0] = rho * s),
            None => {
                for (j, &(sa, ca)) in trig.iter().enumerate() {
                    row[j][0] = if sky_row[j] == 0.0 {
                        0.0
                    } else {
                        let l = DVec3::new(ca, sa * cd, sa * sd);
                        let rho = if full {
                            brdf.eval(l, v)
                        } else {
                            brdf.smooth(l, v) + brdf.lobe_tail(l, v, cos_core)
                        };
                        rho * sky_row[j]
                    };
                }
            }
        }
    }
}

/// The sine transform that turns integrand values into weights (module docs), for `C`
/// channels at once: `fill(k, row)` writes `f_c(a_j, d_k)` into `row[j][c]` on the `M x M`
/// midpoints, and `samples` holds the lobe-core samples `(a, d, value_c)`. Returns the `N^2`
/// weights of each channel.
pub fn transform<const C: usize>(
    m: usize,
    n: usize,
    mut fill: impl FnMut(usize, &mut [[f64; C]]),
    samples: &[(f64, f64, [f64; C])],
) -> [Vec<f64>; C] {
    let h = PI / m as f64;
    // Sine tables S[l][j] = sin((l+1) x_j).
    let mut sines = vec![0.0; n * m]; // [l * m + j]
    let mut tmp = vec![0.0; n];
    for j in 0..m {
        sin_multiples((j as f64 + 0.5) * h, n, &mut tmp);
        for l in 0..n {
            sines[l * m + j] = tmp[l];
        }
    }
    let mut t: [Vec<f64>; C] = std::array::from_fn(|_| vec![0.0; n * m]); // T[l][k] = Σ_j S[l][j] f(a_j, d_k)
    let mut row = vec![[0.0; C]; m];
    for k in 0..m {
        fill(k, &mut row);
        for l in 0..n {
            let s = &sines[l * m..(l + 1) * m];
            for c in 0..C {
                t[c][l * m + k] = s.iter().zip(&row).map(|(a, b)| a * b[c]).sum();
            }
        }
    }
    let mut out: [Vec<f64>; C] = std::array::from_fn(|_| vec![0.0; n * n]);
    for c in 0..C {
        let values = &mut out[c];
        for l in 0..n {
            let tl = &t[c][l * m..(l + 1) * m];
            for mm in 0..n {
                let s = &sines[mm * m..(mm + 1) * m];
                values[l * n + mm] = tl.iter().zip(s).map(|(a, b)| a * b).sum::<f64>() * h * h;
            }
        }
    }
    if !samples.is_empty() {
        let mut sa = vec![0.0; n];
        let mut sd = vec![0.0; n];
        for (a, d, val) in samples {
            sin_multiples(*a, n, &mut sa);
            sin_multiples(*d, n, &mut sd);
            for c in 0..C {
                let values = &mut out[c];
                for l in 0..n {
                    let x = val[c] * sa[l];
                    let o = &mut values[l * n..(l + 1) * n];
                    for mm in 0..n {
                        o[mm] += x * sd[mm];
                    }
                }
            }
        }
    }
    for values in &mut out {
        for l in 0..n {
            for mm in 0..n {
                values[l * n + mm] *= 4.0 / (PI * PI * ((l + 1) * (mm + 1)) as f64);
            }
        }
    }
    out
}

/// The sky side of a colour weight grid (the colour counterpart of [`SkyGrid`]): at the
/// `M x M` midpoints of one normal's frame, the sky's linear sRGB — or only its luminance
/// when the sky is achromatic — and, when a spectral term needs them, its spectral samples,
/// each times `sin^2 a sin d`.
#[derive(Clone, Debug)]
pub struct ColourGrid {
    pub m: usize,
    pub frame: LocalFrame,
    trig: Vec<(f64, f64)>,
    /// `Some`: achromatic sky, luminance per point (`rgb` then empty).
    luminance: Option<Vec<f64>>,
    rgb: Vec<[f64; 3]>,
    /// `K` per point, or empty.
    samples: Vec<f64>,
}

impl ColourGrid {
    pub fn new(
        frame: LocalFrame,
        sky: &Sky,
        sampling: &Sampling,
        m: usize,
        spectral: bool,
    ) -> Self {
        let h = PI / m as f64;
        let trig: Vec<(f64, f64)> = (0..m).map(|j| ((j as f64 + 0.5) * h).sin_cos()).collect();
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
        for (k, &(sd, cd)) in trig.iter().enumerate() {
            let yz = frame.y * cd + frame.z * sd;
            for (j, &(sa, ca)) in trig.iter().enumerate() {
                let dir = frame.x * ca + yz * sa;
                let f = sa * sa * sd;
                let i = k * m + j;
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
        }
        Self {
            m,
            frame,
            trig,
            luminance,
            rgb,
            samples,
        }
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

/// The colour weights of one entry: `N^2` weights per channel, and whether the three channels
/// are equal (an achromatic sky and a grey term: computed once).
pub fn compute_colour(
    grid: &ColourGrid,
    sky: &Sky,
    sampling: &Sampling,
    term: &Resolved,
    view: DVec3,
    n: usize,
    q: Quadrature,
) -> Result<([Vec<f64>; 3], bool)> {
    check_degree_and_grid(n, grid.m, q)?;
    let m = q.m;
    if !term.is_grey() && grid.samples.is_empty() {
        return Err(Error::Input(
            "a spectral term needs a sky grid with spectral samples".into(),
        ));
    }
    let h = PI / m as f64;
    let full = q.lobe_q.is_none();
    let reference = term.reference();
    let theta_core = core_angle(reference.lobe_width().unwrap_or(PI), h);
    let cos_core = theta_core.cos();
    let kk = sampling.len();
    let frame = grid.frame;
    if let (Some(lum), Resolved::Grey(brdf)) = (&grid.luminance, term) {
        // Achromatic sky, grey term: one channel serves all three.
        let fill = grey_fill(&grid.trig, lum, brdf, view, full, cos_core);
        let samples: Vec<(f64, f64, [f64; 1])> = match q.lobe_q {
            Some(qn) => lobe_points(brdf, view, qn, theta_core)
                .filter_map(|(a, d, dir, w)| {
                    let y = sky.luminance(frame.to_world(dir));
                    (y != 0.0).then_some((a, d, [w * y]))
                })
                .collect(),
            None => Vec::new(),
        };
        let [w] = transform(m, n, fill, &samples);
        return Ok(([w.clone(), w.clone(), w], true));
    }
    let fill = |k: usize, row: &mut [[f64; 3]]| {
        let (sd, cd) = grid.trig[k];
        for (j, &(sa, ca)) in grid.trig.iter().enumerate() {
            let (rgb, samples) = grid.light(k * m + j, kk);
            row[j] = if rgb == [0.0; 3] {
                [0.0; 3]
            } else {
                let l = DVec3::new(ca, sa * cd, sa * sd);
                term.channels(rgb, samples, sampling, |b| {
                    if full {
                        b.eval(l, view)
                    } else {
                        b.smooth(l, view) + b.lobe_tail(l, view, cos_core)
                    }
                })
            };
        }
    };
    let mut buf = vec![0.0; kk];
    let samples: Vec<(f64, f64, [f64; 3])> = match q.lobe_q {
        Some(qn) => lobe_points(reference, view, qn, theta_core)
            .filter_map(|(a, d, dir, w)| {
                let world = frame.to_world(dir);
                let rgb = sky.rgb(world, sampling);
                if rgb == [0.0; 3] {
                    return None;
                }
                if !term.is_grey() {
                    sky.samples(world, sampling, &mut buf);
                }
                Some((a, d, term.lobe_channels(rgb, &buf, sampling, dir, view, w)))
            })
            .collect(),
        None => Vec::new(),
    };
    Ok((transform(m, n, fill, &samples), false))
}

/// The lobe-core samples of `brdf` as `(a, d, local direction, weight)`.
fn lobe_points(
    brdf: &Brdf,
    view: DVec3,
    q: usize,
    theta_core: f64,
) -> impl Iterator<Item = (f64, f64, DVec3, f64)> {
    brdf.sample_lobe(view, q, theta_core)
        .into_iter()
        .filter(|s| s.weight != 0.0)
        .map(|s| {
            let a = s.dir.x.clamp(-1.0, 1.0).acos();
            let d = s.dir.z.atan2(s.dir.y).clamp(0.0, PI);
            (a, d, s.dir, s.weight)
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::brdf::GltfPbr;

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
        use crate::sky::{SkyModel, Sun};
        let sky = Sky::new(
            SkyModel::Cie(12),
            Sun::from_degrees(30.0, 100.0).unwrap(),
            1.0,
        )
        .unwrap();
        let frame = LocalFrame::new(DVec3::new(0.2, 0.1, 1.0)).unwrap();
        let brdf = Brdf::Gltf(GltfPbr::new(0.5, 0.0, 0.4).unwrap());
        let q = quadrature(12, &brdf, None).unwrap();
        let grid = SkyGrid::new(frame, &sky, q.m);
        for view in [DVec3::Z, DVec3::new(1.0, 0.5, 0.4)] {
            let it = Integrand::new(frame, view, &sky, &brdf);
            assert_eq!(
                compute_on(&grid, &it, 12, q).unwrap(),
                compute(&it, 12, None).unwrap()
            );
        }
        let tilted = LocalFrame::new(DVec3::new(0.2, 0.1, 0.9)).unwrap();
        assert!(compute_on(&grid, &Integrand::new(tilted, DVec3::Z, &sky, &brdf), 12, q).is_err());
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

    #[test]
    fn sine_recurrence_matches_sin() {
        let mut s = vec![0.0; 64];
        sin_multiples(0.3, 64, &mut s);
        for (l, v) in s.iter().enumerate() {
            assert!((v - ((l + 1) as f64 * 0.3).sin()).abs() < 1e-12);
        }
    }
}

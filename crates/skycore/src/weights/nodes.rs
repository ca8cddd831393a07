//! Product quadrature for smooth lobes: the sky integrated once per move against a BRDF known
//! only at `P x P` Chebyshev nodes, so a view-dependent entry costs `P^2` BRDF evaluations and
//! one small matrix product instead of a whole sky grid.
//!
//! A cosine entry's weights are (module docs of [`crate::weights`])
//!
//! ```text
//! c^c_lm = ∫∫ rho(s) s_c Y(a, d) sin(l a) cos(m d) da dd / norms,   Y = L sin a.
//! ```
//!
//! The sky `Y` has sharp features (the circumsolar peak, the horizon) and needs the fine grid;
//! a broad lobe `rho(s)` does not. Interpolating `rho` by the tensor-product polynomial through
//! its values at Chebyshev nodes `(a_i, d_j)` (first kind, mapped to `[0, pi]`),
//! `R(a, d) = Σ_ij rho_ij ℓ_i(a) ℓ_j(d)`, makes the weights linear in the node values:
//!
//! ```text
//! c^c_lm ≈ Σ_ij rho_ij Λ^c_ij,lm,   Λ^c_ij,lm = ∫∫ Y s_c ℓ_i(a) ℓ_j(d) sin(l a) cos(m d) / norms,
//! ```
//!
//! and `Λ` depends on the sky only: [`NodeTable::new`] computes it per move on the fine grid
//! with the same midpoint rule and horizon end correction as [`super::transform`] (separably:
//! `M^2 N P + M N^2 P^2` per channel and component). The approximation is only the
//! interpolation of `rho` (nothing is interpolated across normals or views: every entry has
//! its own node values), so its error falls as fast as the lobe is smooth, and `P` follows the
//! lobe width ([`nodes_for`]).
//!
//! Behind the entry's tangent plane `rho` is continued by its mirror image (`rho(l')`, `l'`
//! reflected in the plane): continuous, so the interpolant does not ring across the plane
//! (the constant continuation of the direct rule jumps there, which a polynomial cannot follow).

use glam::DVec3;
use rayon::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI};

use super::{ColourGrid, end_estimate, midpoint_multiples, projection_norm};
use crate::basis::coefficients;
use crate::brdf::Brdf;
use crate::frame::{LocalFrame, SHARED};
use crate::{Error, MAX_DEGREE, Result};

/// Fewest nodes per axis.
pub const MIN_NODES: usize = 4;
/// Most nodes per axis; a lobe that would need more takes the direct rule.
pub const MAX_NODES: usize = 24;

/// First-kind Chebyshev nodes on `[0, pi]` (ascending) and their barycentric weights.
fn chebyshev(p: usize) -> (Vec<f64>, Vec<f64>) {
    let mut t = Vec::with_capacity(p);
    let mut w = Vec::with_capacity(p);
    for i in 0..p {
        // x_i = cos((2i + 1) pi / 2p) descends from ~1 to ~-1, so t ascends.
        let theta = (2 * i + 1) as f64 * PI / (2 * p) as f64;
        t.push(FRAC_PI_2 * (1.0 - theta.cos()));
        w.push(if i % 2 == 0 { 1.0 } else { -1.0 } * theta.sin());
    }
    (t, w)
}

/// The Lagrange basis `ℓ_i(x)` of `nodes` at `x` and its derivative, by the barycentric
/// formula (`x` must not be a node).
fn lagrange(nodes: &[f64], weights: &[f64], x: f64) -> (Vec<f64>, Vec<f64>) {
    let u: Vec<f64> = nodes
        .iter()
        .zip(weights)
        .map(|(&t, &w)| w / (x - t))
        .collect();
    let s: f64 = u.iter().sum();
    // s' = -Σ w / (x - t)^2, u_i' = -w_i / (x - t_i)^2.
    let du: Vec<f64> = u.iter().zip(nodes).map(|(&ui, &t)| -ui / (x - t)).collect();
    let ds: f64 = du.iter().sum();
    let l = u.iter().map(|&ui| ui / s).collect();
    let dl = u
        .iter()
        .zip(&du)
        .map(|(&ui, &dui)| (dui * s - ui * ds) / (s * s))
        .collect();
    (l, dl)
}

/// Nodes per axis for a lobe of microfacet width `width` (GGX alpha, Beckmann m) at degree
/// `n`, or `None` when the lobe is too narrow for [`MAX_NODES`] (the direct rule then).
///
/// The rule, `P = max(MIN_NODES, ceil(K / width))`, puts `K / pi` nodes per radian
/// of half-vector width; `K` was chosen from the measured interpolation error
/// (`docs/pipeline.md`).
pub fn nodes_for(width: f64) -> Option<usize> {
    let p = (NODE_DENSITY / width.max(1e-9)).ceil();
    (p <= MAX_NODES as f64).then(|| (p as usize).max(MIN_NODES))
}

/// `K` of [`nodes_for`].
pub const NODE_DENSITY: f64 = 12.0;

/// `Λ` of one sky at degree `n` on `p x p` nodes (module docs).
#[derive(Clone, Debug)]
pub struct NodeTable {
    pub n: usize,
    pub p: usize,
    /// Shared-frame direction of node `(a_i, d_j)` at `[j * p + i]`.
    dirs: Vec<DVec3>,
    /// Per light channel (one for an achromatic sky, else red, green, blue):
    /// `[(node * 3 + c) * coefficients(n) + (l - 1)(n + 1) + m]` (f32: the weight table's
    /// precision, and half the memory traffic of the contraction).
    tables: Vec<Vec<f32>>,
}

impl NodeTable {
    /// The table of the sky on `grid` (its luminance, or its linear sRGB when it has colour).
    pub fn new(grid: &ColourGrid, n: usize, p: usize) -> Result<Self> {
        if n == 0 || n > MAX_DEGREE {
            return Err(Error::Degree(n));
        }
        if !(2..=MAX_NODES).contains(&p) {
            return Err(Error::Setting(format!(
                "{p} nodes per axis is invalid: between 2 and {MAX_NODES}"
            )));
        }
        let m = grid.m;
        if m < 3 {
            return Err(Error::Parameter {
                name: "sky grid size",
                value: m as f64,
                reason: "the node table needs at least 3",
            });
        }
        let (nodes, bary) = chebyshev(p);
        let h = PI / m as f64;
        // ℓ_i at the midpoints ([j * p + i]), and at the ends with derivatives.
        let mut lmid = vec![0.0; m * p];
        for j in 0..m {
            let (l, _) = lagrange(&nodes, &bary, (j as f64 + 0.5) * h);
            lmid[j * p..(j + 1) * p].copy_from_slice(&l);
        }
        let (l0, dl0) = lagrange(&nodes, &bary, 0.0);
        let (lpi, dlpi) = lagrange(&nodes, &bary, PI);
        // SA[j][l * p + i] = sin((l + 1) a_j) ℓ_i(a_j); CD[k][mm * p + i] = cos(mm d_k) ℓ_i(d_k).
        let w = n + 1;
        let np = n * p;
        let wp = w * p;
        let (st, ct) = midpoint_multiples(m, n);
        let mut sa = vec![0.0; m * np];
        let mut cd = vec![0.0; m * wp];
        for j in 0..m {
            let (ts, tc) = (&st[j * n..(j + 1) * n], &ct[j * w..(j + 1) * w]);
            let li = &lmid[j * p..(j + 1) * p];
            for l in 0..n {
                for i in 0..p {
                    sa[j * np + l * p + i] = ts[l] * li[i];
                }
            }
            for mm in 0..w {
                for i in 0..p {
                    cd[j * wp + mm * p + i] = tc[mm] * li[i];
                }
            }
        }
        let nn = coefficients(n);
        // Λ of one light channel's Y = L sin a and component c, at `[node * nn + lm]`.
        let component = |y: &[f64], c: usize| -> Vec<f64> {
            // A[k][l * p + i] = Σ_j Y s_c (a_j, d_k) SA[j][l * p + i].
            let mut a_rows = vec![0.0; m * np];
            for k in 0..m {
                let ak = &mut a_rows[k * np..(k + 1) * np];
                for j in 0..m {
                    let r = y[k * m + j] * grid.points.dirs[k * m + j][c];
                    if r != 0.0 {
                        let s = &sa[j * np..(j + 1) * np];
                        ak.iter_mut().zip(s).for_each(|(o, &v)| *o += r * v);
                    }
                }
            }
            // Λ[li][mm, jd] = h^2 (Σ_k A[k][li] CD[k][mm, jd] + end terms) / norm.
            let mut lam = vec![0.0; np * wp];
            for k in 0..m {
                let ak = &a_rows[k * np..(k + 1) * np];
                let ck = &cd[k * wp..(k + 1) * wp];
                for (li, &a) in ak.iter().enumerate() {
                    if a != 0.0 {
                        let o = &mut lam[li * wp..(li + 1) * wp];
                        o.iter_mut().zip(ck).for_each(|(o, &v)| *o += a * v);
                    }
                }
            }
            let mut out = vec![0.0; p * p * nn];
            let mut column = vec![0.0; m];
            for li in 0..np {
                // A and h A' at d = 0 and pi from the three nearest rows (quadratic).
                column
                    .iter_mut()
                    .enumerate()
                    .for_each(|(k, x)| *x = a_rows[k * np + li]);
                let (a0, da0) = end_estimate(&column, false);
                let (api, dapi) = end_estimate(&column, true);
                let (l, ia) = (li / p, li % p);
                for mm in 0..w {
                    let sign = if mm % 2 == 0 { 1.0 } else { -1.0 };
                    for jd in 0..p {
                        // h G'(x) for G = A ℓ_jd cos(mm d) (cos' = 0 at the ends).
                        let g0 = da0 * l0[jd] + a0 * h * dl0[jd];
                        let gpi = sign * (dapi * lpi[jd] + api * h * dlpi[jd]);
                        out[(jd * p + ia) * nn + l * w + mm] =
                            (lam[li * wp + mm * p + jd] + (gpi - g0) / 24.0) * h * h
                                / projection_norm(mm);
                    }
                }
            }
            out
        };
        // Every (light channel, component) on its own thread, then interleaved per node.
        let ys: Vec<Vec<f64>> = match &grid.luminance {
            Some(lum) => vec![lum.clone()],
            None => (0..3)
                .map(|ch| grid.rgb.iter().map(|c| c[ch]).collect())
                .collect(),
        };
        let channels = ys.len();
        let parts: Vec<Vec<f64>> = (0..channels * 3)
            .into_par_iter()
            .map(|job| component(&ys[job / 3], job % 3))
            .collect();
        let tables = (0..channels)
            .map(|ch| {
                let mut t = vec![0f32; p * p * 3 * nn];
                for c in 0..3 {
                    let part = &parts[ch * 3 + c];
                    for node in 0..p * p {
                        let o = &mut t[(node * 3 + c) * nn..(node * 3 + c + 1) * nn];
                        o.iter_mut()
                            .zip(&part[node * nn..(node + 1) * nn])
                            .for_each(|(o, &v)| *o = v as f32);
                    }
                }
                t
            })
            .collect();
        let dirs = (0..p * p)
            .map(|k| SHARED.direction(nodes[k % p], nodes[k / p]))
            .map(|s| SHARED.to_local(s))
            .collect();
        Ok(Self { n, p, dirs, tables })
    }

    /// Light channels of the table (1: achromatic, 3: linear sRGB).
    pub fn channels(&self) -> usize {
        self.tables.len()
    }

    /// The cosine weights `[c][channel]` of `brdf` for the normal of `local` (its axes in
    /// shared components, as [`super::shared_local`] gives them) and local view `view`.
    pub fn cosines(&self, brdf: &Brdf, local: &LocalFrame, view: DVec3) -> [[Vec<f64>; 3]; 3] {
        let nn = coefficients(self.n);
        let chs = self.channels();
        let acc = self.batch(brdf, &[(*local, view)]);
        std::array::from_fn(|c| {
            std::array::from_fn(|ch| {
                let ch = ch.min(chs - 1);
                acc[(ch * 3 + c) * nn..(ch * 3 + c + 1) * nn]
                    .iter()
                    .map(|&x| x as f64)
                    .collect()
            })
        })
    }

    /// The cosine weights of a batch of `(local, view)` items of one BRDF (as
    /// [`NodeTable::cosines`]): item `b`, table channel `ch`, component `c` at
    /// `((b * channels + ch) * 3 + c) * coefficients(n)`. A batch reads the table once, so
    /// batches of a few dozen items run at the speed of arithmetic, not of memory.
    pub fn batch(&self, brdf: &Brdf, items: &[(LocalFrame, DVec3)]) -> Vec<f32> {
        self.contract(&self.values(brdf, items), items.len())
    }

    /// Nodes of the table (`p x p`).
    pub fn nodes(&self) -> usize {
        self.dirs.len()
    }

    /// The node values of a batch (`items x nodes`): the BRDF (continued behind the tangent
    /// plane) at every node, which no sky changes; [`NodeTable::contract`] turns them into
    /// weights.
    pub fn values(&self, brdf: &Brdf, items: &[(LocalFrame, DVec3)]) -> Vec<f32> {
        let nodes = self.dirs.len();
        let mut rho = vec![0f32; items.len() * nodes];
        for (r, (local, view)) in rho.chunks_exact_mut(nodes).zip(items) {
            for (x, &s) in r.iter_mut().zip(&self.dirs) {
                *x = mirrored(brdf, local.to_local(s), *view) as f32;
            }
        }
        rho
    }

    /// [`NodeTable::values`] of two BRDFs at the same items (a glTF material's two terms, whose
    /// lobe geometry [`Brdf::eval_two`] evaluates once for both), each the same to the bit as
    /// its own.
    pub fn values_two(&self, a: &Brdf, b: &Brdf, items: &[(LocalFrame, DVec3)]) -> [Vec<f32>; 2] {
        let nodes = self.dirs.len();
        let mut rho = [
            vec![0f32; items.len() * nodes],
            vec![0f32; items.len() * nodes],
        ];
        let [ra, rb] = &mut rho;
        for ((xa, xb), (local, view)) in ra
            .chunks_exact_mut(nodes)
            .zip(rb.chunks_exact_mut(nodes))
            .zip(items)
        {
            for ((ya, yb), &s) in xa.iter_mut().zip(xb.iter_mut()).zip(&self.dirs) {
                let [va, vb] = Brdf::eval_two(a, b, mirror_light(local.to_local(s)), *view);
                (*ya, *yb) = (va as f32, vb as f32);
            }
        }
        rho
    }

    /// The weights of `count` items from their node values `rho` (`count x nodes`): per light
    /// channel the product `rho (count x nodes) x table (nodes x row)`, by `matrixmultiply`'s
    /// register-blocked single-precision GEMM (runtime AVX2 / FMA), into
    /// `[(item * channels + channel) * row ..]`.
    pub fn contract(&self, rho: &[f32], count: usize) -> Vec<f32> {
        let nodes = self.dirs.len();
        let row = 3 * coefficients(self.n);
        let chs = self.channels();
        let mut acc = vec![0f32; count * chs * row];
        if count == 0 {
            return acc;
        }
        assert!(rho.len() >= count * nodes, "node values for {count} items");
        for (ch, table) in self.tables.iter().enumerate() {
            assert!(table.len() >= nodes * row, "a node table of {nodes} rows");
            // SAFETY: the pointers and strides describe `rho` (count x nodes, row-major),
            // `table` (nodes x row, row-major) and the channel's rows of `acc` (count x row
            // with a stride of chs x row), all in bounds (asserted above, `acc` sized so).
            unsafe {
                matrixmultiply::sgemm(
                    count,
                    nodes,
                    row,
                    1.0,
                    rho.as_ptr(),
                    nodes as isize,
                    1,
                    table.as_ptr(),
                    row as isize,
                    1,
                    0.0,
                    acc.as_mut_ptr().add(ch * row),
                    (chs * row) as isize,
                    1,
                );
            }
        }
        acc
    }
}

/// The BRDF at local light `l`, continued behind the tangent plane by its mirror image
/// `rho(l')`, `l'` reflected in the plane (module docs).
#[inline]
fn mirrored(brdf: &Brdf, l: DVec3, v: DVec3) -> f64 {
    brdf.eval(mirror_light(l), v)
}

/// `l` reflected in the tangent plane when it lies behind it.
#[inline]
fn mirror_light(l: DVec3) -> DVec3 {
    if l.z < 0.0 {
        DVec3::new(l.x, l.y, -l.z)
    } else {
        l
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::basis::{BandLayout, Visibility, basis_vector, tangent_section};
    use crate::brdf::GltfPbr;
    use crate::frame::shared;
    use crate::material::Resolved;
    use crate::sky::Sky;
    use crate::weights::tests::clear_sky;
    use crate::weights::{compute_cosines, quadrature, shared_local};

    /// A point's basis vector: the open sky above its tangent plane, optionally with a wall
    /// that hides `d < cut` (the lower part of every band... a horizon obstruction).
    fn basis(normal: DVec3, n: usize, obstruction: f64) -> Vec<f64> {
        let layout = BandLayout::uniform(256).unwrap();
        let mut vis = Visibility::open(&layout);
        let ns = shared(normal.normalize());
        for b in &mut vis.bands {
            let dc = 0.5 * (b.d_lo + b.d_hi);
            b.sections = match tangent_section(ns, dc) {
                Some((lo, hi)) if dc >= obstruction => vec![(lo, hi)],
                Some((lo, hi)) => {
                    let lo2 = lo.max(0.5 * PI);
                    if hi > lo2 { vec![(lo2, hi)] } else { vec![] }
                }
                None => vec![],
            };
        }
        basis_vector(&vis, n).unwrap()
    }

    /// The direct rule's cosine weights (first channel) with the mirror continuation.
    fn mirrored_direct(
        grid: &ColourGrid,
        brdf: &Brdf,
        local: &LocalFrame,
        v: DVec3,
        n: usize,
    ) -> [[Vec<f64>; 3]; 3] {
        let m = grid.m;
        let lum = grid.luminance.as_ref().unwrap();
        let fill = |k: usize, row: &mut [[f64; 3]]| {
            for (j, r) in row.iter_mut().enumerate() {
                let i = k * m + j;
                let s = grid.points.dirs[i];
                let rho = mirrored(brdf, local.to_local(s), v) * lum[i];
                *r = [rho * s.x, rho * s.y, rho * s.z];
            }
        };
        let w = crate::weights::transform(m, n, fill, &[]);
        w.map(|wc| [wc.clone(), wc.clone(), wc])
    }

    /// `∫ H rho (n·s) L dω` by the midpoint rule on a `k x k` grid of the shared angles, with
    /// `H` the same band visibility as [`basis`]'s.
    fn truth(
        sky: &Sky,
        brdf: &Brdf,
        frame: &LocalFrame,
        v: DVec3,
        obstruction: f64,
        k: usize,
    ) -> f64 {
        let ns = shared(frame.z);
        let bands = 256;
        let hb = PI / bands as f64;
        let sections: Vec<Option<(f64, f64)>> = (0..bands)
            .map(|b| {
                let dc = (b as f64 + 0.5) * hb;
                match tangent_section(ns, dc) {
                    Some((lo, hi)) if dc >= obstruction => Some((lo, hi)),
                    Some((lo, hi)) => {
                        let lo2 = lo.max(0.5 * PI);
                        (hi > lo2).then_some((lo2, hi))
                    }
                    None => None,
                }
            })
            .collect();
        let h = PI / k as f64;
        let mut sum = 0.0;
        for jd in 0..k {
            let d = (jd as f64 + 0.5) * h;
            let Some((lo, hi)) = sections[((d / hb) as usize).min(bands - 1)] else {
                continue;
            };
            for ja in 0..k {
                let a = (ja as f64 + 0.5) * h;
                if a < lo || a > hi {
                    continue;
                }
                let world = SHARED.direction(a, d);
                let l = frame.to_local(world);
                if l.z <= 0.0 {
                    continue;
                }
                sum += brdf.eval(l, v) * l.z * sky.luminance(world) * a.sin();
            }
        }
        sum * h * h
    }

    /// Normals (world) of the checks: a roof, tilted roofs, walls facing the four ways and
    /// between, surfaces facing down, a normal in the horizon.
    const NORMALS: [DVec3; 9] = [
        DVec3::Y,
        DVec3::new(0.3, 0.2, 1.0),
        DVec3::new(0.2, -1.0, 0.4),
        DVec3::new(0.0, 0.0, 1.0),
        DVec3::new(1.0, 0.1, 0.0),
        DVec3::new(0.3, -0.5, -0.6),
        DVec3::new(0.0, -1.0, 0.05),
        DVec3::new(0.1, -0.95, 0.2),
        DVec3::new(-0.3, -0.9, -0.1),
    ];

    /// Per BRDF, the largest error of the node weights and of the direct rule's (constant
    /// continuation) against the dense quadrature of the same visibility, over every normal,
    /// three views and two visibilities (open; a low wall on half the bands), in % of what a
    /// white Lambertian roof under the open sky reflects: `(nodes, direct, nodes vs the direct rule
    /// with the nodes' own continuation)`.
    fn errors(brdf: &Brdf, sun: (f64, f64), n: usize) -> (f64, f64, f64) {
        let sky = clear_sky(sun.0, sun.1);
        let sampling = crate::pipeline::light::default_sampling();
        let views = [
            DVec3::new(0.4, 0.6, 0.7),
            DVec3::new(-0.8, 0.3, 0.1),
            DVec3::new(0.1, -0.9, 0.4),
        ];
        let q = quadrature(n, brdf, None).unwrap();
        let grid = ColourGrid::new(&sky, &sampling, q.m, false);
        let qs = quadrature(n, &Brdf::lambert(1.0).unwrap(), None).unwrap();
        let grid_s = ColourGrid::new(&sky, &sampling, qs.m, false);
        let p = nodes_for(brdf.lobe_width().unwrap()).unwrap();
        let table = NodeTable::new(&grid_s, n, p).unwrap();
        let term = Resolved::Grey(brdf.clone());
        let white = Brdf::lambert(1.0).unwrap();
        // The unit of error: what a white Lambertian roof under the open sky reflects.
        let roof = {
            let f = LocalFrame::new(DVec3::Y).unwrap();
            let lam = table.cosines(&white, &shared_local(&f), DVec3::Z);
            let g = basis(DVec3::Y, n, 0.0);
            (0..3)
                .map(|c| shared(f.z)[c] * crate::basis::dot(&lam[c][0], &g))
                .sum::<f64>()
        };
        let (mut e_nodes, mut e_direct, mut e_interp) = (0.0f64, 0.0f64, 0.0f64);
        for normal in NORMALS {
            let frame = LocalFrame::new(normal).unwrap();
            let local = shared_local(&frame);
            let ns = shared(frame.z);
            for vw in views {
                let mut v = frame.to_local(vw.normalize());
                if v.z < 0.05 {
                    v.z = -v.z + 0.05;
                    v = v.normalize();
                }
                let (direct, _) =
                    compute_cosines(&grid, &sky, &sampling, &term, &frame, v, n, q).unwrap();
                let mirror = mirrored_direct(&grid, brdf, &local, v, n);
                let nodes = table.cosines(brdf, &local, v);
                for obstruction in [0.0, 0.6] {
                    let g = basis(normal, n, obstruction);
                    let value = |w: &[[Vec<f64>; 3]; 3]| -> f64 {
                        (0..3)
                            .map(|c| ns[c] * crate::basis::dot(&w[c][0], &g))
                            .sum()
                    };
                    let t = truth(&sky, brdf, &frame, v, obstruction, 768);
                    let scale = roof;
                    e_nodes = e_nodes.max((value(&nodes) - t).abs() / scale);
                    e_direct = e_direct.max((value(&direct) - t).abs() / scale);
                    e_interp = e_interp.max((value(&nodes) - value(&mirror)).abs() / scale);
                }
            }
        }
        (100.0 * e_nodes, 100.0 * e_direct, 100.0 * e_interp)
    }

    /// The truth converges: the dense quadrature at 768 and 1536 agree.
    #[test]
    fn dense_quadrature_is_converged() {
        let sky = clear_sky(30.0, 200.0);
        let brdf = Brdf::Gltf(GltfPbr::new(1.0, 1.0, 1.0).unwrap());
        for normal in [NORMALS[1], NORMALS[7]] {
            let frame = LocalFrame::new(normal).unwrap();
            let v = DVec3::new(0.3, 0.2, 0.9).normalize();
            let (a, b) = (
                truth(&sky, &brdf, &frame, v, 0.6, 768),
                truth(&sky, &brdf, &frame, v, 0.6, 1536),
            );
            assert!((a - b).abs() <= 1e-3 * b.abs(), "{a} vs {b}");
        }
    }

    /// Node weights of broad lobes (glTF roughness 0.75 and 1, metal and dielectric, base
    /// colour 0 and 1: the terms of a glTF material) are as close to the dense quadrature as
    /// the direct rule's, at N = 10 and 16 and two suns: within 0.15% of a white roof's
    /// luminance more (measured at most 0.10% more; both at most 0.26%), and the interpolation
    /// itself (against the direct rule with the same continuation) within 0.1% (measured at
    /// most 0.071%).
    #[test]
    fn node_weights_match_the_dense_quadrature_as_the_direct_rule_does() {
        for (n, sun, roughness, metallic, base) in [
            (10, (30.0, 200.0), 1.0, 1.0, 1.0),
            (10, (30.0, 200.0), 1.0, 0.0, 1.0),
            (10, (30.0, 200.0), 0.75, 1.0, 0.0),
            (16, (60.0, 120.0), 1.0, 1.0, 0.0),
            (16, (60.0, 120.0), 0.75, 1.0, 1.0),
            (16, (60.0, 120.0), 0.75, 0.0, 1.0),
        ] {
            let brdf = Brdf::Gltf(GltfPbr::new(base, metallic, roughness).unwrap());
            let (nodes, direct, interp) = errors(&brdf, sun, n);
            let case = format!("N {n} r {roughness} m {metallic} b {base}");
            println!("{case}: nodes {nodes:.3}% direct {direct:.3}% interpolation {interp:.3}%");
            assert!(
                nodes <= direct + 0.15,
                "{case}: nodes {nodes:.3}% direct {direct:.3}%"
            );
            assert!(interp <= 0.1, "{case}: interpolation {interp:.3}%");
        }
    }

    /// A batch gives each item what it gives alone, and a constant BRDF gives the Lambertian
    /// weights exactly (the interpolation of a constant is exact).
    #[test]
    fn batches_and_constants_are_exact() {
        let sky = clear_sky(40.0, 150.0);
        let sampling = crate::pipeline::light::default_sampling();
        let n = 8;
        let grid = ColourGrid::new(&sky, &sampling, 64, false);
        let table = NodeTable::new(&grid, n, 9).unwrap();
        let brdf = Brdf::Gltf(GltfPbr::new(0.5, 0.3, 0.9).unwrap());
        let items: Vec<(LocalFrame, DVec3)> = NORMALS
            .iter()
            .map(|&nm| {
                let f = LocalFrame::new(nm).unwrap();
                (shared_local(&f), DVec3::new(0.2, 0.3, 0.9).normalize())
            })
            .collect();
        let acc = table.batch(&brdf, &items);
        let nn = coefficients(n);
        for (b, (local, v)) in items.iter().enumerate() {
            let one = table.cosines(&brdf, local, *v);
            for c in 0..3 {
                for i in 0..nn {
                    assert_eq!(acc[(b * 3 + c) * nn + i] as f64, one[c][0][i]);
                }
            }
        }
        let lam = Brdf::lambert(0.7).unwrap();
        let frame = LocalFrame::new(NORMALS[2]).unwrap();
        let w = table.cosines(&lam, &shared_local(&frame), DVec3::Z);
        let exact = crate::weights::lambert_luminance(&sky, n).unwrap();
        let scale = exact[2].iter().map(|x| x.abs()).fold(0.0, f64::max);
        for c in 0..3 {
            for i in 0..nn {
                let e = 0.7 * exact[c][i];
                assert!((w[c][0][i] - e).abs() <= 1e-5 * scale, "c {c} i {i}");
            }
        }
        assert!(NodeTable::new(&grid, n, 1).is_err());
        assert!(NodeTable::new(&grid, 0, 8).is_err());
        assert_eq!(nodes_for(1.0), Some(12));
        assert_eq!(nodes_for(0.09), None);
    }
}

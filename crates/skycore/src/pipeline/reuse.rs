//! Pixel reuse: exact bases on a coarse lattice of the image, bilinear interpolation inside the
//! tiles where the exact values at their midpoints agree with it (docs/visibility.md, "Pixel
//! reuse").
//!
//! Neighbouring pixels of one flat surface see nearly the same sky: their basis vectors differ
//! smoothly with the position, except where an occluder's edge sweeps across them. A tile of
//! pixels between four exact corners is *homogeneous* when every pixel of it (its edges
//! included) is the centre surface of a pixel that is not an edge pixel, with the corners'
//! normal and on their plane. Such a tile is tested with five more exact vectors, at the
//! midpoints of its sides and at its centre; where each agrees with the bilinear prediction
//! from the corners to within `tolerance` (relative, in the norm of the visibility function
//! below), the tile's other pixels are interpolated. Otherwise, and for every tile that is not
//! homogeneous, the five points are the corners of its four quarters, tested in turn. What no
//! accepted tile covers is computed exactly: every edge pixel's parts, curved and small surfaces.
//!
//! The norm: `g_lm` are the sine-cosine coefficients of the visibility `H(a, d)`, so by Parseval
//! `Σ w_m g_lm^2` with `w_0 = 1/2`, `w_m = 1` is proportional to `∫∫ H_N^2`, the squared L2
//! norm of the degree-N visibility. A midpoint passes when
//! `|g - g_pred| <= tolerance max(|g|, FLOOR |g_open|)`, `g_open` the open sky of a roof:
//! dim pixels are judged against 5% of the open sky, as the floored error metric judges them.
//!
//! What it cannot see: a feature that changes a tile's basis only between its nine tested
//! points (a thin occluder whose "sky shadow" falls wholly inside a tile quarter). Its error is
//! bounded by how much sky that feature hides, and the measured effect on the demo and Sponza
//! is in docs/visibility.md.

use glam::Vec3;
use rayon::prelude::*;

use super::gbuffer::{GBuffer, SKY};
use crate::basis::coefficients;
use crate::{Error, Result};

/// Largest tile side accepted.
pub const MAX_TILE: usize = 64;

/// Dim vectors are judged against this fraction of the open sky's norm.
const FLOOR: f64 = 0.05;

/// Normals closer than this (`|n - n0|`, about the angle in radians: 0.06 degrees) count as
/// the same: the tangent cut moves by less than the tests resolve.
const SAME_NORMAL: f32 = 1e-3;

/// A pixel lies on the first corner's plane when its distance to it is below this fraction of
/// the corner's distance to the eye (the anti-aliasing's test of one surface).
const COPLANAR: f32 = 1e-3;

/// How neighbouring pixels share exact bases.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reuse {
    /// Largest tile side (a power of two, at most [`MAX_TILE`]); 1: every pixel exact.
    pub tile: usize,
    /// Relative error a tested midpoint may have against the bilinear prediction.
    pub tolerance: f64,
}

impl Reuse {
    /// Every pixel exact.
    pub const OFF: Reuse = Reuse {
        tile: 1,
        tolerance: 0.0,
    };

    /// Whether any pixel may be interpolated.
    pub fn is_on(&self) -> bool {
        self.tile > 1
    }

    /// Checks the tile side and the tolerance.
    pub fn check(&self) -> Result<()> {
        if !(self.tile.is_power_of_two() && self.tile <= MAX_TILE) {
            return Err(Error::Setting(format!(
                "pixel reuse tile {} is invalid: a power of two from 1 to {MAX_TILE}",
                self.tile
            )));
        }
        if self.is_on()
            && !(self.tolerance.is_finite() && self.tolerance > 0.0 && self.tolerance < 1.0)
        {
            return Err(Error::Setting(format!(
                "pixel reuse tolerance {} is invalid: it must be in (0, 1)",
                self.tolerance
            )));
        }
        Ok(())
    }
}

/// The Parseval norm of a basis vector of degree `n` (module docs).
pub fn norm(g: &[f32], n: usize) -> f64 {
    g.iter()
        .enumerate()
        .map(|(i, &x)| {
            let w = if i % (n + 1) == 0 { 0.5 } else { 1.0 };
            w * (x as f64) * (x as f64)
        })
        .sum::<f64>()
        .sqrt()
}

/// The norm of the open sky of a roof: `g_l0 = 2 pi / l` for odd `l`.
fn open_norm(n: usize) -> f64 {
    (1..=n)
        .step_by(2)
        .map(|l| 0.5 * (2.0 * std::f64::consts::PI / l as f64).powi(2))
        .sum::<f64>()
        .sqrt()
}

/// A tile: pixel columns `x0..=x1`, rows `y0..=y1`.
#[derive(Clone, Copy, Debug)]
struct Tile {
    x0: usize,
    y0: usize,
    x1: usize,
    y1: usize,
}

impl Tile {
    fn mid(&self) -> (usize, usize) {
        ((self.x0 + self.x1) / 2, (self.y0 + self.y1) / 2)
    }

    /// The five test points: side midpoints and centre.
    fn tests(&self) -> [(usize, usize); 5] {
        let (xm, ym) = self.mid();
        [
            (xm, self.y0),
            (xm, self.y1),
            (self.x0, ym),
            (self.x1, ym),
            (xm, ym),
        ]
    }

    /// Whether it has pixels besides its corners.
    fn has_inside(&self) -> bool {
        self.x1 - self.x0 >= 2 || self.y1 - self.y0 >= 2
    }

    fn quarters(&self) -> impl Iterator<Item = Tile> + use<> {
        let (xm, ym) = self.mid();
        let t = *self;
        let xs: Vec<(usize, usize)> = if xm > t.x0 {
            vec![(t.x0, xm), (xm, t.x1)]
        } else {
            vec![(t.x0, t.x1)]
        };
        let ys: Vec<(usize, usize)> = if ym > t.y0 {
            vec![(t.y0, ym), (ym, t.y1)]
        } else {
            vec![(t.y0, t.y1)]
        };
        ys.into_iter().flat_map(move |(y0, y1)| {
            xs.clone()
                .into_iter()
                .map(move |(x0, x1)| Tile { x0, y0, x1, y1 })
        })
    }
}

/// The exact computation [`run`] calls: surface `s`'s vector into its slot. Called in
/// parallel.
pub type Exact<'a> = dyn Fn(usize, &mut [f32]) -> Result<()> + Sync + 'a;

/// Surfaces a parallel task of [`run`] computes (and reports) together.
const CHUNK: usize = 256;

/// Fills `data` (`surfaces x N (N + 1)`) for every surface of `g`: exact vectors from
/// `exact`, written in place, the rest interpolated where `reuse` allows; `progress(count)`
/// hears of each group of surfaces done, exact or interpolated. `exact` runs level by level;
/// every surface is computed or interpolated once, except that an exact computation may
/// replace an interpolated value. Returns the number of surfaces left interpolated.
pub fn run(
    g: &GBuffer,
    n: usize,
    reuse: Reuse,
    data: &mut [f32],
    exact: &Exact<'_>,
    progress: &(dyn Fn(usize) + Sync),
) -> Result<usize> {
    let k = coefficients(n);
    let total = g.surfaces.len();
    // 0 pending, 1 exact, 2 interpolated.
    let mut state = vec![0u8; total];
    let mut want = vec![false; total];
    let mut recomputed = 0;
    // The listed surfaces not yet exact, computed in place.
    let mut batch = |list: &mut Vec<u32>, state: &mut [u8], data: &mut [f32]| -> Result<()> {
        for &s in list.iter() {
            want[s as usize] = state[s as usize] != 1;
        }
        let wanted: &[bool] = &want;
        data.par_chunks_mut(CHUNK * k)
            .enumerate()
            .try_for_each(|(c, out)| -> Result<()> {
                let mut count = 0;
                for (j, o) in out.chunks_mut(k).enumerate() {
                    let s = c * CHUNK + j;
                    if wanted[s] {
                        exact(s, o)?;
                        count += 1;
                    }
                }
                if count > 0 {
                    progress(count);
                }
                Ok(())
            })?;
        for &s in list.iter() {
            let s = s as usize;
            if std::mem::take(&mut want[s]) {
                recomputed += (state[s] == 2) as usize;
                state[s] = 1;
            }
        }
        list.clear();
        Ok(())
    };
    let mut interpolated = 0;
    if reuse.is_on() && g.width >= 2 && g.height >= 2 {
        let (w, h) = (g.width, g.height);
        let mut edge = vec![false; w * h];
        for e in &g.edges {
            edge[e.pixel as usize] = true;
        }
        // The centre surface of a pixel that may take part in a tile.
        let eligible = |x: usize, y: usize| -> Option<u32> {
            let p = y * w + x;
            let s = g.index[p];
            (s != SKY && !edge[p]).then_some(s)
        };
        let open = open_norm(n);
        let t = reuse.tile;
        let cuts = |len: usize| -> Vec<usize> {
            let mut c: Vec<usize> = (0..len).step_by(t).collect();
            if *c.last().unwrap() != len - 1 {
                c.push(len - 1);
            }
            c
        };
        let (cx, cy) = (cuts(w), cuts(h));
        let mut tiles: Vec<Tile> = Vec::new();
        for wy in cy.windows(2) {
            for wx in cx.windows(2) {
                tiles.push(Tile {
                    x0: wx[0],
                    y0: wy[0],
                    x1: wx[1],
                    y1: wy[1],
                });
            }
        }
        let mut list: Vec<u32> = Vec::new();
        for &y in &cy {
            for &x in &cx {
                list.extend(eligible(x, y));
            }
        }
        batch(&mut list, &mut state, data)?;
        while !tiles.is_empty() {
            tiles.retain(|t| t.has_inside());
            // The five test points of every tile: the next corners if it splits.
            for t in &tiles {
                for (x, y) in t.tests() {
                    list.extend(eligible(x, y));
                }
            }
            batch(&mut list, &mut state, data)?;
            let mut next = Vec::new();
            for t in &tiles {
                if homogeneous(g, &eligible, t) && passes(g, data, n, k, t, open, reuse.tolerance) {
                    let c = fill(g, data, &mut state, k, t);
                    progress(c);
                    interpolated += c;
                } else {
                    next.extend(t.quarters().filter(|q| q.has_inside()));
                }
            }
            tiles = next;
        }
    }
    let mut list: Vec<u32> = (0..total as u32)
        .filter(|&s| state[s as usize] == 0)
        .collect();
    batch(&mut list, &mut state, data)?;
    Ok(interpolated - recomputed)
}

/// Whether every pixel of the tile is eligible, with the first corner's normal, on its plane.
fn homogeneous(g: &GBuffer, eligible: &dyn Fn(usize, usize) -> Option<u32>, t: &Tile) -> bool {
    let Some(s0) = eligible(t.x0, t.y0) else {
        return false;
    };
    let (p0, n0): (Vec3, Vec3) = {
        let s = &g.surfaces[s0 as usize];
        (s.pos, s.normal)
    };
    let far = COPLANAR * (p0 - g.camera.eye.as_vec3()).length();
    for y in t.y0..=t.y1 {
        for x in t.x0..=t.x1 {
            let Some(s) = eligible(x, y) else {
                return false;
            };
            let s = &g.surfaces[s as usize];
            if (s.normal - n0).length() > SAME_NORMAL || n0.dot(s.pos - p0).abs() > far {
                return false;
            }
        }
    }
    true
}

/// The bilinear weights of pixel `(x, y)` in the tile, corners in the order
/// `(x0, y0), (x1, y0), (x0, y1), (x1, y1)`.
fn weights(t: &Tile, x: usize, y: usize) -> [f64; 4] {
    let fx = if t.x1 > t.x0 {
        (x - t.x0) as f64 / (t.x1 - t.x0) as f64
    } else {
        0.0
    };
    let fy = if t.y1 > t.y0 {
        (y - t.y0) as f64 / (t.y1 - t.y0) as f64
    } else {
        0.0
    };
    [
        (1.0 - fx) * (1.0 - fy),
        fx * (1.0 - fy),
        (1.0 - fx) * fy,
        fx * fy,
    ]
}

/// The corners' surfaces (all eligible in a homogeneous tile).
fn corners(g: &GBuffer, t: &Tile) -> [usize; 4] {
    let w = g.width;
    [(t.x0, t.y0), (t.x1, t.y0), (t.x0, t.y1), (t.x1, t.y1)]
        .map(|(x, y)| g.index[y * w + x] as usize)
}

/// The bilinear prediction at `(x, y)` into `out`.
fn predict(data: &[f32], k: usize, c: &[usize; 4], wt: &[f64; 4], out: &mut [f64]) {
    out.fill(0.0);
    for (ci, wi) in c.iter().zip(wt) {
        if *wi == 0.0 {
            continue;
        }
        for (o, v) in out.iter_mut().zip(&data[ci * k..(ci + 1) * k]) {
            *o += wi * *v as f64;
        }
    }
}

/// Whether each of the tile's five exact test points agrees with the prediction.
fn passes(g: &GBuffer, data: &[f32], n: usize, k: usize, t: &Tile, open: f64, tol: f64) -> bool {
    let c = corners(g, t);
    let mut pred = vec![0f64; k];
    for (x, y) in t.tests() {
        let s = g.index[y * g.width + x] as usize;
        predict(data, k, &c, &weights(t, x, y), &mut pred);
        let exact = &data[s * k..(s + 1) * k];
        let diff: Vec<f32> = exact
            .iter()
            .zip(&pred)
            .map(|(e, p)| (*e as f64 - p) as f32)
            .collect();
        let scale = norm(exact, n).max(FLOOR * open);
        if norm(&diff, n) > tol * scale {
            return false;
        }
    }
    true
}

/// Interpolates every pixel of the tile not yet exact; returns how many were new.
fn fill(g: &GBuffer, data: &mut [f32], state: &mut [u8], k: usize, t: &Tile) -> usize {
    let c = corners(g, t);
    let mut pred = vec![0f64; k];
    let mut count = 0;
    for y in t.y0..=t.y1 {
        for x in t.x0..=t.x1 {
            let s = g.index[y * g.width + x] as usize;
            if state[s] != 0 {
                continue;
            }
            predict(data, k, &c, &weights(t, x, y), &mut pred);
            for (d, p) in data[s * k..(s + 1) * k].iter_mut().zip(&pred) {
                *d = *p as f32;
            }
            state[s] = 2;
            count += 1;
        }
    }
    count
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::precompute::{Accuracy, PrecomputeParams, precompute};
    use crate::scene::{Camera, Material, Scene, Tracer};
    use crate::test_util::{Aabb, box_triangles};
    use glam::DVec3;

    /// A ground with a block and a thin pole on it, seen from above at an angle.
    fn view(w: usize, h: usize) -> (Scene, Tracer, GBuffer) {
        let g = 30.0;
        let mut tris = vec![
            [
                Vec3::new(-g, 0.0, -g),
                Vec3::new(g, 0.0, g),
                Vec3::new(g, 0.0, -g),
            ],
            [
                Vec3::new(-g, 0.0, -g),
                Vec3::new(-g, 0.0, g),
                Vec3::new(g, 0.0, g),
            ],
        ];
        for (lo, hi) in [
            (DVec3::new(-1.0, 0.0, -1.0), DVec3::new(1.0, 3.0, 1.0)),
            (DVec3::new(3.0, 0.0, 2.0), DVec3::new(3.08, 4.0, 2.08)),
        ] {
            tris.extend(box_triangles(&Aabb::new(lo, hi)));
        }
        let scene = Scene::from_triangles(tris, Material::gltf_default());
        let tracer = Tracer::new(&scene).unwrap();
        let eye = DVec3::new(9.0, 7.0, 11.0);
        let cam = Camera::new(eye, DVec3::new(1.0, 0.5, 1.0) - eye, DVec3::Y, 0.9).unwrap();
        let gb = GBuffer::trace(&scene, &tracer, cam, w, h).unwrap();
        (scene, tracer, gb)
    }

    #[test]
    fn interpolated_bases_stay_near_the_exact_ones() {
        let (scene, tracer, g) = view(192, 144);
        let n = 8;
        let mut p = PrecomputeParams::new(n, Accuracy::Draft.bands());
        p.visibility = Accuracy::Draft.visibility();
        let exact = precompute(&tracer, &g, scene.ray_offset(), p, &|_, _| {}).unwrap();
        let tol = 3e-3;
        p.reuse = Reuse {
            tile: 8,
            tolerance: tol,
        };
        let reused = precompute(&tracer, &g, scene.ray_offset(), p, &|_, _| {}).unwrap();
        let total = g.surfaces.len();
        assert_eq!(exact.interpolated, 0);
        // Smooth ground fills most tiles (measured: 35% of the surfaces).
        assert!(
            reused.interpolated > total / 4,
            "only {} of {total} surfaces interpolated",
            reused.interpolated
        );
        // Every vector against the exact one, in the norm the tests use.
        let floor = FLOOR * open_norm(n);
        let (mut worst, mut sum) = (0f64, 0f64);
        for i in 0..total {
            let (a, b) = (reused.vector(i), exact.vector(i));
            let d: Vec<f32> = a.iter().zip(b).map(|(x, y)| x - y).collect();
            let e = norm(&d, n) / norm(b, n).max(floor);
            worst = worst.max(e);
            sum += e;
        }
        let mean = sum / total as f64;
        // The tested points are within `tol` by construction; what lies between them is not
        // tested, and must stay within a small multiple of it (measured: 1.5 tol, mean 0.15).
        assert!(
            worst <= 2.0 * tol,
            "worst vector {worst:.2e} against {tol:.0e}"
        );
        assert!(mean <= 0.25 * tol, "mean {mean:.2e} against {tol:.0e}");
        eprintln!(
            "{} of {total} interpolated: worst {worst:.2e}, mean {mean:.2e}",
            reused.interpolated
        );
    }

    #[test]
    fn off_computes_every_surface_and_bad_settings_are_refused() {
        let (scene, tracer, g) = view(24, 18);
        let p = PrecomputeParams::new(4, 8);
        let b = precompute(&tracer, &g, scene.ray_offset(), p, &|_, _| {}).unwrap();
        assert_eq!(b.interpolated, 0);
        for (tile, tolerance) in [(3, 1e-3), (128, 1e-3), (8, 0.0), (8, f64::NAN), (8, 1.5)] {
            let r = Reuse { tile, tolerance };
            let e = r.check().unwrap_err().to_string();
            assert!(e.contains("pixel reuse"), "{e}");
        }
        assert!(Reuse::OFF.check().is_ok());
    }
}

//! The G-buffer: one primary ray per pixel gives the visible surface point, its normal
//! (geometric, turned towards the eye: surfaces are two-sided), its material and its base
//! colour (texture filtered over the pixel's footprint). Pixels whose ray escapes see the sky.

use glam::{DVec3, Vec3};
use rayon::prelude::*;

use crate::scene::{Camera, Scene, Tracer};
use crate::{Error, Result};

/// Largest image side accepted.
pub const MAX_SIDE: usize = 16384;

/// Marks a sky pixel in [`GBuffer::index`].
pub const SKY: u32 = u32::MAX;

/// Marks an edge pixel in [`GBuffer::pixel_map`] (with the offset of its mix below it).
pub const EDGE: u32 = 1 << 31;

/// A visible surface point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Surface {
    pub pos: Vec3,
    /// Unit geometric normal on the side of the eye.
    pub normal: Vec3,
    /// Scene material index.
    pub material: u32,
    /// Linear base colour (factor x texture).
    pub base: [f32; 3],
}

/// Per-pixel surfaces of one camera view.
#[derive(Clone, Debug, PartialEq)]
pub struct GBuffer {
    pub width: usize,
    pub height: usize,
    pub camera: Camera,
    /// Per pixel (row-major, top row first): index into `surfaces` of what the pixel's
    /// centre sees, or [`SKY`]. These surfaces come first in `surfaces`, in pixel order.
    pub index: Vec<u32>,
    /// The centres' surfaces, then the further surfaces of edge pixels.
    pub surfaces: Vec<Surface>,
    /// Sub-samples per pixel side on edges (1: none; [`GBuffer::trace_antialiased`]).
    pub antialias: usize,
    /// Pixels on edges, in pixel order: what their sub-samples see. A pixel shows the
    /// coverage-weighted mean of its parts ([`GBuffer::resolve_rgb`]).
    pub edges: Vec<Edge>,
}

/// Most surfaces an edge pixel keeps (besides the sky): sub-samples on further ones count
/// towards its largest part.
pub const MAX_PARTS: usize = 4;

/// Most further surfaces edge pixels add, as a share of the centres' surfaces (the
/// anti-aliasing's budget of basis memory and relight work: the picture issue's 1.3x). Beyond
/// it the parts of least estimated contrast with their pixel's own surface ([`contrast`],
/// times their coverage) count towards that surface instead.
pub const EXTRA_SHARE: f64 = 0.3;

/// Largest sub-sample grid side ([`GBuffer::trace_antialiased`]).
pub const MAX_ANTIALIAS: usize = 8;

/// A pixel on an edge (of geometry, material or sky) and what its `antialias^2` sub-samples
/// see: up to [`MAX_PARTS`] surfaces, each standing for the sub-samples on the same plane
/// and material, and the sky.
#[derive(Clone, Debug, PartialEq)]
pub struct Edge {
    pub pixel: u32,
    /// Index into [`GBuffer::surfaces`] and the fraction of the sub-samples it covers.
    pub parts: Vec<(u32, f32)>,
    /// Fraction of the sub-samples that leave the model.
    pub sky: f32,
    /// Their mean direction (unit; any unit vector when `sky` is 0).
    pub sky_dir: Vec3,
}

/// Checks an image size.
pub fn check_size(width: usize, height: usize) -> Result<()> {
    if width == 0 || height == 0 || width > MAX_SIDE || height > MAX_SIDE {
        return Err(Error::Setting(format!(
            "image size {width}x{height} is invalid: each side must be between 1 and {MAX_SIDE}"
        )));
    }
    Ok(())
}

impl GBuffer {
    /// Traces one primary ray per pixel ([`GBuffer::trace_antialiased`] with 1).
    pub fn trace(
        scene: &Scene,
        tracer: &Tracer,
        camera: Camera,
        width: usize,
        height: usize,
    ) -> Result<Self> {
        Self::trace_antialiased(scene, tracer, camera, width, height, 1)
    }

    /// Traces the primary rays: one through each pixel's centre, and on pixels whose
    /// neighbours see another surface (another plane or material, or the sky) a grid of
    /// `antialias` x `antialias` sub-samples, grouped by plane and material into an [`Edge`]
    /// ([`MAX_PARTS`] surfaces at most, and over the image further surfaces within the budget
    /// [`EXTRA_SHARE`]) so that the pixel shows the mean of its sub-samples.
    /// Sub-samples of one surface share one point, so the basis grows only by the further
    /// surfaces of edge pixels. Fails on a bad size or grid, and on a camera inside geometry
    /// (under 5% of the pixels see the sky and more than 90% of the hits are back faces).
    pub fn trace_antialiased(
        scene: &Scene,
        tracer: &Tracer,
        camera: Camera,
        width: usize,
        height: usize,
        antialias: usize,
    ) -> Result<Self> {
        check_size(width, height)?;
        check_antialias(antialias)?;
        let rows: Vec<Vec<(Option<Surface>, bool)>> = (0..height)
            .into_par_iter()
            .map(|y| {
                (0..width)
                    .map(|x| {
                        let (fx, fy) = (x as f64 + 0.5, y as f64 + 0.5);
                        sample(scene, tracer, &camera, (fx, fy, 1.0), width, height)
                            .map_or((None, false), |(s, back)| (Some(s), back))
                    })
                    .collect()
            })
            .collect();
        let mut index = Vec::with_capacity(width * height);
        let mut surfaces = Vec::new();
        let mut back = 0usize;
        for (s, b) in rows.into_iter().flatten() {
            match s {
                Some(s) => {
                    index.push(surfaces.len() as u32);
                    surfaces.push(s);
                    back += b as usize;
                }
                None => index.push(SKY),
            }
        }
        let sky = width * height - surfaces.len();
        // (Rays slip through the shared edges of a closed mesh now and then, so "no sky" is
        // "under 5% sky".)
        if sky * 20 < width * height && back * 10 > surfaces.len() * 9 {
            return Err(Error::Scene {
                path: scene.source.clone(),
                reason: format!(
                    "the camera at {} seems to be inside geometry: {} pixels see the sky and {:.0}% of the primary rays hit back faces",
                    camera.eye,
                    sky,
                    100.0 * back as f64 / surfaces.len() as f64
                ),
            });
        }
        let mut g = Self {
            width,
            height,
            camera,
            index,
            surfaces,
            antialias,
            edges: Vec::new(),
        };
        if antialias > 1 {
            g.add_edges(scene, tracer);
        }
        Ok(g)
    }

    /// Finds the edge pixels and traces their sub-samples.
    fn add_edges(&mut self, scene: &Scene, tracer: &Tracer) {
        let (w, h, k) = (self.width, self.height, self.antialias);
        let eye = self.camera.eye.as_vec3();
        let at = |i: usize| match self.index[i] {
            SKY => None,
            s => Some(&self.surfaces[s as usize]),
        };
        let on_edge: Vec<usize> = (0..w * h)
            .into_par_iter()
            .filter(|&i| {
                let me = at(i);
                self.around(i).any(|j| match (me, at(j)) {
                    (None, None) => false,
                    (Some(a), Some(b)) => !same_surface(a, b, eye),
                    _ => true,
                })
            })
            .collect();
        let camera = self.camera;
        let n = (k * k) as f32;
        let found: Vec<Found> = on_edge
            .par_iter()
            .map(|&i| {
                let mut parts: Vec<Part> = Vec::new();
                let (mut sky, mut sky_dir) = (0usize, Vec3::ZERO);
                let step = 1.0 / k as f64;
                for (fx, fy) in self.sub_pixels(i) {
                    match sample(scene, tracer, &camera, (fx, fy, step), w, h) {
                        None => {
                            sky += 1;
                            sky_dir += camera.ray_at(fx, fy, w, h).as_vec3();
                        }
                        Some((s, _)) => {
                            match parts.iter_mut().find(|p| same_surface(&p.first, &s, eye)) {
                                Some(p) => p.add(&s),
                                None => parts.push(Part::new(s)),
                            }
                        }
                    }
                }
                // The largest parts, the rest counted towards the largest.
                parts.sort_by_key(|p| std::cmp::Reverse(p.count));
                let extra: usize = parts.iter().skip(MAX_PARTS).map(|p| p.count).sum();
                parts.truncate(MAX_PARTS);
                if let Some(p) = parts.first_mut() {
                    p.count += extra;
                }
                (
                    i as u32,
                    parts.iter().map(|p| (p.surface(), p.count)).collect(),
                    sky as f32 / n,
                    sky_dir.try_normalize().unwrap_or(Vec3::Y),
                )
            })
            .collect();
        // Which parts get a surface of their own: within the budget, those of most
        // estimated contrast with the pixel's own surface (the centre's, or where the centre
        // sees the sky the largest part, which is always kept); the others count towards it.
        let centres = self.surfaces.len();
        let own_of = |pixel: u32| match self.index[pixel as usize] {
            SKY => None,
            s => Some(self.surfaces[s as usize]),
        };
        let mut mandatory = 0usize;
        let mut candidates: Vec<(f32, usize, usize)> = Vec::new();
        for (e, (pixel, parts, _, _)) in found.iter().enumerate() {
            let own = own_of(*pixel);
            let Some(reference) = own.or_else(|| parts.first().map(|p| p.0)) else {
                continue;
            };
            for (k, &(s, count)) in parts.iter().enumerate() {
                if own.is_some_and(|o| same_surface(&o, &s, eye)) {
                    continue;
                }
                if own.is_none() && k == 0 {
                    mandatory += 1;
                    continue;
                }
                let cover = count as f32 / n;
                candidates.push((cover * contrast(&reference, &s, eye), e, k));
            }
        }
        let budget = ((EXTRA_SHARE * centres as f64) as usize).saturating_sub(mandatory);
        let mut kept: Vec<Vec<bool>> = found.iter().map(|f| vec![true; f.1.len()]).collect();
        if candidates.len() > budget {
            candidates.sort_by(|a, b| b.0.total_cmp(&a.0));
            for &(_, e, k) in &candidates[budget..] {
                kept[e][k] = false;
            }
        }
        for ((pixel, parts, sky, sky_dir), kept) in found.into_iter().zip(kept) {
            let own = self.index[pixel as usize];
            let mut out: Vec<(u32, f32)> = Vec::with_capacity(parts.len());
            let mut merged = 0.0f32;
            for ((s, count), keep) in parts.into_iter().zip(kept) {
                let cover = count as f32 / n;
                let mine = own != SKY && same_surface(&self.surfaces[own as usize], &s, eye);
                if !mine && !keep {
                    merged += cover;
                    continue;
                }
                let id = if mine {
                    own
                } else {
                    self.surfaces.push(s);
                    (self.surfaces.len() - 1) as u32
                };
                out.push((id, cover));
            }
            if merged > 0.0 {
                // Towards the pixel's own surface (kept whenever a part was merged).
                let reference = if own == SKY { out[0].0 } else { own };
                match out.iter_mut().find(|(id, _)| *id == reference) {
                    Some(o) => o.1 += merged,
                    None => out.insert(0, (reference, merged)),
                }
            }
            // A pixel whose sub-samples all see its own surface needs no mix.
            if sky == 0.0 && out.len() == 1 && out[0].0 == own {
                continue;
            }
            self.edges.push(Edge {
                pixel,
                parts: out,
                sky,
                sky_dir,
            });
        }
    }

    /// The pixels of the 3 x 3 block around pixel `i` (itself included) that lie in the image.
    pub fn around(&self, i: usize) -> impl Iterator<Item = usize> + use<> {
        let (w, h) = (self.width, self.height);
        let (x, y) = (i % w, i / w);
        (y.saturating_sub(1)..(y + 2).min(h))
            .flat_map(move |ny| (x.saturating_sub(1)..(x + 2).min(w)).map(move |nx| ny * w + nx))
    }

    /// The image points (in pixels, [`Camera::ray_at`]) of pixel `i`'s `antialias` x
    /// `antialias` sub-samples: a grid at `(a + 1/2) / antialias` across the pixel, row by row.
    pub fn sub_pixels(&self, i: usize) -> impl Iterator<Item = (f64, f64)> + use<> {
        let k = self.antialias;
        let (x, y) = ((i % self.width) as f64, (i / self.width) as f64);
        let step = 1.0 / k as f64;
        (0..k * k).map(move |j| {
            (
                x + ((j % k) as f64 + 0.5) * step,
                y + ((j / k) as f64 + 0.5) * step,
            )
        })
    }

    /// Per image pixel, what it shows from a value per surface (`per_surface`, indexed like
    /// [`GBuffer::surfaces`]) and `backdrop(direction)` where rays leave the model: the
    /// centre's surface, or on edges the coverage-weighted mean of the parts and the sky.
    pub fn resolve_rgb(
        &self,
        per_surface: &[[f32; 3]],
        backdrop: impl Fn(DVec3) -> [f32; 3] + Sync,
    ) -> Vec<[f32; 3]> {
        let mut out: Vec<[f32; 3]> = (0..self.index.len())
            .into_par_iter()
            .map(|i| match self.index[i] {
                SKY => backdrop(self.ray(i)),
                s => per_surface[s as usize],
            })
            .collect();
        let mixed: Vec<[f32; 3]> = self
            .edges
            .par_iter()
            .map(|e| self.mix(e, per_surface, &backdrop))
            .collect();
        for (e, v) in self.edges.iter().zip(mixed) {
            out[e.pixel as usize] = v;
        }
        out
    }

    /// An edge pixel's coverage-weighted mean of its parts' values and the backdrop.
    fn mix(
        &self,
        e: &Edge,
        per_surface: &[[f32; 3]],
        backdrop: impl Fn(DVec3) -> [f32; 3],
    ) -> [f32; 3] {
        let mut v = [0f32; 3];
        if e.sky > 0.0 {
            let b = backdrop(e.sky_dir.as_dvec3());
            for c in 0..3 {
                v[c] += e.sky * b[c];
            }
        }
        for &(s, w) in &e.parts {
            let p = per_surface[s as usize];
            for c in 0..3 {
                v[c] += w * p[c];
            }
        }
        v
    }

    /// The pixel map a GPU evaluates [`GBuffer::resolve_rgb`] with: per pixel its surface,
    /// [`SKY`], or [`EDGE`] | `o` for an edge pixel whose mix starts at word `o` of the same
    /// array, after the pixels: `parts | own << 16` (`own` 1 when the centre sees a surface),
    /// then per part its surface and its coverage's f32 bits. The sky's share is not in the
    /// map: the direct light carries it.
    pub fn pixel_map(&self) -> Vec<u32> {
        let mut map = self.index.clone();
        for e in &self.edges {
            let o = map.len() as u32;
            map[e.pixel as usize] = EDGE | o;
            let own = (self.index[e.pixel as usize] != SKY) as u32;
            map.push(e.parts.len() as u32 | own << 16);
            for &(s, w) in &e.parts {
                map.push(s);
                map.push(w.to_bits());
            }
        }
        map
    }

    /// The number of surfaces the pixels' centres see (the first ones of `surfaces`).
    pub fn centre_surfaces(&self) -> usize {
        self.index.iter().filter(|&&i| i != SKY).count()
    }

    /// Unit direction from a surface point towards the eye.
    pub fn view(&self, s: &Surface) -> DVec3 {
        (self.camera.eye - s.pos.as_dvec3()).normalize_or(s.normal.as_dvec3())
    }

    /// Snaps every normal to the nearest node of a grid of spacing `tolerance` (radians) on
    /// the sphere, [`snap_normal`]: the basis and the weights then share a few hundred
    /// normals instead of one per facet of a curved, decimated mesh, at the price of normals
    /// off by up to half the spacing. `tolerance = 0` leaves them as they are.
    pub fn snap_normals(&mut self, tolerance: f64) -> Result<()> {
        if !(0.0..=0.2).contains(&tolerance) {
            return Err(Error::Setting(format!(
                "normal tolerance {} degrees is invalid: between 0 and 11.4",
                tolerance.to_degrees()
            )));
        }
        if tolerance > 0.0 {
            let eye = self.camera.eye.as_vec3();
            for s in &mut self.surfaces {
                let n = snap_normal(s.normal.as_dvec3(), tolerance).as_vec3();
                // Keep the snapped normal on the eye's side.
                s.normal = if n.dot(eye - s.pos) < 0.0 && s.normal.dot(eye - s.pos) >= 0.0 {
                    s.normal
                } else {
                    n
                };
            }
        }
        Ok(())
    }

    /// Direction of pixel `i`'s primary ray.
    pub fn ray(&self, i: usize) -> DVec3 {
        self.camera
            .ray(i % self.width, i / self.width, self.width, self.height)
    }
}

/// Checks a sub-sample grid side.
pub fn check_antialias(k: usize) -> Result<usize> {
    if !(1..=MAX_ANTIALIAS).contains(&k) {
        return Err(Error::Setting(format!(
            "anti-aliasing {k} is invalid: between 1 (none) and {MAX_ANTIALIAS} sub-samples a pixel side"
        )));
    }
    Ok(k)
}

/// Whether two visible points lie on one surface: the same material and normal, and each on
/// the other's plane to within 1e-3 of its distance from the eye.
fn same_surface(a: &Surface, b: &Surface, eye: Vec3) -> bool {
    a.material == b.material
        && a.normal.dot(b.normal) > 0.9995
        && a.normal.dot(b.pos - a.pos).abs() <= 1e-3 * (a.pos - eye).length()
}

/// How differently two surfaces of one pixel are likely lit and coloured, before any light is
/// known: the angle between their normals (`1 - cos`), their materials, their base colours'
/// luminance (relative) and their distances from the eye (relative: a silhouette against
/// something far behind), each up to 1.
pub fn contrast(a: &Surface, b: &Surface, eye: Vec3) -> f32 {
    let lum = |c: [f32; 3]| 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2];
    let (la, lb) = (lum(a.base), lum(b.base));
    let (da, db) = ((a.pos - eye).length(), (b.pos - eye).length());
    (1.0 - a.normal.dot(b.normal)).clamp(0.0, 1.0)
        + (a.material != b.material) as u8 as f32
        + ((la - lb).abs() / la.max(lb).max(0.05)).min(1.0)
        + ((da - db).abs() / da.min(db).max(1e-6)).min(1.0)
}

/// An edge pixel as its sub-samples found it: the pixel, its parts (each as one surface, with
/// its sub-samples, largest first), its sky share and the sky's mean direction.
type Found = (u32, Vec<(Surface, usize)>, f32, Vec3);

/// The sub-samples of an edge pixel that see one surface.
struct Part {
    first: Surface,
    count: usize,
    pos: Vec3,
    base: [f32; 3],
    points: Vec<Vec3>,
}

impl Part {
    fn new(s: Surface) -> Self {
        Self {
            first: s,
            count: 1,
            pos: s.pos,
            base: s.base,
            points: vec![s.pos],
        }
    }

    fn add(&mut self, s: &Surface) {
        self.count += 1;
        self.pos += s.pos;
        for c in 0..3 {
            self.base[c] += s.base[c];
        }
        self.points.push(s.pos);
    }

    /// The part as one surface: at its sub-sample nearest to their mean (a point on the
    /// geometry), with their mean base colour.
    fn surface(&self) -> Surface {
        let mean = self.pos / self.count as f32;
        let pos = *self
            .points
            .iter()
            .min_by(|a, b| {
                a.distance_squared(mean)
                    .total_cmp(&b.distance_squared(mean))
            })
            .expect("a part has a sub-sample");
        Surface {
            pos,
            normal: self.first.normal,
            material: self.first.material,
            base: self.base.map(|v| v / self.count as f32),
        }
    }
}

/// What the ray through image point `(fx, fy)` sees, with whether it hit a back face;
/// `step` is the spacing (in pixels) of the samples around it, the footprint its texture is
/// filtered over (ray differentials: the rays `step` to the right and below on the hit
/// triangle's plane, [`Scene::base_color_footprint`]).
fn sample(
    scene: &Scene,
    tracer: &Tracer,
    camera: &Camera,
    (fx, fy, step): (f64, f64, f64),
    width: usize,
    height: usize,
) -> Option<(Surface, bool)> {
    let eye = camera.eye.as_vec3();
    let dir = camera.ray_at(fx, fy, width, height).as_vec3();
    let h = tracer.closest(eye, dir)?;
    let n = scene.normal(h.triangle);
    let back = n.dot(dir) > 0.0;
    let n = if n == Vec3::ZERO {
        -dir
    } else if back {
        -n
    } else {
        n
    };
    let tri = h.triangle;
    let base = if scene.is_textured(tri) {
        let at = |fx: f64, fy: f64| {
            scene.plane_bary(tri, eye, camera.ray_at(fx, fy, width, height).as_vec3())
        };
        scene.base_color_footprint(tri, h.bary, at(fx + step, fy), at(fx, fy + step))
    } else {
        scene.base_color(tri, h.bary)
    };
    Some((
        Surface {
            pos: eye + dir * h.t,
            normal: canonical(n),
            material: scene.triangle_material[tri],
            base,
        },
        back,
    ))
}

/// `n` with components below 1e-6 set to zero (then renormalised): the f32 noise of a flat
/// roof's normal would otherwise give it a frame of its own ([`crate::frame::LocalFrame`]
/// turns x for any horizontal tilt) and a weight entry of its own.
pub fn canonical(n: Vec3) -> Vec3 {
    let c = Vec3::select(n.abs().cmplt(Vec3::splat(1e-6)), Vec3::ZERO, n);
    c.try_normalize().unwrap_or(n)
}

/// The node nearest to `n` of a grid on the sphere with spacing about `step` radians: rings of
/// constant angle from +Y (up) at multiples of a step that divides 90 degrees, and on each
/// ring a multiple of four nodes, so that up, down and the four horizontal axes are nodes
/// (axis-aligned walls and flat roofs keep their exact normals).
pub fn snap_normal(n: DVec3, step: f64) -> DVec3 {
    let n = n.normalize();
    let quarter = (std::f64::consts::FRAC_PI_2 / step).round().max(1.0);
    let dt = std::f64::consts::FRAC_PI_2 / quarter;
    let theta = n.y.clamp(-1.0, 1.0).acos();
    let ring = (theta / dt).round();
    let t = ring * dt;
    if t.sin() < 1e-9 {
        return DVec3::new(0.0, t.cos().signum(), 0.0);
    }
    let per_ring = 4.0
        * (std::f64::consts::TAU * t.sin() / (4.0 * step))
            .round()
            .max(1.0);
    let dp = std::f64::consts::TAU / per_ring;
    let phi = n.z.atan2(n.x);
    let p = (phi / dp).round() * dp;
    let (st, ct) = t.sin_cos();
    let v = DVec3::new(st * p.cos(), ct, st * p.sin());
    // Exact zeros on the axes (no 6e-17 from cos(pi/2)).
    DVec3::new(
        if v.x.abs() < 1e-12 { 0.0 } else { v.x },
        if v.y.abs() < 1e-12 { 0.0 } else { v.y },
        if v.z.abs() < 1e-12 { 0.0 } else { v.z },
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn snapping_keeps_axes_and_stays_within_the_step() {
        let step = 2f64.to_radians();
        for axis in [
            DVec3::X,
            DVec3::NEG_X,
            DVec3::Y,
            DVec3::NEG_Y,
            DVec3::Z,
            DVec3::NEG_Z,
        ] {
            assert_eq!(snap_normal(axis, step), axis);
        }
        let mut k = 0u64;
        for i in 0..2000 {
            // A deterministic spread of directions.
            k = k
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let u = (k >> 11) as f64 / (1u64 << 53) as f64;
            let v = i as f64 * 0.618_033_988_749_895 % 1.0;
            let z = 2.0 * u - 1.0;
            let r = (1.0 - z * z).sqrt();
            let n = DVec3::new(
                r * (v * std::f64::consts::TAU).cos(),
                z,
                r * (v * std::f64::consts::TAU).sin(),
            );
            let s = snap_normal(n, step);
            assert!((s.length() - 1.0).abs() < 1e-12);
            assert!(s.dot(n).clamp(-1.0, 1.0).acos() < step, "{n} -> {s}");
        }
    }
}

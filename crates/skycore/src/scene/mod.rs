//! Scenes: triangles in the scene frame (glTF's: metres, +Y up, +X east, -Z north), their
//! materials and textures, and the cameras a file defines.
//!
//! * [`Scene::load`] reads `.gltf` / `.glb` files ([`gltf_load`]).
//! * [`Tracer`] is the BVH (obvhs CWBVH) for closest hits and occlusion ([`tracer`]).
//! * [`Camera`] makes primary rays ([`camera`]).
//!
//! Every triangle is a two-sided occluder (real meshes have inconsistent winding and holes).

pub mod camera;
pub mod coplanar;
pub mod fan;
pub mod gltf_load;
pub mod tracer;

pub use camera::Camera;
pub use tracer::{Hit, Tracer};

use glam::{DVec3, Vec2, Vec3};

/// A glTF metallic-roughness material (glTF 2.0 section 3.9.2; the BRDF of Appendix B).
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    pub name: String,
    /// Linear base colour factor (RGB; alpha is ignored: every surface is opaque).
    pub base_color: [f32; 3],
    /// `[0, 1]`.
    pub metallic: f32,
    /// Perceptual roughness `[0, 1]`.
    pub roughness: f32,
    /// Index into [`Scene::textures`] of the base colour texture (sRGB-encoded in the file,
    /// linear in memory), multiplied with `base_color`.
    pub texture: Option<usize>,
}

impl Material {
    /// The glTF default material (base colour 1, metallic 1, roughness 1), used by primitives
    /// without one, as the specification says.
    pub fn gltf_default() -> Self {
        Self {
            name: "default".into(),
            base_color: [1.0; 3],
            metallic: 1.0,
            roughness: 1.0,
            texture: None,
        }
    }
}

/// A base colour texture, decoded to linear RGB, with its mip pyramid.
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    pub width: usize,
    pub height: usize,
    /// Row-major, top row first, linear RGB.
    pub texels: Vec<[f32; 3]>,
    /// Levels 1, 2, ... of the pyramid (each half the one before, box filtered in linear
    /// light, down to 1 x 1).
    mips: Vec<Level>,
}

/// One level of a mip pyramid.
#[derive(Clone, Debug, PartialEq)]
struct Level {
    width: usize,
    height: usize,
    texels: Vec<[f32; 3]>,
}

/// Samples across a footprint's short side ([`Texture::sample_footprint`]).
pub const FOOTPRINT_SAMPLES: usize = 4;

/// Footprints longer than this many times their width are blurred across (as GPUs' 16x
/// anisotropic filtering is), so that a footprint takes at most
/// `FOOTPRINT_SAMPLES^2 MAX_ANISOTROPY` samples.
pub const MAX_ANISOTROPY: usize = 16;

impl Texture {
    /// A texture and its mip pyramid.
    pub fn new(width: usize, height: usize, texels: Vec<[f32; 3]>) -> Self {
        let mut mips: Vec<Level> = Vec::new();
        let (mut w, mut h) = (width, height);
        while !texels.is_empty() && (w > 1 || h > 1) {
            let src = mips.last().map_or(&texels[..], |l| &l.texels[..]);
            let (nw, nh) = ((w / 2).max(1), (h / 2).max(1));
            let mut out = Vec::with_capacity(nw * nh);
            for y in 0..nh {
                let (ya, yb) = ((2 * y) % h, (2 * y + 1) % h);
                for x in 0..nw {
                    let (xa, xb) = ((2 * x) % w, (2 * x + 1) % w);
                    let t = |x: usize, y: usize| src[y * w + x];
                    let q = [t(xa, ya), t(xb, ya), t(xa, yb), t(xb, yb)];
                    out.push(std::array::from_fn(|c| {
                        0.25 * (q[0][c] + q[1][c] + q[2][c] + q[3][c])
                    }));
                }
            }
            mips.push(Level {
                width: nw,
                height: nh,
                texels: out,
            });
            (w, h) = (nw, nh);
        }
        Self {
            width,
            height,
            texels,
            mips,
        }
    }

    /// Bilinear sample with repeat wrapping (glTF's default sampler), `uv` in texture space
    /// (`v` down, as glTF defines it).
    pub fn sample(&self, uv: Vec2) -> [f32; 3] {
        if self.texels.is_empty() {
            return [1.0; 3];
        }
        bilinear(self.width, self.height, &self.texels, uv)
    }

    /// Trilinear sample at level of detail `lod` (0: full resolution, each unit halves it).
    pub fn sample_lod(&self, uv: Vec2, lod: f32) -> [f32; 3] {
        if self.texels.is_empty() {
            return [1.0; 3];
        }
        let top = self.mips.len() as f32;
        let lod = lod.clamp(0.0, top);
        let k = lod.floor() as usize;
        let f = lod - k as f32;
        let at = |k: usize| match k {
            0 => bilinear(self.width, self.height, &self.texels, uv),
            k => {
                let l = &self.mips[(k - 1).min(self.mips.len() - 1)];
                bilinear(l.width, l.height, &l.texels, uv)
            }
        };
        let a = at(k);
        if f <= 0.0 || k >= self.mips.len() {
            return a;
        }
        let b = at(k + 1);
        std::array::from_fn(|c| a[c] * (1.0 - f) + b[c] * f)
    }

    /// The texture averaged over a pixel's footprint: the parallelogram `uv + s dx + t dy`,
    /// `s, t` in `[-1/2, 1/2]`, where `dx` and `dy` are the changes of `uv` from one pixel to
    /// the next (ray differentials). A grid of trilinear samples over the parallelogram, at
    /// the level whose texels are a [`FOOTPRINT_SAMPLES`]th of its short side (or of its long
    /// side over [`MAX_ANISOTROPY`]), one sample per such texel: a box filter of the
    /// footprint up to the blur of one such texel, so no moiré however far or grazing the
    /// surface, and the full-resolution bilinear sample where a texel covers more than a pixel.
    pub fn sample_footprint(&self, uv: Vec2, dx: Vec2, dy: Vec2) -> [f32; 3] {
        let size = Vec2::new(self.width as f32, self.height as f32);
        let (lx, ly) = ((dx * size).length(), (dy * size).length());
        if !(lx.is_finite() && ly.is_finite()) {
            return self.sample_lod(uv, f32::INFINITY);
        }
        let (major, minor) = (lx.max(ly), lx.min(ly));
        if major <= 1.0 {
            return self.sample(uv);
        }
        let k = FOOTPRINT_SAMPLES as f32;
        let texel = (minor / k)
            .max(major / (k * MAX_ANISOTROPY as f32))
            .max(1.0 / k);
        let lod = texel.max(1.0).log2();
        let count = |l: f32| ((l / texel).ceil() as usize).max(1);
        let (nx, ny) = (count(lx), count(ly));
        let mut sum = [0.0f32; 3];
        for j in 0..ny {
            let t = (j as f32 + 0.5) / ny as f32 - 0.5;
            for i in 0..nx {
                let s = (i as f32 + 0.5) / nx as f32 - 0.5;
                let c = self.sample_lod(uv + dx * s + dy * t, lod);
                for k in 0..3 {
                    sum[k] += c[k];
                }
            }
        }
        sum.map(|v| v / (nx * ny) as f32)
    }
}

/// Bilinear sample of a `w` x `h` image with repeat wrapping.
fn bilinear(w: usize, h: usize, texels: &[[f32; 3]], uv: Vec2) -> [f32; 3] {
    let x = uv.x * w as f32 - 0.5;
    let y = uv.y * h as f32 - 0.5;
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let wrap = |i: f32, n: usize| (i as i64).rem_euclid(n as i64) as usize;
    let (xa, xb) = (wrap(x0, w), wrap(x0 + 1.0, w));
    let (ya, yb) = (wrap(y0, h), wrap(y0 + 1.0, h));
    let t = |x: usize, y: usize| texels[y * w + x];
    let mut out = [0.0; 3];
    for (c, o) in out.iter_mut().enumerate() {
        let top = t(xa, ya)[c] * (1.0 - fx) + t(xb, ya)[c] * fx;
        let bottom = t(xa, yb)[c] * (1.0 - fx) + t(xb, yb)[c] * fx;
        *o = top * (1.0 - fy) + bottom * fy;
    }
    out
}

/// A camera defined by the scene file (glTF perspective camera at a node).
#[derive(Clone, Debug, PartialEq)]
pub struct NamedCamera {
    pub name: String,
    pub camera: Camera,
}

/// Triangles with materials in the scene frame.
#[derive(Clone, Debug)]
pub struct Scene {
    /// World-space vertices, scene frame.
    pub triangles: Vec<[Vec3; 3]>,
    /// Texture coordinates of the base colour texture, per triangle vertex (zero without one).
    pub uvs: Vec<[Vec2; 3]>,
    /// Material index per triangle.
    pub triangle_material: Vec<u32>,
    pub materials: Vec<Material>,
    pub textures: Vec<Texture>,
    pub cameras: Vec<NamedCamera>,
    /// Where it came from (for messages).
    pub source: String,
}

impl Scene {
    /// A scene from raw triangles, all with material 0 (tests and generators).
    pub fn from_triangles(triangles: Vec<[Vec3; 3]>, material: Material) -> Self {
        let count = triangles.len();
        Self {
            triangles,
            uvs: vec![[Vec2::ZERO; 3]; count],
            triangle_material: vec![0; count],
            materials: vec![material],
            textures: Vec::new(),
            cameras: Vec::new(),
            source: "<memory>".into(),
        }
    }

    /// Axis-aligned bounds `(min, max)`.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let mut lo = Vec3::splat(f32::INFINITY);
        let mut hi = Vec3::splat(f32::NEG_INFINITY);
        for v in self.triangles.iter().flatten() {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
        (lo, hi)
    }

    /// Largest extent of the bounds (metres), at least 1.
    pub fn extent(&self) -> f32 {
        let (lo, hi) = self.bounds();
        (hi - lo).max_element().max(1.0)
    }

    /// Offset along the normal that keeps rays from a surface off the surface itself:
    /// `1e-5` of the scene extent (2 cm for the 2 km demo ground, 0.4 mm for Sponza), some
    /// 100 times the f32 rounding of coordinates that large.
    pub fn ray_offset(&self) -> f32 {
        1e-5 * self.extent()
    }

    /// Material index by name.
    pub fn material_index(&self, name: &str) -> Option<usize> {
        self.materials.iter().position(|m| m.name == name)
    }

    /// Camera by name.
    pub fn camera(&self, name: &str) -> Option<&Camera> {
        self.cameras
            .iter()
            .find(|c| c.name == name)
            .map(|c| &c.camera)
    }

    /// Base colour of triangle `tri` at barycentric `(u, v)` (of vertices 1 and 2).
    pub fn base_color(&self, tri: usize, bary: Vec2) -> [f32; 3] {
        self.base_color_with(tri, |t| t.sample(self.uv(tri, bary)))
    }

    /// Base colour of triangle `tri` averaged over a pixel's footprint, from the barycentrics
    /// of the pixel's ray and of its neighbours' rays (to the right and below) on the
    /// triangle's plane ([`Scene::plane_bary`]); a neighbour whose ray misses the plane
    /// gives the coarsest level ([`Texture::sample_footprint`]).
    pub fn base_color_footprint(
        &self,
        tri: usize,
        bary: Vec2,
        right: Option<Vec2>,
        below: Option<Vec2>,
    ) -> [f32; 3] {
        self.base_color_with(tri, |t| {
            let uv = self.uv(tri, bary);
            let inf = Vec2::splat(f32::INFINITY);
            let d = |b: Option<Vec2>| b.map_or(inf, |b| self.uv(tri, b) - uv);
            t.sample_footprint(uv, d(right), d(below))
        })
    }

    /// Whether triangle `tri`'s material has a base colour texture.
    pub fn is_textured(&self, tri: usize) -> bool {
        let m = &self.materials[self.triangle_material[tri] as usize];
        m.texture.is_some_and(|t| t < self.textures.len())
    }

    /// Texture coordinates of triangle `tri` at barycentric `bary`.
    pub fn uv(&self, tri: usize, bary: Vec2) -> Vec2 {
        let [a, b, d] = self.uvs[tri];
        a * (1.0 - bary.x - bary.y) + b * bary.x + d * bary.y
    }

    /// Barycentrics (of vertices 1 and 2, unbounded) where the ray `origin + t dir`, `t > 0`,
    /// meets the plane of triangle `tri`; `None` if it runs parallel to the plane or meets it
    /// behind the origin.
    pub fn plane_bary(&self, tri: usize, origin: Vec3, dir: Vec3) -> Option<Vec2> {
        let [a, b, c] = self.triangles[tri];
        let (e1, e2) = (b - a, c - a);
        let p = dir.cross(e2);
        let det = e1.dot(p);
        if det.abs() < 1e-12 * e1.length_squared().max(e2.length_squared()) {
            return None;
        }
        let inv = 1.0 / det;
        let s = origin - a;
        let u = s.dot(p) * inv;
        let q = s.cross(e1);
        let v = dir.dot(q) * inv;
        let t = e2.dot(q) * inv;
        (t > 0.0 && u.is_finite() && v.is_finite()).then_some(Vec2::new(u, v))
    }

    /// The base colour factor times what `sample` takes from the texture.
    fn base_color_with(&self, tri: usize, sample: impl Fn(&Texture) -> [f32; 3]) -> [f32; 3] {
        let m = &self.materials[self.triangle_material[tri] as usize];
        let mut c = m.base_color;
        if let Some(t) = m.texture.and_then(|t| self.textures.get(t)) {
            let s = sample(t);
            for k in 0..3 {
                c[k] *= s[k];
            }
        }
        c
    }

    /// Geometric unit normal of a triangle (zero for a degenerate one).
    pub fn normal(&self, tri: usize) -> Vec3 {
        let [a, b, c] = self.triangles[tri];
        (b - a).cross(c - a).normalize_or_zero()
    }

    /// A 64-bit FNV-1a hash of everything that changes pixels: geometry, texture coordinates,
    /// materials and textures. The basis file records it so a basis is never applied to
    /// another scene.
    pub fn hash(&self) -> u64 {
        let mut h = Fnv::new();
        h.u64(self.triangles.len() as u64);
        for (t, uv) in self.triangles.iter().zip(&self.uvs) {
            for v in t {
                h.f32s(&v.to_array());
            }
            for w in uv {
                h.f32s(&w.to_array());
            }
        }
        for m in &self.triangle_material {
            h.u64(*m as u64);
        }
        for m in &self.materials {
            h.bytes(m.name.as_bytes());
            h.f32s(&m.base_color);
            h.f32s(&[m.metallic, m.roughness]);
            h.u64(m.texture.map_or(u64::MAX, |t| t as u64));
        }
        for t in &self.textures {
            h.u64(t.width as u64);
            h.u64(t.height as u64);
            for x in &t.texels {
                h.f32s(x);
            }
        }
        h.finish()
    }
}

/// FNV-1a, 64 bit: small, stable across platforms and versions (unlike `DefaultHasher`).
#[derive(Clone, Copy, Debug)]
pub struct Fnv(u64);

impl Fnv {
    pub fn new() -> Self {
        Self(0xcbf2_9ce4_8422_2325)
    }
    pub fn bytes(&mut self, b: &[u8]) {
        for &x in b {
            self.0 ^= x as u64;
            self.0 = self.0.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    pub fn u64(&mut self, x: u64) {
        self.bytes(&x.to_le_bytes());
    }
    pub fn f32s(&mut self, x: &[f32]) {
        for v in x {
            self.bytes(&v.to_le_bytes());
        }
    }
    pub fn f64s(&mut self, x: &[f64]) {
        for v in x {
            self.bytes(&v.to_le_bytes());
        }
    }
    pub fn finish(&self) -> u64 {
        self.0
    }
}

impl Default for Fnv {
    fn default() -> Self {
        Self::new()
    }
}

/// Rotation about +Y that brings a model whose true north lies `north_deg` clockwise (seen from
/// above) from its -Z axis into the scene frame (north = -Z).
pub fn north_rotation(north_deg: f64) -> glam::DMat3 {
    glam::DMat3::from_rotation_y(north_deg.to_radians())
}

/// `DVec3` from a `Vec3`.
#[inline]
pub fn d(v: Vec3) -> DVec3 {
    v.as_dvec3()
}

//! Scenes: triangles in the scene frame (glTF's: metres, +Y up, +X east, -Z north), their
//! materials and textures, and the cameras a file defines.
//!
//! * [`Scene::load`] reads `.gltf` / `.glb` files ([`gltf_load`]).
//! * [`Tracer`] is the BVH (obvhs CWBVH) for closest hits and occlusion ([`tracer`]).
//! * [`Camera`] makes primary rays ([`camera`]).
//!
//! Every triangle is a two-sided occluder (real meshes have inconsistent winding and holes).

pub mod camera;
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

/// A base colour texture, decoded to linear RGB.
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    pub width: usize,
    pub height: usize,
    /// Row-major, top row first, linear RGB.
    pub texels: Vec<[f32; 3]>,
}

impl Texture {
    /// Bilinear sample with repeat wrapping (glTF's default sampler), `uv` in texture space
    /// (`v` down, as glTF defines it).
    pub fn sample(&self, uv: Vec2) -> [f32; 3] {
        if self.texels.is_empty() {
            return [1.0; 3];
        }
        let x = uv.x * self.width as f32 - 0.5;
        let y = uv.y * self.height as f32 - 0.5;
        let (x0, y0) = (x.floor(), y.floor());
        let (fx, fy) = (x - x0, y - y0);
        let wrap = |i: f32, n: usize| (i as i64).rem_euclid(n as i64) as usize;
        let (xa, xb) = (wrap(x0, self.width), wrap(x0 + 1.0, self.width));
        let (ya, yb) = (wrap(y0, self.height), wrap(y0 + 1.0, self.height));
        let t = |x: usize, y: usize| self.texels[y * self.width + x];
        let mut out = [0.0; 3];
        for (c, o) in out.iter_mut().enumerate() {
            let top = t(xa, ya)[c] * (1.0 - fx) + t(xb, ya)[c] * fx;
            let bottom = t(xa, yb)[c] * (1.0 - fx) + t(xb, yb)[c] * fx;
            *o = top * (1.0 - fy) + bottom * fy;
        }
        out
    }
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
        let m = &self.materials[self.triangle_material[tri] as usize];
        let mut c = m.base_color;
        if let Some(t) = m.texture.and_then(|t| self.textures.get(t)) {
            let [a, b, d] = self.uvs[tri];
            let uv = a * (1.0 - bary.x - bary.y) + b * bary.x + d * bary.y;
            let s = t.sample(uv);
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

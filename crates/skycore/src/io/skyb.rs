//! The basis file (`.skyb`): everything a relight needs from a precompute — the G-buffer and
//! the per-pixel basis — with the parameters that made it and hashes that tie it to its scene
//! and camera. All integers and floats little-endian.
//!
//! ```text
//! offset  size  field
//! 0       8     magic "SKYB\r\n\x1a\n" (catches text-mode and truncating transfers)
//! 8       4     version (u32) = 5 (4: shared-frame basis, METHOD.md section 9; 5: edges)
//! 12      4     header length H (u32)
//! 16      H     header: scene hash u64, camera hash u64, north (deg) f64,
//!               normal snapping tolerance (deg, 0 = none) f64, ray offset f32,
//!               width u32, height u32, degree N u32, bands u32, march steps u32,
//!               strips per band u32 (0: band-centre lines), line method u32 (0 rays, 1 planes),
//!               bisection tolerance f64, band sampling u32 (0 centre lines,
//!               1 interpolated strips, 2 adaptive), adaptive tolerance (sr/rad) f64,
//!               narrowest adaptive band (rad) f64, camera [eye, forward, up, yfov] 10 x f64,
//!               surface count S u32, anti-aliasing grid side u32 (1: none),
//!               edge section length E u32 (0 without a G-buffer),
//!               flags u32 (1: G-buffer stored, 2: raw basis stored,
//!               4: codebook stored, 8: gain-shape gains stored, 16: bounces stored,
//!               32: the bounces' open-sky flags stored, set with 16 by every writer since
//!               2026-12-18, 64: the codebook has a residual stage),
//!               G-buffer hash u64,
//!               codebook size K u32 (both stages' codewords),
//!               scene path (u32 length + UTF-8)
//! 16+H    4     CRC-32 of bytes 0 .. 16+H
//! 20+H    ...   payload, each part present when its flag is set:
//!               G-buffer: pixel index (width x height u32, u32::MAX = sky) and S surfaces
//!               (position 3 f32, normal 3 f32, material u32, base colour 3 f32: the pixel
//!               centres' in pixel order, then the edges' further surfaces), then E bytes of
//!               edges (`edge_bytes`'s layout);
//!               raw basis: S x N (N + 1) f32;
//!               codebook: K x N (N + 1) f16 (IEEE half: 11 significant bits, ample for basis
//!               values of a few units), then S indices (u16 when K <= 65,536, else u32),
//!               then, with flag 8, S gains f16, then with flag 64 the residual stage: its
//!               first codeword's index K1 u32 (codewords K1 .. K are the stage's, K1 the
//!               zero one) and S residual indices (u16 or u32 as the first);
//!               bounces (flag 16): u64 length L, then L bytes ([`bounce_bytes`]'s layout)
//! end-4   4     CRC-32 of the payload
//!
//! A file without its G-buffer (small quantized files: the G-buffer is 40 bytes a pixel, the
//! codebook indices 2) is completed by tracing the view again ([`BasisFile::attach_gbuffer`]),
//! which must reproduce the stored G-buffer hash.
//! ```
//!
//! Writes go to a temporary file in the same directory, are synced, then renamed over the
//! target, so a crash never leaves a half-written basis under the final name. Reads check the
//! magic, version, lengths, both checksums and the internal consistency of the index.

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

use glam::Vec3;

use crate::bounce::{BounceParams, MAX_BOUNCES, PATCH_POINTS, Patch, Patches, Rows};
use crate::pipeline::gbuffer::{
    Edge, GBuffer, MAX_PARTS, SKY, Surface, check_antialias, check_size,
};
use crate::pipeline::indirect::{ImageBounces, ImageParams};
use crate::pipeline::precompute::{
    BandSampling, BasisImage, LineMethod, Storage, VisibilityParams,
};
use crate::scene::{Camera, Fnv};
use crate::visibility::MarchParams;
use crate::vq::{Codebook, Residual};
use crate::{Error, MAX_DEGREE, Result};

/// File magic.
pub const MAGIC: [u8; 8] = *b"SKYB\r\n\x1a\n";
/// Format version written and read.
pub const VERSION: u32 = 5;

/// A basis with its view and provenance.
#[derive(Clone, Debug, PartialEq)]
pub struct BasisFile {
    /// Scene file the basis was computed from (as given to the precompute, made absolute).
    pub scene_path: String,
    /// [`crate::scene::Scene::hash`] of that scene after the north rotation.
    pub scene_hash: u64,
    pub north_deg: f64,
    /// Spacing of the normal grid the G-buffer's normals were snapped to (degrees; 0: none).
    pub normal_tolerance_deg: f64,
    /// Ray offset along the normal used for visibility (metres).
    pub offset: f32,
    /// The view's G-buffer (empty `index` and `surfaces` when read from a file that does not
    /// store it, until [`BasisFile::attach_gbuffer`]).
    pub gbuffer: GBuffer,
    /// Whether [`BasisFile::to_bytes`] writes the G-buffer (and whether a read file held it).
    pub store_gbuffer: bool,
    /// [`gbuffer_hash`] of the G-buffer the basis was computed for.
    pub gbuffer_hash: u64,
    pub basis: BasisImage,
    /// The interreflection precompute of the view, when one was made (`--bounces`).
    pub bounces: Option<ImageBounces>,
}

/// FNV-1a hash of a G-buffer's index and surfaces.
pub fn gbuffer_hash(g: &GBuffer) -> u64 {
    let mut h = Fnv::new();
    for &i in &g.index {
        h.u64(i as u64);
    }
    for s in &g.surfaces {
        h.f32s(&s.pos.to_array());
        h.f32s(&s.normal.to_array());
        h.u64(s.material as u64);
        h.f32s(&s.base);
    }
    h.u64(g.antialias as u64);
    for e in &g.edges {
        h.u64(e.pixel as u64);
        for &(s, w) in &e.parts {
            h.u64(s as u64);
            h.f32s(&[w]);
        }
        h.f32s(&[e.sky]);
        h.f32s(&e.sky_dir.to_array());
    }
    h.finish()
}

/// Hash of a camera and image size.
pub fn camera_hash(camera: &Camera, width: usize, height: usize) -> u64 {
    let mut h = Fnv::new();
    h.f64s(&camera.to_array());
    h.u64(width as u64);
    h.u64(height as u64);
    h.finish()
}

fn put_u32(b: &mut Vec<u8>, x: u32) {
    b.extend_from_slice(&x.to_le_bytes());
}
fn put_f32(b: &mut Vec<u8>, x: f32) {
    b.extend_from_slice(&x.to_le_bytes());
}

impl BasisFile {
    /// A file for the basis of `gbuffer`'s view of `scene` (loaded from `scene_path`, made
    /// absolute here, with north `north_deg` and normals snapped to `normal_tolerance_deg`;
    /// `offset` the ray offset used), storing the G-buffer.
    pub fn new(
        scene: &crate::scene::Scene,
        scene_path: &Path,
        north_deg: f64,
        normal_tolerance_deg: f64,
        offset: f32,
        gbuffer: GBuffer,
        basis: BasisImage,
    ) -> Self {
        Self {
            scene_path: fs::canonicalize(scene_path)
                .unwrap_or_else(|_| scene_path.to_path_buf())
                .display()
                .to_string(),
            scene_hash: scene.hash(),
            north_deg,
            normal_tolerance_deg,
            offset,
            gbuffer_hash: gbuffer_hash(&gbuffer),
            gbuffer,
            store_gbuffer: true,
            basis,
            bounces: None,
        }
    }

    /// Serialises to bytes.
    pub fn to_bytes(&self) -> Vec<u8> {
        let g = &self.gbuffer;
        let b = &self.basis;
        let raw = b.raw().is_some();
        let gains = b.codebook().is_some_and(|c| c.gains.is_some());
        let flags = self.store_gbuffer as u32
            | (raw as u32) << 1
            | (b.codebook().is_some() as u32) << 2
            | (gains as u32) << 3
            | (self.bounces.is_some() as u32) << 4
            | (self.bounces.is_some() as u32) << 5
            | (b.codebook().is_some_and(|c| c.residual.is_some()) as u32) << 6;
        let surfaces = b.surfaces();
        let mut head = Vec::new();
        head.extend_from_slice(&self.scene_hash.to_le_bytes());
        head.extend_from_slice(&camera_hash(&g.camera, g.width, g.height).to_le_bytes());
        head.extend_from_slice(&self.north_deg.to_le_bytes());
        head.extend_from_slice(&self.normal_tolerance_deg.to_le_bytes());
        put_f32(&mut head, self.offset);
        for x in [
            g.width,
            g.height,
            b.degree,
            b.bands,
            b.visibility.march.steps,
            b.visibility.sampling.strips(),
            b.visibility.lines.code() as usize,
        ] {
            put_u32(&mut head, x as u32);
        }
        head.extend_from_slice(&b.visibility.march.tolerance.to_le_bytes());
        let (kind, _, refine_tol, min_width) = b.visibility.sampling.to_code();
        put_u32(&mut head, kind);
        head.extend_from_slice(&refine_tol.to_le_bytes());
        head.extend_from_slice(&min_width.to_le_bytes());
        for x in g.camera.to_array() {
            head.extend_from_slice(&x.to_le_bytes());
        }
        put_u32(&mut head, surfaces as u32);
        put_u32(&mut head, g.antialias as u32);
        let edges = if self.store_gbuffer {
            edge_bytes(g)
        } else {
            Vec::new()
        };
        put_u32(&mut head, edges.len() as u32);
        put_u32(&mut head, flags);
        head.extend_from_slice(&self.gbuffer_hash.to_le_bytes());
        put_u32(&mut head, b.codebook().map_or(0, |c| c.len()) as u32);
        put_u32(&mut head, self.scene_path.len() as u32);
        head.extend_from_slice(self.scene_path.as_bytes());

        let mut out = Vec::with_capacity(head.len() + 24 + b.raw().map_or(0, |r| r.len()) * 4);
        out.extend_from_slice(&MAGIC);
        put_u32(&mut out, VERSION);
        put_u32(&mut out, head.len() as u32);
        out.extend_from_slice(&head);
        let crc = crc32fast::hash(&out);
        put_u32(&mut out, crc);
        let start = out.len();
        if self.store_gbuffer {
            for &i in &g.index {
                put_u32(&mut out, i);
            }
            for s in &g.surfaces {
                for x in s.pos.to_array().into_iter().chain(s.normal.to_array()) {
                    put_f32(&mut out, x);
                }
                put_u32(&mut out, s.material);
                for x in s.base {
                    put_f32(&mut out, x);
                }
            }
            out.extend_from_slice(&edges);
        }
        for &x in b.raw().unwrap_or(&[]) {
            put_f32(&mut out, x);
        }
        if let Some(cb) = b.codebook() {
            for &x in &cb.codewords {
                out.extend_from_slice(&half::f16::from_f32(x).to_le_bytes());
            }
            let wide = !cb.narrow_indices();
            let put_indices = |out: &mut Vec<u8>, indices: &[u32]| {
                for &i in indices {
                    if wide {
                        put_u32(out, i);
                    } else {
                        out.extend_from_slice(&(i as u16).to_le_bytes());
                    }
                }
            };
            put_indices(&mut out, &cb.indices);
            for &g in cb.gains.iter().flatten() {
                out.extend_from_slice(&half::f16::from_f32(g).to_le_bytes());
            }
            if let Some(r) = &cb.residual {
                put_u32(&mut out, r.first as u32);
                put_indices(&mut out, &r.indices);
            }
        }
        if let Some(bounces) = &self.bounces {
            let section = bounce_bytes(bounces);
            out.extend_from_slice(&(section.len() as u64).to_le_bytes());
            out.extend_from_slice(&section);
        }
        let crc = crc32fast::hash(&out[start..]);
        put_u32(&mut out, crc);
        out
    }

    /// Completes a file read without its G-buffer with one traced again from the scene and
    /// camera; it must be the one the basis was computed for.
    pub fn attach_gbuffer(&mut self, g: GBuffer) -> Result<()> {
        if gbuffer_hash(&g) != self.gbuffer_hash || g.surfaces.len() != self.basis.surfaces() {
            return Err(Error::Mismatch(
                "the view traced again differs from the one the basis was computed for (G-buffer hash mismatch)".into(),
            ));
        }
        self.gbuffer = g;
        Ok(())
    }

    /// Whether the G-buffer is present (stored, or attached).
    pub fn has_gbuffer(&self) -> bool {
        self.gbuffer.surfaces.len() == self.basis.surfaces()
            && self.gbuffer.index.len() == self.gbuffer.width * self.gbuffer.height
    }

    /// Writes atomically (temporary file, sync, rename).
    pub fn write(&self, path: &Path) -> Result<()> {
        write_atomic(path, &self.to_bytes())
    }

    /// Reads and checks a basis file.
    pub fn read(path: &Path) -> Result<Self> {
        let name = path.display().to_string();
        let bytes = fs::read(path).map_err(|e| Error::Basis {
            path: name.clone(),
            reason: format!("cannot read: {e}"),
        })?;
        Self::from_bytes(&bytes).map_err(|reason| Error::Basis { path: name, reason })
    }

    /// Parses bytes (see the module docs); the error says what is wrong.
    pub fn from_bytes(bytes: &[u8]) -> std::result::Result<Self, String> {
        if bytes.len() < 16 || bytes[..8] != MAGIC {
            return Err("not a skylight basis file (bad magic)".into());
        }
        let mut r = Reader { b: bytes, at: 8 };
        let version = r.u32()?;
        if version == 4 {
            return Err(format!(
                "format version 4 is not supported (this build reads version {VERSION}): it predates anti-aliased views (edge pixels with their sub-samples' surfaces); run precompute again"
            ));
        }
        if version < VERSION {
            return Err(format!(
                "format version {version} is not supported (this build reads version {VERSION}): it holds a basis in the older per-normal local frame, which this build no longer relights; run precompute again"
            ));
        }
        if version != VERSION {
            return Err(format!(
                "format version {version} is not supported (this build reads version {VERSION})"
            ));
        }
        let head_len = r.u32()? as usize;
        if bytes.len() < 16 + head_len + 4 {
            return Err(format!(
                "truncated: {} bytes, the header alone needs {}",
                bytes.len(),
                16 + head_len + 4
            ));
        }
        let crc = u32::from_le_bytes(bytes[16 + head_len..20 + head_len].try_into().unwrap());
        if crc32fast::hash(&bytes[..16 + head_len]) != crc {
            return Err("header checksum mismatch: the file is corrupted".into());
        }
        let scene_hash = r.u64()?;
        let cam_hash = r.u64()?;
        let north_deg = r.f64()?;
        let normal_tolerance_deg = r.f64()?;
        let offset = r.f32()?;
        let width = r.u32()? as usize;
        let height = r.u32()? as usize;
        let degree = r.u32()? as usize;
        let bands = r.u32()? as usize;
        let steps = r.u32()? as usize;
        let strips = r.u32()? as usize;
        let lines = r.u32()?;
        let lines = LineMethod::from_code(lines).ok_or(format!("unknown line method {lines}"))?;
        let tolerance = r.f64()?;
        let kind = r.u32()?;
        let refine_tol = r.f64()?;
        let min_width = r.f64()?;
        let sampling = BandSampling::from_code(kind, strips, refine_tol, min_width)
            .ok_or(format!("unknown band sampling {kind}"))?;
        let mut cam = [0.0; 10];
        for c in &mut cam {
            *c = r.f64()?;
        }
        let count = r.u32()? as usize;
        let antialias = r.u32()? as usize;
        let edges_len = r.u32()? as usize;
        let flags = r.u32()?;
        let gbuffer_hash = r.u64()?;
        let k = r.u32()? as usize;
        let path_len = r.u32()? as usize;
        let scene_path = String::from_utf8(r.take(path_len)?.to_vec())
            .map_err(|_| "scene path is not UTF-8".to_string())?;
        if r.at != 16 + head_len {
            return Err("header length does not match its fields".into());
        }
        check_size(width, height).map_err(|e| e.to_string())?;
        if degree == 0 || degree > MAX_DEGREE || bands == 0 {
            return Err(format!("degree {degree} / bands {bands} out of range"));
        }
        let camera = Camera::from_array(cam).map_err(|e| e.to_string())?;
        if camera_hash(&camera, width, height) != cam_hash {
            return Err("camera hash does not match the stored camera".into());
        }
        if count > width * height * (1 + MAX_PARTS) {
            return Err(format!("{count} surfaces for {width}x{height} pixels"));
        }
        check_antialias(antialias).map_err(|e| e.to_string())?;
        let (has_g, has_raw, has_cb) = (flags & 1 != 0, flags & 2 != 0, flags & 4 != 0);
        let has_gains = flags & 8 != 0;
        let has_bounces = flags & 16 != 0;
        let has_open = flags & 32 != 0;
        let has_residual = flags & 64 != 0;
        if flags > 127
            || (has_gains && !has_cb)
            || (has_open && !has_bounces)
            || (has_residual && !has_cb)
        {
            return Err(format!("unknown flags {flags}"));
        }
        if !has_raw && !has_cb {
            return Err("it holds no basis vectors (neither raw nor a codebook)".into());
        }
        if has_cb && (k == 0 || k > count.max(1)) {
            return Err(format!("codebook size {k} for {count} surfaces"));
        }
        let dim = crate::basis::coefficients(degree) as u64;
        let mut payload = 0u64;
        if has_g {
            payload += (width * height) as u64 * 4 + count as u64 * 40 + edges_len as u64;
        } else if edges_len != 0 {
            return Err("edges without a G-buffer".into());
        }
        if has_raw {
            payload += count as u64 * dim * 4;
        }
        if has_cb {
            let index = if k > 1 << 16 { 4 } else { 2 };
            payload += k as u64 * dim * 2 + count as u64 * index;
            if has_gains {
                payload += count as u64 * 2;
            }
            if has_residual {
                payload += 4 + count as u64 * index;
            }
        }
        if has_bounces {
            // The section's length sits after the fixed parts.
            let at = (20 + head_len) as u64 + payload;
            let len = bytes.get(at as usize..at as usize + 8).ok_or_else(|| {
                format!(
                    "truncated: {} bytes, the bounces start at {at}",
                    bytes.len()
                )
            })?;
            payload += 8 + u64::from_le_bytes(len.try_into().unwrap());
        }
        let expected = (20 + head_len) as u64 + payload + 4;
        if (bytes.len() as u64) < expected {
            return Err(format!(
                "truncated: {} bytes, expected {expected}",
                bytes.len()
            ));
        }
        if bytes.len() as u64 > expected {
            return Err(format!(
                "{} unexpected bytes after the end",
                bytes.len() as u64 - expected
            ));
        }
        let start = 20 + head_len;
        let end = bytes.len() - 4;
        let crc = u32::from_le_bytes(bytes[end..].try_into().unwrap());
        if crc32fast::hash(&bytes[start..end]) != crc {
            return Err("payload checksum mismatch: the file is corrupted".into());
        }
        r.at = start;
        let mut index = Vec::new();
        let mut surfaces = Vec::new();
        if has_g {
            index.reserve(width * height);
            let mut next = 0u32;
            for _ in 0..width * height {
                let i = r.u32()?;
                if i != SKY {
                    if i != next {
                        return Err("pixel index is inconsistent".into());
                    }
                    next += 1;
                }
                index.push(i);
            }
            if next as usize > count {
                return Err(format!(
                    "pixel index names {next} surfaces, header says {count}"
                ));
            }
            surfaces.reserve(count);
            for _ in 0..count {
                let pos = Vec3::new(r.f32()?, r.f32()?, r.f32()?);
                let normal = Vec3::new(r.f32()?, r.f32()?, r.f32()?);
                let material = r.u32()?;
                let base = [r.f32()?, r.f32()?, r.f32()?];
                surfaces.push(Surface {
                    pos,
                    normal,
                    material,
                    base,
                });
            }
        }
        let edges = if has_g {
            let section = r.take(edges_len)?;
            read_edges(section, &index, count, next_centre(&index))
                .map_err(|e| format!("edges: {e}"))?
        } else {
            Vec::new()
        };
        let floats = |r: &mut Reader, n: usize| -> std::result::Result<Vec<f32>, String> {
            Ok(r.take(n * 4)?
                .chunks_exact(4)
                .map(|c| f32::from_le_bytes(c.try_into().unwrap()))
                .collect())
        };
        let data = if has_raw {
            floats(&mut r, count * dim as usize)?
        } else {
            Vec::new()
        };
        let codebook = if has_cb {
            let codewords: Vec<f32> = r
                .take(k * dim as usize * 2)?
                .chunks_exact(2)
                .map(|c| half::f16::from_le_bytes([c[0], c[1]]).to_f32())
                .collect();
            if codewords.iter().any(|x| !x.is_finite()) {
                return Err("codebook holds a non-finite value".into());
            }
            let indices = |r: &mut Reader| -> std::result::Result<Vec<u32>, String> {
                let mut out = Vec::with_capacity(count);
                for _ in 0..count {
                    out.push(if k > 1 << 16 {
                        r.u32()?
                    } else {
                        u16::from_le_bytes(r.take(2)?.try_into().unwrap()) as u32
                    });
                }
                Ok(out)
            };
            let first_stage = indices(&mut r)?;
            let gains = if has_gains {
                let g: Vec<f32> = r
                    .take(count * 2)?
                    .chunks_exact(2)
                    .map(|c| half::f16::from_le_bytes([c[0], c[1]]).to_f32())
                    .collect();
                if g.iter().any(|x| !x.is_finite()) {
                    return Err("a gain is not finite".into());
                }
                Some(g)
            } else {
                None
            };
            // Index ranges are checked with the rest of the basis (`BasisImage::new`).
            let residual = if has_residual {
                let first = r.u32()? as usize;
                Some(Residual {
                    first,
                    indices: indices(&mut r)?,
                })
            } else {
                None
            };
            Some(Codebook {
                dim: dim as usize,
                codewords,
                indices: first_stage,
                gains,
                residual,
            })
        } else {
            None
        };
        let storage = match (has_raw, codebook) {
            (true, None) => Storage::Raw(data),
            (true, Some(codebook)) => Storage::Both {
                raw: data,
                codebook,
            },
            (false, Some(cb)) => Storage::Quantized(cb),
            (false, None) => return Err("it holds no basis vectors".into()),
        };
        let visibility = VisibilityParams {
            lines,
            march: MarchParams { steps, tolerance },
            sampling,
        };
        let basis = BasisImage::new(degree, bands, visibility, count, storage)
            .map_err(|e| e.to_string())?;
        let bounces = if has_bounces {
            let len = r.u64()? as usize;
            let section = r.take(len)?;
            Some(
                read_bounces(section, count, offset, has_open)
                    .map_err(|e| format!("bounces: {e}"))?,
            )
        } else {
            None
        };
        Ok(Self {
            scene_path,
            scene_hash,
            north_deg,
            normal_tolerance_deg,
            offset,
            gbuffer: GBuffer {
                width,
                height,
                camera,
                index,
                surfaces,
                antialias,
                edges,
            },
            store_gbuffer: has_g,
            gbuffer_hash,
            basis,
            bounces,
        })
    }
}

/// The edges of a G-buffer (all little-endian): edge count u32, then per edge its pixel u32,
/// part count u32, per part its surface u32 and coverage f32, its sky coverage f32 and sky
/// direction 3 f32.
fn edge_bytes(g: &GBuffer) -> Vec<u8> {
    let mut out = Vec::new();
    put_u32(&mut out, g.edges.len() as u32);
    for e in &g.edges {
        put_u32(&mut out, e.pixel);
        put_u32(&mut out, e.parts.len() as u32);
        for &(s, w) in &e.parts {
            put_u32(&mut out, s);
            put_f32(&mut out, w);
        }
        put_f32(&mut out, e.sky);
        for x in e.sky_dir.to_array() {
            put_f32(&mut out, x);
        }
    }
    out
}

/// The number of surfaces the pixel centres name (they come first).
fn next_centre(index: &[u32]) -> usize {
    index.iter().filter(|&&i| i != SKY).count()
}

/// Reads [`edge_bytes`]: pixels in increasing order, at most [`MAX_PARTS`] parts each, every
/// surface either the pixel's own or one of the further surfaces (each used once), coverages
/// finite, in `[0, 1]` and summing to 1, and every further surface used.
fn read_edges(
    bytes: &[u8],
    index: &[u32],
    count: usize,
    centres: usize,
) -> std::result::Result<Vec<Edge>, String> {
    let mut r = Reader { b: bytes, at: 0 };
    let n = r.u32()? as usize;
    if n > index.len() {
        return Err(format!("{n} edges for {} pixels", index.len()));
    }
    let mut edges = Vec::with_capacity(n);
    let mut next_extra = centres;
    let mut last: Option<u32> = None;
    for _ in 0..n {
        let pixel = r.u32()?;
        if pixel as usize >= index.len() || last.is_some_and(|l| pixel <= l) {
            return Err(format!("edge pixel {pixel} out of order or range"));
        }
        last = Some(pixel);
        let parts_n = r.u32()? as usize;
        if parts_n > MAX_PARTS {
            return Err(format!("{parts_n} parts on one pixel"));
        }
        let mut parts = Vec::with_capacity(parts_n);
        let mut sum = 0f32;
        for _ in 0..parts_n {
            let s = r.u32()?;
            let w = r.f32()?;
            let own = s == index[pixel as usize];
            if !own {
                if s as usize != next_extra {
                    return Err(format!("edge surface {s} out of order"));
                }
                next_extra += 1;
            }
            if !(w.is_finite() && (0.0..=1.0).contains(&w)) {
                return Err(format!("coverage {w}"));
            }
            sum += w;
            parts.push((s, w));
        }
        let sky = r.f32()?;
        let sky_dir = Vec3::new(r.f32()?, r.f32()?, r.f32()?);
        if !(sky.is_finite() && (0.0..=1.0).contains(&sky) && sky_dir.is_finite()) {
            return Err(format!("sky coverage {sky}"));
        }
        if ((sum + sky) - 1.0).abs() > 1e-4 {
            return Err(format!("coverages sum to {}", sum + sky));
        }
        edges.push(Edge {
            pixel,
            parts,
            sky,
            sky_dir,
        });
    }
    if next_extra != count {
        return Err(format!(
            "edges name {} surfaces, header says {count}",
            next_extra
        ));
    }
    if r.at != bytes.len() {
        return Err("edge section length does not match its edges".into());
    }
    Ok(edges)
}

/// The bounce section (all little-endian):
///
/// ```text
/// bounces K u32, gather stride u32, gather rays u32, patch spacing f64, patch rays u32,
/// patch gather rays u32, seed u64,
/// patch count P u32, then per patch: point count (<= PATCH_POINTS, 4) u32, per point its position and
///   its surface normal (3 + 3 f32), the patch's mean normal 3 f32, material count u32, per material: index u32, area f32, base colour 3 f32;
/// four sparse row sets: patch -> patch transfers, patch -> sky bin, gather point -> patch,
///   surface -> gather point; each: rows u32, entries u32, row starts (rows + 1) u32,
///   columns u32 x entries, weights f32 x entries;
/// gather points: count u32, then their surface indices u32;
/// with file flag 32, per patch a byte: 1 where its sky row lists the rays blocked on the way
///   up instead of those that escaped (a patch under open sky), else 0 (files without the flag:
///   every row lists what escaped).
/// ```
pub fn bounce_bytes(b: &ImageBounces) -> Vec<u8> {
    let mut out = Vec::new();
    let p = &b.patches.params;
    for x in [b.bounces, b.image.stride, b.image.rays] {
        put_u32(&mut out, x as u32);
    }
    out.extend_from_slice(&p.spacing.to_le_bytes());
    put_u32(&mut out, p.rays as u32);
    put_u32(&mut out, p.gather_rays as u32);
    out.extend_from_slice(&p.seed.to_le_bytes());
    put_u32(&mut out, b.patches.patches.len() as u32);
    for patch in &b.patches.patches {
        put_u32(&mut out, patch.points.len() as u32);
        for x in patch
            .points
            .iter()
            .zip(&patch.normals)
            .flat_map(|(p, n)| p.to_array().into_iter().chain(n.to_array()))
        {
            put_f32(&mut out, x);
        }
        for x in patch.normal.to_array() {
            put_f32(&mut out, x);
        }
        put_u32(&mut out, patch.materials.len() as u32);
        for &(m, area, base) in &patch.materials {
            put_u32(&mut out, m);
            put_f32(&mut out, area);
            for x in base {
                put_f32(&mut out, x);
            }
        }
    }
    for rows in [&b.patches.transfer, &b.patches.sky, &b.gather, &b.links] {
        put_u32(&mut out, rows.rows() as u32);
        put_u32(&mut out, rows.col.len() as u32);
        for &x in rows.start.iter().chain(&rows.col) {
            put_u32(&mut out, x);
        }
        for &w in &rows.weight {
            put_f32(&mut out, w);
        }
    }
    put_u32(&mut out, b.points.len() as u32);
    for &s in &b.points {
        put_u32(&mut out, s);
    }
    out.extend((0..b.patches.patches.len()).map(|i| b.patches.is_open(i) as u8));
    out
}

/// Parses [`bounce_bytes`] for a view of `surfaces` surfaces (every count checked against
/// the bytes left before anything is allocated for it).
fn read_bounces(
    bytes: &[u8],
    surfaces: usize,
    offset: f32,
    has_open: bool,
) -> std::result::Result<ImageBounces, String> {
    let mut r = Reader { b: bytes, at: 0 };
    let bounces = r.u32()? as usize;
    let stride = r.u32()? as usize;
    let rays = r.u32()? as usize;
    let spacing = r.f64()?;
    let patch_rays = r.u32()? as usize;
    let gather_rays = r.u32()? as usize;
    let seed = r.u64()?;
    let image = ImageParams { stride, rays };
    let params = BounceParams {
        spacing,
        rays: patch_rays,
        gather_rays,
        seed,
        ..BounceParams::default()
    };
    image.check().map_err(|e| e.to_string())?;
    params.check().map_err(|e| e.to_string())?;
    if !(1..=MAX_BOUNCES).contains(&bounces) {
        return Err(format!(
            "{bounces} bounces prepared, not 1 .. {MAX_BOUNCES}"
        ));
    }
    let left = |r: &Reader, n: usize, each: usize| -> std::result::Result<(), String> {
        if n.saturating_mul(each) > r.b.len() - r.at {
            return Err(format!("a count of {n} at byte {} runs past the end", r.at));
        }
        Ok(())
    };
    let count = r.u32()? as usize;
    left(&r, count, 20)?;
    let mut patches = Vec::with_capacity(count);
    for _ in 0..count {
        let k = r.u32()? as usize;
        if k > PATCH_POINTS {
            return Err(format!("a patch with {k} points (at most {PATCH_POINTS})"));
        }
        let (mut points, mut normals) = (Vec::with_capacity(k), Vec::with_capacity(k));
        for _ in 0..k {
            points.push(Vec3::new(r.f32()?, r.f32()?, r.f32()?));
            normals.push(Vec3::new(r.f32()?, r.f32()?, r.f32()?));
        }
        let normal = Vec3::new(r.f32()?, r.f32()?, r.f32()?);
        let m = r.u32()? as usize;
        left(&r, m, 20)?;
        let materials = (0..m)
            .map(|_| Ok((r.u32()?, r.f32()?, [r.f32()?, r.f32()?, r.f32()?])))
            .collect::<std::result::Result<Vec<_>, String>>()?;
        let finite = points
            .iter()
            .chain(&normals)
            .chain([&normal])
            .all(|v| v.is_finite())
            && materials
                .iter()
                .all(|m| m.1.is_finite() && m.2.iter().all(|x| x.is_finite()));
        if !finite {
            return Err("a patch holds a non-finite value".into());
        }
        // Normals are unit (or zero: a degenerate triangle's, a patch's mean of opposite
        // sides); areas and colours not negative.
        let unit = |n: &Vec3| (n.length() - 1.0).abs() < 1e-3 || *n == Vec3::ZERO;
        if !(normals.iter().all(unit) && unit(&normal))
            || materials
                .iter()
                .any(|m| m.1 < 0.0 || m.2.iter().any(|&c| c < 0.0))
        {
            return Err(
                "a patch holds a normal that is not unit length or a negative area or colour"
                    .into(),
            );
        }
        patches.push(Patch {
            points,
            normals,
            normal,
            materials,
        });
    }
    let mut rows = || -> std::result::Result<Rows, String> {
        let n = r.u32()? as usize;
        let e = r.u32()? as usize;
        left(&r, n.saturating_add(1).saturating_add(e), 4)?;
        left(&r, e, 8)?;
        let mut u32s = |k: usize| -> std::result::Result<Vec<u32>, String> {
            (0..k).map(|_| r.u32()).collect()
        };
        let start = u32s(n + 1)?;
        let col = u32s(e)?;
        let weight = (0..e)
            .map(|_| r.f32())
            .collect::<std::result::Result<Vec<_>, String>>()?;
        let rows = Rows { start, col, weight };
        // Every weight is a fraction (of a patch's or a gather point's rays, or a link's
        // share of a pixel), and so is every row's sum.
        if !rows.is_consistent()
            || rows.weight.iter().any(|w| !(0.0..=1.0).contains(w))
            || (0..rows.rows())
                .any(|i| rows.row(i).map(|(_, w)| w as f64).sum::<f64>() > 1.0 + 1e-4)
        {
            return Err("a sparse row set is inconsistent".into());
        }
        Ok(rows)
    };
    let transfer = rows()?;
    let sky = rows()?;
    let gather = rows()?;
    let links = rows()?;
    let n = r.u32()? as usize;
    left(&r, n, 4)?;
    let points = (0..n)
        .map(|_| r.u32())
        .collect::<std::result::Result<Vec<_>, String>>()?;
    let open = if has_open {
        let flags = r.take(count)?;
        if let Some(x) = flags.iter().find(|&&x| x > 1) {
            return Err(format!("an open-sky flag of {x} (0 or 1)"));
        }
        flags.iter().map(|&x| x == 1).collect()
    } else {
        vec![false; count]
    };
    if r.at != bytes.len() {
        return Err(format!(
            "{} unexpected bytes after the section",
            bytes.len() - r.at
        ));
    }
    if links.rows() != surfaces {
        return Err(format!("{} linked surfaces for {surfaces}", links.rows()));
    }
    let out = ImageBounces::from_parts(
        Patches::from_parts(patches, transfer, sky, &open, offset, params),
        points,
        gather,
        links,
        bounces,
        image,
    )
    .map_err(|e| e.to_string())?;
    Ok(out)
}

struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take(&mut self, n: usize) -> std::result::Result<&'a [u8], String> {
        let s = self
            .b
            .get(self.at..self.at + n)
            .ok_or_else(|| format!("truncated at byte {}", self.at))?;
        self.at += n;
        Ok(s)
    }
    fn u32(&mut self) -> std::result::Result<u32, String> {
        Ok(u32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    fn u64(&mut self) -> std::result::Result<u64, String> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    fn f32(&mut self) -> std::result::Result<f32, String> {
        Ok(f32::from_le_bytes(self.take(4)?.try_into().unwrap()))
    }
    fn f64(&mut self) -> std::result::Result<f64, String> {
        Ok(f64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
}

/// Writes `bytes` to `path` through a temporary sibling file that is synced and renamed
/// ([`Error::Output`] names the path).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = temp_sibling(path);
    let result = (|| -> std::io::Result<()> {
        let mut f = fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        fs::rename(&tmp, path)
    })();
    result.map_err(|e| {
        let _ = fs::remove_file(&tmp);
        Error::Output {
            path: path.display().to_string(),
            reason: e.to_string(),
        }
    })
}

/// `dir/.name.tmp-PID-K` next to `path`, unique within the process (K counts calls), so two
/// threads writing the same name never share a temporary file.
pub fn temp_sibling(path: &Path) -> PathBuf {
    static COUNT: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    let k = COUNT.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "out".into());
    path.with_file_name(format!(".{name}.tmp-{}-{k}", std::process::id()))
}

//! glTF 2.0 loading (`.gltf` with external or embedded buffers, and `.glb`) with the `gltf`
//! crate: the default scene's node hierarchy with its transforms, every triangle primitive
//! (triangles, strips and fans; points and lines are skipped), metallic-roughness materials
//! with their base colour textures, and perspective cameras.
//!
//! Not read (and stated here so nobody expects it): metallic-roughness, normal, occlusion and
//! emissive textures, `KHR_texture_transform`, alpha (every surface is opaque), vertex normals
//! (shading uses geometric normals, which is what the band visibility sees too), skins,
//! morph targets and orthographic cameras.

use std::collections::HashSet;
use std::path::Path;

use glam::{DMat3, Mat4, Vec2, Vec3};
use gltf::image::Format;

use super::{Camera, Material, NamedCamera, Scene, Texture, north_rotation};
use crate::{Error, Result};

/// Checks what the `gltf` crate trusts without checking: every mesh primitive's attributes
/// and indices must name existing accessors (gltf-json 1.4.1's validation panics otherwise;
/// found by the `fuzz/` target `scene_bytes`), and every accessor's count must be at least 1
/// (its reader computes `count - 1`; found by the bad-input suite), and every image needs a
/// URI, or a buffer view with a MIME type (`Image::source` unwraps them; found by fuzzing), and
/// a GLB must declare at least its 12-byte header (found by fuzzing), and positions,
/// texture coordinates and indices must have the types the reader assumes (found by fuzzing).
/// Unparseable input passes through, for the crate's own error message.
fn precheck(bytes: &[u8]) -> std::result::Result<(), String> {
    // gltf 1.4.1 subtracts the 12-byte header from the GLB's declared length unchecked.
    if bytes.len() >= 12 && bytes.starts_with(b"glTF") {
        let length = u32::from_le_bytes(bytes[8..12].try_into().expect("4 bytes"));
        if length < 12 {
            return Err(format!(
                "its GLB header declares {length} bytes, less than the header itself"
            ));
        }
    }
    let Ok(g) = gltf::Gltf::from_slice_without_validation(bytes) else {
        return Ok(());
    };
    let root = g.as_json();
    let n = root.accessors.len();
    // gltf 1.4.1 computes `count - 1` and `stride * (count - 1)` unchecked when reading.
    for (i, a) in root.accessors.iter().enumerate() {
        let count = a.count.0;
        if count == 0 || count > 1 << 31 {
            return Err(format!(
                "accessor {i} has count {count} (it must be between 1 and 2^31)"
            ));
        }
    }
    // gltf 1.4.1's `Image::source` unwraps the URI when there is no buffer view, and the MIME
    // type when there is one.
    for (i, img) in root.images.iter().enumerate() {
        match (&img.buffer_view, &img.uri, &img.mime_type) {
            (None, None, _) => {
                return Err(format!("image {i} has neither a URI nor a buffer view"));
            }
            (Some(_), _, None) => {
                return Err(format!(
                    "image {i} is in a buffer view but has no MIME type"
                ));
            }
            _ => {}
        }
    }
    for (mi, mesh) in root.meshes.iter().enumerate() {
        for (pi, prim) in mesh.primitives.iter().enumerate() {
            let refs = prim
                .attributes
                .values()
                .chain(prim.indices.iter())
                .map(|a| a.value());
            for a in refs {
                if a >= n {
                    return Err(format!(
                        "mesh {mi} primitive {pi} refers to accessor {a}, but the file has {n}"
                    ));
                }
            }
            // The reader debug-asserts that the accessor's layout is what it reads.
            use gltf::json::accessor::{ComponentType as C, Type as T};
            use gltf::json::mesh::Semantic;
            use gltf::json::validation::Checked::Valid;
            let kind = |a: usize| {
                let acc = &root.accessors[a];
                let c = match acc.component_type {
                    Valid(c) => Some(c.0),
                    _ => None,
                };
                let t = match acc.type_ {
                    Valid(t) => Some(t),
                    _ => None,
                };
                (t, c)
            };
            for (sem, a) in &prim.attributes {
                let (t, c) = kind(a.value());
                let ok = match sem {
                    Valid(Semantic::Positions) => t == Some(T::Vec3) && c == Some(C::F32),
                    Valid(Semantic::TexCoords(_)) => {
                        t == Some(T::Vec2) && matches!(c, Some(C::F32 | C::U8 | C::U16))
                    }
                    _ => true,
                };
                if !ok {
                    return Err(format!(
                        "mesh {mi} primitive {pi}: accessor {} has the wrong type for its attribute ({t:?} of {c:?})",
                        a.value()
                    ));
                }
            }
            if let Some(a) = &prim.indices {
                let (t, c) = kind(a.value());
                if !(t == Some(T::Scalar) && matches!(c, Some(C::U8 | C::U16 | C::U32))) {
                    return Err(format!(
                        "mesh {mi} primitive {pi}: index accessor {} is {t:?} of {c:?}, not unsigned scalars",
                        a.value()
                    ));
                }
            }
        }
    }
    Ok(())
}

/// The error maker for scene `name`, after checking the north angle.
fn failure(name: &str, north_deg: f64) -> Result<impl Fn(String) -> Error + '_> {
    let fail = move |reason: String| Error::Scene {
        path: name.to_string(),
        reason,
    };
    if !north_deg.is_finite() {
        return Err(fail(format!(
            "north angle {north_deg} is not a finite number"
        )));
    }
    Ok(fail)
}

impl Scene {
    /// Loads a glTF scene and rotates it so that its north (`north_deg` clockwise from its -Z
    /// axis, seen from above) becomes the scene frame's -Z.
    pub fn load(path: &Path, north_deg: f64) -> Result<Self> {
        let name = path.display().to_string();
        let fail = failure(&name, north_deg)?;
        if !path.is_file() {
            return Err(fail("no such file".into()));
        }
        let bytes = std::fs::read(path).map_err(|e| fail(format!("cannot read it: {e}")))?;
        precheck(&bytes).map_err(|r| fail(format!("cannot read it as glTF: {r}")))?;
        let (doc, buffers, images) =
            gltf::import(path).map_err(|e| fail(format!("cannot read it as glTF: {e}")))?;
        Self::from_document(&doc, &buffers, &images, &name, north_deg)
    }

    /// A scene from the bytes of a `.glb` or a `.gltf` with embedded (data URI) buffers;
    /// `name` names it in errors. External files cannot be resolved from bytes alone.
    pub fn from_slice(bytes: &[u8], name: &str, north_deg: f64) -> Result<Self> {
        let fail = failure(name, north_deg)?;
        precheck(bytes).map_err(|r| fail(format!("cannot read it as glTF: {r}")))?;
        let (doc, buffers, images) =
            gltf::import_slice(bytes).map_err(|e| fail(format!("cannot read it as glTF: {e}")))?;
        Self::from_document(&doc, &buffers, &images, name, north_deg)
    }

    fn from_document(
        doc: &gltf::Document,
        buffers: &[gltf::buffer::Data],
        images: &[gltf::image::Data],
        name: &str,
        north_deg: f64,
    ) -> Result<Self> {
        let name = name.to_string();
        let fail = |reason: String| Error::Scene {
            path: name.clone(),
            reason,
        };
        let rot = north_rotation(north_deg);
        let root = Mat4::from_mat3(DMat3::as_mat3(&rot));

        let mut textures = Vec::with_capacity(images.len());
        for (i, img) in images.iter().enumerate() {
            textures.push(decode(img).map_err(|r| fail(format!("image {i}: {r}")))?);
        }

        let mut materials: Vec<Material> = doc
            .materials()
            .enumerate()
            .map(|(i, m)| {
                let pbr = m.pbr_metallic_roughness();
                let f = pbr.base_color_factor();
                Material {
                    name: m
                        .name()
                        .map_or_else(|| format!("material{i}"), str::to_owned),
                    base_color: [f[0], f[1], f[2]],
                    metallic: pbr.metallic_factor().clamp(0.0, 1.0),
                    roughness: pbr.roughness_factor().clamp(0.0, 1.0),
                    texture: pbr
                        .base_color_texture()
                        .map(|t| t.texture().source().index()),
                }
            })
            .collect();
        let default_material = materials.len() as u32;
        materials.push(Material::gltf_default());

        let mut scene = Scene {
            triangles: Vec::new(),
            uvs: Vec::new(),
            triangle_material: Vec::new(),
            materials,
            textures,
            cameras: Vec::new(),
            source: name.clone(),
        };

        // Roots: the default scene's (or the first scene's) nodes; without scenes, every node
        // that is nobody's child.
        let roots: Vec<gltf::Node> = match doc.default_scene().or_else(|| doc.scenes().next()) {
            Some(s) => s.nodes().collect(),
            None => {
                let children: HashSet<usize> = doc
                    .nodes()
                    .flat_map(|n| n.children().map(|c| c.index()))
                    .collect();
                doc.nodes()
                    .filter(|n| !children.contains(&n.index()))
                    .collect()
            }
        };
        let mut stack: Vec<(gltf::Node, Mat4, usize)> =
            roots.into_iter().map(|n| (n, root, 0)).collect();
        while let Some((node, parent, depth)) = stack.pop() {
            if depth > 256 {
                return Err(fail("node hierarchy deeper than 256 levels".into()));
            }
            let m = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
            if let Some(mesh) = node.mesh() {
                for prim in mesh.primitives() {
                    add_primitive(&mut scene, &prim, buffers, m, default_material).map_err(
                        |r| {
                            fail(format!(
                                "mesh {} primitive {}: {r}",
                                mesh.index(),
                                prim.index()
                            ))
                        },
                    )?;
                }
            }
            if let Some(cam) = node.camera()
                && let gltf::camera::Projection::Perspective(p) = cam.projection()
            {
                let eye = m.transform_point3(Vec3::ZERO).as_dvec3();
                let fwd = m.transform_vector3(Vec3::NEG_Z).as_dvec3();
                let up = m.transform_vector3(Vec3::Y).as_dvec3();
                let camera = Camera::new(eye, fwd, up, p.yfov() as f64).map_err(|e| {
                    fail(format!("camera {}: {e}", cam.name().unwrap_or("(unnamed)")))
                })?;
                let name = cam
                    .name()
                    .map_or_else(|| format!("camera{}", cam.index()), str::to_owned);
                scene.cameras.push(NamedCamera { name, camera });
            }
            for c in node.children() {
                stack.push((c, m, depth + 1));
            }
        }
        if scene.triangles.is_empty() {
            return Err(fail("it has no triangles".into()));
        }
        Ok(scene)
    }
}

fn add_primitive(
    scene: &mut Scene,
    prim: &gltf::Primitive,
    buffers: &[gltf::buffer::Data],
    m: Mat4,
    default_material: u32,
) -> std::result::Result<(), String> {
    use gltf::mesh::Mode;
    let mode = prim.mode();
    if !matches!(
        mode,
        Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan
    ) {
        return Ok(());
    }
    let reader = prim.reader(|b| buffers.get(b.index()).map(|d| &d.0[..]));
    let positions: Vec<Vec3> = reader
        .read_positions()
        .ok_or("no POSITION attribute")?
        .map(|p| m.transform_point3(Vec3::from(p)))
        .collect();
    let material = prim.material();
    let tex_set = material
        .pbr_metallic_roughness()
        .base_color_texture()
        .map_or(0, |t| t.tex_coord());
    let uvs: Vec<Vec2> = match reader.read_tex_coords(tex_set) {
        Some(t) => t.into_f32().map(Vec2::from).collect(),
        None => vec![Vec2::ZERO; positions.len()],
    };
    if uvs.len() != positions.len() {
        return Err(format!(
            "{} texture coordinates for {} positions",
            uvs.len(),
            positions.len()
        ));
    }
    let indices: Vec<u32> = match reader.read_indices() {
        Some(i) => i.into_u32().collect(),
        None => (0..positions.len() as u32).collect(),
    };
    if let Some(&bad) = indices.iter().find(|&&i| i as usize >= positions.len()) {
        return Err(format!(
            "index {bad} is out of range ({} vertices)",
            positions.len()
        ));
    }
    let tris: Vec<[u32; 3]> = match mode {
        Mode::Triangles => indices
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect(),
        Mode::TriangleStrip => (2..indices.len())
            .map(|i| {
                if i % 2 == 0 {
                    [indices[i - 2], indices[i - 1], indices[i]]
                } else {
                    [indices[i - 1], indices[i - 2], indices[i]]
                }
            })
            .collect(),
        _ => (2..indices.len())
            .map(|i| [indices[0], indices[i - 1], indices[i]])
            .collect(),
    };
    let mat = material.index().map_or(default_material, |i| i as u32);
    for t in tris {
        let [a, b, c] = t.map(|i| i as usize);
        scene
            .triangles
            .push([positions[a], positions[b], positions[c]]);
        scene.uvs.push([uvs[a], uvs[b], uvs[c]]);
        scene.triangle_material.push(mat);
    }
    Ok(())
}

/// sRGB transfer function, decoded to linear.
fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

fn decode(img: &gltf::image::Data) -> std::result::Result<Texture, String> {
    let (w, h) = (img.width as usize, img.height as usize);
    let (channels, bytes) = match img.format {
        Format::R8 => (1, 1),
        Format::R8G8 => (2, 1),
        Format::R8G8B8 => (3, 1),
        Format::R8G8B8A8 => (4, 1),
        Format::R16 => (1, 2),
        Format::R16G16 => (2, 2),
        Format::R16G16B16 => (3, 2),
        Format::R16G16B16A16 => (4, 2),
        Format::R32G32B32FLOAT => (3, 4),
        Format::R32G32B32A32FLOAT => (4, 4),
    };
    let stride = channels * bytes;
    if img.pixels.len() != w * h * stride {
        return Err(format!(
            "{} bytes for {w}x{h} pixels of {stride} bytes",
            img.pixels.len()
        ));
    }
    let value = |p: &[u8], c: usize| -> f32 {
        let o = c * bytes;
        match bytes {
            1 => srgb_to_linear(p[o] as f32 / 255.0),
            2 => srgb_to_linear(u16::from_le_bytes([p[o], p[o + 1]]) as f32 / 65535.0),
            // Float images are linear already.
            _ => f32::from_le_bytes([p[o], p[o + 1], p[o + 2], p[o + 3]]),
        }
    };
    let texels = img
        .pixels
        .chunks_exact(stride)
        .map(|p| {
            if channels < 3 {
                [value(p, 0); 3]
            } else {
                [value(p, 0), value(p, 1), value(p, 2)]
            }
        })
        .collect();
    Ok(Texture::new(w, h, texels))
}

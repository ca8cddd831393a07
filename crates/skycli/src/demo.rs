//! The bundled demo scene (`assets/demo.glb`), generated here so it can be rebuilt and
//! reviewed: `skycli make-demo -o assets/demo.glb`. A test checks that the committed file is
//! byte-for-byte what this code writes.
//!
//! Scene frame (metres, +Y up, +X east, -Z north), on a 2 km square of paving (it reaches the
//! horizon of every camera):
//! * a courtyard building, 30 x 30 m, 12 m high, around a 14 x 14 m courtyard (brick);
//! * a street canyon: two 50 m long blocks, 18 m and 15 m high, 8 m apart (concrete);
//! * a 45 m tower (plaster) whose south facade is glossy metal (glTF metallic 1, roughness 0.3);
//! * cameras `overview`, `street` (down the canyon, looking north) and `courtyard`.

use anyhow::{Context, Result};
use serde_json::{Value, json};
use std::path::Path;

/// One primitive's vertices and triangles.
#[derive(Default)]
struct Mesh {
    positions: Vec<[f32; 3]>,
    uvs: Vec<[f32; 2]>,
    indices: Vec<u32>,
}

impl Mesh {
    /// A planar quad `a b c d` (counter-clockwise seen from its front), texture coordinates
    /// from world position / `tile` metres.
    fn quad(&mut self, q: [[f32; 3]; 4], uv_axes: (usize, usize), tile: f32) {
        let base = self.positions.len() as u32;
        for p in q {
            self.positions.push(p);
            self.uvs.push([p[uv_axes.0] / tile, p[uv_axes.1] / tile]);
        }
        self.indices
            .extend_from_slice(&[base, base + 1, base + 2, base, base + 2, base + 3]);
    }
}

/// Faces of an axis-aligned box `[x0, x1] x [0, h] x [z0, z1]`.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Face {
    North,
    South,
    East,
    West,
    Roof,
}

fn box_faces(m: &mut Mesh, x: (f32, f32), z: (f32, f32), h: f32, faces: &[Face]) {
    let (x0, x1, z0, z1) = (x.0, x.1, z.0, z.1);
    for f in faces {
        match f {
            // Outward normal -Z.
            Face::North => m.quad(
                [[x1, 0.0, z0], [x0, 0.0, z0], [x0, h, z0], [x1, h, z0]],
                (0, 1),
                3.0,
            ),
            Face::South => m.quad(
                [[x0, 0.0, z1], [x1, 0.0, z1], [x1, h, z1], [x0, h, z1]],
                (0, 1),
                3.0,
            ),
            Face::East => m.quad(
                [[x1, 0.0, z1], [x1, 0.0, z0], [x1, h, z0], [x1, h, z1]],
                (2, 1),
                3.0,
            ),
            Face::West => m.quad(
                [[x0, 0.0, z0], [x0, 0.0, z1], [x0, h, z1], [x0, h, z0]],
                (2, 1),
                3.0,
            ),
            Face::Roof => m.quad(
                [[x0, h, z1], [x1, h, z1], [x1, h, z0], [x0, h, z0]],
                (0, 2),
                3.0,
            ),
        }
    }
}

const ALL: [Face; 5] = [Face::North, Face::South, Face::East, Face::West, Face::Roof];

/// A 64 x 64 paving texture: 16-pixel slabs with 2-pixel joints and a slight variation per
/// slab, as sRGB PNG bytes.
fn paving_png() -> Result<Vec<u8>> {
    let mut img = image::RgbImage::new(64, 64);
    for (x, y, p) in img.enumerate_pixels_mut() {
        let slab = (x / 16) * 7 + (y / 16) * 13;
        let joint = x % 16 < 2 || y % 16 < 2;
        let v = if joint {
            95
        } else {
            150 + (slab % 5) as u8 * 8
        };
        *p = image::Rgb([v, v - 4, v - 10]);
    }
    let mut out = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
        .context("encoding the paving texture")?;
    Ok(out)
}

/// The demo scene as GLB bytes.
pub fn glb() -> Result<Vec<u8>> {
    // (material name, mesh)
    let mut ground = Mesh::default();
    ground.quad(
        [
            [-1000.0, 0.0, 1000.0],
            [1000.0, 0.0, 1000.0],
            [1000.0, 0.0, -1000.0],
            [-1000.0, 0.0, -1000.0],
        ],
        (0, 2),
        4.0,
    );
    let mut brick = Mesh::default();
    // Courtyard building x in [-45, -15], z in [-25, 5], courtyard [-38, -22] x [-18, -2].
    box_faces(&mut brick, (-45.0, -15.0), (-25.0, -18.0), 12.0, &ALL);
    box_faces(&mut brick, (-45.0, -15.0), (-2.0, 5.0), 12.0, &ALL);
    box_faces(
        &mut brick,
        (-45.0, -38.0),
        (-18.0, -2.0),
        12.0,
        &[Face::West, Face::East, Face::Roof],
    );
    box_faces(
        &mut brick,
        (-22.0, -15.0),
        (-18.0, -2.0),
        12.0,
        &[Face::West, Face::East, Face::Roof],
    );
    let mut concrete = Mesh::default();
    box_faces(&mut concrete, (-5.0, 3.0), (0.0, 50.0), 18.0, &ALL);
    box_faces(&mut concrete, (11.0, 19.0), (0.0, 50.0), 15.0, &ALL);
    let mut plaster = Mesh::default();
    box_faces(
        &mut plaster,
        (25.0, 35.0),
        (-35.0, -25.0),
        45.0,
        &[Face::North, Face::East, Face::West, Face::Roof],
    );
    let mut metal = Mesh::default();
    box_faces(
        &mut metal,
        (25.0, 35.0),
        (-35.0, -25.0),
        45.0,
        &[Face::South],
    );

    let materials = json!([
        {"name": "paving", "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 1.0],
            "baseColorTexture": {"index": 0}, "metallicFactor": 0.0, "roughnessFactor": 0.9}},
        {"name": "brick", "pbrMetallicRoughness": {"baseColorFactor": [0.42, 0.22, 0.15, 1.0],
            "metallicFactor": 0.0, "roughnessFactor": 0.85}},
        {"name": "concrete", "pbrMetallicRoughness": {"baseColorFactor": [0.55, 0.55, 0.52, 1.0],
            "metallicFactor": 0.0, "roughnessFactor": 0.9}},
        {"name": "plaster", "pbrMetallicRoughness": {"baseColorFactor": [0.75, 0.73, 0.68, 1.0],
            "metallicFactor": 0.0, "roughnessFactor": 0.7}},
        {"name": "metal", "pbrMetallicRoughness": {"baseColorFactor": [0.91, 0.92, 0.92, 1.0],
            "metallicFactor": 1.0, "roughnessFactor": 0.3}}
    ]);
    let meshes = [
        ("ground", 0, ground),
        ("courtyard", 1, brick),
        ("canyon", 2, concrete),
        ("tower", 3, plaster),
        ("tower_south_facade", 4, metal),
    ];

    let mut bin: Vec<u8> = Vec::new();
    let mut views: Vec<Value> = Vec::new();
    let mut accessors: Vec<Value> = Vec::new();
    let mut push_view = |bin: &mut Vec<u8>, bytes: &[u8], target: Option<u32>| -> usize {
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let mut v = json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": bytes.len()});
        if let Some(t) = target {
            v["target"] = json!(t);
        }
        bin.extend_from_slice(bytes);
        views.push(v);
        views.len() - 1
    };
    let mut gltf_meshes = Vec::new();
    for (name, material, m) in &meshes {
        let pos: Vec<u8> = m
            .positions
            .iter()
            .flatten()
            .flat_map(|x| x.to_le_bytes())
            .collect();
        let uv: Vec<u8> = m
            .uvs
            .iter()
            .flatten()
            .flat_map(|x| x.to_le_bytes())
            .collect();
        let idx: Vec<u8> = m.indices.iter().flat_map(|x| x.to_le_bytes()).collect();
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for p in &m.positions {
            for k in 0..3 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let vp = push_view(&mut bin, &pos, Some(34962));
        let vu = push_view(&mut bin, &uv, Some(34962));
        let vi = push_view(&mut bin, &idx, Some(34963));
        let a = accessors.len();
        accessors.push(
            json!({"bufferView": vp, "componentType": 5126, "count": m.positions.len(),
            "type": "VEC3", "min": lo, "max": hi}),
        );
        accessors.push(
            json!({"bufferView": vu, "componentType": 5126, "count": m.uvs.len(), "type": "VEC2"}),
        );
        accessors.push(json!({"bufferView": vi, "componentType": 5125, "count": m.indices.len(), "type": "SCALAR"}));
        gltf_meshes.push(
            json!({"name": name, "primitives": [{"attributes": {"POSITION": a, "TEXCOORD_0": a + 1},
            "indices": a + 2, "material": material}]}),
        );
    }
    let png = paving_png()?;
    let png_view = push_view(&mut bin, &png, None);
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }

    // Cameras: glTF cameras look down their node's -Z; rotations as quaternions.
    let look = |eye: [f32; 3], target: [f32; 3]| -> Vec<f32> {
        let e = glam::Vec3::from(eye);
        let f = (glam::Vec3::from(target) - e).normalize();
        let r = f.cross(glam::Vec3::Y).normalize();
        let u = r.cross(f);
        let m = glam::Mat3::from_cols(r, u, -f);
        glam::Quat::from_mat3(&m).to_array().to_vec()
    };
    let cams = [
        ("overview", [40.0, 60.0, 95.0], [-5.0, 6.0, -10.0], 50.0f32),
        ("street", [7.0, 1.7, 58.0], [7.0, 8.0, 0.0], 60.0),
        ("courtyard", [-30.0, 1.7, -4.0], [-30.0, 7.0, -18.0], 75.0),
    ];
    let mut nodes: Vec<Value> = (0..meshes.len())
        .map(|i| json!({"name": meshes[i].0, "mesh": i}))
        .collect();
    let mut cameras = Vec::new();
    for (i, (name, eye, target, fov)) in cams.iter().enumerate() {
        cameras.push(json!({"name": name, "type": "perspective",
            "perspective": {"yfov": fov.to_radians(), "znear": 0.1, "aspectRatio": 1.2190476}}));
        nodes.push(json!({"name": format!("camera_{name}"), "camera": i,
            "translation": eye, "rotation": look(*eye, *target)}));
    }
    let doc = json!({
        "asset": {"version": "2.0", "generator": "skycli make-demo"},
        "scene": 0,
        "scenes": [{"name": "demo", "nodes": (0..nodes.len()).collect::<Vec<_>>()}],
        "nodes": nodes,
        "meshes": gltf_meshes,
        "materials": materials,
        "cameras": cameras,
        "textures": [{"source": 0, "sampler": 0}],
        "samplers": [{"wrapS": 10497, "wrapT": 10497}],
        "images": [{"bufferView": png_view, "mimeType": "image/png", "name": "paving"}],
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": bin.len()}],
    });
    let mut js = serde_json::to_vec(&doc)?;
    while !js.len().is_multiple_of(4) {
        js.push(b' ');
    }
    let total = 12 + 8 + js.len() + 8 + bin.len();
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(js.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&js);
    out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    out.extend_from_slice(b"BIN\0");
    out.extend_from_slice(&bin);
    Ok(out)
}

/// `skycli make-demo -o FILE`.
pub fn run(out: &Path) -> Result<()> {
    let bytes = glb()?;
    skycore::io::skyb::write_atomic(out, &bytes)?;
    eprintln!("wrote {} ({} bytes)", out.display(), bytes.len());
    Ok(())
}

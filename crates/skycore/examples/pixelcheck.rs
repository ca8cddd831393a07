//! One pixel's sky view, three ways: band visibility by plane slicing (at each accuracy
//! preset), and a dense hemisphere of occlusion rays; prints the cosine-weighted visible sky
//! fraction of each and where rays and planes disagree (the judge check of docs/visibility.md).
//!
//! `cargo run --release -p skycore --example pixelcheck -- SCENE EX,EY,EZ TX,TY,TZ FOV W H PX PY [K]`
use glam::{DVec3, Vec3A};
use skycore::basis::{BandLayout, Visibility, basis_vector, dot};
use skycore::brdf::{Brdf, GltfPbr};
use skycore::frame::LocalFrame;
use skycore::frame::{SHARED, shared};
use skycore::pipeline::gbuffer::{GBuffer, SKY};
use skycore::pipeline::precompute::{Accuracy, point_visibility};
use skycore::reference::{ReferenceParams, integrate};
use skycore::scene::{Camera, Scene, Tracer};
use skycore::sky::{Sky, SkyModel, Sun};
use skycore::weights::{Integrand, compute};
use std::f64::consts::PI;

fn v3(s: &str) -> DVec3 {
    let v: Vec<f64> = s.split(',').map(|x| x.parse().unwrap()).collect();
    DVec3::new(v[0], v[1], v[2])
}

/// `∫ H (n·s) dω / pi` over a visibility (midpoint rule inside each visible rectangle).
fn fraction(vis: &Visibility, n: DVec3) -> f64 {
    let mut total = 0.0;
    for b in &vis.bands {
        let kd = 8;
        for i in 0..kd {
            let d = b.d_lo + (i as f64 + 0.5) * (b.d_hi - b.d_lo) / kd as f64;
            for &(a0, a1) in &b.sections {
                let ka = 64;
                for j in 0..ka {
                    let a = a0 + (j as f64 + 0.5) * (a1 - a0) / ka as f64;
                    let s = SHARED.to_local(SHARED.direction(a, d));
                    total +=
                        n.dot(s) * a.sin() * (a1 - a0) / ka as f64 * (b.d_hi - b.d_lo) / kd as f64;
                }
            }
        }
    }
    total / PI
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let scene = Scene::load(std::path::Path::new(&a[1]), 0.0).unwrap();
    let tracer = Tracer::new(&scene).unwrap();
    let (eye, target) = (v3(&a[2]), v3(&a[3]));
    let fov: f64 = a[4].parse().unwrap();
    let (w, h): (usize, usize) = (a[5].parse().unwrap(), a[6].parse().unwrap());
    let (px, py): (usize, usize) = (a[7].parse().unwrap(), a[8].parse().unwrap());
    let k: usize = a.get(9).map_or(1024, |s| s.parse().unwrap());
    let cam = Camera::new(eye, target - eye, DVec3::Y, fov.to_radians()).unwrap();
    let g = GBuffer::trace(&scene, &tracer, cam, w, h).unwrap();
    let si = g.index[py * w + px];
    assert!(si != SKY, "pixel shows the sky");
    let s = g.surfaces[si as usize];
    let n = s.normal.as_dvec3().normalize();
    let ns = shared(n);
    let offset = scene.ray_offset();
    println!(
        "pixel ({px}, {py}): pos {} normal {} offset {offset}",
        s.pos, s.normal
    );
    let mut vis_final = None;
    for acc in [Accuracy::Draft, Accuracy::Balanced, Accuracy::Final] {
        let layout = BandLayout::uniform(acc.bands()).unwrap();
        let (vis, work) =
            point_visibility(&tracer, s.pos, s.normal, offset, &layout, acc.visibility()).unwrap();
        println!(
            "planes {:>8}: visible sky fraction {:.6} ({} bands, {work} nodes)",
            acc.name(),
            fraction(&vis, ns),
            vis.bands.len()
        );
        vis_final = Some(vis);
    }
    let vis = vis_final.unwrap();
    // The pixel's sky light (CIE 12, sun 50 / 210, the glTF default material), by dense rays
    // here and below by the reference quadrature over the same visibility and the basis.
    let sky = Sky::new(
        SkyModel::Cie(12),
        Sun::from_degrees(50.0, 210.0).unwrap(),
        10000.0,
    )
    .unwrap();
    let brdf = Brdf::Gltf(GltfPbr::new(1.0, 1.0, 1.0).unwrap());
    let frame = LocalFrame::new(n).unwrap();
    let view = (eye - s.pos.as_dvec3()).normalize();
    let vl = frame.to_local(view);
    // Dense rays over the shared-frame sky: K x K midpoints of (a, d), one ray each.
    let origin = Vec3A::from(s.pos + s.normal * offset);
    let (mut f_rays, mut leak, mut hidden, mut truth) = (0.0, 0.0, 0.0, 0.0);
    let mut examples = Vec::new();
    let hstep = PI / k as f64;
    for i in 0..k {
        let d = (i as f64 + 0.5) * hstep;
        for j in 0..k {
            let aa = (j as f64 + 0.5) * hstep;
            let dir = SHARED.direction(aa, d);
            let l = frame.to_local(dir);
            if l.z <= 0.0 {
                continue;
            }
            let dw = aa.sin() * hstep * hstep;
            let wgt = l.z * dw / PI;
            let ray = tracer.sees_sky(origin, Vec3A::from(dir.as_vec3()));
            let plane = vis.is_visible(aa, d);
            if ray {
                f_rays += wgt;
                truth += brdf.eval(l, vl) * sky.luminance(dir) * l.z * dw;
            }
            if ray && !plane {
                leak += wgt;
                if examples.len() < 5 {
                    examples.push((aa, d, dir));
                }
            }
            if !ray && plane {
                hidden += wgt;
            }
        }
    }
    println!("rays ({k} x {k}): visible sky fraction {f_rays:.6}");
    println!(
        "rays see sky where planes say blocked: {leak:.6}; planes see sky where rays are blocked: {hidden:.6}"
    );
    for (aa, d, dir) in examples {
        println!("  leak at a {aa:.4} d {d:.4}: direction {dir}");
    }
    let it = Integrand::new(frame, view, &sky, &brdf);
    let reference = integrate(&it, &vis, ReferenceParams::default()).unwrap();
    println!(
        "sky light: dense rays {truth:.4}, quadrature over the final visibility {reference:.4} cd/m^2"
    );
    for nn in [10, 16, 24, 32] {
        let w = compute(&it, nn, None).unwrap();
        let b = basis_vector(&vis, nn).unwrap();
        println!("  basis N {nn}: {:.4}", dot(&w.values, &b));
    }
}

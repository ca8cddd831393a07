//! Cost model of the exact band visibility on a scene: lines per pixel, BVH nodes tested per
//! line, triangles cut and intervals kept, for every surface pixel of a small view.
//!
//! `cargo run --release -p skycore --example fanstat -- SCENE EX,EY,EZ TX,TY,TZ FOV W H [draft|balanced|final]`;
//! `UNMERGED=1`: every triangle its own occluder (coplanar faces not merged).
use glam::{DVec3, Vec3A};
use skycore::basis::BandLayout;
use skycore::basis::tangent_section;
use skycore::frame::{SHARED, shared};
use skycore::pipeline::gbuffer::GBuffer;
use skycore::pipeline::precompute::Accuracy;
use skycore::scene::fan::FanWork;
use skycore::scene::{Camera, Scene, Tracer};
use skycore::visibility::{LineFn, adaptive_lines};
use std::time::Instant;

fn v3(s: &str) -> DVec3 {
    let v: Vec<f64> = s.split(',').map(|x| x.parse().unwrap()).collect();
    DVec3::new(v[0], v[1], v[2])
}

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let scene = Scene::load(std::path::Path::new(&a[1]), 0.0).unwrap();
    let t0 = Instant::now();
    let tracer = if std::env::var("UNMERGED").is_ok() {
        Tracer::unmerged(&scene).unwrap()
    } else {
        Tracer::new(&scene).unwrap()
    };
    let t_bvh = t0.elapsed().as_secs_f64();
    let (eye, target) = (v3(&a[2]), v3(&a[3]));
    let fov: f64 = a[4].parse().unwrap();
    let (w, h): (usize, usize) = (a[5].parse().unwrap(), a[6].parse().unwrap());
    let acc = match a.get(7).map(|s| s.as_str()) {
        Some("draft") => Accuracy::Draft,
        Some("final") => Accuracy::Final,
        _ => Accuracy::Balanced,
    };
    let cam = Camera::new(eye, target - eye, DVec3::Y, fov.to_radians()).unwrap();
    let g = GBuffer::trace(&scene, &tracer, cam, w, h).unwrap();
    let layout = BandLayout::uniform(acc.bands()).unwrap();
    let offset = scene.ray_offset();
    let t1 = Instant::now();
    let mut total = FanWork::default();
    let (mut lines, mut bands) = (0usize, 0usize);
    for s in &g.surfaces {
        let frame = SHARED;
        let ns = shared(s.normal.as_dvec3().normalize());
        let origin = Vec3A::from(s.pos + s.normal * offset);
        let x = Vec3A::from(frame.x.as_vec3());
        let mut work = FanWork::default();
        let mut hint = Vec::new();
        let hinted = std::env::var("NOHINT").is_err();
        let mut f = |d: f64| {
            let u = frame.y * d.cos() + frame.z * d.sin();
            let (sec, wk) = if hinted {
                let keep = tangent_section(ns, d);
                tracer.slice_sections_hinted(origin, x, Vec3A::from(u.as_vec3()), keep, &mut hint)
            } else {
                tracer.slice_sections(origin, x, Vec3A::from(u.as_vec3()))
            };
            work += wk;
            (sec, 1)
        };
        let line: &mut LineFn<'_> = &mut f;
        let (vis, n) = adaptive_lines(s.normal.as_dvec3(), &layout, acc.adaptive(), line);
        lines += n;
        bands += vis.bands.len();
        total += work;
    }
    let dt = t1.elapsed().as_secs_f64();
    let px = g.surfaces.len() as f64;
    println!(
        "{} triangles, {} occluders; {} surfaces, BVH {:.2} s, visibility {:.2} s ({:.1} us a pixel, 1 thread): {:.1} lines a pixel, {:.1} bands a pixel, {:.0} nodes a line, {:.1} cuts a line, {:.1} intervals a line",
        scene.triangles.len(),
        tracer.fan_occluders(),
        g.surfaces.len(),
        t_bvh,
        dt,
        1e6 * dt / px,
        lines as f64 / px,
        bands as f64 / px,
        total.nodes as f64 / lines as f64,
        total.cuts as f64 / lines as f64,
        total.intervals as f64 / lines as f64
    );
}

//! Scaling: precompute and relight time against pixels, triangles (a generated city) and N.

#[allow(unused_imports)]
use super::*;

/// A generated city: a ground square and a `k x k` grid of boxes whose faces are subdivided
/// `s x s`: `2 + 10 k^2 s^2` triangles.
pub fn city(k: usize, s: usize) -> Scene {
    let mut tris: Vec<[Vec3; 3]> = Vec::new();
    let r = 10.0 * k as f32;
    tris.push([
        Vec3::new(-r, 0.0, -r),
        Vec3::new(-r, 0.0, r),
        Vec3::new(r, 0.0, r),
    ]);
    tris.push([
        Vec3::new(-r, 0.0, -r),
        Vec3::new(r, 0.0, r),
        Vec3::new(r, 0.0, -r),
    ]);
    let mut quad = |o: Vec3, u: Vec3, v: Vec3| {
        for i in 0..s {
            for j in 0..s {
                let (a, b) = (i as f32 / s as f32, (i + 1) as f32 / s as f32);
                let (c, d) = (j as f32 / s as f32, (j + 1) as f32 / s as f32);
                let p = |x: f32, y: f32| o + u * x + v * y;
                tris.push([p(a, c), p(b, c), p(b, d)]);
                tris.push([p(a, c), p(b, d), p(a, d)]);
            }
        }
    };
    for bx in 0..k {
        for bz in 0..k {
            let x = -r + 20.0 * bx as f32 + 5.0;
            let z = -r + 20.0 * bz as f32 + 5.0;
            let hgt = 8.0 + ((bx * 7 + bz * 13) % 5) as f32 * 6.0;
            let (w, dz) = (10.0, 10.0);
            let (x0, x1, z0, z1) = (x, x + w, z, z + dz);
            // Four walls (outward) and a roof.
            quad(
                Vec3::new(x0, 0.0, z1),
                Vec3::new(w, 0.0, 0.0),
                Vec3::new(0.0, hgt, 0.0),
            );
            quad(
                Vec3::new(x1, 0.0, z0),
                Vec3::new(-w, 0.0, 0.0),
                Vec3::new(0.0, hgt, 0.0),
            );
            quad(
                Vec3::new(x0, 0.0, z0),
                Vec3::new(0.0, 0.0, dz),
                Vec3::new(0.0, hgt, 0.0),
            );
            quad(
                Vec3::new(x1, 0.0, z1),
                Vec3::new(0.0, 0.0, -dz),
                Vec3::new(0.0, hgt, 0.0),
            );
            quad(
                Vec3::new(x0, hgt, z1),
                Vec3::new(w, 0.0, 0.0),
                Vec3::new(0.0, 0.0, -dz),
            );
        }
    }
    let mut scene = Scene::from_triangles(tris, Material::gltf_default());
    scene.source = format!("city {k}x{k}, {s}x{s} per face");
    scene
}

pub(super) fn scaling(out: &Path, scene_path: &Path) -> Result<()> {
    let mut t = Table::new(&[
        "series",
        "x",
        "triangles",
        "surface_pixels",
        "N",
        "lines",
        "precompute_s",
        "relight_ms",
    ]);
    let mut pix_pre = Vec::new();
    let mut pix_rel = Vec::new();
    for (w, h) in [(64, 52), (128, 105), (256, 210), (512, 420)] {
        let v = open_view(scene_path, w, h)?;
        let (b, pre) = basis(&v, 10, 32)?;
        let (_, rel, _) = relight(
            &v,
            &b,
            &scene_shadings(&v.scene),
            &lighting(40.0, 200.0, 10)?,
            None,
            1.0,
        )?;
        let s = v.gbuffer.surfaces.len();
        t.row(vec![
            "pixels".into(),
            format!("{w}x{h}"),
            v.scene.triangles.len().to_string(),
            s.to_string(),
            "10".into(),
            format!("{:?}", LineMethod::auto()),
            format!("{pre:.2}"),
            format!("{:.1}", rel * 1e3),
        ]);
        pix_pre.push((s as f64, pre));
        pix_rel.push((s as f64, rel));
    }
    write_svg(
        out,
        "scaling_pixels",
        &svg_chart(
            "Cost vs surface pixels (demo, N = 10, 32 bands)",
            "surface pixels",
            "seconds",
            (true, true),
            &[
                ("precompute".into(), pix_pre),
                ("relight (glTF)".into(), pix_rel),
            ],
        ),
    )?;
    // Triangles: a generated city seen from above, 96 x 80 pixels.
    let mut tri_series: Vec<(String, Vec<(f64, f64)>)> = vec![
        ("precompute, rays".into(), vec![]),
        ("precompute, planes".into(), vec![]),
        ("precompute, planes (triangles unmerged)".into(), vec![]),
        ("BVH build".into(), vec![]),
    ];
    for (k, s) in [(10usize, 1usize), (10, 2), (10, 3), (10, 10), (10, 32)] {
        let scene = city(k, s);
        let t0 = Instant::now();
        let tracer = Tracer::new(&scene)?;
        let bvh = t0.elapsed().as_secs_f64();
        let r = 10.0 * k as f64;
        let camera = Camera::look_at(DVec3::new(0.6 * r, 0.9 * r, 1.4 * r), DVec3::ZERO, 50.0)?;
        let g = GBuffer::trace(&scene, &tracer, camera, 96, 80)?;
        let mut v = TracedView {
            scene,
            tracer,
            gbuffer: g,
        };
        let n = v.scene.triangles.len();
        eprintln!(
            "city {k}x{k}, {s}x{s}: {n} triangles, {} band-line occluders",
            v.tracer.fan_occluders()
        );
        // Both line methods at every size, and the planes with every triangle cut on its own
        // (coplanar faces not merged): the culled plane query's cost follows what is visible,
        // not what the plane cuts.
        for (m, merged) in [
            (LineMethod::Rays, true),
            (LineMethod::Planes, true),
            (LineMethod::Planes, false),
        ] {
            if !merged {
                v.tracer = Tracer::unmerged(&v.scene)?;
            }
            let (b, pre) = basis_with(&v, 10, 32, m)?;
            let light = lighting(40.0, 200.0, 10)?;
            let (_, rel, _) = relight(&v, &b, &scene_shadings(&v.scene), &light, None, 1.0)?;
            t.row(vec![
                "triangles".into(),
                format!("{k}x{k} boxes, {s}x{s}"),
                n.to_string(),
                v.gbuffer.surfaces.len().to_string(),
                "10".into(),
                if merged {
                    format!("{m:?}")
                } else {
                    format!("{m:?}, triangles unmerged")
                },
                format!("{pre:.2}"),
                format!("{:.1}", rel * 1e3),
            ]);
            let series = match (m, merged) {
                (LineMethod::Rays, _) => 0,
                (_, true) => 1,
                _ => 2,
            };
            tri_series[series].1.push((n as f64, pre));
        }
        t.row(vec![
            "BVH build".into(),
            format!("{k}x{k} boxes, {s}x{s}"),
            n.to_string(),
            "-".into(),
            "-".into(),
            "-".into(),
            format!("{bvh:.2}"),
            "-".into(),
        ]);
        tri_series[3].1.push((n as f64, bvh));
    }
    write_svg(
        out,
        "scaling_triangles",
        &svg_chart(
            "Precompute vs triangles (generated city, 96 x 80, N = 10)",
            "triangles",
            "seconds",
            (true, true),
            &tri_series,
        ),
    )?;
    // Relight vs N (demo 256 x 210).
    let v = open_view(scene_path, 256, 210)?;
    let (b, _) = basis(&v, 32, 32)?;
    let mut rel_n = Vec::new();
    for n in [2usize, 4, 8, 10, 16, 24, 32] {
        let (_, rel, _) = relight(
            &v,
            &b,
            &lambert_shadings(&v.scene),
            &lighting(40.0, 200.0, n)?,
            None,
            1.0,
        )?;
        t.row(vec![
            "relight vs n (diffuse, N = 32 stored)".into(),
            n.to_string(),
            v.scene.triangles.len().to_string(),
            v.gbuffer.surfaces.len().to_string(),
            n.to_string(),
            "-".into(),
            "-".into(),
            format!("{:.1}", rel * 1e3),
        ]);
        rel_n.push((n as f64, rel * 1e3));
    }
    write_svg(
        out,
        "scaling_relight_degree",
        &svg_chart(
            "Relight time vs degree n (demo 256 x 210, diffuse)",
            "degree n",
            "milliseconds",
            (false, false),
            &[("relight".into(), rel_n)],
        ),
    )?;
    t.write(out, "scaling", "Scaling of precompute and relight cost")
}

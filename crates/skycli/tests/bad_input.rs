//! The bad-input suite (hardening): every flag at and beyond its range, malformed sensor
//! files, non-finite and degenerate geometry, huge coordinates, empty and sky-less scenes, and
//! image sizes from 1x1 to 8192x8192. Bad input gives one line on stderr naming what is wrong
//! and exit status 1 (2 for flags clap itself rejects), never a panic and never an output file.

use std::path::{Path, PathBuf};

mod common;

use common::{refuse, skycli};

fn s(v: &[&str]) -> Vec<String> {
    v.iter().map(|x| x.to_string()).collect()
}

fn scratch(name: &str) -> PathBuf {
    common::scratch("bad", name)
}

fn demo() -> String {
    common::asset("demo.glb")
}

/// A `.gltf` with one mesh of `triangles` (positions inline as a base64 data URI) and a
/// level camera at `eye` turned towards the origin (`gltf_at` for another target).
fn gltf(dir: &Path, name: &str, triangles: &[[[f32; 3]; 3]], eye: [f32; 3]) -> String {
    gltf_at(dir, name, triangles, eye, [0.0; 3])
}

fn gltf_at(
    dir: &Path,
    name: &str,
    triangles: &[[[f32; 3]; 3]],
    eye: [f32; 3],
    target: [f32; 3],
) -> String {
    let mut bytes = Vec::new();
    let (mut lo, mut hi) = ([f32::MAX; 3], [f32::MIN; 3]);
    for t in triangles {
        for v in t {
            for k in 0..3 {
                bytes.extend_from_slice(&v[k].to_le_bytes());
                if v[k].is_finite() {
                    lo[k] = lo[k].min(v[k]);
                    hi[k] = hi[k].max(v[k]);
                }
            }
        }
    }
    let count = triangles.len() * 3;
    // The camera node looks along its -Z: place it at `eye` turned to face the origin.
    let yaw = (eye[0] - target[0]).atan2(eye[2] - target[2]);
    let (sy, cy) = ((yaw / 2.0).sin(), (yaw / 2.0).cos());
    let num = |x: f32| {
        if x.is_finite() {
            format!("{x}")
        } else {
            "0".into()
        }
    };
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0,1]}}],
"nodes":[{{"mesh":0}},{{"camera":0,"translation":[{},{},{}],"rotation":[0,{sy},0,{cy}],"name":"cam"}}],
"cameras":[{{"type":"perspective","name":"cam","perspective":{{"yfov":0.9,"znear":0.01}}}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}}}}]}}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":{count},"type":"VEC3","min":[{},{},{}],"max":[{},{},{}]}}],
"bufferViews":[{{"buffer":0,"byteLength":{}}}],
"buffers":[{{"byteLength":{},"uri":"data:application/octet-stream;base64,{}"}}]}}"#,
        eye[0],
        eye[1],
        eye[2],
        num(lo[0]),
        num(lo[1]),
        num(lo[2]),
        num(hi[0]),
        num(hi[1]),
        num(hi[2]),
        bytes.len(),
        bytes.len(),
        base64(&bytes)
    );
    let p = dir.join(name);
    std::fs::write(&p, json).unwrap();
    p.display().to_string()
}

fn base64(b: &[u8]) -> String {
    const T: &[u8] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::new();
    for c in b.chunks(3) {
        let n = (c[0] as u32) << 16
            | (*c.get(1).unwrap_or(&0) as u32) << 8
            | *c.get(2).unwrap_or(&0) as u32;
        for k in 0..4 {
            if k <= c.len() {
                out.push(T[(n >> (18 - 6 * k) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

/// A ground square of side `2 r` at height 0 (two triangles).
fn ground(r: f32) -> Vec<[[f32; 3]; 3]> {
    vec![
        [[-r, 0.0, -r], [-r, 0.0, r], [r, 0.0, r]],
        [[-r, 0.0, -r], [r, 0.0, r], [r, 0.0, -r]],
    ]
}

#[test]
fn every_precompute_and_render_flag_beyond_its_range_is_refused() {
    let d = scratch("flags");
    let out = d.join("o.skyb");
    let o = out.display().to_string();
    let demo = demo();
    let pre = |extra: &[&str]| {
        let mut a = s(&[
            "precompute",
            &demo,
            "--width",
            "16",
            "--height",
            "12",
            "-o",
            &o,
        ]);
        a.extend(s(extra));
        a
    };
    for (extra, needle) in [
        (&["--degree", "0"][..], "degree"),
        (&["--degree", "257"], "degree"),
        (&["--bands", "0"], "bands"),
        (&["--bands", "100000"], "bands"),
        (&["--march-steps", "0"], "march"),
        (&["--march-steps", "100000000"], "march"),
        (&["--strips", "65"], "strips"),
        (&["--normal-tolerance", "-1"], "normal-tolerance"),
        (&["--normal-tolerance", "11"], "normal-tolerance"),
        (&["--normal-tolerance", "nan"], "normal-tolerance"),
        (&["--max-memory-gb", "0"], "max-memory-gb"),
        (&["--max-memory-gb", "nan"], "max-memory-gb"),
        (
            &["--fov", "0", "--eye", "0,5,20", "--target", "0,0,0"],
            "field of view",
        ),
        (
            &["--fov", "180", "--eye", "0,5,20", "--target", "0,0,0"],
            "field of view",
        ),
        (
            &["--fov", "nan", "--eye", "0,5,20", "--target", "0,0,0"],
            "field of view",
        ),
        (&["--eye", "nan,5,20", "--target", "0,0,0"], "eye"),
        (&["--eye", "inf,5,20", "--target", "0,0,0"], "eye"),
        (&["--eye", "1,2", "--target", "0,0,0"], "eye"),
        (&["--north-deg", "inf"], "north"),
        (&["--codebook", "0"], "codebook"),
        (
            &["--codebook", "10", "--metric-power", "nan"],
            "metric-power",
        ),
        (&["--codebook", "10", "--metric-power", "9"], "metric-power"),
        (&["--codebook", "10", "--residual", "1"], "residual"),
    ] {
        refuse(pre(extra), needle, &out);
    }
    for (w, h) in [("0", "10"), ("10", "0"), ("16385", "10"), ("-1", "10")] {
        let mut a = s(&["precompute", &demo, "-o", &o, "--width", w, "--height", h]);
        a.push("--quiet".into());
        refuse(a, if w == "-1" { "width" } else { "image size" }, &out);
    }

    // A real basis to render from.
    let (code, _, err) = skycli(&pre(&["--degree", "4", "--bands", "8", "--quiet"]));
    assert_eq!(code, 0, "{err}");
    let img = d.join("x.png");
    let im = img.display().to_string();
    let render = |extra: &[&str]| {
        let mut a = s(&["render", &o, "-o", &im]);
        a.extend(s(extra));
        a
    };
    let sun = ["--sun-altitude", "30", "--sun-azimuth", "180"];
    for (extra, needle) in [
        (
            &["--sun-altitude", "91", "--sun-azimuth", "180"][..],
            "altitude",
        ),
        (
            &["--sun-altitude", "-91", "--sun-azimuth", "180"],
            "altitude",
        ),
        (
            &["--sun-altitude", "nan", "--sun-azimuth", "180"],
            "altitude",
        ),
        (&["--sun-altitude", "30", "--sun-azimuth", "inf"], "azimuth"),
        (&["--sun-altitude", "30", "--sun-azimuth", "nan"], "azimuth"),
    ] {
        refuse(render(extra), needle, &img);
    }
    for (extra, needle) in [
        (&["--degree", "0"][..], "degree"),
        (&["--degree", "5"], "degree"),
        (&["--zenith-luminance", "-1"], "zenith"),
        (&["--zenith-luminance", "inf"], "zenith"),
        (&["--sun-illuminance", "1e9"], "sun-illuminance"),
        (&["--sun-illuminance", "nan"], "sun-illuminance"),
        (&["--false-color", "0:10"], "false-colour"),
        (&["--false-color", "10:1"], "false-colour"),
        (&["--false-color", "nan:10"], "false-colour"),
        (&["--material", "brick=gltf:2,0,0.5"], "brick=gltf:2,0,0.5"),
        (&["--material", "brick=gltf:0.5,0,-0.5"], "roughness"),
        (
            &["--material", "brick=aluminium:-0.1"],
            "brick=aluminium:-0.1",
        ),
        (&["--material", "brick=lambert:nan"], "albedo"),
    ] {
        let mut e = extra.to_vec();
        e.extend_from_slice(&sun);
        refuse(render(&e), needle, &img);
    }
    let mut fc = sun.to_vec();
    fc.extend(["--false-color", "auto"]);
    let exr = d.join("x.exr");
    let mut a = s(&["render", &o, "-o", &exr.display().to_string()]);
    a.extend(s(&fc));
    refuse(a, "false-color", &exr);

    // quantize and sensors flags.
    let q = d.join("q.skyb");
    for (extra, needle) in [
        (&["--codebook", "0"][..], "codebook"),
        (&["--codebook", "100000000"], "codebook"),
        (&["--codebook", "10", "--residual", "1"], "residual"),
        (&["--codebook", "10", "--residual", "100000000"], "residual"),
        (&["--pca", "0"], "pca"),
        (&["--pca", "21"], "pca"),
    ] {
        let mut a = s(&["quantize", &o, "-o", &q.display().to_string(), "--quiet"]);
        a.extend(s(extra));
        refuse(a, needle, &q);
    }
}

#[test]
fn malformed_and_non_finite_sensor_files_are_refused_with_their_line() {
    let d = scratch("sensors");
    let out = d.join("lux.csv");
    for (name, body, needle) in [
        (
            "nan.csv",
            "x,y,z,nx,ny,nz\n0,1,0,0,1,0\nnan,1,0,0,1,0\n",
            "line 3",
        ),
        ("inf.csv", "x,y,z,nx,ny,nz\n0,inf,0,0,1,0\n", "line 2"),
        (
            "nan-normal.csv",
            "x,y,z,nx,ny,nz\n0,1,0,0,nan,0\n",
            "line 2",
        ),
        ("short.csv", "x,y,z,nx,ny,nz\n0,1,0,0,1\n", "line 2"),
        ("long.csv", "x,y,z,nx,ny,nz\n0,1,0,0,1,0,7\n", "line 2"),
        ("text.csv", "x,y,z,nx,ny,nz\n0,1,zero,0,1,0\n", "line 2"),
        ("empty.csv", "", "header"),
        ("only-header.csv", "x,y,z,nx,ny,nz\n", "no points"),
        ("huge.csv", "x,y,z,nx,ny,nz\n1e300,1,0,0,1,0\n", "line 2"),
    ] {
        let p = d.join(name);
        std::fs::write(&p, body).unwrap();
        let a = s(&[
            "sensors",
            &demo(),
            "--points",
            &p.display().to_string(),
            "--sky",
            "uniform",
            "-o",
            &out.display().to_string(),
        ]);
        refuse(a, needle, &out);
    }
}

#[test]
fn scenes_with_bad_geometry_fail_clearly_or_render_finite() {
    let d = scratch("geometry");
    let out = d.join("o.skyb");
    let o = out.display().to_string();
    let pre = |scene: &str, extra: &[&str]| {
        let mut a = s(&[
            "precompute",
            scene,
            "--width",
            "24",
            "--height",
            "16",
            "--degree",
            "4",
        ]);
        a.extend(s(&["--bands", "8", "--quiet", "-o", &o]));
        a.extend(s(extra));
        a
    };
    let mut nan = ground(10.0);
    nan.push([[0.0, 1.0, 0.0], [f32::NAN, 1.0, 1.0], [1.0, 1.0, 0.0]]);
    let nan = gltf(&d, "nan.gltf", &nan, [0.0, 5.0, 20.0]);
    refuse(pre(&nan, &[]), "non-finite", &out);
    let mut inf = ground(10.0);
    inf.push([[0.0, 1.0, 0.0], [f32::INFINITY, 1.0, 1.0], [1.0, 1.0, 0.0]]);
    let inf = gltf(&d, "inf.gltf", &inf, [0.0, 5.0, 20.0]);
    refuse(pre(&inf, &[]), "non-finite", &out);
    let absurd = gltf(&d, "absurd.gltf", &ground(1.0e13), [0.0, 5.0, 20.0]);
    refuse(pre(&absurd, &[]), "units", &out);
    let empty = gltf(&d, "empty.gltf", &[], [0.0, 5.0, 20.0]);
    refuse(pre(&empty, &[]), "", &out);
    // Only zero-area triangles: nothing can be hit.
    let flat = gltf(
        &d,
        "degenerate.gltf",
        &[
            [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.0, 0.0]],
            [[1.0, 1.0, 1.0], [1.0, 1.0, 1.0], [1.0, 1.0, 1.0]],
        ],
        [0.0, 5.0, 20.0],
    );
    refuse(pre(&flat, &[]), "shows no surface", &out);
    // A closed box around the camera: no sky anywhere.
    let mut room = Vec::new();
    let c = [[-5.0f32, -5.0, -5.0], [5.0, 5.0, 5.0]];
    let v = |x: usize, y: usize, z: usize| [c[x][0], c[y][1], c[z][2]];
    for (a, b, cc, dd) in [
        (v(0, 0, 0), v(1, 0, 0), v(1, 1, 0), v(0, 1, 0)),
        (v(0, 0, 1), v(0, 1, 1), v(1, 1, 1), v(1, 0, 1)),
        (v(0, 0, 0), v(0, 1, 0), v(0, 1, 1), v(0, 0, 1)),
        (v(1, 0, 0), v(1, 0, 1), v(1, 1, 1), v(1, 1, 0)),
        (v(0, 0, 0), v(0, 0, 1), v(1, 0, 1), v(1, 0, 0)),
        (v(0, 1, 0), v(1, 1, 0), v(1, 1, 1), v(0, 1, 1)),
    ] {
        room.push([a, b, cc]);
        room.push([a, cc, dd]);
    }
    // Its faces wind towards the camera: a windowless room, not a camera inside a solid. It
    // is valid and its sky light (and sun) is exactly zero everywhere.
    let room = gltf(&d, "room.gltf", &room, [0.0, 0.0, 1.0]);

    // Degenerate triangles mixed with real ones, and huge coordinates: these are valid
    // scenes; they precompute and render to finite, non-negative pixels.
    let mut mixed = ground(20.0);
    mixed.push([[0.0, 0.5, 0.0], [0.0, 0.5, 0.0], [1.0, 0.5, 0.0]]);
    mixed.push([[3.0, 0.0, 3.0], [3.0, 4.0, 3.0], [3.0, 4.0, 3.0]]);
    let mixed = gltf(&d, "mixed.gltf", &mixed, [0.0, 8.0, 25.0]);
    let huge = gltf(&d, "huge.gltf", &ground(1.0e7), [0.0, 8.0e5, 2.5e6]);
    let far = gltf_at(
        &d,
        "far.gltf",
        &ground(20.0)
            .iter()
            .map(|t| t.map(|p| [p[0] + 1.0e6, p[1], p[2] - 1.0e6]))
            .collect::<Vec<_>>(),
        [1.0e6, 8.0, -1.0e6 + 25.0],
        [1.0e6, 0.0, -1.0e6],
    );
    for scene in [&mixed, &huge, &far, &room] {
        let (code, _, err) = skycli(&pre(scene, &[]));
        assert_eq!(code, 0, "{scene}: {err}");
        let exr = d.join("o.exr");
        let (code, _, err) = skycli(&s(&[
            "render",
            &o,
            "--sun-altitude",
            "35",
            "--sun-azimuth",
            "200",
            "-o",
            &exr.display().to_string(),
        ]));
        assert_eq!(code, 0, "{scene}: {err}");
        let img = exr::prelude::read_first_rgba_layer_from_file(
            &exr,
            |res, _| vec![[0f32; 4]; res.width() * res.height()],
            |px: &mut Vec<[f32; 4]>, pos, (r, g, b, a): (f32, f32, f32, f32)| {
                px[pos.y() * 24 + pos.x()] = [r, g, b, a]
            },
        )
        .unwrap();
        let px = img.layer_data.channel_data.pixels;
        assert!(
            px.iter()
                .all(|p| p.iter().all(|x| x.is_finite() && *x >= 0.0)),
            "{scene}: non-finite or negative pixels"
        );
        assert!(px.iter().any(|p| p[3] > 0.5), "{scene}: no surface seen");
        if scene == &room {
            // Dark to the precision of the visibility: slivers of about 1e-9 rad where the
            // faces' triangles meet let through ~1e-8 of the sky (measured: 3.8e-5 cd/m^2
            // under a sky of ~6000 cd/m^2); 0.01 cd/m^2 is 1e-6 of it.
            let worst = px
                .iter()
                .map(|p| p[0].max(p[1]).max(p[2]))
                .fold(0f32, f32::max);
            assert!(px.iter().all(|p| p[3] > 0.5), "the room has no sky pixels");
            assert!(worst <= 0.01, "a closed room is dark: {worst} cd/m^2");
        }
        std::fs::remove_file(&out).unwrap();
    }
}

#[test]
fn image_sizes_from_one_pixel_to_the_memory_limit() {
    let d = scratch("sizes");
    let out = d.join("o.skyb");
    let o = out.display().to_string();
    let demo = demo();
    // 1 x 1 works.
    let (code, _, err) = skycli(&s(&[
        "precompute",
        &demo,
        "--width",
        "1",
        "--height",
        "1",
        "--degree",
        "4",
        "--bands",
        "8",
        "--quiet",
        "-o",
        &o,
    ]));
    assert_eq!(code, 0, "{err}");
    let png = d.join("one.png");
    let (code, _, err) = skycli(&s(&[
        "render",
        &o,
        "--sun-altitude",
        "30",
        "--sun-azimuth",
        "180",
        "-o",
        &png.display().to_string(),
    ]));
    assert_eq!(code, 0, "{err}");
    std::fs::remove_file(&out).unwrap();
    // 8192 x 8192 at N = 10 needs 25 GiB of basis: refused by the memory estimate before any
    // tracing, in well under a second.
    let t0 = std::time::Instant::now();
    refuse(
        s(&[
            "precompute",
            &demo,
            "--width",
            "8192",
            "--height",
            "8192",
            "-o",
            &o,
        ]),
        "GiB",
        &out,
    );
    assert!(t0.elapsed().as_secs_f64() < 5.0, "{:?}", t0.elapsed());
}

//! Narrow lobes sampled per surface against the weight table alone and the brute force: the
//! demo's `overview` with its four wall materials aluminium (the seed's Figure 7 d-f), N 10,
//! 32 bands, CIE clear sky and sun; relative luminance error over lit pixels (>= 1% of the
//! reference's mean), as `skycli bench table1` reports it.
//!
//! `cargo run --release -p skycore --example lobe_accuracy [W H] [ALT AZ]` (default 128 x 105,
//! sun 10 / 260). The reference is cached in `/tmp` by size and sun.
use skycore::image::Image;
use skycore::material::Shading;
use skycore::pipeline::brute::{self, BruteParams};
use skycore::pipeline::gbuffer::GBuffer;
use skycore::pipeline::light::Lighting;
use skycore::pipeline::precompute::{PrecomputeParams, precompute};
use skycore::pipeline::relight::{LobeMode, Relighter};
use skycore::scene::{Scene, Tracer};
use skycore::sky::{Sky, SkyModel, Sun};
use skycore::sun::SunLight;
use std::time::Instant;

fn errors(a: &Image, b: &Image) -> (f64, f64, f64, usize) {
    let idx: Vec<usize> = (0..b.rgb.len()).filter(|&i| b.surface[i]).collect();
    let mean = idx.iter().map(|&i| b.luminance(i) as f64).sum::<f64>() / idx.len() as f64;
    let mut rel: Vec<(f64, usize)> = idx
        .iter()
        .filter(|&&i| b.luminance(i) as f64 >= 0.01 * mean)
        .map(|&i| {
            let (ya, yb) = (a.luminance(i) as f64, b.luminance(i) as f64);
            ((ya - yb).abs() / yb, i)
        })
        .collect();
    rel.sort_by(|x, y| x.0.total_cmp(&y.0));
    let n = rel.len();
    let rms = (rel.iter().map(|x| x.0 * x.0).sum::<f64>() / n as f64).sqrt();
    let p99 = rel[((0.99 * n as f64).ceil() as usize).clamp(1, n) - 1].0;
    (rel[n - 1].0, rms, p99, rel[n - 1].1)
}

fn main() {
    let args: Vec<f64> = std::env::args()
        .skip(1)
        .map(|s| s.parse().expect("numbers"))
        .collect();
    let (w, h) = match args.as_slice() {
        [w, h, ..] => (*w as usize, *h as usize),
        _ => (128, 105),
    };
    let (alt, az) = match args.as_slice() {
        [_, _, a, z, ..] => (*a, *z),
        _ => (10.0, 260.0),
    };
    let assets = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets");
    let scene = Scene::load(&assets.join("demo.glb"), 0.0).unwrap();
    let camera = *scene.camera("overview").unwrap();
    let tracer = Tracer::new(&scene).unwrap();
    let g = GBuffer::trace(&scene, &tracer, camera, w, h).unwrap();
    let walls = ["brick", "concrete", "plaster", "metal"];
    let tiles = std::env::var("TILES").is_ok();
    let shadings: Vec<Shading> = scene
        .materials
        .iter()
        .map(|m| {
            if !tiles && walls.contains(&m.name.as_str()) {
                Shading::parse_preset("aluminium").unwrap()
            } else {
                Shading::from_material(m)
            }
        })
        .collect();
    let sun = Sun::from_degrees(alt, az).unwrap();
    let light = Lighting::new(
        Sky::with_default_scale(SkyModel::Cie(12), sun).unwrap(),
        SunLight::for_sky(SkyModel::Cie(12), sun),
        10,
    );
    // REF_K=K: the reference's polar cells (default 64, `BruteParams::default`).
    let ref_k: usize = std::env::var("REF_K").map_or(64, |s| s.parse().expect("REF_K"));
    let cache = format!(
        "/tmp/lobe_ref_{w}x{h}_{alt}_{az}{}_k{ref_k}.bin",
        if tiles { "_tiles" } else { "" }
    );
    let reference = match std::fs::read(&cache) {
        Ok(bytes) if bytes.len() == w * h * 12 => {
            let rgb: Vec<[f32; 3]> = bytes
                .chunks(12)
                .map(|c| {
                    std::array::from_fn(|k| {
                        f32::from_le_bytes(c[4 * k..4 * k + 4].try_into().unwrap())
                    })
                })
                .collect();
            let surface = g
                .index
                .iter()
                .map(|&s| s != skycore::pipeline::gbuffer::SKY)
                .collect();
            Image {
                width: w,
                height: h,
                rgb,
                surface,
            }
        }
        _ => {
            let t = Instant::now();
            let (img, _) = brute::render(
                &tracer,
                &g,
                scene.ray_offset(),
                &shadings,
                &light,
                BruteParams {
                    k: ref_k,
                    ..BruteParams::default()
                },
                &|_, _| {},
            )
            .unwrap();
            eprintln!("reference {:.1} s", t.elapsed().as_secs_f64());
            let bytes: Vec<u8> = img
                .rgb
                .iter()
                .flat_map(|c| c.iter().flat_map(|v| v.to_le_bytes()))
                .collect();
            std::fs::write(&cache, bytes).unwrap();
            img
        }
    };
    // COMPARE_K=K: the reference against one of K polar cells (its convergence).
    if let Ok(k) = std::env::var("COMPARE_K") {
        let other = format!(
            "/tmp/lobe_ref_{w}x{h}_{alt}_{az}{}_k{k}.bin",
            if tiles { "_tiles" } else { "" }
        );
        let bytes = std::fs::read(&other).expect("run with REF_K first");
        let rgb: Vec<[f32; 3]> = bytes
            .chunks(12)
            .map(|c| {
                std::array::from_fn(|k| f32::from_le_bytes(c[4 * k..4 * k + 4].try_into().unwrap()))
            })
            .collect();
        let fine = Image {
            width: w,
            height: h,
            rgb,
            surface: reference.surface.clone(),
        };
        let (max, rms, p99, wi) = errors(&reference, &fine);
        println!(
            "reference K = {ref_k} against K = {k}: max {:.2}% at ({}, {}), rms {:.3}%, p99 {:.2}%",
            100.0 * max,
            wi % w,
            wi / w,
            100.0 * rms,
            100.0 * p99
        );
    }
    let t = Instant::now();
    let basis = precompute(
        &tracer,
        &g,
        scene.ray_offset(),
        PrecomputeParams::new(10, 32),
        &|_, _| {},
    )
    .unwrap();
    eprintln!("basis {:.1} s", t.elapsed().as_secs_f64());
    for mode in [LobeMode::Table, LobeMode::Sampled] {
        let r = Relighter::with_lobes(
            &g,
            &basis,
            &tracer,
            scene.ray_offset(),
            &shadings,
            1.0,
            mode,
        )
        .unwrap();
        let t = Instant::now();
        let (img, _) = r.relight(&light).unwrap();
        let first = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let (img2, _) = r.relight(&light).unwrap();
        let second = t.elapsed().as_secs_f64();
        assert_eq!(img.rgb, img2.rgb);
        let (max, rms, p99, wi) = errors(&img, &reference);
        if let Ok(px) = std::env::var("PIXEL") {
            let v: Vec<usize> = px.split(',').map(|x| x.parse().unwrap()).collect();
            let i = v[1] * w + v[0];
            let si = g.index[i] as usize;
            println!(
                "pixel {:?}: ours {:?} ref {:?} normal {:?} material {}",
                v,
                img.rgb[i],
                reference.rgb[i],
                g.surfaces[si].normal,
                scene.materials[g.surfaces[si].material as usize].name
            );
        }
        println!(
            "{mode:?}: max {:.2}% at ({}, {}), rms {:.3}%, p99 {:.2}%, first relight {:.3} s, next {:.3} s, entries {}",
            100.0 * max,
            wi % w,
            wi / w,
            100.0 * rms,
            100.0 * p99,
            first,
            second,
            r.entries()
        );
    }
}

//! The parts of a demo relight, as `benches/pipeline.rs` sets it up (512 x 420, N 10, planes,
//! the scene's glTF materials, CIE 12 sky and sun, a new sun each time): weights, direct sun,
//! combine, mean milliseconds over `ITERS` relights.
//!
//! `cargo run --release -p skycore --example relight_parts [ITERS] [weights|direct|combine|relight]`:
//! with a part named, only that part is repeated (for a profiler), and its median and fastest
//! time are printed. `SPONZA=lambert|default|r0.3|r0.3-grey` relights the criterion bench's Sponza atrium
//! (512 x 420, its cheap basis) with every material Lambert 0.5, glTF's default or a glTF
//! dielectric of roughness 0.3 (white, or base 0.5 as in the bench) instead; `ALUMINIUM=1` makes the demo's four wall materials
//! aluminium, `LOBES=table` keeps narrow lobes in the weight table instead of sampling
//! them per surface, and `PROGRESSIVE=1` traces them as the viewer does (drafts first, then in
//! full a step at a time, with a move after each). `AA=k` traces the view with k x k
//! sub-samples on edge pixels (the precompute's anti-aliasing).
use skycore::material::Shading;
use skycore::pipeline::gbuffer::GBuffer;
use skycore::pipeline::light::Lighting;
use skycore::pipeline::precompute::{BandSampling, LineMethod, PrecomputeParams, precompute};
use skycore::pipeline::relight::{LobeMode, Relighter};
use skycore::scene::{Camera, Scene, Tracer};
use skycore::sky::{Sky, SkyModel, Sun};
use skycore::sun::SunLight;
use std::time::Instant;

fn lighting(az: f64) -> Lighting {
    let sun = Sun::from_degrees(40.0, az).unwrap();
    Lighting::new(
        Sky::with_default_scale(SkyModel::Cie(12), sun).unwrap(),
        SunLight::for_sky(SkyModel::Cie(12), sun),
        10,
    )
}

fn main() {
    // As the CLI and the viewer run; SYSTEM_MALLOC=1 leaves malloc as it is.
    if std::env::var("SYSTEM_MALLOC").is_err() {
        skycore::memory::keep_freed_memory();
    }
    let mut args = std::env::args().skip(1);
    let iters: usize = args.next().map_or(20, |s| s.parse().expect("ITERS")).max(1);
    let part = args.next();
    let assets = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets");
    // SPONZA=lambert|default: the criterion bench's Sponza relight instead (its cheap basis,
    // every material Lambert 0.5 or glTF's default).
    let sponza = std::env::var("SPONZA").ok();
    let (scene, camera, p) = match &sponza {
        Some(_) => {
            let scene = Scene::load(&assets.join("sponza_lod4.glb"), 0.0).unwrap();
            let camera = Camera::sponza_atrium();
            let mut p = PrecomputeParams::new(10, 8);
            p.visibility.lines = LineMethod::Rays;
            p.visibility.march.steps = 8;
            p.visibility.sampling = BandSampling::Interpolated(1);
            (scene, camera, p)
        }
        None => {
            let scene = Scene::load(&assets.join("demo.glb"), 0.0).unwrap();
            let camera = *scene.camera("overview").unwrap();
            let mut p = PrecomputeParams::new(10, 32);
            p.visibility.lines = LineMethod::Planes;
            (scene, camera, p)
        }
    };
    let tracer = Tracer::new(&scene).unwrap();
    // AA=k: k x k sub-samples on edge pixels (the precompute's anti-aliasing); default 1.
    let aa: usize = std::env::var("AA").map_or(1, |s| s.parse().expect("AA=k"));
    let full = GBuffer::trace_antialiased(&scene, &tracer, camera, 512, 420, aa).unwrap();
    println!("{} surfaces", full.surfaces.len());
    let basis = precompute(&tracer, &full, scene.ray_offset(), p, &|_, _| {}).unwrap();
    // ALUMINIUM=1: the demo's four wall materials aluminium (the seed's Figure 7 d-f).
    let aluminium = std::env::var("ALUMINIUM").is_ok();
    let shadings: Vec<Shading> = match sponza.as_deref() {
        None => scene
            .materials
            .iter()
            .map(|m| match m.name.as_str() {
                "brick" | "concrete" | "plaster" | "metal" if aluminium => {
                    Shading::parse_preset("aluminium").expect("the aluminium preset")
                }
                _ => Shading::from_material(m),
            })
            .collect(),
        Some(kind) => {
            let s = match kind {
                "lambert" => Shading::Lambert { albedo: 0.5 },
                "default" => Shading::Gltf {
                    metallic: 1.0,
                    roughness: 1.0,
                },
                "r0.3" => Shading::Gltf {
                    metallic: 0.0,
                    roughness: 0.3,
                },
                // The criterion bench's material.
                "r0.3-grey" => Shading::GltfGrey {
                    base: 0.5,
                    metallic: 0.0,
                    roughness: 0.3,
                },
                other => panic!("SPONZA={other}: lambert, default, r0.3 or r0.3-grey"),
            };
            vec![s; scene.materials.len().max(1)]
        }
    };
    // LOBES=table: narrow lobes in the weight table instead of sampled per surface.
    let lobes = match std::env::var("LOBES").as_deref() {
        Ok("table") => LobeMode::Table,
        _ => LobeMode::Sampled,
    };
    let mut r = Relighter::with_lobes(
        &full,
        &basis,
        &tracer,
        scene.ray_offset(),
        &shadings,
        1.0,
        lobes,
    )
    .unwrap();
    // KERNEL_MB=M: the relighter's budget for kept BRDF kernels and node values.
    if let Some(mb) = std::env::var("KERNEL_MB")
        .ok()
        .and_then(|s| s.parse::<usize>().ok())
    {
        r.set_kernel_budget(mb << 20);
    }
    // PROGRESSIVE=1: the viewer's way, drafts first, then traced in full in steps of 0.25 s
    // with a move after each step.
    if std::env::var("PROGRESSIVE").is_ok() {
        r.set_progressive_lobes(true);
        let light = lighting(160.0);
        let t = Instant::now();
        r.relight(&light).unwrap();
        let first = t.elapsed().as_secs_f64();
        let s = r.lobe_stats().unwrap_or_default();
        println!(
            "draft: first relight {first:.2} s ({} rays), {} surfaces to trace in full",
            s.rays, s.pending
        );
        let (t, mut steps, mut moves) = (Instant::now(), 0, Vec::new());
        while r
            .refine_lobes(&light, std::time::Duration::from_millis(250))
            .unwrap()
            > 0
        {
            steps += 1;
            let m = Instant::now();
            r.relight(&lighting(160.0 + steps as f64)).unwrap();
            moves.push(m.elapsed().as_secs_f64() * 1e3);
        }
        moves.sort_by(f64::total_cmp);
        println!(
            "refined in {:.1} s, {steps} steps; moves between them: median {:.1} ms, slowest {:.1} ms",
            t.elapsed().as_secs_f64(),
            moves.get(moves.len() / 2).copied().unwrap_or(0.0),
            moves.last().copied().unwrap_or(0.0)
        );
    }
    if let Some(part) = part {
        let light = lighting(160.0);
        let table = r.weight_table(&light).unwrap();
        let direct = r.direct(&light).unwrap();
        let mut times = Vec::with_capacity(iters);
        for _ in 0..iters {
            let t = Instant::now();
            match part.as_str() {
                "weights" => r.recycle(std::hint::black_box(r.weight_table(&light).unwrap())),
                "direct" => drop(std::hint::black_box(r.direct(&light).unwrap())),
                "combine" => drop(std::hint::black_box(r.combine(&table, &direct).unwrap())),
                "relight" => drop(std::hint::black_box(r.relight(&light).unwrap())),
                other => panic!("unknown part '{other}': weights, direct, combine or relight"),
            }
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
        times.sort_by(f64::total_cmp);
        println!(
            "{part}: median {:.2} ms, fastest {:.2} ms",
            times[iters / 2],
            times[0]
        );
        return;
    }
    let (mut tw, mut td, mut tc) = (0.0, 0.0, 0.0);
    for i in 0..iters + 2 {
        let light = lighting(150.0 + i as f64);
        let t0 = Instant::now();
        let table = r.weight_table(&light).unwrap();
        let t1 = Instant::now();
        let direct = r.direct(&light).unwrap();
        let t2 = Instant::now();
        std::hint::black_box(r.combine(&table, &direct).unwrap());
        r.recycle(table);
        let t3 = Instant::now();
        if i == 0 {
            if let Some(l) = r.lobe_stats() {
                println!(
                    "sampled lobes: {} surfaces, {} rays ({} strata refined), {} clusters, {:.1} MB, traced in {:.2} s",
                    l.surfaces,
                    l.rays,
                    l.refined,
                    l.clusters,
                    l.bytes as f64 / 1e6,
                    l.seconds
                );
            }
            println!(
                "first relight: weights {:.1} ms, direct {:.1} ms (the sampled lobes traced), combine {:.1} ms",
                (t1 - t0).as_secs_f64() * 1e3,
                (t2 - t1).as_secs_f64() * 1e3,
                (t3 - t2).as_secs_f64() * 1e3
            );
        }
        // The first two warm the relighter's kept BRDF values.
        if i >= 2 {
            tw += (t1 - t0).as_secs_f64();
            td += (t2 - t1).as_secs_f64();
            tc += (t3 - t2).as_secs_f64();
        }
    }
    let k = 1e3 / iters as f64;
    println!(
        "{} entries, {} surfaces: weights {:.2} ms, direct {:.2} ms, combine {:.2} ms, total {:.2} ms",
        r.entries(),
        full.surfaces.len(),
        tw * k,
        td * k,
        tc * k,
        (tw + td + tc) * k
    );
}

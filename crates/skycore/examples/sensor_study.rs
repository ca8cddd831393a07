//! The Sponza sensors' bounced light against the path tracer, per sensor and per source (sky,
//! sun), for one set of bounce settings: what `skycli bench bounce` summarises, opened up so a
//! setting's effect on each sensor shows. The judge (1M paths a sensor and source) is cached in
//! `$JUDGE_DIR` (default `target/judge`) by K and sky, since it costs minutes; `JUDGE_PATHS`
//! sets its paths (a finer judge wants its own `JUDGE_DIR`).
//!
//! `cargo run --release -p skycore --example sensor_study [K] [SKY: clear|overcast]`, with the
//! settings from the environment: `GATHER` (rays a sensor), `RAYS` (a patch), `SPACING` (m).
use glam::Vec3;
use skycore::bounce::{BounceParams, Bounces, PathJudge};
use skycore::material::Shading;
use skycore::pipeline::light::default_sampling;
use skycore::scene::{Scene, Tracer};
use skycore::sky::{Sky, SkyModel, Sun};
use skycore::sun::SunLight;
use std::time::Instant;

fn env<T: std::str::FromStr>(name: &str, default: T) -> T {
    std::env::var(name)
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(default)
}

fn main() {
    let mut args = std::env::args().skip(1);
    let k: usize = args.next().map_or(2, |s| s.parse().unwrap());
    let sky_name = args.next().unwrap_or_else(|| "clear".into());
    let model = if sky_name == "clear" {
        SkyModel::Cie(12)
    } else {
        SkyModel::Overcast
    };
    skycore::memory::keep_freed_memory();
    let assets = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets");
    let receivers: Vec<(Vec3, Vec3)> = vec![
        (Vec3::new(0.0, 0.4, 0.0), Vec3::Y),
        (Vec3::new(6.0, 0.4, 1.5), Vec3::Y),
        (Vec3::new(-8.0, 0.4, -1.0), Vec3::Y),
        (Vec3::new(2.0, 0.4, 4.5), Vec3::Y),
        (Vec3::new(-4.0, 0.4, -4.5), Vec3::Y),
        (Vec3::new(0.0, 6.0, 3.5), Vec3::Y),
        (Vec3::new(0.0, 2.0, 0.0), Vec3::Z),
        (Vec3::new(0.0, 2.0, 0.0), Vec3::X),
    ];
    let scene = Scene::load(&assets.join("sponza_lod4.glb"), 0.0).unwrap();
    let tracer = Tracer::new(&scene).unwrap();
    let shadings = vec![Shading::Lambert { albedo: 0.5 }; scene.materials.len()];
    let sampling = default_sampling();
    let sun = Sun::from_degrees(50.0, 210.0).unwrap();
    let sky = Sky::with_default_scale(model, sun).unwrap();
    let light = SunLight::for_sky(model, sun);

    let dir = std::env::var("JUDGE_DIR").unwrap_or_else(|_| "target/judge".into());
    std::fs::create_dir_all(&dir).unwrap();
    let paths: usize = env("JUDGE_PATHS", 1_000_000);
    let cache = format!("{dir}/sponza_{sky_name}_k{k}.txt");
    let judge: Vec<[f64; 4]> = match std::fs::read_to_string(&cache) {
        Ok(text) => text
            .lines()
            .map(|l| {
                let v: Vec<f64> = l.split_whitespace().map(|x| x.parse().unwrap()).collect();
                [v[0], v[1], v[2], v[3]]
            })
            .collect(),
        Err(_) => {
            let t = Instant::now();
            let judge = PathJudge {
                scene: &scene,
                tracer: &tracer,
                shadings: &shadings,
                sampling: &sampling,
                bounces: k,
                paths,
            };
            let j: Vec<[f64; 4]> = judge
                .receivers(&receivers, &sky, light.as_ref())
                .unwrap()
                .into_iter()
                .map(|[(a, a_se), (c, c_se)]| [a, a_se, c, c_se])
                .collect();
            let text: String = j
                .iter()
                .map(|v| format!("{} {} {} {}\n", v[0], v[1], v[2], v[3]))
                .collect();
            std::fs::write(&cache, text).unwrap();
            eprintln!("judge: {:.0} s", t.elapsed().as_secs_f64());
            j
        }
    };

    let params = BounceParams {
        gather_rays: env("GATHER", BounceParams::default().gather_rays),
        rays: env("RAYS", BounceParams::default().rays),
        spacing: env("SPACING", BounceParams::default().spacing),
        seed: env("SEED", BounceParams::default().seed),
        ..BounceParams::default()
    };
    // ONLY=i: the bounces prepared for sensor i alone (the others' entries then repeat it).
    let receivers: Vec<(Vec3, Vec3)> = match std::env::var("ONLY")
        .ok()
        .and_then(|s| s.parse::<usize>().ok())
    {
        Some(i) => vec![receivers[i]; receivers.len()],
        None => receivers,
    };
    let t = Instant::now();
    let mut b = Bounces::new(&scene, &tracer, &receivers, params, k).unwrap();
    let pre = t.elapsed().as_secs_f64();
    let t = Instant::now();
    let ind = b.indirect(&tracer, &sky, &sampling, light.as_ref(), &shadings);
    let move_ms = 1e3 * t.elapsed().as_secs_f64();
    println!(
        "{params:?} K {k} {sky_name}: {} patches, precompute {pre:.1} s, move {move_ms:.0} ms",
        b.patches.patches.len()
    );
    println!("sensor   sky err (judge se)   sun err (judge se)   total err");
    let mut errors = Vec::new();
    for (i, j) in judge.iter().enumerate() {
        let e_sky = 100.0 * (ind.sky[i] / j[0] - 1.0);
        let e_sun = if j[2] > 0.0 {
            100.0 * (ind.sun[i] / j[2] - 1.0)
        } else {
            0.0
        };
        let total = 100.0 * ((ind.sky[i] + ind.sun[i]) / (j[0] + j[2]) - 1.0);
        errors.push(total.abs());
        println!(
            "{i}  {e_sky:+6.2}% ({:.2}%)  {e_sun:+6.2}% ({:.2}%)  {total:+6.2}%   sky {:.0} lx sun {:.0} lx",
            100.0 * j[1] / j[0],
            100.0 * j[3] / j[2].max(1e-30),
            j[0],
            j[2]
        );
    }
    if k > 1 && std::env::var("DIFF").is_ok() {
        // The last bounce alone: the model's K less its K - 1 against the judges' difference.
        let below = std::fs::read_to_string(format!("{dir}/sponza_{sky_name}_k{}.txt", k - 1))
            .expect("the judge of K - 1 (run that K first)");
        let below: Vec<Vec<f64>> = below
            .lines()
            .map(|l| l.split_whitespace().map(|x| x.parse().unwrap()).collect())
            .collect();
        b.bounces = k - 1;
        let ind1 = b.indirect(&tracer, &sky, &sampling, light.as_ref(), &shadings);
        b.bounces = k;
        println!("bounce {k} alone: sky err, sun err (model / judge lx)");
        for (i, j) in judge.iter().enumerate() {
            let (ms, js) = (ind.sky[i] - ind1.sky[i], j[0] - below[i][0]);
            let (mu, ju) = (ind.sun[i] - ind1.sun[i], j[2] - below[i][2]);
            println!(
                "{i}  {:+6.1}% ({ms:.1} / {js:.1})  {:+6.1}% ({mu:.1} / {ju:.1})",
                100.0 * (ms / js - 1.0),
                100.0 * (mu / ju - 1.0)
            );
        }
    }
    errors.sort_by(f64::total_cmp);
    println!(
        "max {:.2}%  median {:.2}%",
        errors[errors.len() - 1],
        0.5 * (errors[3] + errors[4])
    );
}

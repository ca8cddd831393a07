//! The parts of an image's bounce move: sky bins, patch direct light (sky and sun rays),
//! bounces among the patches, the gather rows and the links, for a `.skyb` with bounces.
//!
//! `cargo run --release -p skycore --example bounce_parts FILE.skyb [ITERS] [K]`
use skycore::bounce::bin_luminance;
use skycore::pipeline::light::Lighting;
use skycore::sky::{Sky, SkyModel, Sun};
use skycore::sun::SunLight;
use skycore::view::{Representation, View};
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args.next().expect("FILE.skyb");
    let iters: usize = args.next().map_or(10, |s| s.parse().unwrap());
    let k: usize = args.next().map_or(2, |s| s.parse().unwrap());
    if std::env::var("SYSTEM_MALLOC").is_err() {
        skycore::memory::keep_freed_memory();
    }
    let view = View::open(path.as_ref(), None, Representation::Stored).unwrap();
    let b = view.file.bounces.as_ref().expect("bounces");
    let shadings: Vec<skycore::material::Shading> = view
        .scene_shadings()
        .iter()
        .map(|_| skycore::material::Shading::Lambert { albedo: 0.5 })
        .collect();
    let tracer = &view.tracer;
    let mut t = [
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
        Vec::new(),
    ];
    let needed: Vec<bool> = b.hops().iter().map(|&h| (h as usize) < k).collect();
    println!(
        "{} patches, {} needed, {} points in needed, {} gather points, transfer {} entries",
        b.patches.patches.len(),
        needed.iter().filter(|&&x| x).count(),
        b.patches
            .patches
            .iter()
            .zip(&needed)
            .filter(|x| *x.1)
            .map(|x| x.0.points.len())
            .sum::<usize>(),
        b.points.len(),
        b.patches.transfer.weight.len()
    );
    let sky_needed: usize = (0..needed.len())
        .filter(|&i| needed[i])
        .map(|i| b.patches.sky.row(i).count())
        .sum();
    let tr_needed: usize = (0..needed.len())
        .filter(|&i| b.hops()[i] as usize + 2 <= k)
        .map(|i| b.patches.transfer.row(i).count())
        .sum();
    println!(
        "sky entries {} ({} in needed), transfer rows needed entries {}, gather entries {}, links {}",
        b.patches.sky.weight.len(),
        sky_needed,
        tr_needed,
        b.gather.weight.len(),
        b.links.weight.len()
    );
    println!(
        "bytes: patches {} (transfer {}, sky {}), gather {}, links {}, open patches {}",
        b.patches.bytes(),
        b.patches.transfer.bytes(),
        b.patches.sky.bytes(),
        b.gather.bytes(),
        b.links.bytes(),
        (0..b.patches.patches.len())
            .filter(|&i| b.patches.is_open(i))
            .count()
    );
    for i in 0..iters {
        let sun = Sun::from_degrees(40.0, 150.0 + 7.0 * i as f64).unwrap();
        let lighting = Lighting::new(
            Sky::with_default_scale(SkyModel::Cie(12), sun).unwrap(),
            SunLight::for_sky(SkyModel::Cie(12), sun),
            10,
        );
        let t0 = Instant::now();
        let albedo = b.patches.albedo(&shadings);
        let ta = Instant::now();
        let bins = bin_luminance(&lighting.sky, &lighting.sampling);
        let t1 = Instant::now();
        if i == 0 {
            println!(
                "albedo {:.2} ms, bins {:.2} ms",
                (ta - t0).as_secs_f64() * 1e3,
                (t1 - ta).as_secs_f64() * 1e3
            );
        }
        let sky_only = b.patches.direct_where(tracer, &bins, None, Some(&needed));
        let t2 = Instant::now();
        let direct = b
            .patches
            .direct_where(tracer, &bins, lighting.sun.as_ref(), Some(&needed));
        let t3 = Instant::now();
        let (total, _) = b
            .patches
            .irradiance_within(&direct, &albedo, k, Some(b.hops()));
        let t4 = Instant::now();
        let exitance: Vec<[f32; 3]> = total
            .iter()
            .zip(&albedo)
            .map(|(e, a)| [e[0] * a[0], e[1] * a[1], e[2] * a[2]])
            .collect();
        let at = b.gather.apply(&exitance);
        let t5 = Instant::now();
        let whole = b.irradiance(tracer, &lighting, &shadings, k).unwrap();
        let t6 = Instant::now();
        std::hint::black_box((sky_only, at, whole));
        for (v, d) in t
            .iter_mut()
            .zip([t1 - t0, t2 - t1, t3 - t2, t4 - t3, t5 - t4, t6 - t5])
        {
            v.push(d.as_secs_f64() * 1e3);
        }
    }
    // The whole move, end to end (weights, direct sun, bounces, pixels), warm.
    let relighter = view.relighter(&shadings).unwrap();
    let mut moves = Vec::new();
    let mut parts = Vec::new();
    for i in 0..iters.max(3) {
        let sun = Sun::from_degrees(40.0, 150.0 + 7.0 * i as f64).unwrap();
        let lighting = Lighting::new(
            Sky::with_default_scale(SkyModel::Cie(12), sun).unwrap(),
            SunLight::for_sky(SkyModel::Cie(12), sun),
            10,
        );
        let (_, t) = view.relight(&relighter, &lighting, &shadings, k).unwrap();
        if i > 0 {
            moves.push(t.total * 1e3);
            parts.push([t.weights, t.direct, t.indirect, t.pixels].map(|x| x * 1e3));
        }
    }
    let mut order: Vec<usize> = (0..moves.len()).collect();
    order.sort_by(|&a, &b| moves[a].total_cmp(&moves[b]));
    let m = order[order.len() / 2];
    println!(
        "move (warm, K {k}): median {:.1} ms (weights {:.1}, direct {:.1}, indirect {:.1}, pixels {:.1}), fastest {:.1} ms",
        moves[m], parts[m][0], parts[m][1], parts[m][2], parts[m][3], moves[order[0]]
    );
    for (name, v) in [
        "albedo+bins",
        "patch sky",
        "patch sky+sun",
        "bounces",
        "gather",
        "whole irradiance",
    ]
    .iter()
    .zip(&mut t)
    {
        v.sort_by(f64::total_cmp);
        println!(
            "{name:>18}: median {:.2} ms, fastest {:.2} ms",
            v[v.len() / 2],
            v[0]
        );
    }
}

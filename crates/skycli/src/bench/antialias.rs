//! `bench antialias`: what anti-aliasing costs and buys. The demo's overview at 512 x 420
//! against the same view rendered at 2048 x 1680 with one ray a pixel and box filtered 4 x 4
//! (issue 19's judge), for 1 .. 4 sub-samples a pixel side; the Sponza atrium's costs at
//! 256 x 210 and its error at 128 x 105 against 512 x 420. Draft visibility throughout: the
//! judge and the judged share it, so the error is the picture's sampling alone, and the
//! demo's judge at the balanced accuracy alone takes most of an hour on two cores.

#[allow(unused_imports)]
use super::*;

use skycore::pipeline::precompute::Accuracy;

/// One view traced and precomputed with `k` sub-samples a pixel side.
struct Run {
    gbuffer: GBuffer,
    basis: BasisImage,
    trace_s: f64,
    basis_s: f64,
}

fn run(
    scene: &Scene,
    tracer: &Tracer,
    camera: Camera,
    w: usize,
    h: usize,
    k: usize,
) -> Result<Run> {
    let t0 = Instant::now();
    let gbuffer = GBuffer::trace_antialiased(scene, tracer, camera, w, h, k)?;
    let trace_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let mut p = PrecomputeParams::new(10, Accuracy::Draft.bands());
    p.visibility = Accuracy::Draft.visibility();
    let basis = precompute(tracer, &gbuffer, scene.ray_offset(), p, &|_, _| {})?;
    Ok(Run {
        gbuffer,
        basis,
        trace_s,
        basis_s: t1.elapsed().as_secs_f64(),
    })
}

/// One relight of a run with the scene's materials.
fn relight(scene: &Scene, tracer: &Tracer, r: &Run, light: &Lighting) -> Result<Image> {
    let shadings: Vec<Shading> = scene.materials.iter().map(Shading::from_material).collect();
    let relighter = Relighter::new(&r.gbuffer, &r.basis, tracer, scene.ray_offset(), &shadings)?;
    Ok(relighter.relight(light)?.0)
}

/// Medians (ms) of 15 relights of `a` and of `b` after one of each (the first relight keeps
/// BRDF values for the next ones), taken in turns whose order alternates, so that the
/// machine's drift and whatever the one before leaves in the caches fall on both alike.
fn relight_times(
    scene: &Scene,
    tracer: &Tracer,
    (a, b): (&Run, &Run),
    light: &Lighting,
) -> Result<(f64, f64)> {
    let shadings: Vec<Shading> = scene.materials.iter().map(Shading::from_material).collect();
    let ra = Relighter::new(&a.gbuffer, &a.basis, tracer, scene.ray_offset(), &shadings)?;
    let rb = Relighter::new(&b.gbuffer, &b.basis, tracer, scene.ray_offset(), &shadings)?;
    ra.relight(light)?;
    rb.relight(light)?;
    let (mut ta, mut tb) = (Vec::new(), Vec::new());
    for round in 0..15 {
        let mut turn = [(&ra, &mut ta), (&rb, &mut tb)];
        if round % 2 == 1 {
            turn.reverse();
        }
        for (r, t) in turn {
            let t0 = Instant::now();
            r.relight(light)?;
            t.push(t0.elapsed().as_secs_f64() * 1e3);
        }
    }
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    Ok((median(ta), median(tb)))
}

fn luminance(img: &Image) -> Luminance {
    Luminance {
        width: img.width,
        height: img.height,
        y: (0..img.rgb.len()).map(|i| img.luminance(i)).collect(),
        surface: img.surface.clone(),
    }
}

/// The study of one scene and camera: the judge at `w k` x `h k`, then each sub-sample count.
#[allow(clippy::too_many_arguments)]
fn scene_rows(
    t: &mut Table,
    name: &str,
    scene: &Scene,
    tracer: &Tracer,
    camera: Camera,
    (w, h): (usize, usize),
    (cost_w, cost_h): (usize, usize),
    counts: &[usize],
    light: &Lighting,
) -> Result<()> {
    const JUDGE: usize = 4;
    eprintln!(
        "antialias: {name}, the judge at {}x{}",
        w * JUDGE,
        h * JUDGE
    );
    let judge = run(scene, tracer, camera, w * JUDGE, h * JUDGE, 1)?;
    let big = relight(scene, tracer, &judge, light)?;
    drop(judge);
    let reference = luminance(&big).box_filtered(JUDGE)?;
    // The costs' baseline: one ray a pixel at the cost size.
    let mut base: Option<Run> = None;
    for &k in counts {
        eprintln!("antialias: {name}, {k} x {k}");
        let small = run(scene, tracer, camera, w, h, k)?;
        let img = relight(scene, tracer, &small, light)?;
        let (e, _) = stats(&luminance(&img), &reference, 0.01)?;
        // Costs at the cost size (the error size for the demo).
        let cost = if (cost_w, cost_h) == (w, h) {
            small
        } else {
            drop(small);
            run(scene, tracer, camera, cost_w, cost_h, k)?
        };
        let kept = if base.is_none() {
            base = Some(cost);
            None
        } else {
            Some(cost)
        };
        let b = base.as_ref().expect("set on the first count");
        let c = kept.as_ref().unwrap_or(b);
        let (ms_b, ms) = relight_times(scene, tracer, (b, c), light)?;
        let surfaces = c.basis.surfaces();
        let (pre_b, pre) = (b.trace_s + b.basis_s, c.trace_s + c.basis_s);
        t.row(vec![
            name.to_string(),
            format!("{k} x {k}"),
            format!("{:.2}", 100.0 * e.rms),
            format!("{:.2}", 100.0 * e.p99),
            format!("{:.1}", 100.0 * e.max),
            format!("{:.2}", 100.0 * e.floored.median),
            format!("{:.2}", 100.0 * e.floored.p99),
            c.gbuffer.edges.len().to_string(),
            surfaces.to_string(),
            format!("{:.3}", surfaces as f64 / b.basis.surfaces() as f64),
            format!("{:.2}", c.trace_s),
            format!("{pre:.1}"),
            format!("{:.2}", pre / pre_b),
            format!("{ms:.0}"),
            format!("{:.2}", ms / ms_b),
        ]);
    }
    Ok(())
}

pub(super) fn antialias_study(out: &Path) -> Result<()> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    let sun = Sun::from_degrees(40.0, 200.0)?;
    let light = Lighting::new(
        Sky::with_default_scale(SkyModel::Cie(12), sun)?,
        SunLight::for_sky(SkyModel::Cie(12), sun),
        10,
    );
    let mut t = Table::new(&[
        "scene",
        "sub-samples",
        "rms %",
        "p99 %",
        "max %",
        "floored median %",
        "floored p99 %",
        "edge pixels",
        "surfaces",
        "basis memory (x)",
        "G-buffer s",
        "precompute s",
        "precompute (x)",
        "relight ms",
        "relight (x, interleaved with 1 x 1)",
    ]);
    let demo = Scene::load(&root.join("assets/demo.glb"), 0.0)?;
    let demo_tracer = Tracer::new(&demo)?;
    let overview = *demo.camera("overview").context("the demo's overview")?;
    scene_rows(
        &mut t,
        "demo overview",
        &demo,
        &demo_tracer,
        overview,
        (512, 420),
        (512, 420),
        &[1, 2, 3, 4],
        &light,
    )?;
    let sponza = Scene::load(&root.join("assets/sponza_lod4.glb"), 0.0)?;
    let sponza_tracer = Tracer::new(&sponza)?;
    let atrium = Camera::sponza_atrium();
    scene_rows(
        &mut t,
        "Sponza atrium",
        &sponza,
        &sponza_tracer,
        atrium,
        (128, 105),
        (256, 210),
        &[1, 3],
        &light,
    )?;
    t.write(
        out,
        "antialias",
        "Anti-aliasing: error against a 4 x 4 supersampled render, and its cost (N 10, draft visibility, CIE clear sky, sun 40°/200°)",
    )
}

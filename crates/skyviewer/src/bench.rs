//! `skyviewer --bench R`: what a slider move costs, without a window.
//!
//! Opens the view the viewer would (the full stage, or `--bench-stage S`, from the cache when
//! there; the load or precompute is timed), then moves the
//! sun through ten positions, `R` times each, and reports medians of: the weight table, the
//! direct sun (shadow rays), the CPU combine (the CPU path's dot products), the GPU passes
//! (upload of weights and direct light, relight and display compute passes, wait for the
//! GPU), the bounced light where the stage prepared bounces (the viewer's default count, as
//! its worker adds it to the direct light) and the two end-to-end paths, slider move to new
//! pixels: CPU weights + sun + bounces + GPU passes, and CPU weights + sun + bounces + CPU
//! combine.

use std::time::Instant;

use anyhow::{Context, Result};

use crate::app::Options;
use crate::gpu::{DisplayMode, GpuView, Recipe, headless_device};
use crate::job;
use crate::settings::Settings;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Runs the benchmark on stage `stage` of [`job::stages`] and prints the results.
pub fn run(opts: &Options, repeats: usize, stage: usize) -> Result<()> {
    let input = opts.input.as_ref().context("no scene to benchmark")?;
    let (scene, tracer) = job::load_scene(input)?;
    let (_, camera) = crate::app::initial_camera(&scene)?;
    let stages = job::stages(opts.width, opts.height, opts.codebook, opts.bounces);
    let stage = *stages.get(stage).with_context(|| {
        format!(
            "--bench-stage {stage}: the viewer has stages 0 .. {}",
            stages.len() - 1
        )
    })?;
    let t0 = Instant::now();
    let (view, cached) = job::load_or_compute(
        opts.cache.as_deref(),
        &scene,
        &tracer,
        input,
        camera,
        &stage,
        None,
        &|_| {},
    )?;
    println!(
        "view: {} {}x{} ({} surfaces), N = {}, {}: {} in {:.1} s",
        input.display(),
        stage.width,
        stage.height,
        view.file.gbuffer.surfaces.len(),
        stage.degree,
        match stage.codebook {
            Some(k) => format!("{k} codewords"),
            None => "raw vectors".into(),
        },
        if cached {
            "read from the cache"
        } else {
            "precomputed"
        },
        t0.elapsed().as_secs_f64()
    );
    let gpu = if opts.cpu_only {
        None
    } else {
        match headless_device() {
            Ok(d) => Some(d),
            Err(e) => {
                println!("GPU: none ({e:#})");
                None
            }
        }
    };
    if let Some((_, _, info)) = &gpu {
        println!(
            "GPU: {} ({:?}, {:?})",
            info.name, info.backend, info.device_type
        );
    }
    for (label, lambert) in [
        ("diffuse (Lambert 0.5 everywhere)", true),
        ("glTF materials", false),
    ] {
        let mut s = Settings::new(&view.scene, stage.degree);
        if lambert {
            s.materials =
                vec![Some(skycore::material::Shading::Lambert { albedo: 0.5 }); s.materials.len()];
        }
        let t = Instant::now();
        let relighter = view.relighter(&s.shadings(&view.scene))?;
        let setup = t.elapsed().as_secs_f64();
        let mut gv = match &gpu {
            Some((d, q, _)) => Some(GpuView::new(
                d.clone(),
                q.clone(),
                &view.file.gbuffer,
                &view.file.basis,
                &Recipe::of(&relighter),
            )?),
            None => None,
        };
        let shadings = s.shadings(&view.scene);
        let bounces = s.bounces.min(view.bounces_prepared());
        let (mut w, mut dsun, mut comb, mut g, mut pass) = (vec![], vec![], vec![], vec![], vec![]);
        let mut ind = vec![];
        for r in 0..repeats {
            for k in 0..10 {
                s.sun_altitude_deg = 8.0 + 7.0 * k as f64;
                s.sun_azimuth_deg = 120.0 + 12.0 * k as f64 + r as f64 * 0.01;
                let lighting = s.lighting()?;
                let t = Instant::now();
                let table = relighter.weight_table(&lighting)?;
                w.push(t.elapsed().as_secs_f64());
                let t = Instant::now();
                let mut direct = relighter.direct(&lighting)?;
                dsun.push(t.elapsed().as_secs_f64());
                let t = Instant::now();
                if let Some(extra) = view.indirect(&lighting, &shadings, bounces)? {
                    skycore::pipeline::indirect::add(&mut direct, &extra);
                }
                ind.push(t.elapsed().as_secs_f64());
                let t = Instant::now();
                let img = relighter.combine(&table, &direct)?;
                comb.push(t.elapsed().as_secs_f64());
                if let Some(gv) = gv.as_mut() {
                    let ev = skycore::display::auto_exposure(&img);
                    g.push(gv.relight(&table, &direct, DisplayMode::Tone { ev100: ev })?);
                    pass.extend(gv.last_pass_seconds());
                }
                relighter.recycle(table);
            }
        }
        let ms = |v: &Vec<f64>| median(v.clone()) * 1e3;
        println!(
            "{label}: {} weight entries, {} normals, setup {:.1} ms",
            relighter.entries(),
            relighter.normals(),
            setup * 1e3
        );
        println!(
            "  medians of {} moves: weights {:.2} ms, sun {:.2} ms, {bounces} bounces {:.2} ms, CPU combine {:.2} ms",
            w.len(),
            ms(&w),
            ms(&dsun),
            ms(&ind),
            ms(&comb)
        );
        println!(
            "  end to end, CPU path: {:.2} ms",
            ms(&w) + ms(&dsun) + ms(&ind) + ms(&comb)
        );
        if let Some(gv) = &gv {
            println!(
                "  GPU passes (upload + relight + display + wait): {:.2} ms; end to end, GPU path: {:.2} ms; GPU memory {:.2} MB",
                ms(&g),
                ms(&w) + ms(&dsun) + ms(&ind) + ms(&g),
                gv.bytes().total() as f64 / 1e6
            );
            if pass.is_empty() {
                println!("  compute pass alone: no timestamp queries on this device");
            } else {
                println!("  compute pass alone (GPU timestamps): {:.2} ms", ms(&pass));
            }
        }
    }
    Ok(())
}

//! The compute shaders against the CPU path, on whatever adapter wgpu finds (Mesa's lavapipe
//! in CI: software Vulkan).

mod common;

use std::sync::Arc;

use skycore::display::{FalseColor, tone_map};
use skycore::material::Shading;
use skyviewer::gpu::{DisplayMode, GpuView, headless_device};
use skyviewer::settings::Settings;
use skyviewer::worker::{Frame, Request, Worker};

fn frame(worker: &Worker, settings: &Settings) -> Frame {
    worker.request(Request {
        id: 0,
        settings: settings.clone(),
        cpu_image: true,
    });
    worker.wait().unwrap().unwrap()
}

/// Largest relative difference over surface pixels and channels, against the pixel's
/// luminance (so dark channels of a bright pixel do not dominate), floored at 1e-3 of the
/// image's mean surface luminance: a pixel whose sky light cancels to nearly nothing (dark
/// aluminium under the physical sky: 0.03 cd/m^2 among pixels of 3,000, its red and green
/// clamped at 0) differs between two orders of f32 sums by their rounding of terms a
/// hundred thousand times its size.
fn max_rel(gpu: &[[f32; 4]], cpu: &skycore::image::Image) -> f64 {
    let surfaces = (0..cpu.rgb.len()).filter(|&i| cpu.surface[i]);
    let count = surfaces.clone().count().max(1);
    let mean = surfaces.map(|i| cpu.luminance(i) as f64).sum::<f64>() / count as f64;
    let mut worst = 0f64;
    for (i, (g, c)) in gpu.iter().zip(&cpu.rgb).enumerate() {
        assert_eq!(g[3] > 0.5, cpu.surface[i], "surface mask of pixel {i}");
        let l = (cpu.luminance(i) as f64).max(1e-3 * mean).max(1e-3);
        // A saturated pixel (channels clamped at 0) is measured against its largest channel.
        let l = c.iter().fold(l, |a, &x| a.max(x as f64));
        for ch in 0..3 {
            worst = worst.max((g[ch] as f64 - c[ch] as f64).abs() / l);
        }
    }
    worst
}

#[test]
fn every_wgsl_file_parses_and_validates() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src/shaders");
    let mut seen = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "wgsl") {
            let src = std::fs::read_to_string(&p).unwrap();
            let module = naga::front::wgsl::parse_str(&src)
                .unwrap_or_else(|e| panic!("{}: {}", p.display(), e.emit_to_string(&src)));
            naga::valid::Validator::new(
                naga::valid::ValidationFlags::all(),
                naga::valid::Capabilities::empty(),
            )
            .validate(&module)
            .unwrap_or_else(|e| panic!("{}: {e:?}", p.display()));
            seen += 1;
        }
    }
    assert!(seen >= 2, "found {seen} shaders in {}", dir.display());
}

#[test]
fn gpu_relighting_equals_the_cpu_path_on_a_real_basis_file() {
    let cache = common::scratch("gpu-eq");
    let (device, queue, info) = headless_device().expect("an adapter (lavapipe in CI)");
    eprintln!("adapter: {} ({:?})", info.name, info.backend);
    // Quantized (read back from its .skyb) and raw; glTF materials (glossy metal facade,
    // view-dependent corners), a Lambert preset, and spectral presets under the physical sky
    // (three distinct channel weights per entry); full and truncated degree.
    for k in [Some(300), None] {
        let view = common::demo_view(&cache, 96, 80, 8, k);
        assert!(view.path.starts_with(&cache), "read from the cache file");
        let worker = Worker::start(view.clone(), Arc::new(|| {}));
        let mut s = Settings::new(&view.scene, 8);
        let mut gpu: Option<GpuView> = None;
        let mut used_pairs = false;
        // Preset 3: half the materials the aluminium preset, whose lobes are sampled per
        // surface (`pipeline::lobes`) and reach the GPU with the direct sun; preset 4 half a
        // glTF dielectric of roughness 0.3 (its lobe sampled, its smooth part in the table).
        for (alt, degree, preset) in [
            (35.0, 8, 0),
            (12.0, 5, 0),
            (60.0, 8, 1),
            (20.0, 7, 2),
            (25.0, 8, 3),
            (30.0, 8, 4),
        ] {
            s.sun_altitude_deg = alt;
            s.degree = degree;
            let lambert = preset == 1;
            s.sky = if preset == 2 {
                skycore::sky::SkyModel::Physical
            } else {
                skycore::sky::SkyModel::Cie(12)
            };
            s.materials = (0..s.materials.len())
                .map(|i| match preset {
                    1 => Some(Shading::Lambert { albedo: 0.6 }),
                    2 if i % 2 == 0 => Some(Shading::Aluminium { slope: 0.2 }),
                    2 => Some(Shading::Measured { index: i % 3 }),
                    3 if i % 2 == 1 => Some(Shading::Aluminium {
                        slope: skycore::material::ALUMINIUM_SLOPE,
                    }),
                    // A glTF dielectric whose lobe is sampled and whose smooth part alone is
                    // in the weight table.
                    4 if i % 2 == 0 => Some(Shading::Gltf {
                        metallic: 0.0,
                        roughness: 0.3,
                    }),
                    _ => None,
                })
                .collect();
            let f = frame(&worker, &s);
            let recipe = f.recipe.as_ref();
            if let Some(r) = recipe {
                used_pairs |= r.pairs.is_some();
            }
            let g = match gpu.as_mut() {
                None => gpu.insert(
                    GpuView::new(
                        device.clone(),
                        queue.clone(),
                        &view.file.gbuffer,
                        &view.file.basis,
                        recipe.unwrap(),
                    )
                    .unwrap(),
                ),
                Some(g) => {
                    if let Some(r) = recipe {
                        g.set_recipe(r).unwrap();
                    }
                    g
                }
            };
            g.relight(&f.table, &f.direct, DisplayMode::Tone { ev100: 12.0 })
                .unwrap();
            let cpu = f.image.unwrap();
            let d = max_rel(&g.read_linear().unwrap(), &cpu);
            eprintln!("k {k:?} alt {alt} n {degree} lambert {lambert}: max rel {d:.2e}");
            assert!(d <= 1e-4, "GPU vs CPU: {d:.3e}");
        }
        // A codebook-only basis relights pairwise (shared codeword x entry products), on the
        // GPU as on the CPU; raw vectors per pixel.
        assert_eq!(
            used_pairs,
            k.is_some(),
            "pairwise evaluation with codebook {k:?}"
        );
    }
}

/// A two-stage codebook (the viewer quantizes with a residual stage) relit per pixel on the
/// GPU adds each pixel's residual codeword's products, as the CPU does; pairwise evaluation
/// is the other test's.
#[test]
fn gpu_per_pixel_relighting_of_a_two_stage_codebook_equals_the_cpu_path() {
    use skycore::pipeline::relight::Evaluation;
    let cache = common::scratch("gpu-residual");
    let (device, queue, _) = headless_device().unwrap();
    let view = common::demo_view(&cache, 80, 64, 6, Some(200));
    let cb = view.file.basis.codebook().expect("quantized");
    assert!(
        cb.residual.is_some() && view.file.basis.is_quantized(),
        "the viewer's codebook has a residual stage"
    );
    let s = Settings::new(&view.scene, 6);
    let shadings = s.shadings(&view.scene);
    let mut r = view.relighter(&shadings).unwrap();
    r.set_evaluation(Evaluation::PerPixel).unwrap();
    let lighting = s.lighting().unwrap();
    let table = r.weight_table(&lighting).unwrap();
    let direct = r.direct(&lighting).unwrap();
    let cpu = r.combine(&table, &direct).unwrap();
    let recipe = skyviewer::gpu::Recipe::of(&r);
    assert!(recipe.pairs.is_none());
    // Pixels whose residual codeword is the stage's zero one carry none.
    let with = recipe
        .records
        .iter()
        .filter(|x| x.residual != u32::MAX)
        .count();
    assert!(2 * with > recipe.records.len(), "{with} residual codewords");
    let mut g = GpuView::new(device, queue, &view.file.gbuffer, &view.file.basis, &recipe).unwrap();
    g.relight(&table, &direct, DisplayMode::Tone { ev100: 12.0 })
        .unwrap();
    let d = max_rel(&g.read_linear().unwrap(), &cpu);
    assert!(d <= 1e-4, "GPU vs CPU: {d:.3e}");
    // Without the residual codewords the picture is another one: the test sees them.
    let mut first_only = recipe.clone();
    first_only
        .records
        .iter_mut()
        .for_each(|x| x.residual = u32::MAX);
    g.set_recipe(&first_only).unwrap();
    g.relight(&table, &direct, DisplayMode::Tone { ev100: 12.0 })
        .unwrap();
    let d = max_rel(&g.read_linear().unwrap(), &cpu);
    assert!(d > 1e-3, "first stage alone: {d:.3e}");
}

#[test]
fn display_shader_matches_the_cpu_tone_map_and_false_colour() {
    let cache = common::scratch("gpu-display");
    let (device, queue, _) = headless_device().unwrap();
    let view = common::demo_view(&cache, 64, 52, 6, None);
    let worker = Worker::start(view.clone(), Arc::new(|| {}));
    let s = Settings::new(&view.scene, 6);
    let f = frame(&worker, &s);
    let mut g = GpuView::new(
        device,
        queue,
        &view.file.gbuffer,
        &view.file.basis,
        f.recipe.as_ref().unwrap(),
    )
    .unwrap();
    let img = f.image.unwrap();
    let ev = skycore::display::auto_exposure(&img);
    g.relight(&f.table, &f.direct, DisplayMode::Tone { ev100: ev })
        .unwrap();
    let shown = g.read_display().unwrap();
    let mut worst = 0i32;
    for (p, c) in shown.iter().zip(&img.rgb) {
        for ch in 0..3 {
            worst = worst.max((p[ch] as i32 - tone_map(c[ch], ev) as i32).abs());
        }
    }
    assert!(worst <= 1, "tone map differs by {worst} steps");
    let scale = FalseColor::auto(&img);
    g.show(DisplayMode::FalseColor(scale)).unwrap();
    let shown = g.read_display().unwrap();
    let mut worst = 0i32;
    for (i, p) in shown.iter().enumerate() {
        let c = scale.color(img.luminance(i));
        for ch in 0..3 {
            worst = worst.max((p[ch] as i32 - c[ch] as i32).abs());
        }
    }
    assert!(worst <= 1, "false colour differs by {worst} steps");
}

#[test]
fn the_worker_shows_draft_lobes_then_the_full_trace() {
    // Aluminium on half the materials: the worker's first frame has their narrow lobes as
    // drafts (pending surfaces), it then refines them between requests and its last frame
    // equals the relight of a relighter that traces them in full at once, to the bit.
    let cache = common::scratch("worker-lobes");
    let view = common::demo_view(&cache, 128, 104, 6, None);
    let worker = Worker::start(view.clone(), Arc::new(|| {}));
    let mut s = Settings::new(&view.scene, 6);
    s.materials = (0..s.materials.len())
        .map(|i| {
            (i % 2 == 1).then_some(Shading::Aluminium {
                slope: skycore::material::ALUMINIUM_SLOPE,
            })
        })
        .collect();
    worker.request(Request {
        id: 0,
        settings: s.clone(),
        cpu_image: true,
    });
    let first = loop {
        if let Some(f) = worker.poll() {
            break f.unwrap();
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    };
    assert!(first.lobes_pending > 0 && first.recipe.is_some());
    let last = worker.wait().unwrap().unwrap();
    assert_eq!(last.lobes_pending, 0);
    let shadings = s.shadings(&view.scene);
    // Traced afresh, not from the view's cache the worker filled.
    let mut r = view.relighter(&shadings).unwrap();
    r.set_lobe_cache(Arc::new(skycore::pipeline::lobes::LobeCache::default()));
    let (want, _) = r.relight(&s.lighting().unwrap()).unwrap();
    assert!(r.lobe_stats().unwrap().reused == 0);
    assert!(
        last.image.unwrap().rgb == want.rgb,
        "the refined frame differs from the full trace"
    );
}

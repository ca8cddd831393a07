//! The scene commands: `precompute`, `render`, `reference`, `compare`, `sensors`.

use anyhow::{Context, Result, bail};
use glam::Vec3;
use skycore::bounce::{BounceParams, Bounces, MAX_BOUNCES, PathJudge};
use skycore::display::{FalseColor, tick_label};
use skycore::io::skyb::{BasisFile, write_atomic};
use skycore::pipeline::brute::{self, BruteParams};
use skycore::pipeline::gbuffer::GBuffer;
use skycore::pipeline::indirect::ImageParams;
use skycore::pipeline::precompute::{
    Accuracy, BandSampling, LineMethod, PrecomputeParams, VisibilityParams,
};
use skycore::pipeline::relight::Evaluation;
use skycore::pipeline::reuse::Reuse;
use skycore::pipeline::sensors::{self, Method, Sensor};
use skycore::sky::{Sky, UniformSky};
use skycore::view::{
    BounceSpec, Progress as ViewProgress, Quantize, Representation, View, ViewSpec, precompute_view,
};
use skycore::visibility::MarchParams;
use skycore::vq::{self, LbgParams};
use std::fmt::Write as _;
use std::path::Path;
use std::time::Instant;

use crate::args::{
    AccuracyArg, CodebookArgs, CompareArgs, FalseColorArg, LineArg, PrecomputeArgs, QuantizeArgs,
    ReferenceArgs, RenderArgs, SensorMethod, SensorsArgs, SunArgs, VisibilityArgs,
};
use crate::image_io;
use crate::job::{camera, lighting, load_scene, progress, shadings};

/// The accuracy preset of the flags.
pub fn accuracy(v: &VisibilityArgs) -> Accuracy {
    match v.accuracy {
        AccuracyArg::Draft => Accuracy::Draft,
        AccuracyArg::Balanced => Accuracy::Balanced,
        AccuracyArg::Final => Accuracy::Final,
    }
}

/// Initial band count from the flags: `--bands`, else the accuracy's.
pub fn bands(v: &VisibilityArgs) -> usize {
    v.bands.unwrap_or_else(|| accuracy(v).bands())
}

/// Visibility settings from the flags (checked with the precompute parameters): the accuracy
/// preset, with `--lines`, `--march-steps` and `--strips`
/// (uniform bands) overriding its parts.
pub fn visibility(v: &VisibilityArgs) -> VisibilityParams {
    let preset = accuracy(v).visibility();
    VisibilityParams {
        lines: match v.lines {
            LineArg::Auto => LineMethod::auto(),
            LineArg::Rays => LineMethod::Rays,
            LineArg::Planes => LineMethod::Planes,
        },
        march: MarchParams {
            steps: v.march_steps,
            ..MarchParams::default()
        },
        sampling: match v.strips {
            Some(s) => BandSampling::from_strips(s),
            None => preset.sampling,
        },
    }
}

pub fn precompute_cmd(a: PrecomputeArgs) -> Result<()> {
    let t0 = Instant::now();
    let mut params = PrecomputeParams::new(a.degree, bands(&a.visibility));
    params.visibility = visibility(&a.visibility);
    if !(a.normal_tolerance.is_finite() && (0.0..=10.0).contains(&a.normal_tolerance)) {
        bail!(
            "--normal-tolerance {} is invalid: between 0 and 10 degrees",
            a.normal_tolerance
        );
    }
    if !(a.max_memory_gb.is_finite() && a.max_memory_gb > 0.0) {
        bail!(
            "--max-memory-gb {} must be a positive number",
            a.max_memory_gb
        );
    }
    params.max_bytes = (a.max_memory_gb * (1u64 << 30) as f64) as u64;
    let preset = accuracy(&a.visibility).reuse();
    params.reuse = Reuse {
        tile: a.reuse_tile.unwrap_or(preset.tile),
        tolerance: a.reuse_tolerance.unwrap_or(preset.tolerance),
    };
    // Checks that need no scene first: fail in milliseconds.
    skycore::pipeline::gbuffer::check_size(a.view.width, a.view.height)?;
    let antialias = skycore::pipeline::gbuffer::check_antialias(
        a.view
            .antialias
            .unwrap_or(accuracy(&a.visibility).antialias()),
    )
    .context("--antialias")?;
    params.check(a.view.width * a.view.height)?;
    image_io_check_parent(&a.output)?;

    let codebook = match a.codebook {
        None => None,
        Some(k) => {
            let power = a.vq.metric_power;
            if !(power.is_finite() && (0.0..=4.0).contains(&power)) {
                bail!("--metric-power {power} is invalid: between 0 and 4");
            }
            Some(Quantize {
                k,
                residual: residual_codewords(a.vq.residual, k)?,
                power,
                gain_shape: !a.vq.no_gain,
                keep_raw: a.vq.keep_raw,
            })
        }
    };

    let bounces = image_bounce_spec(&a.bounce)?;
    let (scene, tracer) = load_scene(&a.scene, a.view.north_deg)?;
    let cam = camera(&a.view, &scene)?;
    let t_load = t0.elapsed().as_secs_f64();
    let spec = ViewSpec {
        scene: &scene,
        tracer: &tracer,
        scene_path: &a.scene,
        north_deg: a.view.north_deg,
        camera: cam,
        width: a.view.width,
        height: a.view.height,
        antialias,
        normal_tolerance_deg: a.normal_tolerance,
        params,
        codebook,
        bounces,
    };
    let bar = progress(a.view.width * a.view.height, a.progress.quiet, "precompute");
    let (file, report) = precompute_view(
        &spec,
        &|p| match p {
            ViewProgress::Basis { done, total } => {
                bar.set_length(total as u64);
                bar.set_position(done as u64)
            }
            ViewProgress::Quantize { iteration, max } => {
                bar.set_message("quantize");
                bar.set_length(max as u64);
                bar.set_position(iteration as u64)
            }
            ViewProgress::Bounces => bar.set_message("bounces"),
        },
        None,
    )?;
    bar.finish_and_clear();
    if let (Some(b), Some(r)) = (&file.bounces, &report.bounces) {
        eprintln!(
            "bounces: up to {}, {} gather points ({} on the {}-pixel grid, {} own), {} patches, {:.1} MB: {:.2} s patches + {:.2} s gather + {:.2} s transfers",
            b.bounces,
            r.grid_points + r.own_points,
            r.grid_points,
            b.image.stride,
            r.own_points,
            r.patches,
            b.bytes() as f64 / 1e6,
            r.sample_s,
            r.gather_s,
            r.transfer_s
        );
    }
    let (t_setup, t_basis) = (t_load + report.setup, report.basis);
    let surfaces = report.surfaces;
    let rays = file.basis.rays;
    if let Some(q) = &report.quantize {
        eprintln!(
            "quantize: {surfaces} vectors of {} into {} codewords{} in {} iterations ({} splits): {:.2} s, {} bytes stored, distortion {:.3e} ({:.3e} of the mean energy), {:.1} candidate codewords per vector",
            skycore::basis::coefficients(a.degree),
            q.codewords,
            residual_text(q.residual_codewords),
            q.lbg.distortion.len(),
            q.lbg.splits,
            q.seconds,
            q.bytes,
            q.distortion,
            q.distortion / q.energy.max(1e-300),
            q.lbg.candidates
        );
    }
    file.write(&a.output)?;
    eprintln!(
        "precompute: {}x{} pixels, {} surfaces ({} interpolated, reuse tile {}), {} triangles, N = {}, {} bands, {:?} lines, {:?}: {:.2} s setup, {:.2} s basis, {:.0} {} per exact surface -> {}",
        a.view.width,
        a.view.height,
        surfaces,
        file.basis.interpolated,
        params.reuse.tile,
        scene.triangles.len(),
        a.degree,
        params.bands,
        params.visibility.lines,
        params.visibility.sampling,
        t_setup,
        t_basis,
        rays as f64 / (surfaces - file.basis.interpolated).max(1) as f64,
        match params.visibility.lines {
            LineMethod::Rays => "rays",
            LineMethod::Planes => "BVH nodes",
        },
        a.output.display()
    );
    Ok(())
}

/// The residual stage's codewords: `--residual` (0: none, else at least 2), by default
/// [`vq::default_residual`].
fn residual_codewords(residual: Option<usize>, k: usize) -> Result<usize> {
    match residual {
        Some(1) => {
            bail!("--residual 1 is invalid: 0 (no residual stage) or at least 2 codewords")
        }
        Some(r) => Ok(r),
        None => Ok(vq::default_residual(k)),
    }
}

/// " + K residual" after a codebook's first-stage size, when it has that stage.
fn residual_text(k: usize) -> String {
    if k == 0 {
        String::new()
    } else {
        format!(" + {k} residual")
    }
}

/// Quantizes a file's basis into `k` codewords (LBG), keeping the raw vectors if asked;
/// without them the G-buffer is left out too (it is traced again at render time).
fn quantize_file(file: &mut BasisFile, k: usize, opts: &CodebookArgs, quiet: bool) -> Result<()> {
    let (power, keep_raw) = (opts.metric_power, opts.keep_raw);
    if !(power.is_finite() && (0.0..=4.0).contains(&power)) {
        bail!("--metric-power {power} is invalid: between 0 and 4");
    }
    let residual = residual_codewords(opts.residual, k)?;
    let b = &mut file.basis;
    let dim = skycore::basis::coefficients(b.degree);
    let t0 = Instant::now();
    let stages = 1 + (residual > 0) as usize;
    let bar = progress(LbgParams::new(k).max_iterations * stages, quiet, "quantize");
    let (cb, report) = b.quantize(k, residual, power, !opts.no_gain, &|it, _| {
        bar.set_position(it as u64)
    })?;
    bar.finish_and_clear();
    let raw = b.raw().context("the basis holds no raw vectors")?;
    let mse = vq::distortion(raw, &cb);
    let energy = raw.iter().map(|&x| (x as f64) * (x as f64)).sum::<f64>() / b.surfaces() as f64;
    eprintln!(
        "quantize: {} vectors of {dim} into {} codewords{} in {} iterations ({} splits): {:.2} s, {} bytes stored, distortion {:.3e} ({:.3e} of the mean energy), {:.1} candidate codewords per vector",
        b.surfaces(),
        cb.first_len(),
        residual_text(cb.len() - cb.first_len()),
        report.distortion.len(),
        report.splits,
        t0.elapsed().as_secs_f64(),
        cb.bytes(),
        mse,
        mse / energy.max(1e-300),
        report.candidates
    );
    b.set_codebook(cb, keep_raw)?;
    if !keep_raw {
        file.store_gbuffer = false;
    }
    Ok(())
}

/// For comparison with VQ: replaces the raw basis by its projection on its first `p` principal
/// components (per-pixel PCA in the same weighted space) and reports the memory that
/// representation takes.
fn pca_file(file: &mut BasisFile, p: usize, power: f32) -> Result<()> {
    let b = &mut file.basis;
    let dim = skycore::basis::coefficients(b.degree);
    if p == 0 || p > dim {
        bail!("--pca {p} is invalid: between 1 and N (N + 1) = {dim}");
    }
    let surfaces = b.surfaces();
    // In the same luminance-weighted space as the VQ, for a fair comparison.
    let scale = vq::luminance_scale(b.degree, power);
    let Some(data) = b.raw_mut() else {
        bail!("the basis holds no raw vectors");
    };
    let t0 = Instant::now();
    for v in data.chunks_mut(dim) {
        v.iter_mut().zip(&scale).for_each(|(x, s)| *x *= s);
    }
    let pca = vq::Pca::fit(data, dim);
    let mut coords = vec![0f32; p];
    for v in data.chunks_mut(dim) {
        pca.project(v, p, &mut coords);
        pca.reconstruct(&coords, v);
        v.iter_mut().zip(&scale).for_each(|(x, s)| *x /= s);
    }
    // f32 coefficients: f16 ones, spread over all coefficients by the rotation, are magnified
    // up to (l m)^p by the unscaling.
    let bytes = surfaces * p * 4 + dim * (p + 1) * 4;
    let kept: f64 = pca.variance[..p].iter().sum::<f64>() / pca.variance.iter().sum::<f64>();
    eprintln!(
        "pca: {} vectors onto {p} components ({:.4}% of the variance): {:.2} s, {bytes} bytes as f32 coefficients and axes",
        surfaces,
        100.0 * kept,
        t0.elapsed().as_secs_f64()
    );
    Ok(())
}

pub fn quantize_cmd(a: QuantizeArgs) -> Result<()> {
    image_io_check_parent(&a.output)?;
    let mut file = BasisFile::read(&a.basis)?;
    if let Some(p) = a.pca {
        pca_file(&mut file, p, a.vq.metric_power)?;
    } else {
        let k = a
            .codebook
            .context("give --codebook K (or --pca P to compare with principal components)")?;
        quantize_file(&mut file, k, &a.vq, a.progress.quiet)?;
    }
    file.write(&a.output)?;
    Ok(())
}

/// Fails early when an output's directory does not exist.
pub(crate) fn image_io_check_parent(out: &Path) -> Result<()> {
    let parent = out.parent().filter(|p| !p.as_os_str().is_empty());
    if let Some(p) = parent
        && !p.is_dir()
    {
        bail!(
            "output '{}': directory '{}' does not exist",
            out.display(),
            p.display()
        );
    }
    Ok(())
}

pub fn render_cmd(a: RenderArgs) -> Result<()> {
    let format = image_io::format_of(&a.still.output)?;
    image_io_check_parent(&a.still.output)?;
    let false_color = match a.false_color {
        None => None,
        Some(_) if format != image_io::Format::Png => {
            bail!(
                "--false-color writes a .png, not '{}'",
                a.still.output.display()
            )
        }
        Some(FalseColorArg::Auto) => Some(None),
        Some(FalseColorArg::Range(r)) => Some(Some(r)),
    };
    let repr = if a.unquantized {
        Representation::Unquantized
    } else {
        Representation::Stored
    };
    // Light flags first: bad ones fail before the scene loads.
    let mut light = lighting(&a.light, 1)?;
    let view = View::open(&a.stored.basis, a.stored.scene.as_deref(), repr)?;
    let file = &view.file;
    let degree = a.stored.degree.unwrap_or(file.basis.degree);
    if degree == 0 || degree > file.basis.degree {
        bail!(
            "--degree {degree} is invalid: the basis '{}' holds N = {}, use 1..={}",
            a.stored.basis.display(),
            file.basis.degree,
            file.basis.degree
        );
    }
    light.degree = degree;
    let bounces = view.bounces(a.stored.bounces)?;
    let scene = &view.scene;
    let sh = shadings(scene, &a.light.materials)?;
    let t0 = Instant::now();
    let mut relighter = view
        .relighter_with(&sh, a.group_scale, a.lobes)
        .with_context(|| format!("--group-scale {}", a.group_scale))?;
    relighter.set_lobe_rule(a.lobe_rule);
    let t_setup = t0.elapsed().as_secs_f64();
    let (img, t) = view.relight(&relighter, &light, &sh, bounces)?;
    match false_color {
        None => image_io::write(&a.still.output, &img, a.still.exposure)?,
        Some(scale) => {
            let scale = scale.unwrap_or_else(|| FalseColor::auto(&img));
            image_io::write_false_color(&a.still.output, &img, &scale)?;
            let ticks: Vec<String> = scale.ticks().iter().map(|&v| tick_label(v)).collect();
            eprintln!(
                "false colour: {} .. {} cd/m^2, log scale, legend ticks at {} cd/m^2",
                tick_label(scale.min),
                tick_label(scale.max),
                ticks.join(", ")
            );
        }
    }
    if a.timings {
        let (evaluation, products) = relighter.evaluation();
        eprintln!(
            "render: {}x{}, n = {degree}, {} normals, {} weight entries, {:?} ({} dot products), {bounces} bounces: setup {:.1} ms; relight {:.1} ms (weights {:.1} ms, direct sun + sky {:.1} ms, indirect {:.1} ms, {}pixels {:.1} ms)",
            img.width,
            img.height,
            relighter.normals(),
            t.entries,
            evaluation,
            products,
            t_setup * 1e3,
            t.total * 1e3,
            t.weights * 1e3,
            t.direct * 1e3,
            t.indirect * 1e3,
            if evaluation == Evaluation::Pairs {
                "pair dots + "
            } else {
                ""
            },
            t.pixels * 1e3
        );
        if let Some(l) = relighter.lobe_stats().filter(|l| l.surfaces > 0) {
            eprintln!(
                "sampled lobes: {} surfaces, {} rays ({} strata refined on edges), {} clusters, {:.1} MB, traced in {:.1} ms (part of the first relight)",
                l.surfaces,
                l.rays,
                l.refined,
                l.clusters,
                l.bytes as f64 / 1e6,
                l.seconds * 1e3
            );
        }
    }
    Ok(())
}

pub fn reference_cmd(a: ReferenceArgs) -> Result<()> {
    image_io::format_of(&a.still.output)?;
    image_io_check_parent(&a.still.output)?;
    let mut params = BruteParams {
        k: a.samples.unwrap_or(BruteParams::default().k),
        lobe_q: a.lobe_samples,
        refine: a.refine,
    };
    params.check()?;
    skycore::pipeline::gbuffer::check_size(a.view.width, a.view.height)?;
    if a.bounces > MAX_BOUNCES || !(1..=1 << 24).contains(&a.paths) {
        bail!(
            "--bounces {} / --paths {} are invalid: 0 .. {MAX_BOUNCES} bounces, 1 .. 16777216 paths",
            a.bounces,
            a.paths
        );
    }
    let antialias = skycore::pipeline::gbuffer::check_antialias(
        a.view.antialias.unwrap_or(Accuracy::Balanced.antialias()),
    )
    .context("--antialias")?;
    let light = lighting(&a.light, 1)?;
    let (scene, tracer) = load_scene(&a.scene, a.view.north_deg)?;
    let sh = shadings(&scene, &a.light.materials)?;
    if a.samples.is_none() {
        // Enough cells for the narrowest lobe of the materials (the bench's judge).
        params.k = BruteParams::judging(&sh)?.k;
    }
    let cam = camera(&a.view, &scene)?;
    let g =
        GBuffer::trace_antialiased(&scene, &tracer, cam, a.view.width, a.view.height, antialias)?;
    let bar = progress(g.surfaces.len(), a.progress.quiet, "reference");
    let t0 = Instant::now();
    let (img, rays) = brute::render(
        &tracer,
        &g,
        scene.ray_offset(),
        &sh,
        &light,
        params,
        &|done, _| bar.set_position(done as u64),
    )?;
    bar.finish_and_clear();
    let secs = t0.elapsed().as_secs_f64();
    let mut img = img;
    if a.bounces > 0 {
        let t = Instant::now();
        let bar = progress(g.surfaces.len(), a.progress.quiet, "bounces");
        let (extra, noise) = skycore::pipeline::indirect::path_traced_image(
            &scene,
            &tracer,
            &g,
            &sh,
            &light,
            a.bounces,
            a.paths,
            &|done, _| bar.set_position(done as u64),
        )?;
        bar.finish_and_clear();
        for (px, e) in img.rgb.iter_mut().zip(&extra) {
            for c in 0..3 {
                px[c] += e[c];
            }
        }
        let mut noise: Vec<f64> = noise.into_iter().filter(|&n| n > 0.0).collect();
        noise.sort_by(f64::total_cmp);
        let at =
            |q: f64| noise.get(((noise.len() as f64 * q) as usize).min(noise.len().max(1) - 1));
        eprintln!(
            "reference bounces: {} reflections, {} paths a pixel: {:.2} s; standard error of the indirect light: median {:.1}%, p90 {:.1}% of its value",
            a.bounces,
            a.paths,
            t.elapsed().as_secs_f64(),
            100.0 * at(0.5).copied().unwrap_or(0.0),
            100.0 * at(0.9).copied().unwrap_or(0.0)
        );
    }
    image_io::write(&a.still.output, &img, a.still.exposure)?;
    eprintln!(
        "reference: {}x{}, {} surfaces, K = {} ({} directions per pixel), {:.0} rays per surface pixel: {:.2} s",
        g.width,
        g.height,
        g.surfaces.len(),
        params.k,
        params.directions(),
        rays as f64 / g.surfaces.len().max(1) as f64,
        secs
    );
    Ok(())
}

/// Error statistics of `compare`.
#[derive(Debug)]
pub struct ErrorStats {
    /// Lit pixels (the relative statistics are over these).
    pub pixels: usize,
    /// Surface pixels of B darker than the floor (left out of the relative statistics).
    pub dark: usize,
    pub max: f64,
    pub rms: f64,
    pub p99: f64,
    pub worst: (usize, usize),
    /// `max |A - B| / mean(B)` over all surface pixels.
    pub abs_max: f64,
    /// The floored metric over every surface pixel: `|A - B| / max(B, judge x mean(B))`
    /// with `judge` = [`JUDGE_FLOOR`] (a dim pixel is judged against that floor, not its own
    /// value): median, p99, RMS.
    pub floored: Floored,
}

/// Fraction of the reference's mean surface luminance below which a pixel is judged against
/// that floor in [`Floored`] (the real-scene targets are stated in this metric).
pub const JUDGE_FLOOR: f64 = 0.05;

/// The floored relative error ([`ErrorStats::floored`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Floored {
    pub median: f64,
    pub p99: f64,
    pub rms: f64,
    pub max: f64,
}

/// Relative luminance error `|A - B| / B` over the lit surface pixels of B: those at least
/// `floor` times the mean surface luminance of B (a pixel that sees a sliver of sky has a
/// huge relative error on a negligible value); the absolute error over every surface pixel is
/// reported relative to that mean.
pub fn stats(
    a: &image_io::Luminance,
    b: &image_io::Luminance,
    floor: f64,
) -> Result<(ErrorStats, Vec<Option<f64>>)> {
    if (a.width, a.height) != (b.width, b.height) {
        bail!(
            "images differ in size: {}x{} vs {}x{}",
            a.width,
            a.height,
            b.width,
            b.height
        );
    }
    let surface: Vec<usize> = (0..b.y.len())
        .filter(|&i| b.surface[i] && b.y[i].is_finite())
        .collect();
    if surface.is_empty() {
        bail!("the reference image has no surface pixels to compare");
    }
    let mean = surface.iter().map(|&i| b.y[i] as f64).sum::<f64>() / surface.len() as f64;
    if mean <= 0.0 {
        bail!("the reference image is black: nothing to compare against");
    }
    let diff = |i: usize| {
        let (ya, yb) = (a.y[i] as f64, b.y[i] as f64);
        if ya.is_finite() {
            (ya - yb).abs()
        } else {
            f64::INFINITY
        }
    };
    let abs_max = surface.iter().map(|&i| diff(i)).fold(0.0, f64::max) / mean;
    let threshold = floor * mean;
    let rel: Vec<Option<f64>> = (0..a.y.len())
        .map(|i| {
            (b.surface[i] && b.y[i].is_finite() && b.y[i] as f64 >= threshold && b.y[i] > 0.0)
                .then(|| diff(i) / b.y[i] as f64)
        })
        .collect();
    let mut v: Vec<(f64, usize)> = rel
        .iter()
        .enumerate()
        .filter_map(|(i, r)| r.map(|r| (r, i)))
        .collect();
    if v.is_empty() {
        bail!("no lit surface pixels to compare");
    }
    let floor_lum = JUDGE_FLOOR * mean;
    let mut fl: Vec<f64> = surface
        .iter()
        .map(|&i| diff(i) / (b.y[i] as f64).max(floor_lum))
        .collect();
    fl.sort_by(f64::total_cmp);
    let nf = fl.len();
    let floored = Floored {
        median: fl[nf / 2],
        p99: fl[((0.99 * nf as f64).ceil() as usize).clamp(1, nf) - 1],
        rms: (fl.iter().map(|x| x * x).sum::<f64>() / nf as f64).sqrt(),
        max: fl[nf - 1],
    };
    v.sort_by(|x, y| x.0.total_cmp(&y.0));
    let n = v.len();
    let (max, wi) = v[n - 1];
    let rms = (v.iter().map(|x| x.0 * x.0).sum::<f64>() / n as f64).sqrt();
    let p99 = v[((0.99 * n as f64).ceil() as usize).clamp(1, n) - 1].0;
    Ok((
        ErrorStats {
            pixels: n,
            dark: surface.len() - n,
            max,
            rms,
            p99,
            worst: (wi % a.width, wi / a.width),
            abs_max,
            floored,
        },
        rel,
    ))
}

pub fn compare_cmd(a: CompareArgs) -> Result<()> {
    if !(a.heatmap_scale.is_finite() && a.heatmap_scale > 0.0) {
        bail!(
            "--heatmap-scale {} must be a positive percentage",
            a.heatmap_scale
        );
    }
    if let Some(h) = &a.heatmap {
        if image_io::format_of(h)? != image_io::Format::Png {
            bail!(
                "--heatmap '{}': the heat map is written as PNG",
                h.display()
            );
        }
        image_io_check_parent(h)?;
    }
    let ia = image_io::read_exr(&a.a)?;
    let ib = image_io::read_exr(&a.b)?;
    let ib = if a.box_filter == 1 {
        ib
    } else {
        ib.box_filtered(a.box_filter)
            .with_context(|| format!("--box {} on '{}'", a.box_filter, a.b.display()))?
    };
    if !(a.floor.is_finite() && (0.0..1.0).contains(&a.floor)) {
        bail!("--floor {} must be in [0, 1)", a.floor);
    }
    let (s, rel) = stats(&ia, &ib, a.floor)?;
    for at in &a.at {
        let xy: Vec<usize> = at
            .split(',')
            .map(|v| v.trim().parse::<usize>())
            .collect::<std::result::Result<_, _>>()
            .map_err(|_| anyhow::anyhow!("--at '{at}': expected X,Y pixel coordinates"))?;
        let &[x, y] = xy.as_slice() else {
            bail!("--at '{at}': expected X,Y pixel coordinates");
        };
        if x >= ib.width || y >= ib.height {
            bail!("--at '{at}': outside the {}x{} image", ib.width, ib.height);
        }
        let i = y * ib.width + x;
        println!(
            "at ({x}, {y}): A {:.6} cd/m^2, B {:.6} cd/m^2 ({})",
            ia.y[i],
            ib.y[i],
            if ib.surface[i] { "surface" } else { "sky" }
        );
    }
    println!(
        "lit pixels {}  max {:.4}%  rms {:.4}%  p99 {:.4}%  (worst at x = {}, y = {}); {} darker pixels left out; max |A-B| {:.4}% of the mean",
        s.pixels,
        100.0 * s.max,
        100.0 * s.rms,
        100.0 * s.p99,
        s.worst.0,
        s.worst.1,
        s.dark,
        100.0 * s.abs_max
    );
    println!(
        "floored (pixels below {:.0}% of the mean judged against that floor, all {} surface pixels): median {:.4}%  p99 {:.4}%  rms {:.4}%  max {:.4}%",
        100.0 * JUDGE_FLOOR,
        s.pixels + s.dark,
        100.0 * s.floored.median,
        100.0 * s.floored.p99,
        100.0 * s.floored.rms,
        100.0 * s.floored.max
    );
    if let Some(h) = &a.heatmap {
        let scale = a.heatmap_scale / 100.0;
        let img = image::RgbImage::from_fn(ia.width as u32, ia.height as u32, |x, y| {
            match rel[y as usize * ia.width + x as usize] {
                None => image::Rgb([40, 40, 40]),
                Some(r) => {
                    // black -> red -> yellow -> white over [0, scale].
                    let t = (r / scale).clamp(0.0, 1.0) * 3.0;
                    let c = |u: f64| (u.clamp(0.0, 1.0) * 255.0) as u8;
                    image::Rgb([c(t), c(t - 1.0), c(t - 2.0)])
                }
            }
        });
        image_io::write_png(h, &img)
            .map_err(|e| anyhow::anyhow!("cannot write heat map '{}': {e}", h.display()))?;
    }
    Ok(())
}

/// Parses the sensors CSV (header `x,y,z,nx,ny,nz`).
/// Reads a points CSV (`x,y,z,nx,ny,nz`, the model's frame) and turns the points with the
/// scene (`north_deg`, as [`skycore::scene::Scene::load`] turns the model).
pub fn read_points(path: &Path, north_deg: f64) -> Result<Vec<Sensor>> {
    let rot = skycore::scene::north_rotation(north_deg).as_mat3();
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("points file '{}': cannot read", path.display()))?;
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let header: Vec<String> = lines
        .next()
        .map(|(_, l)| {
            l.split(',')
                .map(|c| c.trim().to_ascii_lowercase())
                .collect()
        })
        .unwrap_or_default();
    if header != ["x", "y", "z", "nx", "ny", "nz"] {
        bail!(
            "points file '{}': the header must be x,y,z,nx,ny,nz",
            path.display()
        );
    }
    let mut out = Vec::new();
    for (i, line) in lines {
        let v: Vec<f32> = line
            .split(',')
            .map(|c| c.trim().parse::<f32>())
            .collect::<std::result::Result<_, _>>()
            .ok()
            .filter(|v: &Vec<f32>| v.len() == 6 && v.iter().all(|x| x.is_finite()))
            .with_context(|| {
                format!(
                    "points file '{}' line {}: expected six finite numbers, got '{line}'",
                    path.display(),
                    i + 1
                )
            })?;
        let normal = Vec3::new(v[3], v[4], v[5]);
        if normal.length() < 1e-6 {
            bail!(
                "points file '{}' line {}: the normal is zero",
                path.display(),
                i + 1
            );
        }
        out.push(Sensor {
            pos: rot * Vec3::new(v[0], v[1], v[2]),
            normal: rot * normal,
        });
    }
    if out.is_empty() {
        bail!("points file '{}' has no points", path.display());
    }
    Ok(out)
}

pub fn sensors_cmd(a: SensorsArgs) -> Result<()> {
    let bounces = a.bounce.bounces;
    if !a.light.materials.is_empty() && bounces == 0 {
        bail!(
            "--material has no effect on sensors without --bounces (they measure illuminance; materials reflect only in the bounces)"
        );
    }
    let bounce_params = bounce_params(&a.bounce)?;
    let light = lighting(&a.light, a.degree)?;
    if a.method == SensorMethod::Basis {
        let mut p = PrecomputeParams::new(a.degree, bands(&a.visibility));
        p.visibility = visibility(&a.visibility);
        p.check(0)?;
    }
    image_io_check_parent(&a.output)?;
    let points = read_points(&a.points, a.north_deg)?;
    let (scene, tracer) = load_scene(&a.scene, a.north_deg)?;
    let sh = shadings(&scene, &a.light.materials)?;
    let method = match a.method {
        SensorMethod::Basis => Method::Basis {
            degree: a.degree,
            bands: bands(&a.visibility),
            visibility: visibility(&a.visibility),
        },
        SensorMethod::Reference => Method::Reference(BruteParams {
            k: a.samples,
            lobe_q: 2,
            refine: a.refine,
        }),
    };
    let readings = sensors::read(
        &tracer,
        scene.ray_offset(),
        &points,
        &light.sky,
        light.sun.as_ref(),
        method,
    )?;
    // The bounced light, split by source: patches for the method, paths for the reference.
    let receivers: Vec<(Vec3, Vec3)> = points
        .iter()
        .map(|p| (p.pos, p.normal.normalize()))
        .collect();
    let indirect: Vec<(f64, f64)> = if bounces == 0 {
        vec![(0.0, 0.0); points.len()]
    } else if a.method == SensorMethod::Basis {
        let b = Bounces::new(&scene, &tracer, &receivers, bounce_params, bounces)?;
        let t = Instant::now();
        let ind = b.indirect(
            &tracer,
            &light.sky,
            &light.sampling,
            light.sun.as_ref(),
            &sh,
        );
        eprintln!(
            "bounces: {bounces}, {} patches ({:.1} MB, gather {:.1} MB), precompute {:.2} s patches + {:.2} s gather, relight {:.1} ms",
            b.patches.patches.len(),
            b.patches.bytes() as f64 / 1e6,
            b.gather.bytes() as f64 / 1e6,
            b.precompute_s.0,
            b.precompute_s.1,
            1e3 * t.elapsed().as_secs_f64()
        );
        ind.sky.into_iter().zip(ind.sun).collect()
    } else {
        let paths = a.bounce.paths;
        if !(1..=100_000_000).contains(&paths) {
            bail!("--paths {paths} is invalid: 1 .. 100,000,000");
        }
        use rayon::prelude::*;
        let judge = PathJudge {
            scene: &scene,
            tracer: &tracer,
            shadings: &sh,
            sampling: &light.sampling,
            bounces,
            paths,
        };
        let sky_only = receivers
            .par_iter()
            .enumerate()
            .map(|(i, r)| {
                let sky = judge.indirect(*r, &light.sky, None, 2 * i as u64);
                let sun = match &light.sun {
                    Some(s) => judge.indirect(
                        *r,
                        &Sky::Uniform(UniformSky::new(0.0)),
                        Some(s),
                        2 * i as u64 + 1,
                    ),
                    None => (0.0, 0.0),
                };
                (sky, sun)
            })
            .collect::<Vec<_>>();
        for (i, ((_, e1), (_, e2))) in sky_only.iter().enumerate() {
            eprintln!(
                "sensor {i}: path-traced bounces, standard error {:.3} lx (sky) / {:.3} lx (sun)",
                e1, e2
            );
        }
        sky_only
            .into_iter()
            .map(|((s, _), (u, _))| (s, u))
            .collect()
    };
    let mut csv = String::from("x,y,z,nx,ny,nz,illuminance_lux,sky_lux,sun_lux,indirect_lux\n");
    for ((p, r), (is, iu)) in points.iter().zip(&readings).zip(&indirect) {
        writeln!(
            csv,
            "{},{},{},{},{},{},{:.6},{:.6},{:.6},{:.6}",
            p.pos.x,
            p.pos.y,
            p.pos.z,
            p.normal.x,
            p.normal.y,
            p.normal.z,
            r.total() + is + iu,
            r.sky + is,
            r.sun + iu,
            is + iu
        )
        .expect("writing to a String");
    }
    write_atomic(&a.output, csv.as_bytes())?;
    Ok(())
}

/// The bounce precompute of `precompute`'s flags, checked (`None` for `--bounces 0`).
pub fn image_bounce_spec(b: &crate::args::ImageBounceArgs) -> Result<Option<BounceSpec>> {
    if b.bounces > MAX_BOUNCES {
        bail!("--bounces {} is invalid: 0 .. {MAX_BOUNCES}", b.bounces);
    }
    let params = BounceParams {
        spacing: b.bounce_spacing,
        rays: b.bounce_rays,
        ..BounceParams::default()
    };
    params
        .check()
        .context("--bounce-spacing or --bounce-rays")?;
    let image = ImageParams {
        stride: b.bounce_stride,
        rays: b.gather_rays,
    };
    image.check().context("--bounce-stride or --gather-rays")?;
    Ok((b.bounces > 0).then_some(BounceSpec {
        bounces: b.bounces,
        params,
        image,
    }))
}

/// The bounce settings of the flags, checked.
pub fn bounce_params(b: &crate::args::BounceArgs) -> Result<BounceParams> {
    if b.bounces > MAX_BOUNCES {
        bail!("--bounces {} is invalid: 0 .. {MAX_BOUNCES}", b.bounces);
    }
    let p = BounceParams {
        spacing: b.bounce_spacing,
        rays: b.bounce_rays,
        gather_rays: b.gather_rays,
        ..BounceParams::default()
    };
    p.check()
        .context("--bounce-spacing, --bounce-rays or --gather-rays")?;
    Ok(p)
}

pub fn sun_cmd(a: SunArgs) -> Result<()> {
    if a.clock.lat.is_none() {
        bail!("give --lat, --lon, --date YYYY-MM-DD and --time HH:MM");
    }
    let s = crate::job::sun_of(&a.clock)?;
    if a.json {
        println!(
            "{}",
            serde_json::json!({
                "altitude_deg": s.altitude_deg,
                "apparent_altitude_deg": s.apparent_altitude_deg,
                "azimuth_deg": s.azimuth_deg,
            })
        );
    } else {
        println!(
            "sun altitude {:.4} deg (apparent {:.4} deg with standard refraction), azimuth {:.4} deg clockwise from north",
            s.altitude_deg, s.apparent_altitude_deg, s.azimuth_deg
        );
    }
    Ok(())
}

//! What every study shares: a view of a scene, a precompute, a relight, a reference, errors.

#[allow(unused_imports)]
use super::*;

/// A scene, its BVH and the G-buffer of one camera: what a study relights before any basis
/// exists (skycore's [`skycore::view::View`] is the stored view of a basis file).
pub(super) struct TracedView {
    pub(super) scene: Scene,
    pub(super) tracer: Tracer,
    pub(super) gbuffer: GBuffer,
}

pub(super) fn open_view(scene_path: &Path, w: usize, h: usize) -> Result<TracedView> {
    let scene = Scene::load(scene_path, 0.0)?;
    let tracer = Tracer::new(&scene)?;
    let camera = scene
        .camera("overview")
        .or_else(|| scene.cameras.first().map(|c| &c.camera))
        .copied()
        .context("the scene defines no camera")?;
    let gbuffer = GBuffer::trace(&scene, &tracer, camera, w, h)?;
    Ok(TracedView {
        scene,
        tracer,
        gbuffer,
    })
}

pub(super) fn basis(v: &TracedView, n: usize, bands: usize) -> Result<(BasisImage, f64)> {
    basis_with(v, n, bands, LineMethod::auto())
}

pub(super) fn basis_with(
    v: &TracedView,
    n: usize,
    bands: usize,
    lines: LineMethod,
) -> Result<(BasisImage, f64)> {
    let t0 = Instant::now();
    let mut p = PrecomputeParams::new(n, bands);
    p.visibility = VisibilityParams {
        lines,
        ..VisibilityParams::standard()
    };
    let b = precompute(&v.tracer, &v.gbuffer, v.scene.ray_offset(), p, &|_, _| {})?;
    Ok((b, t0.elapsed().as_secs_f64()))
}

pub(super) fn lighting(alt: f64, az: f64, degree: usize) -> Result<Lighting> {
    let sun = Sun::from_degrees(alt, az)?;
    Ok(Lighting::new(
        Sky::with_default_scale(SkyModel::Cie(12), sun)?,
        SunLight::for_sky(SkyModel::Cie(12), sun),
        degree,
    ))
}

pub(super) fn luminance(img: &Image) -> Luminance {
    Luminance {
        width: img.width,
        height: img.height,
        y: (0..img.rgb.len()).map(|i| img.luminance(i)).collect(),
        surface: img.surface.clone(),
    }
}

pub(super) fn errors(img: &Image, reference: &Image) -> Result<ErrorStats> {
    Ok(stats(&luminance(img), &luminance(reference), 0.01)?.0)
}

/// Relights and returns (image, seconds, weight entries).
pub(super) fn relight(
    v: &TracedView,
    b: &BasisImage,
    shadings: &[Shading],
    light: &Lighting,
    grid: Option<usize>,
    view_scale: f64,
) -> Result<(Image, f64, usize)> {
    let mut r = Relighter::with_lobes(
        &v.gbuffer,
        b,
        &v.tracer,
        v.scene.ray_offset(),
        shadings,
        view_scale,
        LobeMode::Sampled,
    )?;
    r.set_grid(grid);
    // Best of two: the first one also warms caches.
    let mut best = f64::MAX;
    let mut img = None;
    for _ in 0..2 {
        let (i, t) = r.relight(light)?;
        best = best.min(t.total);
        img = Some(i);
    }
    Ok((img.expect("ran"), best, r.entries()))
}

pub(super) fn reference(
    v: &TracedView,
    shadings: &[Shading],
    light: &Lighting,
) -> Result<(Image, f64)> {
    let t0 = Instant::now();
    let (img, _) = brute::render(
        &v.tracer,
        &v.gbuffer,
        v.scene.ray_offset(),
        shadings,
        light,
        judge(shadings)?,
        &|_, _| {},
    )?;
    Ok((img, t0.elapsed().as_secs_f64()))
}

/// The brute force's settings for judging `shadings` ([`BruteParams::judging`]).
pub(super) fn judge(shadings: &[Shading]) -> Result<BruteParams> {
    Ok(BruteParams::judging(shadings)?)
}

pub(super) fn scene_shadings(s: &Scene) -> Vec<Shading> {
    s.materials.iter().map(Shading::from_material).collect()
}

pub(super) fn lambert_shadings(s: &Scene) -> Vec<Shading> {
    vec![Shading::Lambert { albedo: 0.5 }; s.materials.len()]
}

pub(super) fn pct(x: f64) -> String {
    format!("{:.2}", 100.0 * x)
}

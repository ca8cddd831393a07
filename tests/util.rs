//! Helpers of the integration tests: a calculation point with analytic box occluders, its
//! band-source visibility, and the basis-vs-reference comparison.
//!
//! Index of the suites: `numerics.rs` (closed forms, basis vs brute force across N),
//! `extremes.rs` (sun, normals, views, roughness and N at their limits), `pipeline.rs` (the
//! scene pipeline: closed forms, a slot, box edges, basis vs reference, files, Sponza).

use glam::DVec3;
use skycore::basis::{BandLayout, Visibility, basis_vector, dot};
use skycore::brdf::Brdf;
use skycore::frame::LocalFrame;
use skycore::reference::{ReferenceParams, integrate};
use skycore::sky::{Sky, SkyModel, Sun};
use skycore::test_util::{Aabb, BoxScene};
use skycore::visibility::{MarchParams, from_predicate};
use skycore::weights::{Integrand, compute};
use std::path::PathBuf;

/// A calculation point: position, normal, view direction (towards the eye) and occluders.
pub struct Point {
    pub pos: DVec3,
    pub normal: DVec3,
    pub view: DVec3,
    pub scene: BoxScene,
}

impl Point {
    pub fn open(normal: DVec3, view: DVec3) -> Self {
        Self {
            pos: DVec3::ZERO,
            normal,
            view,
            scene: BoxScene::default(),
        }
    }

    pub fn with_box(mut self, min: DVec3, max: DVec3) -> Self {
        self.scene.boxes.push(Aabb::new(min, max));
        self
    }

    pub fn frame(&self) -> LocalFrame {
        LocalFrame::new(self.normal).unwrap()
    }

    /// Visibility with `bands` bands, sections bisected to 1e-7 rad.
    pub fn visibility(&self, bands: usize) -> Visibility {
        let layout = BandLayout::uniform(bands).unwrap();
        let params = MarchParams {
            steps: 256,
            tolerance: 1e-7,
        };
        from_predicate(self.normal, &layout, params, |d| {
            self.scene.visible(self.pos, d)
        })
        .0
    }
}

/// Basis-method luminance at degree `n` and the reference, for the same visibility.
pub struct Comparison {
    pub reference: f64,
    /// `(N, basis value)`.
    pub basis: Vec<(usize, f64)>,
}

impl Comparison {
    pub fn run(point: &Point, sky: &Sky, brdf: &Brdf, degrees: &[usize], bands: usize) -> Self {
        let vis = point.visibility(bands);
        let it = Integrand::new(point.frame(), point.view, sky, brdf);
        let reference = integrate(&it, &vis, ReferenceParams::default()).unwrap();
        let basis = degrees
            .iter()
            .map(|&n| {
                let w = compute(&it, n, None).unwrap();
                let b = basis_vector(&vis, n).unwrap();
                (n, dot(&w.values, &b))
            })
            .collect();
        Self { reference, basis }
    }

    /// Relative error at degree `n`.
    pub fn error(&self, n: usize) -> f64 {
        let v = self.basis.iter().find(|(k, _)| *k == n).unwrap().1;
        (v - self.reference).abs() / self.reference.abs()
    }
}

/// Direction from altitude and azimuth (degrees, clockwise from north), glTF frame.
pub fn dir_deg(alt: f64, az: f64) -> DVec3 {
    skycore::sky::Sun::from_degrees(alt, az)
        .unwrap()
        .direction()
}

/// A sky with the sun at `alt`, `az` (degrees) and zenith luminance `lz` (cd/m^2).
pub fn sky(model: SkyModel, alt: f64, az: f64, lz: f64) -> Sky {
    Sky::new(model, Sun::from_degrees(alt, az).unwrap(), lz).unwrap()
}

/// A roof seen from the south at `view_elev` degrees, with a wall to the north (z in
/// [-30, -10]) whose top edge passes exactly through the mirror direction, raised by `raise`
/// metres (0: the edge cuts the lobe in half; > 0: the mirror direction is blocked).
pub fn roof_under_north_wall(view_elev: f64, raise: f64) -> Point {
    let top = 10.0 * view_elev.to_radians().tan() + raise;
    Point::open(DVec3::Y, dir_deg(view_elev, 180.0))
        .with_box(DVec3::new(-50.0, -1.0, -30.0), DVec3::new(50.0, top, -10.0))
}

/// Path of a file in the workspace's `assets/`.
pub fn assets(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join("assets")
        .join(name)
}

/// The demo scene's `overview` camera at `width` x `height`, traced with `antialias`
/// sub-samples a side on edges (1: one ray a pixel).
pub fn demo_view_antialiased(
    width: usize,
    height: usize,
    antialias: usize,
) -> (
    skycore::scene::Scene,
    skycore::scene::Tracer,
    skycore::pipeline::gbuffer::GBuffer,
) {
    let scene = skycore::scene::Scene::load(&assets("demo.glb"), 0.0).unwrap();
    let tracer = skycore::scene::Tracer::new(&scene).unwrap();
    let camera = *scene.camera("overview").unwrap();
    let g = skycore::pipeline::gbuffer::GBuffer::trace_antialiased(
        &scene, &tracer, camera, width, height, antialias,
    )
    .unwrap();
    (scene, tracer, g)
}

/// [`demo_view_antialiased`] with one ray a pixel.
pub fn demo_view(
    width: usize,
    height: usize,
) -> (
    skycore::scene::Scene,
    skycore::scene::Tracer,
    skycore::pipeline::gbuffer::GBuffer,
) {
    demo_view_antialiased(width, height, 1)
}

/// The basis of view `g` of `scene` at degree `n` with `bands` initial bands (the other
/// parameters at [`skycore::pipeline::precompute::PrecomputeParams::new`]'s), no progress.
pub fn basis_of(
    scene: &skycore::scene::Scene,
    tracer: &skycore::scene::Tracer,
    g: &skycore::pipeline::gbuffer::GBuffer,
    n: usize,
    bands: usize,
) -> skycore::pipeline::precompute::BasisImage {
    skycore::pipeline::precompute::precompute(
        tracer,
        g,
        scene.ray_offset(),
        skycore::pipeline::precompute::PrecomputeParams::new(n, bands),
        &|_, _| {},
    )
    .unwrap()
}

/// The brute-force image of view `g` of `scene` under `light` at the reference's defaults
/// ([`skycore::pipeline::brute::BruteParams::default`]), no progress.
pub fn reference_image(
    scene: &skycore::scene::Scene,
    tracer: &skycore::scene::Tracer,
    g: &skycore::pipeline::gbuffer::GBuffer,
    shadings: &[skycore::material::Shading],
    light: &skycore::pipeline::light::Lighting,
) -> skycore::image::Image {
    let params = skycore::pipeline::brute::BruteParams::default();
    reference_image_with(scene, tracer, g, shadings, light, params)
}

/// [`reference_image`] with the brute force's settings `params`.
pub fn reference_image_with(
    scene: &skycore::scene::Scene,
    tracer: &skycore::scene::Tracer,
    g: &skycore::pipeline::gbuffer::GBuffer,
    shadings: &[skycore::material::Shading],
    light: &skycore::pipeline::light::Lighting,
    params: skycore::pipeline::brute::BruteParams,
) -> skycore::image::Image {
    skycore::pipeline::brute::render(
        tracer,
        g,
        scene.ray_offset(),
        shadings,
        light,
        params,
        &|_, _| {},
    )
    .unwrap()
    .0
}

//! Shared by the viewer's tests: the bundled demo scene and small views of it.

#![allow(dead_code)]

use std::path::PathBuf;
use std::sync::Arc;

use skycore::view::View;
use skyviewer::job::{self, Stage};

/// `assets/` of the workspace.
pub fn assets() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../assets")
}

pub fn demo() -> PathBuf {
    assets().join("demo.glb")
}

pub fn sponza() -> PathBuf {
    assets().join("sponza_lod4.glb")
}

/// A fresh directory under the target's temporary directory.
pub fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("skyviewer-test-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The demo's overview camera at `width x height`, degree `n`, 16 bands, with a codebook of
/// `k` codewords or raw; cached in `cache` (so a second call reads the file back).
pub fn demo_view(
    cache: &std::path::Path,
    width: usize,
    height: usize,
    n: usize,
    k: Option<usize>,
) -> Arc<View> {
    let (scene, tracer) = job::load_scene(&demo()).unwrap();
    let camera = scene.camera("overview").copied().unwrap();
    let stage = Stage {
        width,
        height,
        degree: n,
        bands: 16,
        accuracy: skycore::pipeline::precompute::Accuracy::Draft,
        // Edge pixels too, so the GPU's mix of parts is compared with the CPU's.
        antialias: 2,
        march: false,
        codebook: k,
        bounces: 0,
    };
    let (v, _) = job::load_or_compute(
        Some(cache),
        &scene,
        &tracer,
        &demo(),
        camera,
        &stage,
        None,
        &|_| {},
    )
    .unwrap();
    Arc::new(v)
}

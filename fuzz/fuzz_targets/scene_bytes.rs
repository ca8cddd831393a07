//! glTF loading from bytes (`.glb`, or `.gltf` with data URIs): an error or a scene, never a
//! panic; an accepted scene gets its BVH and a tiny G-buffer from its first camera.
#![no_main]

use libfuzzer_sys::fuzz_target;
use skycore::pipeline::gbuffer::GBuffer;
use skycore::scene::{Scene, Tracer};

fuzz_target!(|data: &[u8]| {
    let Ok(scene) = Scene::from_slice(data, "fuzz input", 0.0) else {
        return;
    };
    let Ok(tracer) = Tracer::new(&scene) else {
        return;
    };
    if let Some(c) = scene.cameras.first() {
        let _ = GBuffer::trace(&scene, &tracer, c.camera, 8, 6);
    }
});

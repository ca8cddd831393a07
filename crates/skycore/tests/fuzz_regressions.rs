//! Inputs the fuzzers (`fuzz/`) found crashing, kept as regression tests: each must now give
//! an error that names the input, not a panic.

use std::path::Path;

use skycore::scene::Scene;

fn input(name: &str) -> Vec<u8> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fuzz_regressions")
        .join(name);
    std::fs::read(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn glb_whose_position_accessor_does_not_exist() {
    // The JSON's "accessors" key is corrupted, so POSITION names accessor 0 of none: gltf-json
    // 1.4.1's validation indexed it unchecked and panicked.
    let bytes = input("scene-accessor-out-of-range.glb");
    let err = Scene::from_slice(&bytes, "crash.glb", 0.0)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("crash.glb") && err.contains("accessor"),
        "{err}"
    );
    // And from a file, as the CLI loads it.
    let dir = std::env::temp_dir().join(format!("skycore-fuzz-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("crash.glb");
    std::fs::write(&path, &bytes).unwrap();
    let err = Scene::load(&path, 0.0).unwrap_err().to_string();
    assert!(err.contains("accessor"), "{err}");
}

#[test]
fn large_mutated_coordinates_build_a_bvh_without_tripping_its_validation() {
    // The demo with its vertex bytes mutated: coordinates of ~1e3 and more, where obvhs 0.4's
    // debug self-validation (absolute tolerance 1e-5) failed on a sound BVH. Debug builds now
    // skip that validation for obvhs (workspace Cargo.toml); loading must give a scene and a
    // BVH or an error, never a panic.
    let bytes = input("scene-bvh-validation-tolerance.glb");
    if let Ok(scene) = Scene::from_slice(&bytes, "mutated.glb", 0.0) {
        let _ = skycore::scene::Tracer::new(&scene);
    }
}

#[test]
fn coordinates_of_1e37_are_refused_before_the_bvh_build() {
    // Vertex bytes mutated into values up to 1.3e37: the BVH builder's surface areas overflowed
    // and obvhs 0.4 indexed out of bounds (a panic in release builds too).
    let bytes = input("scene-coordinates-1e37.glb");
    let scene = Scene::from_slice(&bytes, "huge.glb", 0.0).unwrap();
    let err = skycore::scene::Tracer::new(&scene)
        .err()
        .expect("refused")
        .to_string();
    assert!(err.contains("huge.glb") && err.contains("units"), "{err}");
}

#[test]
fn image_without_uri_or_buffer_view() {
    // An image entry whose source fields were mutated away: gltf 1.4.1 unwrapped its URI.
    let bytes = input("scene-image-without-source.glb");
    let err = Scene::from_slice(&bytes, "image.glb", 0.0)
        .unwrap_err()
        .to_string();
    assert!(err.contains("image"), "{err}");
}

#[test]
fn glb_declaring_fewer_bytes_than_its_header() {
    // The GLB header's total length mutated below 12: gltf 1.4.1 subtracted the header size
    // from it unchecked.
    let bytes = input("scene-glb-length-below-header.glb");
    let err = Scene::from_slice(&bytes, "short.glb", 0.0)
        .unwrap_err()
        .to_string();
    assert!(err.contains("short.glb") && err.contains("header"), "{err}");
}

#[test]
fn position_accessor_of_the_wrong_type() {
    // POSITION's accessor type mutated (no longer VEC3 of f32): gltf 1.4.1's reader
    // debug-asserted the element size and would read misaligned data in release builds.
    let bytes = input("scene-position-accessor-wrong-type.glb");
    let err = Scene::from_slice(&bytes, "type.glb", 0.0)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("wrong type") || err.contains("accessor"),
        "{err}"
    );
}

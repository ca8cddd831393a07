//! `skycli point` end to end: a good run prints the table; bad input is one line and exit 1.

mod common;

use common::skycli;

#[test]
fn point_prints_basis_against_reference() {
    let (code, out, err) = skycli(&[
        "point",
        "--normal",
        "0,0,1",
        "--canyon-deg",
        "30",
        "--degree",
        "10,32",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("reference:"), "{out}");
    // Diffuse wall: the relative error at N = 32 is printed and small.
    let row = out
        .lines()
        .find(|l| l.trim_start().starts_with("32 "))
        .expect("row N = 32");
    let err32: f64 = row.split_whitespace().nth(4).unwrap().parse().unwrap();
    assert!(err32 < 2e-3, "{row}");
}

#[test]
fn bad_input_is_one_line_and_nonzero() {
    for args in [
        &["point", "--sky", "cie:16"][..],
        &["point", "--normal", "0,0,0"],
        &["point", "--normal", "1,nan,0"],
        &["point", "--normal", "1,2"],
        &["point", "--degree", "0"],
        &["point", "--degree", "4.5"],
        &["point", "--sun-altitude", "95"],
        &["point", "--zenith-luminance", "-3"],
        &["point", "--brdf", "velvet:1"],
        &["point", "--brdf", "gltf:0.5,0.5,2"],
        &["point", "--grid", "8", "--degree", "10"],
        &["point", "--bands", "1"],
        &["point", "--canyon-deg", "90"],
    ] {
        let (code, out, err) = skycli(args);
        assert_eq!(code, 1, "{args:?}: {out} {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: {err}");
        assert!(err.starts_with("skycli: error: "), "{args:?}: {err}");
    }
}

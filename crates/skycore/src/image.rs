//! The linear image every relight, reference and display works with.

/// A linear image: linear sRGB in cd/m^2 (photometric: the luminance of a pixel is `Y =
/// 0.2126 R + 0.7152 G + 0.0722 B`, [`crate::spectrum`]), and a mask of the pixels that show
/// a surface (the others show the sky).
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    pub width: usize,
    pub height: usize,
    pub rgb: Vec<[f32; 3]>,
    pub surface: Vec<bool>,
}

impl Image {
    /// Luminance of pixel `i` (cd/m^2).
    pub fn luminance(&self, i: usize) -> f32 {
        let [r, g, b] = self.rgb[i];
        0.2126 * r + 0.7152 * g + 0.0722 * b
    }
}

/// A `width x height` image box filtered `k x k` (each side must divide by `k`): per output
/// pixel the mean of `value` over its sub-pixels, and whether at least half of them show a
/// surface (`surface`, `width x height` long). The judge of a render at `k` times the size.
pub fn box_filter(
    width: usize,
    height: usize,
    k: usize,
    value: impl Fn(usize) -> f64,
    surface: &[bool],
) -> crate::Result<(Vec<f64>, Vec<bool>)> {
    if k == 0 || !width.is_multiple_of(k) || !height.is_multiple_of(k) {
        return Err(crate::Error::Image(format!(
            "cannot box filter a {width}x{height} image by {k}: each side must be a multiple of it"
        )));
    }
    if surface.len() != width * height {
        return Err(crate::Error::Mismatch(format!(
            "a {width}x{height} image has {} surface flags",
            surface.len()
        )));
    }
    let (w, h) = (width / k, height / k);
    let mut mean = vec![0f64; w * h];
    let mut covered = vec![false; w * h];
    for oy in 0..h {
        for ox in 0..w {
            let (mut sum, mut n) = (0f64, 0usize);
            for j in 0..k {
                for i in 0..k {
                    let s = (oy * k + j) * width + ox * k + i;
                    sum += value(s);
                    n += surface[s] as usize;
                }
            }
            mean[oy * w + ox] = sum / (k * k) as f64;
            covered[oy * w + ox] = 2 * n >= k * k;
        }
    }
    Ok((mean, covered))
}

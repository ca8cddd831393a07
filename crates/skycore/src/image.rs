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

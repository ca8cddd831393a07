//! glTF 2.0 metallic-roughness BRDF, as the specification's Appendix B writes it:
//!
//! ```text
//! alpha = roughness^2
//! D   = alpha^2 / (pi ((n·h)^2 (alpha^2 - 1) + 1)^2)
//! Vis = 1 / ((|n·l| + sqrt(alpha^2 + (1 - alpha^2)(n·l)^2)) (|n·v| + sqrt(alpha^2 + (1 - alpha^2)(n·v)^2)))
//! specular = Vis D
//! metal      = specular (c + (1 - c)(1 - |v·h|)^5)                   (conductor_fresnel, f0 = base colour)
//! dielectric = mix(c / pi, specular, 0.04 + 0.96 (1 - |v·h|)^5)     (fresnel_mix, ior 1.5)
//! f = mix(dielectric, metal, metallic)
//! ```
//!
//! `c` is the channel's base colour. Smooth part: `(1 - metallic)(1 - F_dielectric) c / pi`;
//! lobe: `((1 - metallic) F_dielectric + metallic F_metal) Vis D`.

use glam::DVec3;
use std::f64::consts::{FRAC_1_PI, PI};

use super::{MIN_ROUGHNESS, schlick};
use crate::Result;
use crate::error::check_range;

/// Dielectric f0 of the glTF specification (ior = 1.5).
const DIELECTRIC_F0: f64 = 0.04;

/// glTF metallic-roughness parameters for one channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GltfPbr {
    /// Base colour of this channel, linear, `[0, 1]`.
    pub base: f64,
    /// `[0, 1]`.
    pub metallic: f64,
    /// Perceptual roughness, `[0, 1]`; values below [`MIN_ROUGHNESS`] are raised to it.
    pub roughness: f64,
}

impl GltfPbr {
    pub fn new(base: f64, metallic: f64, roughness: f64) -> Result<Self> {
        check_range("base colour", base, 0.0, 1.0)?;
        check_range("metallic", metallic, 0.0, 1.0)?;
        check_range("roughness", roughness, 0.0, 1.0)?;
        Ok(Self {
            base,
            metallic,
            roughness: roughness.max(MIN_ROUGHNESS),
        })
    }

    /// GGX alpha = roughness^2.
    #[inline]
    pub fn alpha(&self) -> f64 {
        self.roughness * self.roughness
    }

    /// The lobe's Fresnel factor at `v·h`: affine in Schlick's `(1 - v·h)^5`, from
    /// `fresnel_weight(1)` at 0 to 1 at 1.
    #[inline]
    pub fn fresnel_weight(&self, vh: f64) -> f64 {
        (1.0 - self.metallic) * schlick(DIELECTRIC_F0, vh) + self.metallic * schlick(self.base, vh)
    }

    #[inline]
    fn vis(&self, nl: f64, nv: f64) -> f64 {
        ggx_vis(self.alpha() * self.alpha(), nl, nv)
    }

    /// The lobe of GGX `alpha` without its Fresnel factor, `Vis D`, and the `v·h` its Fresnel
    /// factor takes, for `l` and `v` above the surface (`None` elsewhere): a metal's value is
    /// `F(v·h)` times the first.
    pub fn lobe_geometry(alpha: f64, l: DVec3, v: DVec3) -> Option<(f64, f64)> {
        let h = (l + v).normalize_or_zero();
        let nh = h.z;
        if nh <= 0.0 || l.z <= 0.0 || v.z <= 0.0 {
            return None;
        }
        let a2 = alpha * alpha;
        Some((ggx_d(a2, nh) * ggx_vis(a2, l.z, v.z), v.dot(h).abs()))
    }

    /// The lobe's sample weight `lobe (n·l) / pdf(l)` without the Fresnel factor,
    /// `4 Vis (n·l)(v·h) / (n·h)` (unit local `l`, `v` and their half vector `h`, above the
    /// surface).
    #[inline]
    pub fn sample_geometry(alpha: f64, l: DVec3, v: DVec3, h: DVec3) -> f64 {
        4.0 * ggx_vis(alpha * alpha, l.z, v.z) * l.z * v.dot(h) / h.z
    }

    /// `smooth + lobe` in one pass (one half vector, one Schlick term each).
    #[inline]
    pub(super) fn eval(&self, l: DVec3, v: DVec3) -> f64 {
        self.eval_at([self.base], l, v)[0]
    }

    /// [`GltfPbr::eval`] of this material's metallic and roughness at `K` base colours (a glTF
    /// material's two weight-table terms are base 0 and 1): one half vector, one D and one Vis
    /// for all of them.
    #[inline]
    pub(super) fn eval_at<const K: usize>(&self, bases: [f64; K], l: DVec3, v: DVec3) -> [f64; K] {
        let h = (l + v).normalize_or_zero();
        let vh = v.dot(h).abs();
        let fd = schlick(DIELECTRIC_F0, vh);
        let diffuse = bases.map(|b| (1.0 - self.metallic) * (1.0 - fd) * b * FRAC_1_PI);
        let nh = h.z;
        if nh <= 0.0 || v.z <= 0.0 {
            return diffuse;
        }
        let a2 = self.alpha() * self.alpha();
        let d = ggx_d(a2, nh);
        let vis = self.vis(l.z, v.z);
        std::array::from_fn(|i| {
            let f = (1.0 - self.metallic) * fd + self.metallic * schlick(bases[i], vh);
            diffuse[i] + f * vis * d
        })
    }

    /// The diffuse part at `v·h = 1` (Schlick's minimum, `F = 0.04`): the constant under
    /// [`super::Brdf::lambertian`].
    pub(super) fn lambertian(&self) -> f64 {
        (1.0 - self.metallic) * (1.0 - DIELECTRIC_F0) * self.base * FRAC_1_PI
    }

    pub(super) fn smooth(&self, l: DVec3, v: DVec3) -> f64 {
        if self.metallic >= 1.0 {
            return 0.0;
        }
        let h = (l + v).normalize_or_zero();
        let vh = v.dot(h).abs();
        (1.0 - self.metallic) * (1.0 - schlick(DIELECTRIC_F0, vh)) * self.base * FRAC_1_PI
    }

    pub(super) fn lobe(&self, l: DVec3, v: DVec3) -> f64 {
        let h = (l + v).normalize_or_zero();
        let nh = h.z;
        if nh <= 0.0 {
            return 0.0;
        }
        let a2 = self.alpha() * self.alpha();
        let d = ggx_d(a2, nh);
        self.fresnel_weight(v.dot(h)) * self.vis(l.z, v.z) * d
    }

    /// `lobe (n·l) / pdf(l)` for `l` reflected about `h`, with `pdf(l) = D (n·h) / (4 v·h)`:
    /// `4 F Vis (n·l)(v·h) / (n·h)`, free of the (possibly huge) `D`.
    pub(super) fn lobe_sample_weight(&self, l: DVec3, v: DVec3, h: DVec3) -> f64 {
        let vh = v.dot(h);
        4.0 * self.fresnel_weight(vh) * self.vis(l.z, v.z) * l.z * vh / h.z
    }
}

/// The GGX distribution `D` of `alpha^2 = a2` at `n·h = nh`.
#[inline]
fn ggx_d(a2: f64, nh: f64) -> f64 {
    let t = nh * nh * (a2 - 1.0) + 1.0;
    a2 / (PI * t * t)
}

/// The height-correlated Smith visibility `Vis` of GGX `alpha^2 = a2`.
#[inline]
fn ggx_vis(a2: f64, nl: f64, nv: f64) -> f64 {
    let gl = nl + (a2 + (1.0 - a2) * nl * nl).sqrt();
    let gv = nv + (a2 + (1.0 - a2) * nv * nv).sqrt();
    1.0 / (gl * gv)
}

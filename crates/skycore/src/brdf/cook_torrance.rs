//! Cook–Torrance (1982) conductor: `f = kd / pi + F(v·h; eta) D G / (4 (n·l)(n·v))` with the
//! Beckmann distribution `D = exp(-tan^2 t / m^2) / (pi m^2 cos^4 t)` (normalised so that
//! `∫ D (n·h) dω = 1`, Walter et al. 2007), the V-cavity masking
//! `G = min(1, 2 (n·h)(n·v) / (v·h), 2 (n·h)(n·l) / (v·h))`, and the exact Fresnel reflectance
//! of the complex index `eta = n + i k`. The seed paper's aluminium walls use this model.

use glam::DVec3;
use std::f64::consts::{FRAC_1_PI, PI};

use super::{Complex, fresnel_conductor};
use crate::Result;
use crate::error::check_range;

/// Smallest Beckmann slope accepted (a mirror for every practical purpose).
const MIN_SLOPE: f64 = 1e-6;

/// Complex refractive index of aluminium, `(wavelength nm, n, k)`: Rakić 1998 (Appl. Opt. 37,
/// 5271), Lorentz–Drude fit, values rounded to three digits (632.8 nm gives n = 1.373,
/// k = 7.618). Linearly interpolated between rows, held constant outside.
pub const ALUMINIUM_NK: [(f64, f64, f64); 9] = [
    (400.0, 0.490, 4.86),
    (450.0, 0.618, 5.47),
    (500.0, 0.769, 6.08),
    (550.0, 0.958, 6.69),
    (600.0, 1.200, 7.26),
    (650.0, 1.470, 7.79),
    (700.0, 1.830, 8.31),
    (750.0, 2.400, 8.62),
    (800.0, 2.800, 8.45),
];

/// Aluminium's complex index at `lambda_nm`.
pub fn aluminium_nk(lambda_nm: f64) -> Complex {
    let t = &ALUMINIUM_NK;
    if lambda_nm <= t[0].0 {
        return Complex::new(t[0].1, t[0].2);
    }
    for w in t.windows(2) {
        let ((l0, n0, k0), (l1, n1, k1)) = (w[0], w[1]);
        if lambda_nm <= l1 {
            let s = (lambda_nm - l0) / (l1 - l0);
            return Complex::new(n0 + s * (n1 - n0), k0 + s * (k1 - k0));
        }
    }
    let last = t[t.len() - 1];
    Complex::new(last.1, last.2)
}

/// Cook–Torrance parameters for one channel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CookTorrance {
    /// Complex refractive index of the conductor at this channel's wavelength.
    pub eta: Complex,
    /// Beckmann RMS slope (radians of half-vector spread), `[1e-6, 1]`.
    pub m: f64,
    /// Diffuse albedo added as `kd / pi` (0 for a bare metal), `[0, 1]`.
    pub kd: f64,
}

impl CookTorrance {
    pub fn new(eta: Complex, m: f64, kd: f64) -> Result<Self> {
        check_range("index n", eta.re, 1e-3, 100.0)?;
        check_range("index k", eta.im, 0.0, 100.0)?;
        check_range("Beckmann slope m", m, 0.0, 1.0)?;
        check_range("diffuse albedo kd", kd, 0.0, 1.0)?;
        Ok(Self {
            eta,
            m: m.max(MIN_SLOPE),
            kd,
        })
    }

    /// Bare aluminium at `lambda_nm` with Beckmann slope `m`.
    pub fn aluminium(lambda_nm: f64, m: f64) -> Result<Self> {
        check_range("wavelength (nm)", lambda_nm, 300.0, 2000.0)?;
        Self::new(aluminium_nk(lambda_nm), m, 0.0)
    }

    pub(super) fn smooth(&self, _l: DVec3, _v: DVec3) -> f64 {
        self.kd * FRAC_1_PI
    }

    /// `G / ((n·l)(n·v))` written so that grazing angles never divide zero by zero.
    #[inline]
    fn g_over_nl_nv(nl: f64, nv: f64, nh: f64, vh: f64) -> f64 {
        (1.0 / (nl * nv))
            .min(2.0 * nh / (vh * nl))
            .min(2.0 * nh / (vh * nv))
    }

    pub(super) fn lobe(&self, l: DVec3, v: DVec3) -> f64 {
        let h = (l + v).normalize_or_zero();
        let nh = h.z;
        if nh <= 0.0 {
            return 0.0;
        }
        let vh = v.dot(h).max(1e-300);
        let c2 = nh * nh;
        let tan2 = (1.0 - c2) / c2;
        let m2 = self.m * self.m;
        let d = (-tan2 / m2).exp() / (PI * m2 * c2 * c2);
        fresnel_conductor(vh, self.eta) * d * Self::g_over_nl_nv(l.z, v.z, nh, vh) / 4.0
    }

    /// [`super::Brdf::eval`] of Cook–Torrance BRDFs that share the slope `m` (a conductor's
    /// spectral samples, which differ in their index and diffuse part) at one pair of
    /// directions, into `out`: the half vector, D and G once, each value the same to the bit
    /// as its own evaluation.
    /// `fresnel(k, c, v·h)` gives sample `k`'s reflectance (the exact equations, or a table).
    pub(super) fn eval_shared<'a>(
        cs: impl Iterator<Item = &'a CookTorrance>,
        m: f64,
        l: DVec3,
        v: DVec3,
        out: &mut [f64],
        fresnel: impl Fn(usize, &CookTorrance, f64) -> f64,
    ) {
        let smooth = |c: &CookTorrance| if l.z <= 0.0 { 0.0 } else { c.kd * FRAC_1_PI };
        let h = (l + v).normalize_or_zero();
        let nh = h.z;
        if l.z <= 0.0 || v.z <= 0.0 || nh <= 0.0 {
            for (o, c) in out.iter_mut().zip(cs) {
                *o = smooth(c) + 0.0;
            }
            return;
        }
        let vh = v.dot(h).max(1e-300);
        let c2 = nh * nh;
        let tan2 = (1.0 - c2) / c2;
        let m2 = m * m;
        let d = (-tan2 / m2).exp() / (PI * m2 * c2 * c2);
        let g = Self::g_over_nl_nv(l.z, v.z, nh, vh);
        for (k, (o, c)) in out.iter_mut().zip(cs).enumerate() {
            *o = smooth(c) + fresnel(k, c, vh) * d * g / 4.0;
        }
    }

    /// The lobe of slope `m` without its Fresnel factor, `D G / (4 (n·l)(n·v))`, and the `v·h`
    /// its Fresnel factor takes, as the whole BRDF ([`super::Brdf::eval_samples_with`];
    /// `whole`: zero unless `l` and `v` are above the surface) or the lobe alone evaluate
    /// them: a bare conductor's value at every sample is `fresnel_k(v·h)` times the first
    /// (`None` where it is zero).
    pub fn lobe_geometry(m: f64, l: DVec3, v: DVec3, whole: bool) -> Option<(f64, f64)> {
        let h = (l + v).normalize_or_zero();
        let nh = h.z;
        if nh <= 0.0 || (whole && (l.z <= 0.0 || v.z <= 0.0)) {
            return None;
        }
        let vh = v.dot(h).max(1e-300);
        let c2 = nh * nh;
        let tan2 = (1.0 - c2) / c2;
        let m2 = m * m;
        let d = (-tan2 / m2).exp() / (PI * m2 * c2 * c2);
        Some((d * Self::g_over_nl_nv(l.z, v.z, nh, vh) / 4.0, vh))
    }

    /// The lobe's sample weight `lobe (n·l) / pdf(l)` without the Fresnel factor, `G (v·h) / ((n·v)(n·h))`
    /// (unit local light `l`, view `v` and their half vector `h`, all above the surface).
    #[inline]
    pub fn sample_geometry(l: DVec3, v: DVec3, h: DVec3) -> f64 {
        let (nh, vh) = (h.z, v.dot(h));
        Self::g_over_nl_nv(l.z, v.z, nh, vh) * l.z * vh / nh
    }

    /// `lobe (n·l) / pdf(l)` with `pdf(l) = D (n·h) / (4 v·h)`: `F G (v·h) / ((n·v)(n·h))`.
    pub(super) fn lobe_sample_weight(&self, l: DVec3, v: DVec3, h: DVec3) -> f64 {
        let (nh, vh) = (h.z, v.dot(h));
        fresnel_conductor(vh, self.eta) * Self::g_over_nl_nv(l.z, v.z, nh, vh) * l.z * vh / nh
    }
}

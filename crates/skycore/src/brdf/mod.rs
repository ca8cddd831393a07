//! Reflectance models, evaluated in the local frame of a calculation point (`z` = normal), for
//! one channel (a wavelength or a colour channel): every value is a scalar in 1/sr.
//!
//! | model | source |
//! |---|---|
//! | [`Brdf::Lambert`] | `albedo / pi` |
//! | [`Brdf::Gltf`] | glTF 2.0 metallic-roughness, specification Appendix B (GGX, separable Smith, Schlick) |
//! | [`Brdf::GltfSmooth`] | the smooth (diffuse) part of a glTF material alone |
//! | [`Brdf::CookTorrance`] | Cook and Torrance 1982 with the exact complex-index Fresnel of a conductor; Beckmann distribution normalised as in Walter et al. 2007 |
//!
//! Every glossy model splits into a smooth part and a specular lobe (`eval = smooth + lobe`) so
//! that the weight quadrature can integrate a lobe too narrow for its grid with samples placed
//! by the lobe's own distribution ([`Brdf::sample_lobe`]).

mod cook_torrance;
mod fresnel;
mod gltf;

pub use cook_torrance::{ALUMINIUM_NK, CookTorrance, aluminium_nk};
pub use fresnel::{Complex, FresnelBank, FresnelTable, fresnel_conductor, schlick};
pub use gltf::GltfPbr;

use glam::DVec3;
use std::f64::consts::{FRAC_1_PI, PI};

use crate::Result;
use crate::error::check_range;

/// The smallest glTF roughness used; below it the lobe (GGX alpha = 1e-6 rad) is a mirror in
/// every practical sense, and 0 would make the distribution a true delta (0/0 in D).
pub const MIN_ROUGHNESS: f64 = 1e-3;

/// A reflectance model for one channel.
#[derive(Clone, Debug, PartialEq)]
pub enum Brdf {
    /// Ideal diffuse reflector, `albedo / pi`, independent of the view.
    Lambert { albedo: f64 },
    /// glTF 2.0 metallic-roughness material.
    Gltf(GltfPbr),
    /// Cook–Torrance conductor (plus an optional diffuse term).
    CookTorrance(CookTorrance),
    /// The smooth part of a glTF material alone, `(1 - metallic)(1 - F(v·h)) base / pi`: what a
    /// base colour adds to a dielectric (`rho(1) - rho(0)`), broad where the material's lobe
    /// is narrow, so the weight table integrates it on node tables while the lobe takes the
    /// grid (`pipeline::relight`). It depends on the view through the Fresnel factor only.
    GltfSmooth(GltfPbr),
}

/// The width [`Brdf::lobe_width`] gives [`Brdf::GltfSmooth`]: its Fresnel factor varies over
/// about a radian of light direction, as a lobe of roughness 1 does.
pub const SMOOTH_WIDTH: f64 = 1.0;

/// One sample of a specular lobe: a unit local light direction and the estimator weight
/// `mass lobe(l, v) (n·l) / pdf(l)`, so that `∫ lobe(l, v) g(l) (n·l) dω ≈ Σ weight g(l)`.
#[derive(Clone, Copy, Debug)]
pub struct LobeSample {
    pub dir: DVec3,
    pub weight: f64,
}

impl Brdf {
    /// Lambertian reflector; `albedo` in `[0, 1]`.
    pub fn lambert(albedo: f64) -> Result<Self> {
        check_range("albedo", albedo, 0.0, 1.0)?;
        Ok(Brdf::Lambert { albedo })
    }

    /// BRDF value (1/sr) for unit local light direction `l` and view direction `v`.
    /// Zero when `l` is below the surface. The specular lobe is zero for views from behind
    /// (`v.z <= 0`); the diffuse part does not depend on the side of the eye (a renderer that
    /// sees a back face flips the normal first).
    #[inline]
    pub fn eval(&self, l: DVec3, v: DVec3) -> f64 {
        match self {
            Brdf::Gltf(g) if l.z > 0.0 => g.eval(l, v),
            _ => self.smooth(l, v) + self.lobe(l, v),
        }
    }

    /// Two BRDFs at the same directions, `[a.eval(l, v), b.eval(l, v)]` to the bit; glTF
    /// materials that differ only in base colour (the two terms of one material) share the
    /// geometry of the lobe.
    #[inline]
    pub fn eval_two(a: &Brdf, b: &Brdf, l: DVec3, v: DVec3) -> [f64; 2] {
        match (a, b) {
            (Brdf::Gltf(x), Brdf::Gltf(y))
                if l.z > 0.0 && x.metallic == y.metallic && x.roughness == y.roughness =>
            {
                x.eval_at([x.base, y.base], l, v)
            }
            _ => [a.eval(l, v), b.eval(l, v)],
        }
    }

    /// `out[k] = brdfs[k].eval(l, v)` to the bit (`out` as long as `brdfs`); Cook–Torrance
    /// BRDFs of one slope (a conductor's spectral samples) share the lobe's geometry.
    pub fn eval_samples(brdfs: &[Brdf], l: DVec3, v: DVec3, out: &mut [f64]) {
        Self::eval_samples_with(brdfs, &[], l, v, out);
    }

    /// [`Brdf::eval_samples`] with each Cook–Torrance sample's Fresnel reflectance from its
    /// [`FresnelTable`] (`tables[k]` for `brdfs[k]`; within 1e-6 of the equations), or from
    /// the equations when `tables` is not one a BRDF.
    pub fn eval_samples_with(
        brdfs: &[Brdf],
        tables: &[std::sync::Arc<FresnelTable>],
        l: DVec3,
        v: DVec3,
        out: &mut [f64],
    ) {
        assert_eq!(out.len(), brdfs.len(), "a value per BRDF");
        let slope = match brdfs.first() {
            Some(Brdf::CookTorrance(c)) => c.m,
            _ => f64::NAN,
        };
        let shared = brdfs
            .iter()
            .all(|b| matches!(b, Brdf::CookTorrance(c) if c.m == slope));
        if shared {
            let cs = brdfs.iter().map(|b| match b {
                Brdf::CookTorrance(c) => c,
                _ => unreachable!("checked above"),
            });
            return if tables.len() == brdfs.len() {
                CookTorrance::eval_shared(cs, slope, l, v, out, |k, _, vh| tables[k].at(vh))
            } else {
                CookTorrance::eval_shared(cs, slope, l, v, out, |_, c, vh| {
                    fresnel_conductor(vh, c.eta)
                })
            };
        }
        for (o, b) in out.iter_mut().zip(brdfs) {
            *o = b.eval(l, v);
        }
    }

    /// The smooth (diffuse) part of [`Brdf::eval`].
    #[inline]
    pub fn smooth(&self, l: DVec3, v: DVec3) -> f64 {
        if l.z <= 0.0 {
            return 0.0;
        }
        match self {
            Brdf::Lambert { albedo } => albedo * FRAC_1_PI,
            Brdf::Gltf(g) | Brdf::GltfSmooth(g) => g.smooth(l, v),
            Brdf::CookTorrance(c) => c.smooth(l, v),
        }
    }

    /// The constant part of the BRDF (1/sr): `albedo / pi` for Lambert, the glTF diffuse part at
    /// normal Fresnel `(1 - metallic)(1 - 0.04) base / pi`, Cook–Torrance's `kd / pi`. Weights
    /// of a constant BRDF are linear in the normal in the shared frame
    /// ([`crate::weights::Part::Lambert`]).
    pub fn lambertian(&self) -> f64 {
        match self {
            Brdf::Lambert { albedo } => albedo * FRAC_1_PI,
            Brdf::Gltf(g) | Brdf::GltfSmooth(g) => g.lambertian(),
            Brdf::CookTorrance(c) => c.kd * FRAC_1_PI,
        }
    }

    /// The specular-lobe part of [`Brdf::eval`].
    #[inline]
    pub fn lobe(&self, l: DVec3, v: DVec3) -> f64 {
        if l.z <= 0.0 || v.z <= 0.0 {
            return 0.0;
        }
        match self {
            Brdf::Lambert { .. } | Brdf::GltfSmooth(_) => 0.0,
            Brdf::Gltf(g) => g.lobe(l, v),
            Brdf::CookTorrance(c) => c.lobe(l, v),
        }
    }

    /// Angular width of the specular lobe's microfacet distribution (GGX alpha or Beckmann
    /// RMS slope, radians of half-vector spread), or `None` for a purely diffuse model.
    pub fn lobe_width(&self) -> Option<f64> {
        match self {
            Brdf::Lambert { .. } => None,
            Brdf::Gltf(g) => Some(g.alpha()),
            Brdf::GltfSmooth(_) => Some(SMOOTH_WIDTH),
            Brdf::CookTorrance(c) => Some(c.m),
        }
    }

    /// Whether the reflectance depends on the view direction (then weights are keyed by it).
    pub fn depends_on_view(&self) -> bool {
        self.lobe_width().is_some()
    }

    /// Cumulative probability of the microfacet distribution `D(h)(n·h)` inside the cone
    /// `theta_h < theta` (GGX: `tan^2 / (alpha^2 + tan^2)`; Beckmann: `1 - exp(-tan^2 / m^2)`).
    pub fn lobe_cdf(&self, theta: f64) -> f64 {
        if theta >= std::f64::consts::FRAC_PI_2 {
            return 1.0;
        }
        let t2 = theta.tan().powi(2);
        match self {
            Brdf::Lambert { .. } | Brdf::GltfSmooth(_) => 1.0,
            Brdf::Gltf(g) => t2 / (g.alpha() * g.alpha() + t2),
            Brdf::CookTorrance(c) => 1.0 - (-t2 / (c.m * c.m)).exp(),
        }
    }

    /// The lobe outside the core cone `theta_h >= theta_core` (the part a grid integrates
    /// when the core is sampled), `cos_core = cos(theta_core)`.
    #[inline]
    pub fn lobe_tail(&self, l: DVec3, v: DVec3, cos_core: f64) -> f64 {
        let h = (l + v).normalize_or_zero();
        if h.z > cos_core { 0.0 } else { self.lobe(l, v) }
    }

    /// Samples the lobe core `theta_h < theta_core` for view `v` with a stratified `q x q` grid
    /// of half vectors drawn from the microfacet distribution `D(h)(n·h)` (deterministic:
    /// midpoints of the strata). The estimator weight already includes the stratum mass, so
    /// `∫_core lobe(l, v) g(l) (n·l) dω ≈ Σ weight g(l)`. Samples below the surface are dropped.
    pub fn sample_lobe(&self, v: DVec3, q: usize, theta_core: f64) -> Vec<LobeSample> {
        let mut out = Vec::with_capacity(q * q);
        if v.z <= 0.0 || matches!(self, Brdf::Lambert { .. } | Brdf::GltfSmooth(_)) {
            return out;
        }
        let u_max = self.lobe_cdf(theta_core);
        let mass = u_max / (q * q) as f64;
        for i in 0..q {
            let u1 = u_max * (i as f64 + 0.5) / q as f64;
            let tan2 = self.lobe_tan2(u1);
            let cos_t = 1.0 / (1.0 + tan2).sqrt();
            let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
            for j in 0..q {
                let phi = 2.0 * PI * (j as f64 + 0.5) / q as f64;
                let h = DVec3::new(sin_t * phi.cos(), sin_t * phi.sin(), cos_t);
                out.extend(self.reflected(v, h, mass));
            }
        }
        out
    }

    /// `tan^2` of the half vector's polar angle inside which the microfacet distribution holds
    /// probability `u` (the inverse of [`Brdf::lobe_cdf`]; 0 for a model without a lobe).
    #[inline]
    pub fn lobe_tan2(&self, u: f64) -> f64 {
        match self {
            Brdf::Lambert { .. } | Brdf::GltfSmooth(_) => 0.0,
            Brdf::Gltf(g) => g.alpha() * g.alpha() * u / (1.0 - u),
            Brdf::CookTorrance(c) => -c.m * c.m * (-u).ln_1p(),
        }
    }

    /// One stratum of the lobe for view `v`: cumulative probability `u` in `[u0, u1]`, half
    /// vector azimuth in `[p0, p1]`, sampled at its middle, its weight times its probability
    /// ([`Brdf::sample_lobe`]'s estimator on one stratum); `None` below the surface.
    pub fn lobe_stratum(&self, v: DVec3, u: [f64; 2], phi: [f64; 2]) -> Option<LobeSample> {
        if v.z <= 0.0 {
            return None;
        }
        let cos_t = 1.0 / (1.0 + self.lobe_tan2(0.5 * (u[0] + u[1]))).sqrt();
        let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
        let (sp, cp) = (0.5 * (phi[0] + phi[1])).sin_cos();
        let h = DVec3::new(sin_t * cp, sin_t * sp, cos_t);
        self.reflected(v, h, (u[1] - u[0]) * (phi[1] - phi[0]) / (2.0 * PI))
    }

    /// The lobe sample of half vector `h` for view `v` (its light direction, `v` reflected
    /// about `h`, and its estimator weight times `mass`); `None` below the surface or for a
    /// model without a lobe.
    #[inline]
    fn reflected(&self, v: DVec3, h: DVec3, mass: f64) -> Option<LobeSample> {
        let vh = v.dot(h);
        if vh <= 0.0 {
            return None;
        }
        let l = 2.0 * vh * h - v;
        if l.z <= 0.0 {
            return None;
        }
        let weight = match self {
            Brdf::Lambert { .. } | Brdf::GltfSmooth(_) => return None,
            Brdf::Gltf(g) => g.lobe_sample_weight(l, v, h),
            Brdf::CookTorrance(c) => c.lobe_sample_weight(l, v, h),
        };
        Some(LobeSample {
            dir: l,
            weight: weight * mass,
        })
    }

    /// Directional albedo `∫ f(l, v) (n·l) dω` by dense quadrature (for energy checks).
    pub fn directional_albedo(&self, v: DVec3) -> f64 {
        let smooth = crate::quadrature::hemisphere(512, |l| self.smooth(l, v) * l.z);
        let lobe = match self.lobe_width() {
            None => 0.0,
            Some(_) if matches!(self, Brdf::GltfSmooth(_)) => 0.0,
            Some(_) => {
                let s = self.sample_lobe(v, 256, std::f64::consts::FRAC_PI_2);
                s.iter().map(|s| s.weight).sum::<f64>()
            }
        };
        smooth + lobe
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A conductor's spectral samples at once equal each one's own evaluation to the bit, in
    /// front of, at and behind the plane; a mixed list falls back to one at a time.
    #[test]
    fn samples_evaluated_together_equal_their_own_values() {
        let mut rng = crate::vq::Rng::new(0x5851_f42d_4c95_7f2d);
        let metal: Vec<Brdf> = (0..17)
            .map(|k| {
                Brdf::CookTorrance(CookTorrance::aluminium(380.0 + 20.0 * k as f64, 0.15).unwrap())
            })
            .collect();
        let mut mixed = metal.clone();
        mixed[3] = Brdf::lambert(0.4).unwrap();
        let mut dir = || {
            let z = rng.uniform() * 2.0 - 1.0;
            let p = rng.uniform() * std::f64::consts::TAU;
            let r = (1.0 - z * z).sqrt();
            DVec3::new(r * p.cos(), r * p.sin(), z)
        };
        for i in 0..2000 {
            let (l, v) = match i {
                0 => (DVec3::Z, DVec3::Z),
                1 => (DVec3::X, DVec3::Z),
                _ => (dir(), dir()),
            };
            for list in [&metal, &mixed] {
                let mut out = vec![f64::NAN; list.len()];
                Brdf::eval_samples(list, l, v, &mut out);
                for (o, b) in out.iter().zip(list.iter()) {
                    assert_eq!(o.to_bits(), b.eval(l, v).to_bits(), "l {l}, v {v}");
                }
            }
        }
    }

    #[test]
    fn two_brdfs_at_once_equal_each_to_the_bit() {
        // A glTF material's two terms (base 0 and 1) share the lobe; any other pair is
        // evaluated one by one.
        let pairs = [
            (GltfPbr::new(0.0, 1.0, 1.0), GltfPbr::new(1.0, 1.0, 1.0)),
            (GltfPbr::new(0.0, 0.3, 0.5), GltfPbr::new(1.0, 0.3, 0.5)),
            (GltfPbr::new(0.2, 0.0, 0.8), GltfPbr::new(0.9, 0.0, 0.3)),
        ];
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut rnd = || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        };
        for (a, b) in pairs {
            let (a, b) = (Brdf::Gltf(a.unwrap()), Brdf::Gltf(b.unwrap()));
            for _ in 0..2000 {
                let l = DVec3::new(rnd(), rnd(), rnd()).normalize();
                let v = DVec3::new(rnd(), rnd(), rnd().abs()).normalize();
                let [x, y] = Brdf::eval_two(&a, &b, l, v);
                assert_eq!(x.to_bits(), a.eval(l, v).to_bits(), "{l} {v}");
                assert_eq!(y.to_bits(), b.eval(l, v).to_bits(), "{l} {v}");
            }
        }
    }

    fn dir(theta: f64, phi: f64) -> DVec3 {
        DVec3::new(
            theta.sin() * phi.cos(),
            theta.sin() * phi.sin(),
            theta.cos(),
        )
    }

    fn glossy_set() -> Vec<Brdf> {
        let mut v = Vec::new();
        for r in [MIN_ROUGHNESS, 0.05, 0.3, 0.7, 1.0] {
            for m in [0.0, 0.5, 1.0] {
                v.push(Brdf::Gltf(GltfPbr::new(0.8, m, r).unwrap()));
            }
        }
        for m in [0.02, 0.1, 0.4] {
            v.push(Brdf::CookTorrance(
                CookTorrance::aluminium(550.0, m).unwrap(),
            ));
        }
        v
    }

    #[test]
    fn fused_eval_is_smooth_plus_lobe() {
        for b in glossy_set() {
            for (l, v) in [
                (dir(0.3, 0.1), dir(1.1, 2.0)),
                (dir(1.5, 0.0), dir(0.0, 0.0)),
                (dir(0.7, 1.0), dir(2.0, 1.0)),
            ] {
                let (e, s) = (b.eval(l, v), b.smooth(l, v) + b.lobe(l, v));
                assert!((e - s).abs() <= 1e-12 * s.max(1.0), "{b:?}: {e} vs {s}");
            }
        }
    }

    #[test]
    fn reciprocity() {
        for b in glossy_set() {
            for &(t1, p1, t2, p2) in &[
                (0.3, 0.1, 1.1, 2.0),
                (1.4, 0.5, 0.2, 4.0),
                (0.8, 1.0, 0.8, 1.0 + PI),
            ] {
                let (l, v) = (dir(t1, p1), dir(t2, p2));
                let (a, c) = (b.eval(l, v), b.eval(v, l));
                assert!(
                    (a - c).abs() <= 1e-12 * a.abs().max(1.0),
                    "{b:?}: {a} vs {c}"
                );
            }
        }
    }

    #[test]
    fn directional_albedo_at_most_one() {
        // Metals (glTF metallic = 1, Cook-Torrance) and every model up to 40 deg from the
        // normal: at most 1 (plus the quadrature's 2e-3).
        for b in glossy_set()
            .into_iter()
            .chain([Brdf::lambert(1.0).unwrap()])
        {
            let metal = match &b {
                Brdf::Gltf(g) => g.metallic == 1.0,
                _ => true,
            };
            for theta in [0.0, 0.35, 0.7, 1.0, 1.4, 1.55] {
                if !metal && theta > 0.7 {
                    continue;
                }
                let a = b.directional_albedo(dir(theta, 0.3));
                assert!(
                    a.is_finite() && a <= 1.0 + 2e-3,
                    "{b:?} at {theta}: albedo {a}"
                );
                assert!(a > 0.0);
            }
        }
    }

    #[test]
    fn gltf_dielectric_exceeds_unit_albedo_at_grazing_as_specified() {
        // Appendix B's fresnel_mix weights the diffuse term by 1 - F(v·h) per light direction,
        // not by the lobe's albedo, so a white smooth dielectric reflects more than it receives
        // at grazing views. We implement the specification as written; this pins the size of
        // the excess (measured: 1.02 at 57 deg, 1.84 at 89 deg for white, roughness 0.001).
        let white_smooth = Brdf::Gltf(GltfPbr::new(1.0, 0.0, MIN_ROUGHNESS).unwrap());
        let at = |t: f64| white_smooth.directional_albedo(dir(t, 0.0));
        assert!(at(0.0) <= 1.0 + 2e-3);
        let grazing = at(1.55);
        assert!(grazing > 1.5 && grazing < 1.9, "{grazing}");
        // The specular lobe alone conserves energy at every angle.
        let lobe_only = Brdf::Gltf(GltfPbr::new(0.0, 0.0, 0.3).unwrap());
        for t in [0.0, 1.0, 1.55] {
            assert!(lobe_only.directional_albedo(dir(t, 0.0)) <= 1.0 + 2e-3);
        }
    }

    #[test]
    fn white_lambert_albedo_is_one() {
        let a = Brdf::lambert(1.0).unwrap().directional_albedo(DVec3::Z);
        assert!((a - 1.0).abs() < 1e-5, "{a}");
    }

    #[test]
    fn no_nan_at_grazing_and_behind() {
        for b in glossy_set() {
            for v in [
                dir(PI / 2.0 - 1e-12, 0.0),
                dir(PI / 2.0, 0.0),
                dir(2.0, 0.0),
                DVec3::Z,
            ] {
                for l in [
                    dir(PI / 2.0 - 1e-12, PI),
                    DVec3::Z,
                    dir(1.0, 1.0),
                    dir(2.5, 0.0),
                ] {
                    let f = b.eval(l, v);
                    assert!(f.is_finite() && f >= 0.0, "{b:?} l {l} v {v}: {f}");
                }
                for s in b.sample_lobe(v, 8, 0.3) {
                    assert!(s.weight.is_finite() && s.weight >= 0.0);
                }
            }
        }
    }
}

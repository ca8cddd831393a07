//! Fresnel reflectance: Schlick's approximation (glTF) and the exact unpolarised reflectance of
//! a conductor with complex index `eta = n + i k` seen from air (Born and Wolf, section 14.4).

/// A complex number, just enough for Fresnel's equations.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Complex {
    pub re: f64,
    pub im: f64,
}

impl Complex {
    pub const fn new(re: f64, im: f64) -> Self {
        Self { re, im }
    }
    fn add(self, o: Self) -> Self {
        Self::new(self.re + o.re, self.im + o.im)
    }
    fn sub(self, o: Self) -> Self {
        Self::new(self.re - o.re, self.im - o.im)
    }
    fn mul(self, o: Self) -> Self {
        Self::new(
            self.re * o.re - self.im * o.im,
            self.re * o.im + self.im * o.re,
        )
    }
    fn scale(self, s: f64) -> Self {
        Self::new(self.re * s, self.im * s)
    }
    fn norm2(self) -> f64 {
        self.re * self.re + self.im * self.im
    }
    fn div(self, o: Self) -> Self {
        let d = o.norm2();
        Self::new(
            (self.re * o.re + self.im * o.im) / d,
            (self.im * o.re - self.re * o.im) / d,
        )
    }
    /// Principal square root (non-negative real part).
    fn sqrt(self) -> Self {
        let r = self.norm2().sqrt();
        let re = ((r + self.re) * 0.5).max(0.0).sqrt();
        let im = ((r - self.re) * 0.5).max(0.0).sqrt().copysign(self.im);
        Self::new(re, im)
    }
}

/// Schlick's approximation `f0 + (1 - f0)(1 - cos)^5`.
#[inline]
pub fn schlick(f0: f64, cos: f64) -> f64 {
    let m = (1.0 - cos.clamp(0.0, 1.0)).powi(5);
    f0 + (1.0 - f0) * m
}

/// Exact unpolarised Fresnel reflectance of a conductor `eta` for incidence cosine `cos_i`.
pub fn fresnel_conductor(cos_i: f64, eta: Complex) -> f64 {
    let c = cos_i.clamp(0.0, 1.0);
    let sin2 = Complex::new(1.0 - c * c, 0.0);
    let eta2 = eta.mul(eta);
    let cos_t = Complex::new(1.0, 0.0).sub(sin2.div(eta2)).sqrt();
    let ci = Complex::new(c, 0.0);
    let r_par = eta.scale(c).sub(cos_t).div(eta.scale(c).add(cos_t));
    let r_perp = ci.sub(eta.mul(cos_t)).div(ci.add(eta.mul(cos_t)));
    0.5 * (r_par.norm2() + r_perp.norm2())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_incidence_closed_form() {
        let eta = Complex::new(0.958, 6.69);
        let want =
            ((eta.re - 1.0).powi(2) + eta.im.powi(2)) / ((eta.re + 1.0).powi(2) + eta.im.powi(2));
        assert!((fresnel_conductor(1.0, eta) - want).abs() < 1e-12);
        assert!(
            (fresnel_conductor(0.0, eta) - 1.0).abs() < 1e-12,
            "grazing reflects all"
        );
    }

    #[test]
    fn dielectric_limit_matches_snell() {
        // k = 0, n = 1.5 at 45 deg: Rs = 0.0920, Rp = 0.00846 (textbook values).
        let r = fresnel_conductor(std::f64::consts::FRAC_1_SQRT_2, Complex::new(1.5, 0.0));
        assert!((r - 0.5 * (0.092_011 + 0.008_466)).abs() < 1e-5, "{r}");
    }
}

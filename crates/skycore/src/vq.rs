//! Vector quantization of basis vectors (METHOD.md section 6; the seed's section 4): LBG.
//!
//! * **Start**: `ceil(K/2)` distinct data vectors drawn at random (seeded) plus their
//!   negations (the seed's choice: sky luminance functions come in opposite-signed pairs).
//! * **Iterate**: assign every vector to its nearest codeword (squared Euclidean, Eq. 11),
//!   move every codeword to the mean of its class; stop when the distortion falls by less than
//!   `tolerance` (relative) or after `max_iterations`.
//! * **Empty classes** are removed and replaced by splitting the classes of largest
//!   distortion, in proportion to it: a class with distortion `D_c` gets about
//!   `E D_c / Σ D` of the `E` replacements; each split adds `c + e` beside `c` (the seed's
//!   `b' = b + e`) with a small random `e` scaled to the class's spread, so no step of the
//!   iteration can raise the distortion.
//!
//! Nearest-codeword search is exact and fast in N (N + 1) dimensions: data and codewords are
//! rotated into their principal axes (an orthogonal change of basis keeps every distance), the
//! codewords sorted by the first principal coordinate, and each vector scans outward from
//! its own first coordinate, starting from last iteration's codeword, with two bounds: the
//! first-coordinate gap `(x_0 - c_0)^2` ends a side of the scan, and partial distances in
//! order of decreasing variance end a candidate early (docs/vq.md measures the alternatives).

use rayon::prelude::*;

use crate::{Error, Result};

/// LBG settings.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LbgParams {
    /// Codebook size K.
    pub k: usize,
    pub max_iterations: usize,
    /// Stop when the distortion falls by less than this fraction.
    pub tolerance: f64,
    pub seed: u64,
}

impl LbgParams {
    pub fn new(k: usize) -> Self {
        Self {
            k,
            max_iterations: 30,
            tolerance: 1e-3,
            seed: 0x5eed_1996,
        }
    }

    /// A residual stage's ([`residual_stage`]): it stops when the distortion falls by less
    /// than 1% an iteration. Residuals converge slowly (0.3% an iteration at the 30th on the
    /// demo) and the images do not follow: stopping at the 10th (1% tolerance) left the
    /// aluminium-walls images' worst pixels where 30 iterations put them (1.39 / 1.49 / 1.16%
    /// against 1.44 / 1.68 / 1.12%, docs/vq.md) in half the time.
    pub fn residual(k: usize) -> Self {
        Self {
            tolerance: 1e-2,
            ..Self::new(k)
        }
    }
}

/// A codebook and the index of every vector's codeword.
#[derive(Clone, Debug, PartialEq)]
pub struct Codebook {
    /// Vector dimension (N (N + 1)).
    pub dim: usize,
    /// `K x dim`, row-major: the first stage's codewords, then the residual stage's when there
    /// is one ([`Residual`]).
    pub codewords: Vec<f32>,
    /// Per vector, its first-stage codeword.
    pub indices: Vec<u32>,
    /// Per-vector gains of gain-shape quantization (vector = gain x codeword), or `None`.
    pub gains: Option<Vec<f32>>,
    /// The residual stage, when made: a second codeword per vector added to the first.
    pub residual: Option<Residual>,
}

/// A residual (second) stage of a [`Codebook`] (two-stage VQ): vector `i` is
/// `gain_i (c[indices_i] + c[residual.indices_i])`, the second codeword quantizing what the
/// first left over. The stage's codewords follow the first stage's in
/// [`Codebook::codewords`]; its first codeword is zero (vectors the stage cannot improve take
/// it).
#[derive(Clone, Debug, PartialEq)]
pub struct Residual {
    /// Codewords of the first stage: this stage's are `first..` of [`Codebook::codewords`].
    pub first: usize,
    /// Per vector, the index in [`Codebook::codewords`] (at least `first`) of its residual
    /// codeword.
    pub indices: Vec<u32>,
}

impl Codebook {
    /// Codewords of both stages.
    pub fn len(&self) -> usize {
        self.codewords.len() / self.dim.max(1)
    }

    pub fn is_empty(&self) -> bool {
        self.codewords.is_empty()
    }

    /// Codewords of the first stage (all of them without a residual stage).
    pub fn first_len(&self) -> usize {
        self.residual.as_ref().map_or(self.len(), |r| r.first)
    }

    pub fn codeword(&self, k: usize) -> &[f32] {
        &self.codewords[k * self.dim..(k + 1) * self.dim]
    }

    /// The first-stage codeword of data vector `i` (add [`Codebook::residual_vector`] and
    /// multiply by [`Codebook::gain`] for the vector).
    pub fn vector(&self, i: usize) -> &[f32] {
        self.codeword(self.indices[i] as usize)
    }

    /// The residual codeword of data vector `i`, with a residual stage and unless it is the
    /// stage's zero codeword.
    pub fn residual_vector(&self, i: usize) -> Option<&[f32]> {
        self.residual_index(i).map(|k| self.codeword(k as usize))
    }

    /// The index of data vector `i`'s residual codeword, with a residual stage and unless it
    /// is the stage's zero codeword.
    pub fn residual_index(&self, i: usize) -> Option<u32> {
        let r = self.residual.as_ref()?;
        let k = r.indices[i];
        (k as usize != r.first).then_some(k)
    }

    /// Checks that every first-stage index names a first-stage codeword and every residual
    /// index one of the residual stage's (which starts after the first codeword and ends
    /// before the last), one message naming the first index that does not.
    pub fn check_indices(&self) -> std::result::Result<(), String> {
        let (k, first_len) = (self.len(), self.first_len());
        if let Some(r) = &self.residual {
            if r.first == 0 || r.first >= k {
                return Err(format!(
                    "residual stage from codeword {} of K = {k}",
                    r.first
                ));
            }
            if r.indices.len() != self.indices.len() {
                return Err(format!(
                    "{} residual indices for {} vectors",
                    r.indices.len(),
                    self.indices.len()
                ));
            }
            if let Some(&i) = r
                .indices
                .iter()
                .find(|&&i| (i as usize) < r.first || i as usize >= k)
            {
                return Err(format!(
                    "residual codeword index {i} out of range ({} .. {k})",
                    r.first
                ));
            }
        }
        match self.indices.iter().find(|&&i| i as usize >= first_len) {
            Some(&i) => Err(format!("codeword index {i} out of range (K = {first_len})")),
            None => Ok(()),
        }
    }

    /// Data vector `i` as the codebook reproduces it (gain x the sum of its codewords).
    pub fn reconstruct(&self, i: usize, out: &mut [f32]) {
        let g = self.gain(i);
        out.iter_mut()
            .zip(self.vector(i))
            .for_each(|(o, c)| *o = c * g);
        if let Some(r) = self.residual_vector(i) {
            out.iter_mut().zip(r).for_each(|(o, c)| *o += c * g);
        }
    }

    /// Gain of data vector `i` (1 without gain-shape quantization).
    #[inline]
    pub fn gain(&self, i: usize) -> f32 {
        self.gains.as_ref().map_or(1.0, |g| g[i])
    }

    /// Whether indices are stored as u16 (every codeword index of both stages below 2^16).
    pub fn narrow_indices(&self) -> bool {
        self.len() <= 1 << 16
    }

    /// Bytes as stored: f16 codewords, u16 (K <= 65,536) or u32 indices (one a stage), f16
    /// gains.
    pub fn bytes(&self) -> usize {
        let index = if self.narrow_indices() { 2 } else { 4 };
        let stages = 1 + self.residual.is_some() as usize;
        self.codewords.len() * 2
            + self.indices.len() * index * stages
            + self.gains.as_ref().map_or(0, |g| g.len() * 2)
    }

    /// The codewords and gains rounded to f16, as a basis file stores them.
    pub fn round_to_f16(&mut self) {
        let f16 = |x: &mut f32| *x = half::f16::from_f32(*x).to_f32();
        self.codewords.iter_mut().for_each(f16);
        if let Some(g) = &mut self.gains {
            g.iter_mut().for_each(f16);
        }
    }
}

/// What one LBG run did.
#[derive(Clone, Debug, PartialEq)]
pub struct LbgReport {
    /// Mean squared distortion after each iteration.
    pub distortion: Vec<f64>,
    /// Empty classes replaced by splits, over the run.
    pub splits: usize,
    /// Mean codeword distance evaluations (started) per vector and iteration.
    pub candidates: f64,
}

impl LbgReport {
    /// This run followed by `next` (a residual stage after its first: the residual stage's
    /// distortion is the two stages' together, in the same space).
    pub fn then(self, next: LbgReport) -> LbgReport {
        let (a, b) = (self.distortion.len() as f64, next.distortion.len() as f64);
        LbgReport {
            candidates: (self.candidates * a + next.candidates * b) / (a + b).max(1.0),
            splits: self.splits + next.splits,
            distortion: self.distortion.into_iter().chain(next.distortion).collect(),
        }
    }
}

/// splitmix64: a small, seeded, portable generator.
#[derive(Clone, Debug)]
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    /// Uniform in `[0, 1)`.
    pub fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub fn below(&mut self, n: usize) -> usize {
        (self.uniform() * n as f64) as usize % n.max(1)
    }
}

/// Principal axes of `data` (`count x dim`): the mean and the eigenvectors of the covariance,
/// by decreasing eigenvalue (cyclic Jacobi, f64).
#[derive(Clone, Debug)]
pub struct Pca {
    pub dim: usize,
    pub mean: Vec<f64>,
    /// `dim x dim`, row `j` = axis `j`.
    pub axes: Vec<f64>,
    /// Variance along each axis, decreasing.
    pub variance: Vec<f64>,
}

impl Pca {
    pub fn fit(data: &[f32], dim: usize) -> Self {
        let count = data.len() / dim;
        let mut mean = vec![0.0; dim];
        for v in data.chunks_exact(dim) {
            for (m, &x) in mean.iter_mut().zip(v) {
                *m += x as f64;
            }
        }
        mean.iter_mut().for_each(|m| *m /= count.max(1) as f64);
        // Covariance, summed in parallel chunks.
        let cov = data
            .par_chunks(dim * 4096)
            .map(|chunk| {
                let mut c = vec![0.0f64; dim * dim];
                let mut d = vec![0.0f64; dim];
                for v in chunk.chunks_exact(dim) {
                    for (j, x) in d.iter_mut().enumerate() {
                        *x = v[j] as f64 - mean[j];
                    }
                    for a in 0..dim {
                        let da = d[a];
                        let row = &mut c[a * dim..(a + 1) * dim];
                        for (r, &db) in row.iter_mut().zip(&d).skip(a) {
                            *r += da * db;
                        }
                    }
                }
                c
            })
            .reduce(
                || vec![0.0; dim * dim],
                |mut a, b| {
                    a.iter_mut().zip(&b).for_each(|(x, y)| *x += y);
                    a
                },
            );
        let mut c = cov;
        for a in 0..dim {
            for b in 0..a {
                c[a * dim + b] = c[b * dim + a];
            }
        }
        c.iter_mut().for_each(|x| *x /= count.max(1) as f64);
        let (values, vectors) = jacobi_eigen(c, dim);
        let mut order: Vec<usize> = (0..dim).collect();
        order.sort_by(|&a, &b| values[b].total_cmp(&values[a]));
        let mut axes = vec![0.0; dim * dim];
        for (j, &o) in order.iter().enumerate() {
            for i in 0..dim {
                axes[j * dim + i] = vectors[i * dim + o];
            }
        }
        Self {
            dim,
            mean,
            variance: order.iter().map(|&o| values[o].max(0.0)).collect(),
            axes,
        }
    }

    /// Coordinates of `v - mean` on the first `p` axes.
    pub fn project(&self, v: &[f32], p: usize, out: &mut [f32]) {
        for (j, o) in out.iter_mut().enumerate().take(p) {
            let axis = &self.axes[j * self.dim..(j + 1) * self.dim];
            *o = axis
                .iter()
                .zip(v)
                .zip(&self.mean)
                .map(|((a, &x), m)| a * (x as f64 - m))
                .sum::<f64>() as f32;
        }
    }

    /// `mean + Σ coords_j axis_j`.
    pub fn reconstruct(&self, coords: &[f32], out: &mut [f32]) {
        for (i, o) in out.iter_mut().enumerate() {
            let mut s = self.mean[i];
            for (j, &c) in coords.iter().enumerate() {
                s += c as f64 * self.axes[j * self.dim + i];
            }
            *o = s as f32;
        }
    }
}

/// Eigen-decomposition of a symmetric `n x n` matrix (row-major) by cyclic Jacobi rotations.
/// Returns the eigenvalues and the eigenvectors as columns of a row-major matrix.
fn jacobi_eigen(mut a: Vec<f64>, n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut v = vec![0.0; n * n];
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    for _sweep in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i * n + j] * a[i * n + j])
            .sum();
        let scale: f64 = (0..n)
            .map(|i| a[i * n + i] * a[i * n + i])
            .sum::<f64>()
            .max(1e-300);
        if off <= 1e-24 * scale {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p * n + q];
                if apq.abs() < 1e-300 {
                    continue;
                }
                let theta = (a[q * n + q] - a[p * n + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (akp, akq) = (a[k * n + p], a[k * n + q]);
                    a[k * n + p] = c * akp - s * akq;
                    a[k * n + q] = s * akp + c * akq;
                }
                for k in 0..n {
                    let (apk, aqk) = (a[p * n + k], a[q * n + k]);
                    a[p * n + k] = c * apk - s * aqk;
                    a[q * n + k] = s * apk + c * aqk;
                }
                for k in 0..n {
                    let (vkp, vkq) = (v[k * n + p], v[k * n + q]);
                    v[k * n + p] = c * vkp - s * vkq;
                    v[k * n + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    ((0..n).map(|i| a[i * n + i]).collect(), v)
}

/// Data rotated into principal coordinates (all `dim` axes: distances are unchanged).
fn rotate(pca: &Pca, data: &[f32]) -> Vec<f32> {
    let dim = pca.dim;
    let mut out = vec![0f32; data.len()];
    out.par_chunks_mut(dim)
        .zip(data.par_chunks(dim))
        .for_each(|(o, v)| pca.project(v, dim, o));
    out
}

/// Squared distance with early exit once it reaches `bound`.
#[inline]
fn partial_distance(a: &[f32], b: &[f32], bound: f32) -> f32 {
    let mut s = 0f32;
    for (ca, cb) in a.chunks(8).zip(b.chunks(8)) {
        for (x, y) in ca.iter().zip(cb) {
            let d = x - y;
            s += d * d;
        }
        if s >= bound {
            return s;
        }
    }
    s
}

/// Codewords sorted by their first coordinate, for the outward scan.
struct SortedCodebook<'a> {
    dim: usize,
    words: &'a [f32],
    /// Codeword ids by first coordinate.
    order: Vec<u32>,
    first: Vec<f32>,
    /// Position of each codeword in `order`.
    rank: Vec<u32>,
}

impl<'a> SortedCodebook<'a> {
    fn new(words: &'a [f32], dim: usize) -> Self {
        let k = words.len() / dim;
        let mut order: Vec<u32> = (0..k as u32).collect();
        order.sort_by(|&a, &b| words[a as usize * dim].total_cmp(&words[b as usize * dim]));
        let first = order.iter().map(|&o| words[o as usize * dim]).collect();
        let mut rank = vec![0u32; k];
        for (r, &o) in order.iter().enumerate() {
            rank[o as usize] = r as u32;
        }
        Self {
            dim,
            words,
            order,
            first,
            rank,
        }
    }

    fn word(&self, k: usize) -> &[f32] {
        &self.words[k * self.dim..(k + 1) * self.dim]
    }

    /// Exact nearest codeword of `v`, starting from the guess `start`; returns it, its
    /// squared distance and the number of candidates whose distance was started.
    fn nearest(&self, v: &[f32], start: usize) -> (usize, f32, usize) {
        let mut best = start;
        let mut bd = partial_distance(v, self.word(start), f32::INFINITY);
        let mut tried = 1;
        let x0 = v[0];
        let pos = self.first.partition_point(|&f| f < x0);
        // Scan left and right, alternating, until the first-coordinate gap exceeds the best.
        let (mut l, mut r) = (pos as isize - 1, pos);
        let n = self.order.len();
        let skip = self.rank[start] as usize;
        loop {
            let dl = if l >= 0 {
                x0 - self.first[l as usize]
            } else {
                f32::INFINITY
            };
            let dr = if r < n {
                self.first[r] - x0
            } else {
                f32::INFINITY
            };
            let (i, gap) = if dl <= dr { (l as usize, dl) } else { (r, dr) };
            if gap * gap >= bd || !gap.is_finite() {
                break;
            }
            if dl <= dr {
                l -= 1;
            } else {
                r += 1;
            }
            if i == skip {
                continue;
            }
            let k = self.order[i] as usize;
            let d = partial_distance(v, self.word(k), bd);
            tried += 1;
            if d < bd {
                bd = d;
                best = k;
            }
        }
        (best, bd, tried)
    }
}

/// Training vectors a codeword of the residual stage: [`residual_stage`] trains its LBG on
/// every `n / (RESIDUAL_TRAINING k)`-th vector.
pub const RESIDUAL_TRAINING: usize = 32;

/// Default codewords of the residual stage ([`residual_stage`]) after the first stage's.
/// Behind 10,000 first-stage codewords on the demo (docs/vq.md; the stage trained on every
/// vector), 1,024 / 2,048 / 4,096 keep the aluminium-walls images within 1.7 / 1.5 / 1.5% of
/// the unquantized relight at three suns; the scene as authored under a 15-degree sun takes
/// 4.4 / 3.1 / 3.0%: 2,048 is where the gain flattens (0.23 MB more than 1,024, 0.45 MB less
/// than 4,096).
pub const RESIDUAL_CODEWORDS: usize = 2048;

/// The residual stage's size behind a first stage of `k` codewords when none is asked for:
/// [`RESIDUAL_CODEWORDS`], but no more than `k` (and at least the stage's 2).
pub fn default_residual(k: usize) -> usize {
    RESIDUAL_CODEWORDS.min(k).max(2)
}

/// Default exponent `p` of [`luminance_scale`] (measured best of 0 .. 3, docs/vq.md).
pub const SCALE_POWER: f32 = 2.0;

/// Per-coefficient scale `(l max(m, 1))^(1 - p)` of a degree-`n` basis (index
/// `(l-1)(n+1) + m`).
///
/// The seed's distance (Eq. 11) is plain Euclidean, but a pixel's luminance is `Σ c_lm g_lm`
/// where the weights `c_lm` fall with `l` and `m` (faster for smooth skies) while `g_lm` falls
/// only as `1 / (l m)` (its `(cos l a1 - cos l a2) / l x (sin m d2 - sin m d1) / m` factors).
/// Quantizing `g_lm (l m)^(1-p)` spends the codebook where the luminance is. The exponent keeps
/// the meaning it had for the seed's basis `B_lm = l m g_lm` (scaled by `(l m)^-p`): at K =
/// 10,000 on the demo, `p = 2` cut the RMS luminance error from 0.68% to 0.28% and the max
/// from 19% to 8.8% against plain VQ (docs/vq.md).
pub fn luminance_scale(n: usize, p: f32) -> Vec<f32> {
    (1..=n)
        .flat_map(|l| (0..=n).map(move |m| ((l * m.max(1)) as f32).powf(1.0 - p)))
        .collect()
}

/// [`lbg`] in the scaled space `x_i scale_i` (distances weighted by `scale^2`); codewords
/// are returned unscaled, in the data's own coordinates.
///
/// With `gain_shape`, each vector's gain `g = |x scale|` (its norm in the weighted space) is
/// kept per vector (stored as f16) and only its shape `x / g` is quantized, so the codebook's
/// error is relative to each vector's size: dim pixels (little sky) get codewords as good,
/// relatively, as bright ones. Vectors of zero norm (no sky) get gain 0. Measured against
/// plain VQ in docs/vq.md.
pub fn lbg_scaled(
    data: &[f32],
    dim: usize,
    scale: &[f32],
    params: LbgParams,
    gain_shape: bool,
    progress: &(dyn Fn(usize, f64) + Sync),
) -> Result<(Codebook, LbgReport)> {
    if scale.len() != dim || scale.iter().any(|&s| !(s > 0.0 && s.is_finite())) {
        return Err(Error::Setting(format!(
            "quantization scale must have {dim} positive entries"
        )));
    }
    let mut scaled: Vec<f32> = data
        .par_chunks(dim)
        .flat_map_iter(|v| v.iter().zip(scale).map(|(x, s)| x * s))
        .collect();
    let gains: Option<Vec<f32>> = gain_shape.then(|| {
        scaled
            .par_chunks_mut(dim)
            .map(|v| {
                let g = v.iter().map(|x| x * x).sum::<f32>().sqrt();
                if g > 1e-20 {
                    v.iter_mut().for_each(|x| *x /= g);
                    g
                } else {
                    v.iter_mut().for_each(|x| *x = 0.0);
                    0.0
                }
            })
            .collect()
    });
    let (mut cb, report) = lbg(&scaled, dim, params, progress)?;
    cb.gains = gains;
    cb.codewords
        .par_chunks_mut(dim)
        .for_each(|c| c.iter_mut().zip(scale).for_each(|(x, s)| *x /= s));
    Ok((cb, report))
}

/// Quantizes `data` (`count x dim` vectors) into `params.k` codewords. `progress(iteration,
/// distortion)` after each iteration.
pub fn lbg(
    data: &[f32],
    dim: usize,
    params: LbgParams,
    progress: &(dyn Fn(usize, f64) + Sync),
) -> Result<(Codebook, LbgReport)> {
    if dim == 0 || data.is_empty() || !data.len().is_multiple_of(dim) {
        return Err(Error::Empty(
            "vector quantization needs a non-empty basis (no vectors were given)".into(),
        ));
    }
    let count = data.len() / dim;
    if params.k == 0 || params.k > count {
        return Err(Error::Setting(format!(
            "codebook size K = {} is invalid: between 1 and the number of vectors ({count})",
            params.k
        )));
    }
    if params.k > 1 << 24 {
        return Err(Error::Budget(format!(
            "codebook size K = {} is too large (at most 2^24)",
            params.k
        )));
    }
    let k = params.k;
    let pca = Pca::fit(data, dim);
    let x = rotate(&pca, data);
    let mut rng = Rng::new(params.seed);

    // Initial codewords: random distinct vectors and their negations (in rotated coordinates
    // the negation of v is -v - 2 mean', with mean' the rotated mean: the mean is subtracted).
    let neg_offset: Vec<f32> = {
        let mut m = vec![0f32; dim];
        let zero = vec![0f32; dim];
        pca.project(&zero, dim, &mut m); // coordinates of the origin
        m
    };
    let mut words = Vec::with_capacity(k * dim);
    let mut picked = std::collections::HashSet::new();
    let mut tries = 0;
    while words.len() < k.div_ceil(2) * dim && tries < 50 * k {
        tries += 1;
        let i = rng.below(count);
        let v = &x[i * dim..(i + 1) * dim];
        let key: Vec<u32> = v.iter().map(|f| f.to_bits()).collect();
        if picked.insert(key) {
            words.extend_from_slice(v);
        }
    }
    let half = words.len() / dim;
    for j in 0..half {
        if words.len() >= k * dim {
            break;
        }
        // -v in original space is 2 o - v in rotated coordinates (o = the origin's coordinates).
        let neg: Vec<f32> = (0..dim)
            .map(|t| 2.0 * neg_offset[t] - words[j * dim + t])
            .collect();
        words.extend_from_slice(&neg);
    }
    // Fewer distinct vectors than K/2: fill with more data vectors.
    while words.len() < k * dim {
        let i = rng.below(count);
        words.extend_from_slice(&x[i * dim..(i + 1) * dim]);
    }

    let mut indices = vec![0u32; count];
    let mut report = LbgReport {
        distortion: Vec::new(),
        splits: 0,
        candidates: 0.0,
    };
    let mut tried_total = 0usize;
    let mut prev = f64::INFINITY;
    for it in 0..params.max_iterations.max(1) {
        // Assign.
        let sorted = SortedCodebook::new(&words, dim);
        let stats: Vec<(f64, usize)> = indices
            .par_chunks_mut(1024)
            .enumerate()
            .map(|(c, idx)| {
                let mut dist = 0.0;
                let mut tried = 0;
                for (j, slot) in idx.iter_mut().enumerate() {
                    let i = c * 1024 + j;
                    let v = &x[i * dim..(i + 1) * dim];
                    let start = (*slot as usize).min(k - 1);
                    let (b, d, t) = sorted.nearest(v, start);
                    *slot = b as u32;
                    dist += d as f64;
                    tried += t;
                }
                (dist, tried)
            })
            .collect();
        let distortion = stats.iter().map(|s| s.0).sum::<f64>() / count as f64;
        tried_total += stats.iter().map(|s| s.1).sum::<usize>();
        report.distortion.push(distortion);
        progress(it + 1, distortion);
        let converged = prev.is_finite() && prev - distortion <= params.tolerance * prev;
        prev = distortion;

        // Re-centre.
        let mut sums = vec![0f64; k * dim];
        let mut counts = vec![0usize; k];
        for (i, &c) in indices.iter().enumerate() {
            let c = c as usize;
            counts[c] += 1;
            let s = &mut sums[c * dim..(c + 1) * dim];
            for (a, &b) in s.iter_mut().zip(&x[i * dim..(i + 1) * dim]) {
                *a += b as f64;
            }
        }
        for c in 0..k {
            if counts[c] > 0 {
                for t in 0..dim {
                    words[c * dim + t] = (sums[c * dim + t] / counts[c] as f64) as f32;
                }
            }
        }
        let empty: Vec<usize> = (0..k).filter(|&c| counts[c] == 0).collect();
        if empty.is_empty() && converged {
            break;
        }
        if !empty.is_empty() {
            // Distortion per class, then splits in proportion to it.
            let mut class_d = vec![0f64; k];
            for (i, &c) in indices.iter().enumerate() {
                let c = c as usize;
                class_d[c] += partial_distance(
                    &x[i * dim..(i + 1) * dim],
                    &words[c * dim..(c + 1) * dim],
                    f32::INFINITY,
                ) as f64;
            }
            let total: f64 = class_d.iter().sum();
            let mut donors: Vec<usize> = (0..k).filter(|&c| counts[c] > 1).collect();
            donors.sort_by(|&a, &b| class_d[b].total_cmp(&class_d[a]));
            let mut plan: Vec<usize> = Vec::with_capacity(empty.len());
            for &c in &donors {
                let share = (empty.len() as f64 * class_d[c] / total.max(1e-300)).round() as usize;
                let share = share.min(counts[c] - 1);
                plan.extend(std::iter::repeat_n(c, share));
                if plan.len() >= empty.len() {
                    break;
                }
            }
            let mut di = 0;
            while plan.len() < empty.len() && !donors.is_empty() {
                plan.push(donors[di % donors.len()]);
                di += 1;
            }
            for (&e, &c) in empty.iter().zip(&plan) {
                let spread = (class_d[c] / counts[c] as f64 / dim as f64)
                    .sqrt()
                    .max(1e-9);
                for t in 0..dim {
                    let eps = (rng.uniform() - 0.5) as f32 * 0.2 * spread as f32;
                    words[e * dim + t] = words[c * dim + t] + eps;
                }
                report.splits += 1;
            }
        }
    }
    report.candidates = tried_total as f64 / (count * report.distortion.len()) as f64;
    // Final assignment to the final codewords, so indices match them exactly.
    let sorted = SortedCodebook::new(&words, dim);
    indices.par_iter_mut().enumerate().for_each(|(i, slot)| {
        let v = &x[i * dim..(i + 1) * dim];
        *slot = sorted.nearest(v, (*slot as usize).min(k - 1)).0 as u32;
    });
    // Remove codewords that ended empty (possible only after the last split), compacting.
    let mut used = vec![false; k];
    for &c in &indices {
        used[c as usize] = true;
    }
    let mut remap = vec![u32::MAX; k];
    let mut compact = Vec::with_capacity(k * dim);
    for c in 0..k {
        if used[c] {
            remap[c] = (compact.len() / dim) as u32;
            compact.extend_from_slice(&words[c * dim..(c + 1) * dim]);
        }
    }
    indices.iter_mut().for_each(|c| *c = remap[*c as usize]);
    // Back to the original coordinates.
    let kk = compact.len() / dim;
    let mut codewords = vec![0f32; kk * dim];
    codewords
        .par_chunks_mut(dim)
        .zip(compact.par_chunks(dim))
        .for_each(|(o, c)| pca.reconstruct(c, o));
    Ok((
        Codebook {
            dim,
            codewords,
            indices,
            gains: None,
            residual: None,
        },
        report,
    ))
}

/// Mean squared distance of each vector to its reproduction (original coordinates; both
/// stages).
pub fn distortion(data: &[f32], cb: &Codebook) -> f64 {
    let dim = cb.dim;
    data.par_chunks(dim)
        .enumerate()
        .map(|(i, v)| {
            let mut q = vec![0f32; dim];
            cb.reconstruct(i, &mut q);
            partial_distance(v, &q, f32::INFINITY) as f64
        })
        .sum::<f64>()
        / (data.len() / dim) as f64
}

/// Adds a residual stage of `k` codewords (the first of them zero) to `cb`, a codebook of
/// `data` made by [`lbg_scaled`] with the same `scale` and rounded to f16 as stored: LBG of
/// what the first stage leaves over, in the same weighted space (and, with gain-shape
/// quantization, relative to each vector's gain, as the first stage's error is). Each vector
/// then takes the nearest of the stage's codewords, zero included. `progress` as [`lbg`]'s.
///
/// Measured on the demo (docs/vq.md): at 10,000 + 2,048 codewords the worst pixel of the
/// aluminium-walls images is 1.5–1.7% off the unquantized relight where 10,000 codewords alone
/// leave 2.0–3.2%, and 15,000 (more memory) 1.6–2.1%. The stage's LBG trains on every
/// `n / (RESIDUAL_TRAINING k)`-th vector (pixel order), then every vector takes its nearest
/// codeword: a third of the vectors on the demo, 5 s instead of 10, the images within 0.2
/// points of a stage trained on all of them.
pub fn residual_stage(
    cb: &mut Codebook,
    data: &[f32],
    scale: &[f32],
    params: LbgParams,
    progress: &(dyn Fn(usize, f64) + Sync),
) -> Result<LbgReport> {
    let dim = cb.dim;
    let count = cb.indices.len();
    if cb.residual.is_some() {
        return Err(Error::Setting(
            "the codebook has a residual stage already".into(),
        ));
    }
    if scale.len() != dim || data.len() != count * dim {
        return Err(Error::Mismatch(format!(
            "residual stage: {} values and {} scales for {count} vectors of {dim}",
            data.len(),
            scale.len()
        )));
    }
    if params.k < 2 || params.k > count {
        return Err(Error::Setting(format!(
            "residual codebook size {} is invalid: between 2 and the number of vectors ({count})",
            params.k
        )));
    }
    // What the first stage leaves over, weighted (and per unit gain).
    let residuals: Vec<f32> = data
        .par_chunks(dim)
        .enumerate()
        .flat_map_iter(|(i, v)| {
            let g = cb.gain(i);
            let c = cb.vector(i);
            let unit = if cb.gains.is_some() { g } else { 1.0 };
            (0..dim).map(move |t| {
                if unit > 0.0 {
                    (v[t] / unit - c[t]) * scale[t]
                } else {
                    0.0
                }
            })
        })
        .collect();
    // Trained on every `stride`-th vector (pixel order: spread over the view), about
    // RESIDUAL_TRAINING vectors a codeword; then every vector takes its nearest codeword.
    let k2 = params.k - 1;
    let stride = (count / (RESIDUAL_TRAINING * k2)).max(1);
    let training: std::borrow::Cow<[f32]> = if stride == 1 {
        std::borrow::Cow::Borrowed(&residuals)
    } else {
        residuals
            .chunks(dim)
            .step_by(stride)
            .flatten()
            .copied()
            .collect()
    };
    let (stage, report) = lbg(&training, dim, LbgParams { k: k2, ..params }, progress)?;
    let nearest: Vec<u32> = if stride == 1 {
        stage.indices.clone()
    } else {
        // Exact nearest codeword of every vector, in the training data's principal axes,
        // starting from the codeword of the training vector before it.
        let pca = Pca::fit(&training, dim);
        let words = rotate(&pca, &stage.codewords);
        let sorted = SortedCodebook::new(&words, dim);
        drop(training);
        residuals
            .par_chunks(dim)
            .enumerate()
            .map_init(
                || vec![0f32; dim],
                |x, (i, r)| {
                    pca.project(r, dim, x);
                    let guess = stage.indices[(i / stride).min(stage.indices.len() - 1)] as usize;
                    sorted.nearest(x, guess).0 as u32
                },
            )
            .collect()
    };
    // The stage's codewords (zero first) unscaled and rounded as stored; each vector takes the
    // nearer of its LBG codeword and zero.
    let f16 = |x: f32| half::f16::from_f32(x).to_f32();
    let first = cb.len();
    let mut words = vec![0f32; dim];
    words.extend(
        stage
            .codewords
            .chunks(dim)
            .flat_map(|c| c.iter().zip(scale).map(move |(x, s)| f16(x / s))),
    );
    let indices: Vec<u32> = residuals
        .par_chunks(dim)
        .zip(nearest.par_iter())
        .map(|(r, &k)| {
            let w = &words[(k as usize + 1) * dim..(k as usize + 2) * dim];
            let to_word: f32 = r
                .iter()
                .zip(w)
                .zip(scale)
                .map(|((x, c), s)| (x - c * s) * (x - c * s))
                .sum();
            let to_zero: f32 = r.iter().map(|x| x * x).sum();
            if to_word < to_zero {
                (first + 1 + k as usize) as u32
            } else {
                first as u32
            }
        })
        .collect();
    cb.codewords.extend_from_slice(&words);
    cb.residual = Some(Residual { first, indices });
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Clustered data in 12 dimensions.
    fn data(count: usize, clusters: usize, seed: u64) -> Vec<f32> {
        let dim = 12;
        let mut rng = Rng::new(seed);
        let centres: Vec<f32> = (0..clusters * dim)
            .map(|_| (rng.uniform() * 8.0 - 4.0) as f32)
            .collect();
        let mut out = Vec::with_capacity(count * dim);
        for _ in 0..count {
            let c = rng.below(clusters);
            for t in 0..dim {
                out.push(centres[c * dim + t] + (rng.uniform() - 0.5) as f32 * 0.5);
            }
        }
        out
    }

    #[test]
    fn distortion_never_increases_and_no_codeword_is_empty() {
        let x = data(3000, 40, 1);
        let (cb, rep) = lbg(&x, 12, LbgParams::new(64), &|_, _| {}).unwrap();
        for w in rep.distortion.windows(2) {
            assert!(w[1] <= w[0] * (1.0 + 1e-6), "{:?}", rep.distortion);
        }
        let mut used = vec![0usize; cb.len()];
        for &i in &cb.indices {
            used[i as usize] += 1;
        }
        assert!(used.iter().all(|&u| u > 0), "an empty codeword survived");
        // Every index is the true nearest codeword (exact search).
        for (i, v) in x.chunks(12).enumerate().step_by(37) {
            let d = |k: usize| partial_distance(v, cb.codeword(k), f32::INFINITY);
            let best = (0..cb.len())
                .min_by(|&a, &b| d(a).total_cmp(&d(b)))
                .unwrap();
            assert!(d(cb.indices[i] as usize) <= d(best) * (1.0 + 1e-4) + 1e-6);
        }
        // Deterministic for a seed.
        let (cb2, _) = lbg(&x, 12, LbgParams::new(64), &|_, _| {}).unwrap();
        assert_eq!(cb, cb2);
    }

    #[test]
    fn k_at_least_the_distinct_vectors_reproduces_them() {
        let base = data(20, 20, 2);
        // 20 distinct vectors, each 5 times.
        let x: Vec<f32> = (0..100)
            .flat_map(|i| base[(i % 20) * 12..(i % 20 + 1) * 12].to_vec())
            .collect();
        for k in [20, 30] {
            let (cb, _) = lbg(&x, 12, LbgParams::new(k), &|_, _| {}).unwrap();
            assert!(distortion(&x, &cb) < 1e-8);
            for (i, v) in x.chunks(12).enumerate() {
                for (a, b) in v.iter().zip(cb.vector(i)) {
                    assert!((a - b).abs() < 1e-4, "k {k} vector {i}");
                }
            }
        }
    }

    #[test]
    fn gain_shape_keeps_gains_and_reproduces_distinct_shapes() {
        let base = data(10, 10, 6);
        // Each of 10 vectors at three scales: 10 shapes.
        let x: Vec<f32> = (0..30)
            .flat_map(|i| {
                let f = [0.5f32, 1.0, 3.0][i / 10];
                base[(i % 10) * 12..(i % 10 + 1) * 12]
                    .iter()
                    .map(move |v| v * f)
                    .collect::<Vec<_>>()
            })
            .collect();
        let scale = vec![1.0; 12];
        let (cb, _) = lbg_scaled(&x, 12, &scale, LbgParams::new(10), true, &|_, _| {}).unwrap();
        assert_eq!(cb.gains.as_ref().unwrap().len(), 30);
        assert!(distortion(&x, &cb) < 1e-8, "{}", distortion(&x, &cb));
    }

    #[test]
    fn a_residual_stage_lowers_the_distortion_and_takes_the_nearest_codeword() {
        let x = data(4000, 300, 9);
        let scale: Vec<f32> = (0..12).map(|t| 1.0 / (1.0 + t as f32)).collect();
        for gain_shape in [false, true] {
            let (mut cb, _) =
                lbg_scaled(&x, 12, &scale, LbgParams::new(40), gain_shape, &|_, _| {}).unwrap();
            cb.round_to_f16();
            let before = distortion(&x, &cb);
            let k1 = cb.len();
            residual_stage(&mut cb, &x, &scale, LbgParams::new(32), &|_, _| {}).unwrap();
            let r = cb.residual.as_ref().unwrap();
            assert_eq!((r.first, cb.first_len(), cb.len()), (k1, k1, k1 + 32));
            assert!(
                cb.codeword(k1).iter().all(|&c| c == 0.0),
                "zero comes first"
            );
            let after = distortion(&x, &cb);
            assert!(
                after < 0.7 * before,
                "gain-shape {gain_shape}: {before} -> {after}"
            );
            // Each vector's residual codeword is its nearest (zero included) in the weighted
            // space, given its first-stage codeword.
            for i in (0..4000).step_by(29) {
                let err = |k: usize| -> f32 {
                    let mut q = cb.vector(i).to_vec();
                    q.iter_mut().zip(cb.codeword(k)).for_each(|(a, b)| *a += b);
                    let g = cb.gain(i);
                    (0..12)
                        .map(|t| ((x[i * 12 + t] - g * q[t]) * scale[t]).powi(2))
                        .sum()
                };
                let chosen = err(r.indices[i] as usize);
                let best = (k1..cb.len()).map(err).fold(f32::INFINITY, f32::min);
                assert!(
                    chosen <= best * (1.0 + 1e-3) + 1e-9,
                    "vector {i}: {chosen} vs {best}"
                );
            }
            // Bad settings.
            assert!(residual_stage(&mut cb, &x, &scale, LbgParams::new(8), &|_, _| {}).is_err());
            let mut fresh = cb.clone();
            fresh.residual = None;
            assert!(residual_stage(&mut fresh, &x, &scale, LbgParams::new(1), &|_, _| {}).is_err());
            assert!(
                residual_stage(
                    &mut fresh,
                    &x[..12 * 100],
                    &scale,
                    LbgParams::new(8),
                    &|_, _| {}
                )
                .is_err()
            );
        }
    }

    #[test]
    fn one_codeword_is_the_mean() {
        let x = data(500, 5, 3);
        let (cb, _) = lbg(&x, 12, LbgParams::new(1), &|_, _| {}).unwrap();
        assert_eq!(cb.len(), 1);
        for t in 0..12 {
            let m: f64 = x.chunks(12).map(|v| v[t] as f64).sum::<f64>() / 500.0;
            assert!((cb.codewords[t] as f64 - m).abs() < 1e-4);
        }
    }

    #[test]
    fn bad_sizes_are_errors() {
        let x = data(10, 2, 4);
        assert!(lbg(&x, 12, LbgParams::new(0), &|_, _| {}).is_err());
        assert!(lbg(&x, 12, LbgParams::new(11), &|_, _| {}).is_err());
        assert!(lbg(&[], 12, LbgParams::new(1), &|_, _| {}).is_err());
    }

    #[test]
    fn pca_axes_are_orthonormal_and_ordered() {
        let x = data(2000, 7, 5);
        let p = Pca::fit(&x, 12);
        for a in 0..12 {
            for b in 0..12 {
                let dot: f64 = (0..12)
                    .map(|i| p.axes[a * 12 + i] * p.axes[b * 12 + i])
                    .sum();
                assert!((dot - if a == b { 1.0 } else { 0.0 }).abs() < 1e-9);
            }
        }
        assert!(p.variance.windows(2).all(|w| w[0] >= w[1]));
        // Each axis is an eigenvector of the covariance: C a = lambda a.
        let n = 2000.0;
        for j in 0..3 {
            let a = &p.axes[j * 12..(j + 1) * 12];
            for r in 0..12 {
                let ca: f64 = x
                    .chunks(12)
                    .map(|v| {
                        let d: f64 = (0..12).map(|t| (v[t] as f64 - p.mean[t]) * a[t]).sum();
                        (v[r] as f64 - p.mean[r]) * d
                    })
                    .sum::<f64>()
                    / n;
                assert!(
                    (ca - p.variance[j] * a[r]).abs() < 1e-6 * p.variance[0],
                    "axis {j}"
                );
            }
        }
    }
}

#[cfg(test)]
mod pca_roundtrip {
    use super::*;

    #[test]
    fn all_components_reconstruct_the_data() {
        let dim = 100;
        let mut rng = Rng::new(9);
        let x: Vec<f32> = (0..300 * dim)
            .map(|i| ((i % dim) as f64 * 0.1 + rng.uniform()) as f32)
            .collect();
        let p = Pca::fit(&x, dim);
        let mut c = vec![0f32; dim];
        let mut y = vec![0f32; dim];
        for v in x.chunks(dim).take(20) {
            p.project(v, dim, &mut c);
            p.reconstruct(&c, &mut y);
            for (a, b) in v.iter().zip(&y) {
                assert!((a - b).abs() < 1e-3, "{a} vs {b}");
            }
        }
    }
}

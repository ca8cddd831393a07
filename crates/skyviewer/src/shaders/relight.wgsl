// Sky light per pixel as the dot product of weights and basis luminances (METHOD.md 6 and 9).
//
// Mirrors `skycore::pipeline::relight::Relighter::combine`: for a surface pixel, each of its
// terms t and each colour channel ch, J[t][ch] = sum over four corners c of weight_c *
// gain * (W[entry_c, ch] . V), truncated to degree n of a basis of degree ns. In the shared
// frame a term's corners are its Lambertian part's three entries (east, north, up) weighted
// by the pixel's normal, and its residual's entry with weight 1: the normal is applied here,
// per pixel. Vectors and weights hold n (n + 1) values, index (l - 1)(n + 1) + m. Then
// rgb[ch] = max(sum_t coefs[ch][t] J[t][ch] + direct[ch], 0), where direct is the sun already
// mixed to linear sRGB. Sky pixels take their direct value (the sky's colour). An edge pixel
// (`skycore::pipeline::gbuffer::GBuffer::pixel_map`) sums its parts' sky light weighted by
// their coverage, then adds its direct value (which holds the sun and the sky's share).
//
// With a codebook, pixels that share a codeword and a weight entry share the product: the
// `pair_dots` pass computes one dot product per distinct (codeword, entry) pair, and
// `relight` then reads `dots[id]` where the record's `entries` hold pair ids (METHOD.md 6).
// A two-stage codebook gives a pixel a residual codeword as well (`residual`, NONE without):
// its products add to the first's, per pixel or through its own pair ids (after the pairs).

struct Params {
    width: u32,
    height: u32,
    // Degree used for relighting (weights hold n (n + 1)) and degree of the stored basis.
    n: u32,
    ns: u32,
    // 1: records hold pair ids into `dots`; 0: entry ids.
    use_pairs: u32,
    pair_count: u32,
    pad0: u32,
    pad1: u32,
}

// One surface pixel: see `skycore::pipeline::relight::PixelRecord`.
struct Pixel {
    vector: u32,
    gain: f32,
    terms: u32,
    residual: u32,
    entries: array<u32, 12>,
    weights: array<f32, 12>,
    coefs: array<f32, 9>,
    pad2: array<f32, 3>,
}

const SKY: u32 = 0xffffffffu;
const EDGE: u32 = 0x80000000u;
const NONE: u32 = 0xffffffffu;

@group(0) @binding(0) var<uniform> params: Params;
// Basis vectors (codewords, or raw vectors), ns (ns + 1) each.
@group(0) @binding(1) var<storage, read> vectors: array<f32>;
// Weight table, three channels of n (n + 1) per entry: entry e, channel ch at
// (3 e + ch) n (n + 1).
@group(0) @binding(2) var<storage, read> weights: array<f32>;
@group(0) @binding(3) var<storage, read> pixels: array<Pixel>;
// Per image pixel: its surface, SKY, or EDGE | the offset of its mix in the same array
// (parts | own << 16, then per part its surface and its coverage's bits).
@group(0) @binding(4) var<storage, read> surface_of: array<u32>;
// Per image pixel, linear sRGB: the sun at surfaces, the sky elsewhere.
@group(0) @binding(5) var<storage, read> direct: array<f32>;
// Linear rgb (cd/m^2) and alpha 1 on surfaces, 0 on the sky.
@group(0) @binding(6) var<storage, read_write> linear: array<vec4<f32>>;
// Distinct (codeword, entry) pairs as u32 twins, then (with a residual stage, from
// 2 pair_count on) each surface's residual pair ids, 12 a surface as `entries`; and the pairs' dot products, three
// channels each. (One buffer for both: WebGPU's default limit is 8 storage buffers a stage.)
@group(0) @binding(7) var<storage, read> pairs: array<u32>;
@group(0) @binding(8) var<storage, read_write> dots: array<f32>;

// The three channels' products of entry `entry` with vector `vector` in one pass over the
// vector, row sums first (as the CPU's truncated dot: the terms alternate in sign, and
// shorter running sums round less).
fn dot_entry3(entry: u32, vector: u32) -> vec3<f32> {
    let n = params.n;
    let ns = params.ns;
    let nn = n * (n + 1u);
    let w0 = 3u * entry * nn;
    let v0 = vector * ns * (ns + 1u);
    var acc = vec3<f32>(0.0);
    for (var l = 0u; l < n; l = l + 1u) {
        var row = vec3<f32>(0.0);
        for (var m = 0u; m <= n; m = m + 1u) {
            let at = l * (n + 1u) + m;
            let v = vectors[v0 + l * (ns + 1u) + m];
            row = row + v * vec3<f32>(weights[w0 + at], weights[w0 + nn + at], weights[w0 + 2u * nn + at]);
        }
        acc = acc + row;
    }
    return acc;
}

@compute @workgroup_size(64, 1, 1)
fn pair_dots(@builtin(global_invocation_id) id: vec3<u32>, @builtin(num_workgroups) groups: vec3<u32>) {
    // Pairs beyond 65535 workgroups of 64 wrap into the second dimension.
    let p = id.y * groups.x * 64u + id.x;
    if (p >= params.pair_count) {
        return;
    }
    let d = dot_entry3(pairs[2u * p + 1u], pairs[2u * p]);
    dots[3u * p] = d.x;
    dots[3u * p + 1u] = d.y;
    dots[3u * p + 2u] = d.z;
}

// Sky light of surface s per channel: sum over its terms of coefs * J.
fn shade(s: u32) -> vec3<f32> {
    let gain = pixels[s].gain;
    let vector = pixels[s].vector;
    let residual = pixels[s].residual;
    let terms = min(pixels[s].terms, 3u);
    var j = array<vec3<f32>, 3>(vec3<f32>(0.0), vec3<f32>(0.0), vec3<f32>(0.0));
    for (var t = 0u; t < terms; t = t + 1u) {
        var acc = vec3<f32>(0.0);
        for (var c = 0u; c < 4u; c = c + 1u) {
            let w = pixels[s].weights[t * 4u + c];
            if (w != 0.0) {
                let e = pixels[s].entries[t * 4u + c];
                var v: vec3<f32>;
                if (params.use_pairs == 1u) {
                    v = vec3<f32>(dots[3u * e], dots[3u * e + 1u], dots[3u * e + 2u]);
                    if (residual != NONE) {
                        let r = pairs[2u * params.pair_count + 12u * s + t * 4u + c];
                        v = v + vec3<f32>(dots[3u * r], dots[3u * r + 1u], dots[3u * r + 2u]);
                    }
                } else {
                    v = dot_entry3(e, vector);
                    if (residual != NONE) {
                        v = v + dot_entry3(e, residual);
                    }
                }
                acc = acc + w * gain * v;
            }
        }
        j[t] = acc;
    }
    var rgb = vec3<f32>(0.0, 0.0, 0.0);
    for (var ch = 0u; ch < 3u; ch = ch + 1u) {
        var v = 0.0;
        for (var t = 0u; t < terms; t = t + 1u) {
            v = v + pixels[s].coefs[ch * 3u + t] * j[t][ch];
        }
        rgb[ch] = v;
    }
    return rgb;
}

@compute @workgroup_size(8, 8, 1)
fn relight(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= params.width || id.y >= params.height) {
        return;
    }
    let i = id.y * params.width + id.x;
    let d = vec3<f32>(direct[3u * i], direct[3u * i + 1u], direct[3u * i + 2u]);
    let s = surface_of[i];
    if (s == SKY) {
        linear[i] = vec4<f32>(d, 0.0);
        return;
    }
    var sky = vec3<f32>(0.0);
    var alpha = 1.0;
    if ((s & EDGE) != 0u) {
        let o = s & ~EDGE;
        let head = surface_of[o];
        let parts = head & 0xffffu;
        alpha = f32(head >> 16u);
        for (var k = 0u; k < parts; k = k + 1u) {
            let part = surface_of[o + 1u + 2u * k];
            let w = bitcast<f32>(surface_of[o + 2u + 2u * k]);
            sky = sky + w * shade(part);
        }
    } else {
        sky = shade(s);
    }
    linear[i] = vec4<f32>(max(sky + d, vec3<f32>(0.0)), alpha);
}

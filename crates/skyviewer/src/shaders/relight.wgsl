// Sky light per pixel as the dot product of weights and basis luminances (METHOD.md 4 and 6).
//
// Mirrors `skycore::pipeline::relight::Relighter::combine`: for a surface pixel and each of
// its BRDF terms t, J_t = sum over four view corners c of weight_c * gain * (W[entry_c] . V),
// truncated to degree n of a basis of degree ns, plus the direct light (sun) of that term;
// then rgb = max(coefs * J, 0). Sky pixels take their direct value (the sky's luminance).
//
// With a codebook, pixels that share a codeword and a weight entry share the product: the
// `pair_dots` pass computes one dot product per distinct (codeword, entry) pair, and
// `relight` then reads `dots[id]` where the record's `entries` hold pair ids (METHOD.md 6).

struct Params {
    width: u32,
    height: u32,
    // Degree used for relighting (weights are n x n) and degree of the stored basis.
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
    pad: u32,
    entries: array<u32, 12>,
    weights: array<f32, 12>,
    coefs: array<f32, 9>,
    pad2: array<f32, 3>,
}

const SKY: u32 = 0xffffffffu;

@group(0) @binding(0) var<uniform> params: Params;
// Basis vectors (codewords, or raw vectors), ns * ns each.
@group(0) @binding(1) var<storage, read> vectors: array<f32>;
// Weight table, n * n per entry.
@group(0) @binding(2) var<storage, read> weights: array<f32>;
@group(0) @binding(3) var<storage, read> pixels: array<Pixel>;
// Per image pixel: its surface, or SKY.
@group(0) @binding(4) var<storage, read> surface_of: array<u32>;
// Per image pixel, three values: sun per term at surfaces, sky luminance elsewhere.
@group(0) @binding(5) var<storage, read> direct: array<f32>;
// Linear rgb (cd/m^2) and alpha 1 on surfaces, 0 on the sky.
@group(0) @binding(6) var<storage, read_write> linear: array<vec4<f32>>;
// Distinct (codeword, entry) pairs and their dot products.
@group(0) @binding(7) var<storage, read> pairs: array<vec2<u32>>;
@group(0) @binding(8) var<storage, read_write> dots: array<f32>;

fn dot_entry(entry: u32, vector: u32) -> f32 {
    let n = params.n;
    let ns = params.ns;
    let w0 = entry * n * n;
    let v0 = vector * ns * ns;
    var acc = 0.0;
    for (var l = 0u; l < n; l = l + 1u) {
        for (var m = 0u; m < n; m = m + 1u) {
            acc = acc + weights[w0 + l * n + m] * vectors[v0 + l * ns + m];
        }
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
    let kv = pairs[p];
    dots[p] = dot_entry(kv.y, kv.x);
}

@compute @workgroup_size(8, 8, 1)
fn relight(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= params.width || id.y >= params.height) {
        return;
    }
    let i = id.y * params.width + id.x;
    var j = array<f32, 3>(direct[3u * i], direct[3u * i + 1u], direct[3u * i + 2u]);
    let s = surface_of[i];
    if (s == SKY) {
        linear[i] = vec4<f32>(j[0], j[1], j[2], 0.0);
        return;
    }
    let gain = pixels[s].gain;
    let vector = pixels[s].vector;
    let terms = min(pixels[s].terms, 3u);
    for (var t = 0u; t < terms; t = t + 1u) {
        var acc = 0.0;
        for (var c = 0u; c < 4u; c = c + 1u) {
            let w = pixels[s].weights[t * 4u + c];
            if (w != 0.0) {
                let e = pixels[s].entries[t * 4u + c];
                var d: f32;
                if (params.use_pairs == 1u) {
                    d = dots[e];
                } else {
                    d = dot_entry(e, vector);
                }
                acc = acc + w * gain * d;
            }
        }
        j[t] = j[t] + acc;
    }
    var rgb = vec3<f32>(0.0, 0.0, 0.0);
    for (var ch = 0u; ch < 3u; ch = ch + 1u) {
        var v = 0.0;
        for (var t = 0u; t < terms; t = t + 1u) {
            v = v + pixels[s].coefs[ch * 3u + t] * j[t];
        }
        rgb[ch] = max(v, 0.0);
    }
    linear[i] = vec4<f32>(rgb, 1.0);
}

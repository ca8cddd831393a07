// Linear cd/m^2 to display colours, as `skycore::display` computes them on the CPU:
// mode 0: exposure + Reinhard shoulder (white at x = 4) + sRGB transfer;
// mode 1: false colour, log10 luminance from log_min to log_max through the palette.

struct Display {
    width: u32,
    height: u32,
    mode: u32,
    pad: u32,
    // 1 / (1.2 * 2^EV100).
    exposure_scale: f32,
    log_min: f32,
    log_max: f32,
    pad2: f32,
}

@group(0) @binding(0) var<uniform> display: Display;
@group(0) @binding(1) var<storage, read> linear: array<vec4<f32>>;
@group(0) @binding(2) var out_image: texture_storage_2d<rgba8unorm, write>;

// skycore::display::PALETTE, 8-bit sRGB.
const PALETTE = array<vec3<f32>, 8>(
    vec3<f32>(0.0, 0.0, 128.0),
    vec3<f32>(0.0, 0.0, 255.0),
    vec3<f32>(0.0, 255.0, 255.0),
    vec3<f32>(0.0, 255.0, 0.0),
    vec3<f32>(255.0, 255.0, 0.0),
    vec3<f32>(255.0, 128.0, 0.0),
    vec3<f32>(255.0, 0.0, 0.0),
    vec3<f32>(255.0, 255.0, 255.0),
);

fn srgb_encode(x: f32) -> f32 {
    if (x <= 0.0031308) {
        return 12.92 * x;
    }
    return 1.055 * pow(x, 1.0 / 2.4) - 0.055;
}

fn tone(l: f32) -> f32 {
    let x = max(l * display.exposure_scale, 0.0);
    let y = x * (1.0 + x / 16.0) / (1.0 + x);
    return srgb_encode(min(y, 1.0));
}

fn false_colour(l: f32) -> vec3<f32> {
    let x = log2(max(l, 1e-30)) * 0.30102999566398120;
    let t = clamp((x - display.log_min) / (display.log_max - display.log_min), 0.0, 1.0);
    let s = t * 7.0;
    let i = min(u32(floor(s)), 6u);
    let f = s - f32(i);
    var palette = PALETTE;
    let c = palette[i] + (palette[i + 1u] - palette[i]) * f;
    return round(c) / 255.0;
}

@compute @workgroup_size(8, 8, 1)
fn show(@builtin(global_invocation_id) id: vec3<u32>) {
    if (id.x >= display.width || id.y >= display.height) {
        return;
    }
    let p = linear[id.y * display.width + id.x];
    var c: vec3<f32>;
    if (display.mode == 1u) {
        let l = 0.2126 * p.r + 0.7152 * p.g + 0.0722 * p.b;
        c = false_colour(l);
    } else {
        c = vec3<f32>(tone(p.r), tone(p.g), tone(p.b));
    }
    textureStore(out_image, vec2<i32>(i32(id.x), i32(id.y)), vec4<f32>(c, 1.0));
}

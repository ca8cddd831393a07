//! GPU relighting: the per-pixel dot products of [`Relighter::combine`] in a WGSL compute
//! shader, then tone mapping or false colour into a texture egui shows.
//!
//! Everything that depends only on the view lives on the GPU once: the basis vectors (the
//! codebook's codewords, or the raw vectors), each surface pixel's [`PixelRecord`] and the
//! image's pixel-to-surface map. A slider move uploads only the weight table (entries x 3 x
//! n (n + 1) floats: three entries per Lambertian term, a few kB, whatever the normals) and the direct light (three floats a pixel: the sun
//! per BRDF term behind the CPU's shadow rays, and the sky where it shows).
//!
//! Storage buffers, not textures, hold the codebook and the indices: a 10,000-codeword N = 10
//! codebook is 4 MB and a raw N = 10 basis of 200k pixels 80 MB, both within the 128 MiB
//! `max_storage_buffer_binding_size` that wgpu's default limits guarantee; [`GpuView::new`]
//! checks the device's limits and says which buffer does not fit (the viewer then relights on
//! the CPU).
//!
//! [`Relighter::combine`]: skycore::pipeline::relight::Relighter::combine
//! [`Relighter`]: skycore::pipeline::relight::Relighter

use std::time::Instant;

use anyhow::{Context, Result, bail};
use bytemuck::{Pod, Zeroable};
use skycore::display::FalseColor;
use skycore::pipeline::gbuffer::GBuffer;
use skycore::pipeline::precompute::BasisImage;
use skycore::pipeline::relight::{NO_VECTOR, PixelRecord, WeightTable};
use wgpu::util::DeviceExt;

/// The relighting shader (`relight` entry point).
pub const RELIGHT_WGSL: &str = include_str!("shaders/relight.wgsl");
/// The display shader (`show` entry point).
pub const DISPLAY_WGSL: &str = include_str!("shaders/display.wgsl");

/// Workgroup of the `pair_dots` entry point (`@workgroup_size(64, 1, 1)` in `relight.wgsl`).
const PAIR_GROUP: u32 = 64;
/// Workgroup side of the per-pixel entry points (`@workgroup_size(8, 8, 1)`).
const TILE: u32 = 8;

/// Format of the displayed texture: gamma-encoded values, as egui-wgpu expects.
pub const TEXTURE_FORMAT: wgpu::TextureFormat = wgpu::TextureFormat::Rgba8Unorm;

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct GpuPixel {
    vector: u32,
    gain: f32,
    terms: u32,
    residual: u32,
    entries: [u32; 12],
    weights: [f32; 12],
    coefs: [f32; 9],
    pad2: [f32; 3],
}

impl From<&PixelRecord> for GpuPixel {
    fn from(r: &PixelRecord) -> Self {
        let mut coefs = [0f32; 9];
        for ch in 0..3 {
            coefs[ch * 3..ch * 3 + 3].copy_from_slice(&r.coefs[ch]);
        }
        Self {
            vector: r.vector,
            gain: r.gain,
            terms: r.terms,
            residual: r.residual,
            entries: r.entries,
            weights: r.weights,
            coefs,
            pad2: [0.0; 3],
        }
    }
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct RelightParams {
    width: u32,
    height: u32,
    n: u32,
    ns: u32,
    use_pairs: u32,
    pair_count: u32,
    pad: [u32; 2],
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct DisplayParams {
    width: u32,
    height: u32,
    mode: u32,
    pad: u32,
    exposure_scale: f32,
    log_min: f32,
    log_max: f32,
    pad2: f32,
}

/// How a view's pixels are relit: the pixel records, and under pairwise evaluation the
/// distinct (codeword, entry) pairs the records' `entries` then index
/// ([`Relighter::pair_records`]).
///
/// [`Relighter::pair_records`]: skycore::pipeline::relight::Relighter::pair_records
#[derive(Clone, Debug, PartialEq)]
pub struct Recipe {
    pub records: Vec<PixelRecord>,
    pub pairs: Option<Vec<[u32; 2]>>,
}

impl Recipe {
    /// The recipe of a relighter: pairwise when it evaluates that way.
    pub fn of(r: &skycore::pipeline::relight::Relighter<'_>) -> Self {
        match r.pair_records() {
            Some((pairs, records)) => Self {
                records,
                pairs: Some(pairs),
            },
            None => Self {
                records: r.pixel_records(),
                pairs: None,
            },
        }
    }
}

/// How linear pixels become display colours (the formulas of [`skycore::display`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum DisplayMode {
    /// Tone mapping at exposure EV100.
    Tone { ev100: f64 },
    /// False-colour luminance.
    FalseColor(FalseColor),
}

/// A device and queue of an adapter picked for compute, outside any window (tests, the
/// benchmark, exports). Asks for the adapter's own limits, not WebGL2's.
pub fn headless_device() -> Result<(wgpu::Device, wgpu::Queue, wgpu::AdapterInfo)> {
    let instance =
        wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    let adapter = pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions {
        power_preference: wgpu::PowerPreference::HighPerformance,
        ..Default::default()
    }))
    .context("no GPU adapter (install Mesa's lavapipe: mesa-vulkan-drivers libvulkan1)")?;
    let info = adapter.get_info();
    if !adapter
        .get_downlevel_capabilities()
        .flags
        .contains(wgpu::DownlevelFlags::COMPUTE_SHADERS)
    {
        bail!("GPU adapter '{}' has no compute shaders", info.name);
    }
    // Timestamps (for the benchmark's compute-pass time) where the adapter has them.
    let required_features = adapter.features() & wgpu::Features::TIMESTAMP_QUERY;
    let (device, queue) = pollster::block_on(adapter.request_device(&wgpu::DeviceDescriptor {
        label: Some("skyviewer compute"),
        required_limits: adapter.limits(),
        required_features,
        ..Default::default()
    }))
    .with_context(|| format!("cannot open GPU adapter '{}'", info.name))?;
    Ok((device, queue, info))
}

/// Bytes of the buffers of one view, by role.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GpuBytes {
    pub vectors: u64,
    pub pixels: u64,
    pub per_frame: u64,
}

impl GpuBytes {
    pub fn total(&self) -> u64 {
        self.vectors + self.pixels + self.per_frame
    }
}

/// One view on the GPU.
pub struct GpuView {
    device: wgpu::Device,
    queue: wgpu::Queue,
    width: u32,
    height: u32,
    ns: u32,
    vector_count: u32,
    surfaces: usize,
    buffers: RelightBuffers,
    display_params: wgpu::Buffer,
    texture: wgpu::Texture,
    texture_view: wgpu::TextureView,
    pair_count: u32,
    use_pairs: bool,
    relight_pipeline: wgpu::ComputePipeline,
    pair_pipeline: wgpu::ComputePipeline,
    display_pipeline: wgpu::ComputePipeline,
    relight_bind: wgpu::BindGroup,
    display_bind: wgpu::BindGroup,
    /// Begin/end timestamps of the compute pass, where the device has them.
    timer: Option<Timer>,
    last_pass_s: Option<f64>,
}

struct Timer {
    queries: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    read: wgpu::Buffer,
}

impl Timer {
    fn new(device: &wgpu::Device) -> Option<Self> {
        if !device.features().contains(wgpu::Features::TIMESTAMP_QUERY) {
            return None;
        }
        let queries = device.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("relight timestamps"),
            ty: wgpu::QueryType::Timestamp,
            count: 2,
        });
        let buf = |label: &str, usage| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: 16,
                usage,
                mapped_at_creation: false,
            })
        };
        Some(Self {
            queries,
            resolve: buf(
                "timestamps",
                wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            ),
            read: buf(
                "timestamps read",
                wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            ),
        })
    }
}

fn storage(
    device: &wgpu::Device,
    label: &str,
    bytes: &[u8],
    extra: wgpu::BufferUsages,
) -> wgpu::Buffer {
    // Bindings may not be empty.
    let pad = [0u8; 16];
    device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
        label: Some(label),
        contents: if bytes.is_empty() { &pad } else { bytes },
        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST | extra,
    })
}

fn check_recipe(recipe: &Recipe, vector_count: u32) -> Result<()> {
    if recipe
        .records
        .iter()
        .any(|r| r.residual != NO_VECTOR && r.residual >= vector_count)
    {
        bail!("pixel records index residual codewords this view does not hold");
    }
    match &recipe.pairs {
        None => {
            if recipe.records.iter().any(|r| r.vector >= vector_count) {
                bail!("pixel records index basis vectors this view does not hold");
            }
        }
        Some(p) => {
            if p.iter().any(|&[k, _]| k >= vector_count) {
                bail!("pairs index codewords this view does not hold");
            }
            let n = p.len() as u32;
            if recipe.records.iter().any(|r| {
                r.entries
                    .iter()
                    .chain(&r.residual_entries)
                    .any(|&e| e >= n.max(1))
            }) {
                bail!("pixel records index pairs that do not exist");
            }
        }
    }
    Ok(())
}

/// An error (the caller relights on the CPU) when a storage buffer of `bytes` exceeds what
/// `device` can bind.
fn fits_binding(device: &wgpu::Device, what: &str, bytes: u64) -> Result<()> {
    let limits = device.limits();
    let max = limits
        .max_storage_buffer_binding_size
        .min(limits.max_buffer_size);
    if bytes > max {
        bail!(
            "the {what} ({bytes} bytes) exceed this GPU's storage buffer limit ({max} bytes): relighting on the CPU"
        );
    }
    Ok(())
}

/// The pair list (as u32 twins) followed, with a residual stage, by every surface's residual
/// pair ids (12 a surface, [`PixelRecord::residual_entries`], from `2 pair_count` on), and
/// the pairs' dot products; 16-byte placeholders without pairs. An error when either exceeds
/// the device's binding limit ([`fits_binding`]).
fn pair_buffers(
    device: &wgpu::Device,
    recipe: &Recipe,
) -> Result<(wgpu::Buffer, wgpu::Buffer, u32)> {
    let list = recipe.pairs.as_deref().unwrap_or(&[]);
    let mut words: Vec<u32> = bytemuck::cast_slice(list).to_vec();
    if !list.is_empty() && recipe.records.iter().any(|r| r.residual != NO_VECTOR) {
        words.extend(recipe.records.iter().flat_map(|r| r.residual_entries));
    }
    fits_binding(device, "pair list", words.len() as u64 * 4)?;
    fits_binding(device, "pair products", list.len() as u64 * 12)?;
    let buf = storage(
        device,
        "pairs",
        bytemuck::cast_slice(&words),
        wgpu::BufferUsages::empty(),
    );
    let dots = device.create_buffer(&wgpu::BufferDescriptor {
        label: Some("pair dots"),
        size: (list.len() as u64 * 12).max(16),
        usage: wgpu::BufferUsages::STORAGE,
        mapped_at_creation: false,
    });
    Ok((buf, dots, list.len() as u32))
}

/// How a shader binds a resource.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Access {
    Uniform,
    /// A read-only storage buffer.
    Read,
    /// A read-write storage buffer.
    ReadWrite,
    /// A write-only storage texture of [`TEXTURE_FORMAT`].
    WriteTexture,
}

/// `relight.wgsl`'s bindings (group 0) in binding order: each global's name and access. The
/// layout, the bind group and the check against the WGSL (`layout` test) all read this table.
const RELIGHT_BINDINGS: [(&str, Access); 9] = [
    ("params", Access::Uniform),
    ("vectors", Access::Read),
    ("weights", Access::Read),
    ("pixels", Access::Read),
    ("surface_of", Access::Read),
    ("direct", Access::Read),
    ("linear", Access::ReadWrite),
    ("pairs", Access::Read),
    ("dots", Access::ReadWrite),
];

/// `display.wgsl`'s bindings (group 0) in binding order.
const DISPLAY_BINDINGS: [(&str, Access); 3] = [
    ("display", Access::Uniform),
    ("linear", Access::Read),
    ("out_image", Access::WriteTexture),
];

/// The layout of a binding table: binding `i` is entry `i`.
fn layout_entries(bindings: &[(&str, Access)]) -> Vec<wgpu::BindGroupLayoutEntry> {
    let buffer = |ty| wgpu::BindingType::Buffer {
        ty,
        has_dynamic_offset: false,
        min_binding_size: None,
    };
    bindings
        .iter()
        .enumerate()
        .map(|(i, &(_, access))| wgpu::BindGroupLayoutEntry {
            binding: i as u32,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: match access {
                Access::Uniform => buffer(wgpu::BufferBindingType::Uniform),
                Access::Read => buffer(wgpu::BufferBindingType::Storage { read_only: true }),
                Access::ReadWrite => buffer(wgpu::BufferBindingType::Storage { read_only: false }),
                Access::WriteTexture => wgpu::BindingType::StorageTexture {
                    access: wgpu::StorageTextureAccess::WriteOnly,
                    format: TEXTURE_FORMAT,
                    view_dimension: wgpu::TextureViewDimension::D2,
                },
            },
            count: None,
        })
        .collect()
}

/// Bind-group entries of resources given in binding order.
fn bind_entries<'a, const K: usize>(
    resources: [wgpu::BindingResource<'a>; K],
) -> Vec<wgpu::BindGroupEntry<'a>> {
    resources
        .into_iter()
        .enumerate()
        .map(|(i, resource)| wgpu::BindGroupEntry {
            binding: i as u32,
            resource,
        })
        .collect()
}

/// The relight shader's buffers, each named as its WGSL global.
struct RelightBuffers {
    params: wgpu::Buffer,
    vectors: wgpu::Buffer,
    weights: wgpu::Buffer,
    pixels: wgpu::Buffer,
    surface_of: wgpu::Buffer,
    direct: wgpu::Buffer,
    linear: wgpu::Buffer,
    pairs: wgpu::Buffer,
    dots: wgpu::Buffer,
}

impl RelightBuffers {
    /// The buffer bound to the WGSL global `name` (a name of [`RELIGHT_BINDINGS`]).
    fn named(&self, name: &str) -> &wgpu::Buffer {
        match name {
            "params" => &self.params,
            "vectors" => &self.vectors,
            "weights" => &self.weights,
            "pixels" => &self.pixels,
            "surface_of" => &self.surface_of,
            "direct" => &self.direct,
            "linear" => &self.linear,
            "pairs" => &self.pairs,
            "dots" => &self.dots,
            _ => unreachable!("relight.wgsl has no buffer '{name}'"),
        }
    }
}

impl GpuView {
    /// Uploads a view: its G-buffer's pixel map, the basis vectors the records index
    /// ([`BasisImage::relight_vectors`]) and the pixel records of a [`Relighter`](skycore::pipeline::relight::Relighter) of it.
    ///
    /// [`BasisImage::relight_vectors`]: skycore::pipeline::precompute::BasisImage::relight_vectors
    pub fn new(
        device: wgpu::Device,
        queue: wgpu::Queue,
        g: &GBuffer,
        basis: &BasisImage,
        recipe: &Recipe,
    ) -> Result<Self> {
        let records = &recipe.records;
        let (width, height) = (g.width as u32, g.height as u32);
        let ns = basis.degree as u32;
        let vectors = basis.relight_vectors();
        if records.len() != g.surfaces.len() || basis.surfaces() != g.surfaces.len() {
            bail!(
                "{} pixel records and {} basis vectors for a view of {} surfaces",
                records.len(),
                basis.surfaces(),
                g.surfaces.len()
            );
        }
        let vector_count = (vectors.len() / skycore::basis::coefficients(ns as usize)) as u32;
        check_recipe(recipe, vector_count)?;
        let records: Vec<GpuPixel> = records.iter().map(GpuPixel::from).collect();
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let limits = device.limits();
        let check = |what: &str, bytes: u64| fits_binding(&device, what, bytes);
        let pixels_n = g.width * g.height;
        check("basis vectors", vectors.len() as u64 * 4)?;
        check(
            "pixel records",
            records.len() as u64 * std::mem::size_of::<GpuPixel>() as u64,
        )?;
        check("linear image", pixels_n as u64 * 16)?;
        let max_side = limits.max_texture_dimension_2d;
        if width > max_side || height > max_side {
            bail!(
                "a {width}x{height} view exceeds this GPU's texture limit of {max_side} pixels a side"
            );
        }
        let vectors_buf = storage(
            &device,
            "basis vectors",
            bytemuck::cast_slice(vectors),
            wgpu::BufferUsages::empty(),
        );
        let pixels = storage(
            &device,
            "pixel records",
            bytemuck::cast_slice(&records),
            wgpu::BufferUsages::empty(),
        );
        let surface_of = storage(
            &device,
            "pixel surfaces",
            bytemuck::cast_slice(&g.pixel_map()),
            wgpu::BufferUsages::empty(),
        );
        let weights = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("weight table"),
            size: 16,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let direct = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("direct light"),
            size: (pixels_n as u64 * 12).max(16),
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let linear = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("linear image"),
            size: (pixels_n as u64 * 16).max(16),
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        let uniform = |label: &str, size: u64| {
            device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size,
                usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        };
        let params = uniform(
            "relight params",
            std::mem::size_of::<RelightParams>() as u64,
        );
        let display_params = uniform(
            "display params",
            std::mem::size_of::<DisplayParams>() as u64,
        );
        let texture = device.create_texture(&wgpu::TextureDescriptor {
            label: Some("relit view"),
            size: wgpu::Extent3d {
                width,
                height,
                depth_or_array_layers: 1,
            },
            mip_level_count: 1,
            sample_count: 1,
            dimension: wgpu::TextureDimension::D2,
            format: TEXTURE_FORMAT,
            usage: wgpu::TextureUsages::STORAGE_BINDING
                | wgpu::TextureUsages::TEXTURE_BINDING
                | wgpu::TextureUsages::COPY_SRC,
            view_formats: &[],
        });
        let texture_view = texture.create_view(&wgpu::TextureViewDescriptor::default());

        let relight_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("relight"),
            entries: &layout_entries(&RELIGHT_BINDINGS),
        });
        let display_layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("display"),
            entries: &layout_entries(&DISPLAY_BINDINGS),
        });
        let pipeline =
            |label: &str, source: &str, layout: &wgpu::BindGroupLayout, entry_point: &str| {
                let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some(label),
                    source: wgpu::ShaderSource::Wgsl(source.into()),
                });
                let pl = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                    label: Some(label),
                    bind_group_layouts: &[Some(layout)],
                    immediate_size: 0,
                });
                device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some(label),
                    layout: Some(&pl),
                    module: &module,
                    entry_point: Some(entry_point),
                    compilation_options: Default::default(),
                    cache: None,
                })
            };
        let relight_pipeline = pipeline("relight", RELIGHT_WGSL, &relight_layout, "relight");
        let pair_pipeline = pipeline("pair dots", RELIGHT_WGSL, &relight_layout, "pair_dots");
        let (pairs, dots, pair_count) = pair_buffers(&device, recipe)?;
        let display_pipeline = pipeline("display", DISPLAY_WGSL, &display_layout, "show");
        // In DISPLAY_BINDINGS' order.
        let display_resources = [
            display_params.as_entire_binding(),
            linear.as_entire_binding(),
            wgpu::BindingResource::TextureView(&texture_view),
        ];
        let display_bind = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("display"),
            layout: &display_layout,
            entries: &bind_entries(display_resources),
        });
        let buffers = RelightBuffers {
            params,
            vectors: vectors_buf,
            weights,
            pixels,
            surface_of,
            direct,
            linear,
            pairs,
            dots,
        };
        let relight_bind = Self::relight_bind(&device, &relight_layout, &buffers);
        if let Some(e) = pollster::block_on(scope.pop()) {
            bail!("cannot set up the GPU relighting: {e}");
        }
        let timer = Timer::new(&device);
        Ok(Self {
            device,
            queue,
            width,
            height,
            ns,
            vector_count,
            surfaces: records.len(),
            buffers,
            display_params,
            texture,
            texture_view,
            pair_count,
            use_pairs: recipe.pairs.is_some(),
            relight_pipeline,
            pair_pipeline,
            display_pipeline,
            relight_bind,
            display_bind,
            timer,
            last_pass_s: None,
        })
    }

    fn relight_bind(
        device: &wgpu::Device,
        layout: &wgpu::BindGroupLayout,
        buffers: &RelightBuffers,
    ) -> wgpu::BindGroup {
        let resources = RELIGHT_BINDINGS.map(|(name, _)| buffers.named(name).as_entire_binding());
        device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("relight"),
            layout,
            entries: &bind_entries(resources),
        })
    }

    fn rebind(&mut self) {
        let layout = self.relight_pipeline.get_bind_group_layout(0);
        self.relight_bind = Self::relight_bind(&self.device, &layout, &self.buffers);
    }

    /// Replaces the recipe (after a material change: new terms, corners, colours, pairs).
    pub fn set_recipe(&mut self, recipe: &Recipe) -> Result<()> {
        if recipe.records.len() != self.surfaces {
            bail!(
                "pixel records of another view ({} surfaces for {})",
                recipe.records.len(),
                self.surfaces
            );
        }
        check_recipe(recipe, self.vector_count)?;
        let (pairs, dots, count) = pair_buffers(&self.device, recipe)?;
        let records: Vec<GpuPixel> = recipe.records.iter().map(GpuPixel::from).collect();
        self.queue
            .write_buffer(&self.buffers.pixels, 0, bytemuck::cast_slice(&records));
        (self.buffers.pairs, self.buffers.dots, self.pair_count) = (pairs, dots, count);
        self.use_pairs = recipe.pairs.is_some();
        self.rebind();
        Ok(())
    }

    /// Width and height of the view.
    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Bytes the view holds on the GPU.
    pub fn bytes(&self) -> GpuBytes {
        GpuBytes {
            vectors: self.buffers.vectors.size(),
            pixels: self.buffers.pixels.size() + self.buffers.surface_of.size(),
            per_frame: self.buffers.weights.size()
                + self.buffers.pairs.size()
                + self.buffers.dots.size()
                + self.buffers.direct.size()
                + self.buffers.linear.size()
                + self.width as u64 * self.height as u64 * 4,
        }
    }

    /// The displayed texture (format [`TEXTURE_FORMAT`]).
    pub fn texture_view(&self) -> &wgpu::TextureView {
        &self.texture_view
    }

    /// Uploads a weight table and the direct light, relights every pixel and writes the
    /// display texture; returns once the GPU has finished, with the seconds from the first
    /// upload to the end.
    pub fn relight(
        &mut self,
        table: &WeightTable,
        direct: &[[f32; 3]],
        mode: DisplayMode,
    ) -> Result<f64> {
        let t0 = Instant::now();
        let n = table.degree as u32;
        let pixels_n = (self.width * self.height) as usize;
        if n == 0 || n > self.ns {
            bail!(
                "weight table of degree {n} for a basis of degree {}",
                self.ns
            );
        }
        if direct.len() != pixels_n {
            bail!(
                "direct light of {} pixels for a {}x{} view",
                direct.len(),
                self.width,
                self.height
            );
        }
        let bytes: &[u8] = bytemuck::cast_slice(&table.values);
        if bytes.len() as u64 > self.buffers.weights.size() {
            let limit = self.device.limits().max_storage_buffer_binding_size;
            if bytes.len() as u64 > limit {
                bail!(
                    "weight table of {} bytes exceeds this GPU's storage buffer limit",
                    bytes.len()
                );
            }
            self.buffers.weights = self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("weight table"),
                size: (bytes.len() as u64).next_power_of_two().min(limit).max(16),
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            });
            self.rebind();
        }
        if !bytes.is_empty() {
            self.queue.write_buffer(&self.buffers.weights, 0, bytes);
        }
        self.queue
            .write_buffer(&self.buffers.direct, 0, bytemuck::cast_slice(direct));
        let p = RelightParams {
            width: self.width,
            height: self.height,
            n,
            ns: self.ns,
            use_pairs: self.use_pairs as u32,
            pair_count: self.pair_count,
            pad: [0; 2],
        };
        self.queue
            .write_buffer(&self.buffers.params, 0, bytemuck::bytes_of(&p));
        self.write_display(mode);
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("relight"),
                timestamp_writes: self
                    .timer
                    .as_ref()
                    .map(|t| wgpu::ComputePassTimestampWrites {
                        query_set: &t.queries,
                        beginning_of_pass_write_index: Some(0),
                        end_of_pass_write_index: Some(1),
                    }),
            });
            pass.set_bind_group(0, &self.relight_bind, &[]);
            if self.use_pairs && self.pair_count > 0 {
                let groups = self.pair_count.div_ceil(PAIR_GROUP);
                let (x, y) = (groups.min(65_535), groups.div_ceil(65_535));
                pass.set_pipeline(&self.pair_pipeline);
                pass.dispatch_workgroups(x, y, 1);
            }
            pass.set_pipeline(&self.relight_pipeline);
            pass.dispatch_workgroups(self.width.div_ceil(TILE), self.height.div_ceil(TILE), 1);
            pass.set_pipeline(&self.display_pipeline);
            pass.set_bind_group(0, &self.display_bind, &[]);
            pass.dispatch_workgroups(self.width.div_ceil(TILE), self.height.div_ceil(TILE), 1);
        }
        if let Some(t) = &self.timer {
            enc.resolve_query_set(&t.queries, 0..2, &t.resolve, 0);
            enc.copy_buffer_to_buffer(&t.resolve, 0, &t.read, 0, 16);
        }
        self.queue.submit([enc.finish()]);
        self.wait()?;
        let total = t0.elapsed().as_secs_f64();
        self.last_pass_s = self.read_timer();
        Ok(total)
    }

    fn read_timer(&self) -> Option<f64> {
        let t = self.timer.as_ref()?;
        let bytes = self.map_read(&t.read).ok()?;
        let ticks: &[u64] = bytemuck::cast_slice(&bytes);
        let period = self.queue.get_timestamp_period() as f64;
        Some(ticks[1].saturating_sub(ticks[0]) as f64 * period * 1e-9)
    }

    /// Maps a `MAP_READ` buffer, copies its bytes out and unmaps it.
    fn map_read(&self, buffer: &wgpu::Buffer) -> Result<Vec<u8>> {
        let slice = buffer.slice(..);
        let (tx, rx) = std::sync::mpsc::channel();
        slice.map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.wait()?;
        rx.recv()
            .context("GPU readback was dropped")?
            .context("cannot map the GPU readback buffer")?;
        let data = slice
            .get_mapped_range()
            .map_err(|e| anyhow::anyhow!("cannot read the GPU readback buffer: {e:?}"))?
            .to_vec();
        buffer.unmap();
        Ok(data)
    }

    /// Seconds the last relight's compute pass (pair products, relight, display) took on the
    /// GPU by its timestamps; `None` where the device has no timestamp queries.
    pub fn last_pass_seconds(&self) -> Option<f64> {
        self.last_pass_s
    }

    fn write_display(&self, mode: DisplayMode) {
        let mut d = DisplayParams {
            width: self.width,
            height: self.height,
            mode: 0,
            pad: 0,
            exposure_scale: 1.0,
            log_min: 0.0,
            log_max: 1.0,
            pad2: 0.0,
        };
        match mode {
            DisplayMode::Tone { ev100 } => {
                d.exposure_scale = (1.0 / (1.2 * 2f64.powf(ev100))) as f32
            }
            DisplayMode::FalseColor(f) => {
                d.mode = 1;
                d.log_min = f.min.log10() as f32;
                d.log_max = f.max.log10() as f32;
            }
        }
        self.queue
            .write_buffer(&self.display_params, 0, bytemuck::bytes_of(&d));
    }

    /// Rewrites the display texture from the last relit image (exposure or mode changed).
    pub fn show(&self, mode: DisplayMode) -> Result<()> {
        self.write_display(mode);
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            pass.set_pipeline(&self.display_pipeline);
            pass.set_bind_group(0, &self.display_bind, &[]);
            pass.dispatch_workgroups(self.width.div_ceil(TILE), self.height.div_ceil(TILE), 1);
        }
        self.queue.submit([enc.finish()]);
        self.wait()
    }

    fn wait(&self) -> Result<()> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map(|_| ())
            .context("GPU did not finish")
    }

    fn read_buffer(
        &self,
        copy: impl FnOnce(&mut wgpu::CommandEncoder, &wgpu::Buffer),
        size: u64,
    ) -> Result<Vec<u8>> {
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("readback"),
            size,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut enc = self.device.create_command_encoder(&Default::default());
        copy(&mut enc, &staging);
        self.queue.submit([enc.finish()]);
        self.map_read(&staging)
    }

    /// The last relit image: linear RGB (cd/m^2) and alpha (1 on surfaces), per pixel.
    pub fn read_linear(&self) -> Result<Vec<[f32; 4]>> {
        let size = self.width as u64 * self.height as u64 * 16;
        let bytes = self.read_buffer(
            |enc, dst| enc.copy_buffer_to_buffer(&self.buffers.linear, 0, dst, 0, size),
            size,
        )?;
        Ok(bytemuck::cast_slice(&bytes).to_vec())
    }

    /// The display texture as 8-bit RGBA rows.
    pub fn read_display(&self) -> Result<Vec<[u8; 4]>> {
        let row = (self.width * 4).div_ceil(256) * 256;
        let size = row as u64 * self.height as u64;
        let bytes = self.read_buffer(
            |enc, dst| {
                enc.copy_texture_to_buffer(
                    self.texture.as_image_copy(),
                    wgpu::TexelCopyBufferInfo {
                        buffer: dst,
                        layout: wgpu::TexelCopyBufferLayout {
                            offset: 0,
                            bytes_per_row: Some(row),
                            rows_per_image: Some(self.height),
                        },
                    },
                    wgpu::Extent3d {
                        width: self.width,
                        height: self.height,
                        depth_or_array_layers: 1,
                    },
                )
            },
            size,
        )?;
        let mut out = Vec::with_capacity((self.width * self.height) as usize);
        for y in 0..self.height as usize {
            let r = &bytes[y * row as usize..y * row as usize + self.width as usize * 4];
            out.extend(r.chunks_exact(4).map(|c| [c[0], c[1], c[2], c[3]]));
        }
        Ok(out)
    }
}

/// The Rust copies of the shaders' structs and constants against the WGSL itself (naga's
/// parser and layouter, no GPU): a mismatch would give wrong pixels with no error.
#[cfg(test)]
mod layout {
    use super::*;
    use std::mem::{offset_of, size_of};

    fn module(src: &str) -> naga::Module {
        naga::front::wgsl::parse_str(src).expect("the shader parses")
    }

    /// Array stride and `(member, offset)` of WGSL struct `name`, by naga's layouter.
    fn layout(m: &naga::Module, name: &str) -> (usize, Vec<(String, usize)>) {
        let mut layouter = naga::proc::Layouter::default();
        layouter.update(m.to_ctx()).expect("layouts");
        let (h, ty) = m
            .types
            .iter()
            .find(|(_, t)| t.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("struct {name} in the shader"));
        let naga::TypeInner::Struct { members, .. } = &ty.inner else {
            panic!("{name} is a struct");
        };
        let stride = layouter[h].to_stride() as usize;
        let members = members
            .iter()
            .map(|mb| (mb.name.clone().unwrap_or_default(), mb.offset as usize))
            .collect();
        (stride, members)
    }

    /// Checks size and the offset of every named field; padding members may be named
    /// differently but must be the only ones left out.
    fn check(m: &naga::Module, wgsl: &str, size: usize, fields: &[(&str, usize)]) {
        let (stride, members) = layout(m, wgsl);
        assert_eq!(stride, size, "{wgsl}: WGSL stride vs Rust size");
        for &(name, offset) in fields {
            let got = members
                .iter()
                .find(|(n, _)| n == name)
                .unwrap_or_else(|| panic!("{wgsl}.{name} in the shader"));
            assert_eq!(got.1, offset, "{wgsl}.{name}: WGSL offset vs Rust");
        }
        for (n, _) in &members {
            assert!(
                n.starts_with("pad") || fields.iter().any(|f| f.0 == n),
                "{wgsl}.{n} has no Rust counterpart"
            );
        }
    }

    macro_rules! fields {
        ($ty:ty: $($f:ident),*) => {
            [$((stringify!($f), offset_of!($ty, $f))),*]
        };
    }

    fn workgroup(m: &naga::Module, entry: &str) -> [u32; 3] {
        m.entry_points
            .iter()
            .find(|e| e.name == entry)
            .unwrap_or_else(|| panic!("entry point {entry}"))
            .workgroup_size
    }

    fn u32_const(m: &naga::Module, name: &str) -> u32 {
        let (_, c) = m
            .constants
            .iter()
            .find(|(_, c)| c.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("const {name}"));
        match m.global_expressions[c.init] {
            naga::Expression::Literal(naga::Literal::U32(v)) => v,
            ref e => panic!("const {name} = {e:?}"),
        }
    }

    /// The module's group-0 globals in binding order against a binding table: same count,
    /// names and access, no gaps.
    fn check_bindings(m: &naga::Module, shader: &str, table: &[(&str, Access)]) {
        let mut globals: Vec<(u32, String, Access)> = m
            .global_variables
            .iter()
            .filter_map(|(_, g)| {
                let b = g.binding.as_ref()?;
                assert_eq!(b.group, 0, "{shader}: every binding is in group 0");
                let access = match g.space {
                    naga::AddressSpace::Uniform => Access::Uniform,
                    naga::AddressSpace::Storage { access }
                        if access == naga::StorageAccess::LOAD =>
                    {
                        Access::Read
                    }
                    naga::AddressSpace::Storage { access }
                        if access == naga::StorageAccess::LOAD | naga::StorageAccess::STORE =>
                    {
                        Access::ReadWrite
                    }
                    naga::AddressSpace::Handle => match m.types[g.ty].inner {
                        naga::TypeInner::Image {
                            class:
                                naga::ImageClass::Storage {
                                    access: naga::StorageAccess::STORE,
                                    ..
                                },
                            ..
                        } => Access::WriteTexture,
                        ref t => panic!("{shader}: unexpected handle {t:?}"),
                    },
                    ref sp => panic!("{shader}: unexpected address space {sp:?}"),
                };
                Some((b.binding, g.name.clone().unwrap_or_default(), access))
            })
            .collect();
        globals.sort_by_key(|g| g.0);
        let got: Vec<(u32, &str, Access)> = globals
            .iter()
            .map(|(b, n, a)| (*b, n.as_str(), *a))
            .collect();
        let want: Vec<(u32, &str, Access)> = table
            .iter()
            .enumerate()
            .map(|(i, &(n, a))| (i as u32, n, a))
            .collect();
        assert_eq!(got, want, "{shader}: WGSL bindings vs the Rust table");
    }

    /// A window's device (eframe's) has WebGPU's default limits, not the adapter's: the
    /// relight shader must bind no more storage buffers than those allow.
    #[test]
    fn the_relight_bindings_fit_the_default_limits() {
        let storage = RELIGHT_BINDINGS
            .iter()
            .filter(|(_, a)| matches!(a, Access::Read | Access::ReadWrite))
            .count() as u32;
        let limit = wgpu::Limits::default().max_storage_buffers_per_shader_stage;
        assert!(storage <= limit, "{storage} storage buffers, limit {limit}");
    }

    #[test]
    fn rust_structs_and_constants_match_the_wgsl() {
        let relight = module(RELIGHT_WGSL);
        check(
            &relight,
            "Pixel",
            size_of::<GpuPixel>(),
            &fields!(GpuPixel: vector, gain, terms, residual, entries, weights, coefs),
        );
        check(
            &relight,
            "Params",
            size_of::<RelightParams>(),
            &fields!(RelightParams: width, height, n, ns, use_pairs, pair_count),
        );
        assert_eq!(u32_const(&relight, "SKY"), skycore::pipeline::gbuffer::SKY);
        assert_eq!(u32_const(&relight, "NONE"), NO_VECTOR);
        assert_eq!(
            u32_const(&relight, "EDGE"),
            skycore::pipeline::gbuffer::EDGE
        );
        assert_eq!(workgroup(&relight, "pair_dots"), [PAIR_GROUP, 1, 1]);
        assert_eq!(workgroup(&relight, "relight"), [TILE, TILE, 1]);
        // Twelve corners: three terms of four (PixelRecord's layout).
        assert_eq!(
            size_of::<[u32; 12]>(),
            size_of_val(&GpuPixel::zeroed().entries)
        );

        let display = module(DISPLAY_WGSL);
        check(
            &display,
            "Display",
            size_of::<DisplayParams>(),
            &fields!(DisplayParams: width, height, mode, exposure_scale, log_min, log_max),
        );
        assert_eq!(workgroup(&display, "show"), [TILE, TILE, 1]);

        check_bindings(&relight, "relight.wgsl", &RELIGHT_BINDINGS);
        check_bindings(&display, "display.wgsl", &DISPLAY_BINDINGS);
    }
}

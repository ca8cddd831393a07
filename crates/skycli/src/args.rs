//! Raw command-line flags (stage one); each command turns them into a checked job before any
//! work starts, so bad input fails in milliseconds.

use clap::{Args, Parser, Subcommand, ValueEnum};
use glam::DVec3;
use skycore::display::FalseColor;
use skycore::material::Shading;
use skycore::pipeline::relight::{LobeMode, LobeRule};
use skycore::sky::{SkyModel, SkySpec};
use skycore::spectrum::SamplingMode;
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "skycli",
    version,
    about = "Sky light by Fourier basis luminances (Dobashi et al. 1996)"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Sky light at one point: basis method at each degree vs the brute-force reference.
    Point(PointArgs),
    /// Trace a view of a glTF scene and store its per-pixel basis (.skyb).
    Precompute(PrecomputeArgs),
    /// Vector-quantize the basis of an existing file (LBG).
    Quantize(QuantizeArgs),
    /// Relight a stored basis under a sky (and sun) to EXR (cd/m^2) or PNG.
    Render(RenderArgs),
    /// A day's sequence from one basis: a frame per step of the clock, the sun and sky
    /// following it (PNG frames plus an animated PNG).
    Timelapse(TimelapseArgs),
    /// Brute-force image of a view (dense hemisphere quadrature, one ray per direction).
    Reference(ReferenceArgs),
    /// Relative luminance error of image A against reference B (EXR).
    Compare(CompareArgs),
    /// Illuminance (lux) at points given in a CSV file.
    Sensors(SensorsArgs),
    /// A climate-based study: illuminance at sensors for every daylight hour of a weather file
    /// (Perez sky, one precompute), and the annual metrics (DA, cDA, UDI, ASE, sDA).
    Annual(AnnualArgs),
    /// Write the bundled demo scene (assets/demo.glb) from its generator.
    MakeDemo(MakeDemoArgs),
    /// The sun's position for a place, date and local time (NREL SPA).
    Sun(SunArgs),
    /// Measure the speed / accuracy / memory trade (tables and plots for docs/tradeoff.md).
    Bench(BenchArgs),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum BenchPart {
    All,
    Fig5,
    Table1,
    Sweep,
    Scaling,
    /// Spectral sampling: the seed's 3 wavelengths and K samples against K = 81.
    Colour,
    /// A year of the bundled weather file at sensor grids, stage by stage.
    Annual,
    /// Interreflection at sensors: bounces against time and error vs path tracing.
    Bounce,
    /// Interreflection in images (demo overview and Sponza atrium, 512 x 420): the bounce
    /// precompute, memory, a move's time per K and the error at sample pixels.
    BounceImage,
    /// Anti-aliasing: error against a supersampled render and its cost, demo and Sponza.
    Antialias,
}

#[derive(Args, Debug)]
pub struct BenchArgs {
    /// Parts to run (default: all).
    #[arg(value_enum)]
    pub parts: Vec<BenchPart>,
    /// Scene for the sweep, scaling and Table 1 (default: the bundled demo; it uses the
    /// camera `overview`, else the first one).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Image size of the sweep (each reference image is a brute-force render of it).
    #[arg(long, default_value_t = 128, allow_negative_numbers = true)]
    pub width: usize,
    #[arg(long, default_value_t = 105, allow_negative_numbers = true)]
    pub height: usize,
    /// Image size of Table 1 (six brute-force renders).
    #[arg(long, default_value_t = 256, allow_negative_numbers = true)]
    pub table_width: usize,
    #[arg(long, default_value_t = 210, allow_negative_numbers = true)]
    pub table_height: usize,
    /// Output directory for the CSV, markdown and SVG files.
    #[arg(short, long, default_value = "docs/tradeoff")]
    pub out: PathBuf,
}

/// A place and a local clock time (instead of sun angles).
#[derive(Args, Debug, Clone)]
pub struct ClockArgs {
    /// Latitude, degrees north (-90..90).
    #[arg(long, allow_negative_numbers = true, requires_all = ["lon", "date"])]
    pub lat: Option<f64>,
    /// Longitude, degrees east (-180..180).
    #[arg(long, allow_negative_numbers = true, requires = "lat")]
    pub lon: Option<f64>,
    /// Local date, YYYY-MM-DD (with --epw: MM-DD, the weather file's day).
    #[arg(long)]
    pub date: Option<String>,
    /// Local clock time, HH:MM (24-hour).
    #[arg(long, requires = "lat")]
    pub time: Option<String>,
    /// Hours the local clock is ahead of UTC (e.g. 2 for CEST, -5 for EST; default 0).
    #[arg(
        long,
        allow_negative_numbers = true,
        default_value_t = 0.0,
        requires = "lat"
    )]
    pub utc_offset: f64,
}

#[derive(Args, Debug)]
pub struct SunArgs {
    #[command(flatten)]
    pub clock: ClockArgs,
    /// Print JSON: {"altitude_deg", "apparent_altitude_deg", "azimuth_deg"}.
    #[arg(long)]
    pub json: bool,
}

/// The view: a camera of the scene file, or one given by eye, target and field of view.
#[derive(Args, Debug, Clone)]
pub struct ViewArgs {
    /// Name of a camera defined in the scene file.
    #[arg(long, conflicts_with_all = ["eye", "target"])]
    pub camera: Option<String>,
    /// Eye position X,Y,Z (scene frame, metres).
    #[arg(long, allow_hyphen_values = true, requires = "target", value_parser = xyz)]
    pub eye: Option<DVec3>,
    /// Point looked at X,Y,Z.
    #[arg(long, allow_hyphen_values = true, requires = "eye", value_parser = xyz)]
    pub target: Option<DVec3>,
    /// Vertical field of view, degrees (with --eye/--target).
    #[arg(long, default_value_t = 60.0, allow_negative_numbers = true)]
    pub fov: f64,
    /// Image width, pixels.
    #[arg(long, default_value_t = 512, allow_negative_numbers = true)]
    pub width: usize,
    /// Image height, pixels.
    #[arg(long, default_value_t = 420, allow_negative_numbers = true)]
    pub height: usize,
    /// Azimuth of true north, degrees clockwise from the model's -Z axis seen from above.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub north_deg: f64,
    /// Anti-aliasing: sub-samples per pixel side on edges of geometry, material, sky and
    /// shadow (1: none). Default: the accuracy's, 2 draft, 3 balanced, 4 final (`reference`: 3).
    #[arg(long, allow_negative_numbers = true)]
    pub antialias: Option<usize>,
}

/// How band visibility is computed.
#[derive(Args, Debug, Clone)]
pub struct VisibilityArgs {
    /// What the precompute aims for: `draft`, `balanced` or `final` (exact lines; bands that
    /// split where visibility changes, to a tolerance each preset states: docs/visibility.md).
    #[arg(long, value_enum, default_value_t = AccuracyArg::Balanced)]
    pub accuracy: AccuracyArg,
    /// Initial number of bands (default: the accuracy's, 16 / 32 / 64).
    #[arg(long, allow_negative_numbers = true)]
    pub bands: Option<usize>,
    /// Visible sections of a line: `planes` (exact slicing with occlusion culling), `rays`
    /// (march and bisect: misses features narrower than the march step; for comparison), or
    /// `auto` (planes).
    #[arg(long, value_enum, default_value_t = LineArg::Auto)]
    pub lines: LineArg,
    /// March samples along each line with --lines rays (features narrower than 180/steps
    /// degrees may be missed).
    #[arg(long, default_value_t = 64, allow_negative_numbers = true)]
    pub march_steps: usize,
    /// Uniform bands instead of adaptive ones: sections interpolated between lines at band
    /// edges over this many strips per band; 0 = one line at each band centre (the seed's
    /// band sources). Default: adaptive bands.
    #[arg(long, allow_negative_numbers = true)]
    pub strips: Option<usize>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum AccuracyArg {
    Draft,
    Balanced,
    Final,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum LineArg {
    Auto,
    Rays,
    Planes,
}

/// Sky, sun and materials.
#[derive(Args, Debug, Clone)]
pub struct LightArgs {
    /// Sky: cie:1 .. cie:15, overcast, uniform, physical (spectral clear sky), perez (the
    /// all-weather sky of --direct-normal and --diffuse-horizontal, or of --epw), or
    /// hdr:PATH.exr[,map=equirect|fisheye][,scale=S][,rotate=DEG] (a measured sky). Default:
    /// cie:12, or perez with --epw.
    #[arg(long, value_parser = sky_arg)]
    pub sky: Option<SkyArg>,
    /// Sun altitude above the horizon, degrees.
    #[arg(long, allow_negative_numbers = true, conflicts_with_all = ["lat", "epw"])]
    pub sun_altitude: Option<f64>,
    /// Sun azimuth, degrees clockwise from north.
    #[arg(long, allow_negative_numbers = true, conflicts_with_all = ["lat", "epw"])]
    pub sun_azimuth: Option<f64>,
    /// Or the sun of a place and time (NREL SPA; geometric altitude).
    #[command(flatten)]
    pub clock: ClockArgs,
    /// Perez sky: direct normal irradiance, W/m^2.
    #[arg(long, allow_negative_numbers = true, conflicts_with = "epw")]
    pub direct_normal: Option<f64>,
    /// Perez sky: diffuse horizontal irradiance, W/m^2.
    #[arg(long, allow_negative_numbers = true, conflicts_with = "epw")]
    pub diffuse_horizontal: Option<f64>,
    /// Perez sky driven by illuminance instead: direct normal illuminance, lux.
    #[arg(long, allow_negative_numbers = true, conflicts_with_all = ["epw", "direct_normal", "diffuse_horizontal"], requires = "diffuse_horizontal_illuminance")]
    pub direct_normal_illuminance: Option<f64>,
    /// Perez sky driven by illuminance: diffuse horizontal illuminance, lux.
    #[arg(long, allow_negative_numbers = true, conflicts_with_all = ["epw", "direct_normal", "diffuse_horizontal"], requires = "direct_normal_illuminance")]
    pub diffuse_horizontal_illuminance: Option<f64>,
    /// Perez sky: surface dew point, °C, for the luminous efficacy (default 11, i.e. 2 cm of
    /// precipitable water).
    #[arg(long, allow_negative_numbers = true, conflicts_with = "epw")]
    pub dew_point: Option<f64>,
    /// A weather file (EnergyPlus EPW): the site, and with --date MM-DD --hour H that hour's
    /// sun (at the middle of the hour, local standard time) and Perez sky.
    #[arg(long, conflicts_with = "lat")]
    pub epw: Option<std::path::PathBuf>,
    /// With --epw: the hour-ending stamp 1..24 (hour H covers H-1 to H).
    #[arg(long, allow_negative_numbers = true, requires = "epw")]
    pub hour: Option<i64>,
    /// Leave out the direct sun (sky light only).
    #[arg(long)]
    pub no_sun: bool,
    /// Zenith luminance in cd/m^2 (default: skycore::sky::default_zenith_luminance).
    #[arg(long, allow_negative_numbers = true)]
    pub zenith_luminance: Option<f64>,
    /// Direct normal illuminance of the sun in lux (default: skycore::sun, clear atmosphere).
    #[arg(long, allow_negative_numbers = true)]
    pub sun_illuminance: Option<f64>,
    /// Replace a scene material: NAME=PRESET with PRESET lambert:A, gltf:B,M,R,
    /// gltf:R,G,B,M,R, aluminium[:SLOPE], glass[:ROUGHNESS], brick, concrete or tile;
    /// repeatable. NAME `default` is glTF's default material.
    #[arg(long = "material", value_name = "NAME=PRESET", value_parser = material_override)]
    pub materials: Vec<MaterialOverride>,
    /// Physical sky: aerosol optical depth at 550 nm (0.05 very clear .. 1 polluted).
    #[arg(long, default_value_t = 0.1, allow_negative_numbers = true)]
    pub aod: f64,
    /// Albedo of the ground: the picture shows it where a view ray leaves the model below
    /// the horizon (lit by the same sky and sun), and the physical sky's atmosphere stands on it.
    #[arg(long, visible_alias = "ground-albedo", default_value_t = skycore::sky::DEFAULT_GROUND_ALBEDO, allow_negative_numbers = true)]
    pub albedo: f64,
    /// Physical sky: observer altitude above the ground, metres.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub site_altitude: f64,
    /// Physical sky: total ozone, Dobson units.
    #[arg(long, default_value_t = 300.0, allow_negative_numbers = true)]
    pub ozone: f64,
    /// Wavelength samples: a count K (3..81, equally spaced over 380..780 nm) or `seed`
    /// (675/520/460 nm as R, G, B, the seed paper's choice).
    #[arg(long, default_value = "17", value_parser = sampling_mode)]
    pub spectral_samples: SamplingMode,
}

#[derive(Args, Debug)]
pub struct PrecomputeArgs {
    /// Scene file (.gltf or .glb).
    pub scene: PathBuf,
    #[command(flatten)]
    pub view: ViewArgs,
    /// Fourier degree N (N (N + 1) basis luminances per pixel).
    #[arg(long, default_value_t = 10, allow_negative_numbers = true)]
    pub degree: usize,
    #[command(flatten)]
    pub visibility: VisibilityArgs,
    /// Snap normals to a grid of this spacing (degrees) so that curved or decimated meshes
    /// share weight entries (0: exact normals; axis-aligned normals always stay exact).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub normal_tolerance: f64,
    /// Refuse bases larger than this many GiB.
    #[arg(long, default_value_t = 8.0, allow_negative_numbers = true)]
    pub max_memory_gb: f64,
    /// Pixel reuse: exact bases on a lattice of tiles of this side (a power of two, 1..64),
    /// interpolated inside flat tiles whose tested midpoints agree (docs/visibility.md);
    /// 1: every pixel exact. Default: the accuracy's.
    #[arg(long, allow_negative_numbers = true)]
    pub reuse_tile: Option<usize>,
    /// Relative error a tile's tested midpoints may have against the interpolation (default:
    /// the accuracy's).
    #[arg(long, allow_negative_numbers = true)]
    pub reuse_tolerance: Option<f64>,
    /// Vector-quantize the basis into K codewords (LBG) and store the codebook.
    #[arg(long, allow_negative_numbers = true)]
    pub codebook: Option<usize>,
    #[command(flatten)]
    pub vq: CodebookArgs,
    #[command(flatten)]
    pub bounce: ImageBounceArgs,
    /// Output basis file (.skyb).
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub progress: ProgressArgs,
}

/// A stored basis to relight (`render`, `timelapse`) and how much of it to use.
#[derive(Args, Debug)]
pub struct StoredBasisArgs {
    /// Basis file from `skycli precompute`.
    pub basis: PathBuf,
    /// Scene file (default: the one recorded in the basis; it must be the same scene).
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Degree n to relight with (at most the basis's N; default N).
    #[arg(long, allow_negative_numbers = true)]
    pub degree: Option<usize>,
    /// Diffuse reflections to add (0: direct light only; default: all the basis file
    /// prepared with `precompute --bounces`, and at most that).
    #[arg(long, allow_negative_numbers = true)]
    pub bounces: Option<usize>,
}

/// A still image to write (`render`, `reference`).
#[derive(Args, Debug)]
pub struct StillArgs {
    /// PNG exposure EV100 (default: automatic, mean surface luminance at 18% grey).
    #[arg(long, allow_negative_numbers = true)]
    pub exposure: Option<f64>,
    /// Output image: .exr (linear RGBA, cd/m^2) or .png (tone mapped sRGB).
    #[arg(short, long)]
    pub output: PathBuf,
}

/// Progress reporting of the long commands.
#[derive(Args, Debug, Clone, Copy)]
pub struct ProgressArgs {
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// How a codebook is made and stored.
#[derive(Args, Debug, Clone)]
pub struct CodebookArgs {
    /// Exponent p of the quantization metric's weights (l m)^-p (0: the seed's Euclidean).
    #[arg(long, default_value_t = skycore::vq::SCALE_POWER, allow_negative_numbers = true)]
    pub metric_power: f32,
    /// Codewords of a residual stage after the first (two-stage VQ: each vector the sum of
    /// two codewords, 2 bytes a pixel more); 0: none. Default: 2,048, at most --codebook's K.
    #[arg(long, allow_negative_numbers = true)]
    pub residual: Option<usize>,
    /// Keep the raw basis (and the G-buffer) in the file too.
    #[arg(long)]
    pub keep_raw: bool,
    /// Plain VQ of the vectors instead of gain-shape VQ (a per-pixel f16 gain times a
    /// quantized shape; 2 bytes a pixel more).
    #[arg(long)]
    pub no_gain: bool,
}

#[derive(Args, Debug)]
pub struct QuantizeArgs {
    /// Basis file with raw vectors.
    pub basis: PathBuf,
    /// Codebook size K.
    #[arg(long, conflicts_with = "pca", allow_negative_numbers = true)]
    pub codebook: Option<usize>,
    /// Instead of VQ: project the raw basis on P principal components (kept raw, for
    /// comparing errors at equal memory).
    #[arg(long, allow_negative_numbers = true)]
    pub pca: Option<usize>,
    #[command(flatten)]
    pub vq: CodebookArgs,
    /// Output basis file.
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub progress: ProgressArgs,
}

#[derive(Args, Debug)]
pub struct RenderArgs {
    #[command(flatten)]
    pub stored: StoredBasisArgs,
    #[command(flatten)]
    pub light: LightArgs,
    /// Relight from the raw vectors even when the file holds a codebook too.
    #[arg(long)]
    pub unquantized: bool,
    /// Grouping lattice of glossy (view-dependent) weight entries, as a multiple of the default
    /// step (half the lobe width, 0.5 to 5 degrees): larger is faster and less exact
    /// (0.1..10, docs/pipeline.md measures the trade).
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub group_scale: f64,
    /// How glossy weight entries are integrated: `auto` (node tables for broad lobes, the
    /// direct grid rule for narrow ones) or `direct` (the grid rule everywhere; slower, the
    /// reference the node tables are measured against).
    #[arg(long, default_value = "auto", value_parser = parse_lobe_rule)]
    pub lobe_rule: LobeRule,
    /// Narrow lobes (Beckmann slope below 0.2: the aluminium preset): `sampled` per surface with
    /// their own visibility rays, traced on the first relight (skycore::pipeline::lobes), or
    /// `table` (the weight table's Fourier series alone, for comparison: far less accurate).
    #[arg(long, default_value = "sampled", value_parser = parse_lobe_mode)]
    pub lobes: LobeMode,
    /// Print the time of each stage.
    #[arg(long)]
    pub timings: bool,
    /// Write a false-colour luminance PNG instead: `auto` (whole decades around the image)
    /// or MIN:MAX in cd/m^2, log scale, with a legend bar below the picture.
    #[arg(long, conflicts_with = "exposure", value_parser = false_color)]
    pub false_color: Option<FalseColorArg>,
    #[command(flatten)]
    pub still: StillArgs,
}

#[derive(Args, Debug)]
pub struct TimelapseArgs {
    #[command(flatten)]
    pub stored: StoredBasisArgs,
    /// Sky, materials and the place (--lat, --lon, --date, --utc-offset; not --time).
    #[command(flatten)]
    pub light: LightArgs,
    /// First frame, local clock time HH:MM (with --epw: every daylight hour of --date instead).
    #[arg(long, required_unless_present = "epw", conflicts_with = "epw")]
    pub from: Option<String>,
    /// Last frame (at most), local clock time HH:MM.
    #[arg(long, required_unless_present = "epw", conflicts_with = "epw")]
    pub to: Option<String>,
    /// Minutes between frames.
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true)]
    pub step: f64,
    /// EV100 of every frame (default: the automatic exposure of the brightest frame, so
    /// that the sequence darkens towards dusk as the eye would see it).
    #[arg(long, allow_negative_numbers = true)]
    pub exposure: Option<f64>,
    /// Frames per second of the animated PNG.
    #[arg(long, default_value_t = 6.0, allow_negative_numbers = true)]
    pub fps: f64,
    /// Output folder: frame_0000.png ..., strip.png (the frames in a row) and timelapse.png
    /// (animated).
    #[arg(short, long)]
    pub output: PathBuf,
}

#[derive(Args, Debug)]
pub struct ReferenceArgs {
    /// Scene file (.gltf or .glb).
    pub scene: PathBuf,
    #[command(flatten)]
    pub view: ViewArgs,
    #[command(flatten)]
    pub light: LightArgs,
    /// Polar samples K of the hemisphere grid (2 K^2 rays per pixel); by default 64, raised
    /// (up to 128) until the materials' narrowest lobe is integrated on the grid.
    #[arg(long, allow_negative_numbers = true)]
    pub samples: Option<usize>,
    /// Samples per dimension of narrow glossy lobes.
    #[arg(long, default_value_t = 64, allow_negative_numbers = true)]
    pub lobe_samples: usize,
    /// Sub-cells per dimension of grid cells on a visibility or horizon edge.
    #[arg(long, default_value_t = 8, allow_negative_numbers = true)]
    pub refine: usize,
    /// Diffuse reflections of sky and sun light, path traced per pixel (0: direct only).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    pub bounces: usize,
    /// With --bounces: paths per surface pixel (deterministic seeds; the noise is printed).
    #[arg(long, default_value_t = 256, allow_negative_numbers = true)]
    pub paths: usize,
    #[command(flatten)]
    pub still: StillArgs,
    #[command(flatten)]
    pub progress: ProgressArgs,
}

#[derive(Args, Debug)]
pub struct CompareArgs {
    /// Image under test (EXR).
    pub a: PathBuf,
    /// Reference image (EXR).
    pub b: PathBuf,
    /// Write a heat map of the relative error (PNG).
    #[arg(long)]
    pub heatmap: Option<PathBuf>,
    /// Relative error (percent) shown as full scale in the heat map.
    #[arg(long, default_value_t = 5.0, allow_negative_numbers = true)]
    pub heatmap_scale: f64,
    /// Lit pixels are those of B at least this fraction of B's mean surface luminance.
    #[arg(long, default_value_t = 0.01, allow_negative_numbers = true)]
    pub floor: f64,
    /// Also print both images' luminance at these pixels: X,Y (repeatable).
    #[arg(long = "at")]
    pub at: Vec<String>,
    /// Box filter B by K x K first: B is a supersampled render of A's view at K times its
    /// size (the judge of anti-aliasing).
    #[arg(long = "box", default_value_t = 1, allow_negative_numbers = true)]
    pub box_filter: usize,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum SensorMethod {
    Basis,
    Reference,
}

#[derive(Args, Debug)]
pub struct SensorsArgs {
    /// Scene file (.gltf or .glb).
    pub scene: PathBuf,
    /// CSV with header x,y,z,nx,ny,nz (scene frame).
    #[arg(long)]
    pub points: PathBuf,
    #[command(flatten)]
    pub light: LightArgs,
    /// Azimuth of true north, degrees clockwise from the model's -Z axis.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub north_deg: f64,
    #[arg(long, default_value_t = 16, allow_negative_numbers = true)]
    pub degree: usize,
    #[command(flatten)]
    pub visibility: VisibilityArgs,
    #[arg(long, value_enum, default_value_t = SensorMethod::Basis)]
    pub method: SensorMethod,
    /// Polar samples K of the reference's hemisphere grid.
    #[arg(long, default_value_t = 128, allow_negative_numbers = true)]
    pub samples: usize,
    /// Sub-cells per dimension of reference cells on an edge.
    #[arg(long, default_value_t = 8, allow_negative_numbers = true)]
    pub refine: usize,
    #[command(flatten)]
    pub bounce: BounceArgs,
    /// Output CSV.
    #[arg(short, long)]
    pub output: PathBuf,
}

#[derive(Args, Debug)]
pub struct AnnualArgs {
    /// Scene file (.gltf or .glb).
    pub scene: PathBuf,
    /// Weather file (EnergyPlus EPW): site, time zone, hourly irradiance and dew point.
    #[arg(long)]
    pub epw: PathBuf,
    /// Sensors: a CSV with header x,y,z,nx,ny,nz (the model's frame).
    #[arg(long, required_unless_present = "grid", conflicts_with = "grid")]
    pub points: Option<PathBuf>,
    /// Or a sensor grid on the horizontal surfaces of a material (`all`: every horizontal
    /// surface): --spacing apart, --height above the surface, facing up.
    #[arg(long)]
    pub grid: Option<String>,
    /// Grid spacing, metres.
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
    pub spacing: f64,
    /// Grid height above the surface (the work plane), metres.
    #[arg(long, default_value_t = 0.75, allow_negative_numbers = true)]
    pub height: f64,
    /// Limit the grid to the plan rectangle X0,Z0,X1,Z1 (the model's frame, metres; with
    /// --north-deg, the turned scene's).
    #[arg(long, allow_hyphen_values = true, requires = "grid", value_parser = region)]
    pub region: Option<[f64; 4]>,
    /// Write the grid's sensors as a points CSV (x,y,z,nx,ny,nz, the model's frame).
    #[arg(long, requires = "grid")]
    pub write_points: Option<PathBuf>,
    /// Plan-view false-colour maps of the grid's metrics into this folder (PNG and SVG with a
    /// legend and the grid's outline): da300, cda300, udi_autonomous, udi_exceeded,
    /// hours_ge_1000 and daylight_factor.
    #[arg(long, requires = "grid")]
    pub maps: Option<PathBuf>,
    /// Hourly illuminance, long form: month,day,hour,sensor,illuminance_lux,sky_lux,sun_lux
    /// (daylight hours only; `hour` the EPW's hour-ending stamp, `sensor` the 0-based row).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Per-sensor metrics: sensor,da300,cda300,udi_fell_short,udi_autonomous,udi_exceeded,
    /// hours_ge_1000 (fractions of occupied hours; hours of direct sun >= 1000 lx).
    #[arg(long)]
    pub metrics: Option<PathBuf>,
    /// The grid's summary as JSON: sDA300/50%, ASE1000,250h, means, and per sensor the
    /// daylight factor (CIE overcast) and the direct sun hours.
    #[arg(long)]
    pub summary: Option<PathBuf>,
    /// Occupied hours of every day, local standard time, START-END.
    #[arg(long, default_value = "8-18")]
    pub occupied: String,
    /// Azimuth of true north, degrees clockwise from the model's -Z axis.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub north_deg: f64,
    #[arg(long, default_value_t = 16, allow_negative_numbers = true)]
    pub degree: usize,
    #[command(flatten)]
    pub visibility: VisibilityArgs,
    /// `basis` (one precompute, every hour a dot product) or `reference` (each sensor's sky
    /// traced by brute force on a hemisphere grid, every hour summed over it: the judge).
    #[arg(long, value_enum, default_value_t = SensorMethod::Basis)]
    pub method: SensorMethod,
    /// Keep every K-th hour of the year only (a quick reference run; K prime to 24, e.g. 7 or
    /// 25, walks through the hours of the day). Metrics count the kept hours.
    #[arg(long, default_value_t = 1, allow_negative_numbers = true)]
    pub hour_step: usize,
    /// Reference: polar cells K of the hemisphere grid (2 K^2 rays a sensor).
    #[arg(long, default_value_t = 128, allow_negative_numbers = true)]
    pub samples: usize,
    /// Reference: sub-cells per dimension of cells on a visibility edge.
    #[arg(long, default_value_t = 8, allow_negative_numbers = true)]
    pub refine: usize,
    /// Format of the hourly output: `csv` (long form) or `bin` (the compact binary of
    /// docs/climate.md: a 16-byte header, then per daylight hour its stamp and the sky and sun
    /// illuminance of every sensor as little-endian f32).
    #[arg(long, value_enum, default_value_t = HourlyFormat::Csv)]
    pub format: HourlyFormat,
    /// Print where the time went.
    #[arg(long)]
    pub timings: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum HourlyFormat {
    Csv,
    Bin,
}

/// Interreflection (skycore::bounce).
#[derive(Args, Debug, Clone)]
pub struct BounceArgs {
    /// Diffuse reflections off scene surfaces before the light reaches a sensor (0: direct
    /// sky and sun only; Radiance's -ab K+1).
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    pub bounces: usize,
    /// Patch spacing of the bounces near the sensors, metres (it doubles with each doubling of
    /// the distance beyond).
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
    pub bounce_spacing: f64,
    /// Rays per patch.
    #[arg(long, default_value_t = 256, allow_negative_numbers = true)]
    pub bounce_rays: usize,
    /// Rays per sensor (each hit then gets its own sun ray per sky, and sky rays and rays on to
    /// the patches out of fixed budgets a sensor: 8 and 4 a hit at the default).
    #[arg(long, default_value_t = 65_536, allow_negative_numbers = true)]
    pub gather_rays: usize,
    /// With --method reference: paths per sensor of the path-traced bounces.
    #[arg(long, default_value_t = 100_000, allow_negative_numbers = true)]
    pub paths: usize,
}

/// Interreflection prepared by a precompute (skycore::pipeline::indirect).
#[derive(Args, Debug, Clone)]
pub struct ImageBounceArgs {
    /// Prepare up to this many diffuse reflections off scene surfaces (0: none; Radiance's
    /// -ab K+1); `render --bounces` applies at most that.
    #[arg(long, default_value_t = 0, allow_negative_numbers = true)]
    pub bounces: usize,
    /// Patch spacing of the bounces around the view's surfaces, metres.
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true)]
    pub bounce_spacing: f64,
    /// Rays per patch.
    #[arg(long, default_value_t = 256, allow_negative_numbers = true)]
    pub bounce_rays: usize,
    /// Pixels between gather points (pixels whose grid corners lie on other surfaces gather
    /// for themselves).
    #[arg(long, default_value_t = 4, allow_negative_numbers = true)]
    pub bounce_stride: usize,
    /// Cosine rays per gather point.
    #[arg(long, default_value_t = 512, allow_negative_numbers = true)]
    pub gather_rays: usize,
}

#[derive(Args, Debug)]
pub struct MakeDemoArgs {
    /// Output .glb.
    #[arg(short, long, default_value = "assets/demo.glb")]
    pub output: PathBuf,
}

#[derive(Args, Debug)]
pub struct PointArgs {
    /// Surface normal, scene frame (+Y up, +X east, -Z north): X,Y,Z.
    #[arg(long, default_value = "0,1,0", allow_hyphen_values = true, value_parser = xyz)]
    pub normal: DVec3,
    /// Direction from the point towards the eye, scene frame: X,Y,Z (default: the normal).
    #[arg(long, allow_hyphen_values = true, value_parser = xyz)]
    pub view: Option<DVec3>,
    /// Sky: cie:1 .. cie:15, overcast, uniform or physical (spectral clear sky).
    #[arg(long, default_value = "cie:12", value_parser = sky_model)]
    pub sky: SkyModel,
    /// Sun altitude above the horizon, degrees.
    #[arg(long, default_value_t = 45.0, allow_negative_numbers = true)]
    pub sun_altitude: f64,
    /// Sun azimuth, degrees clockwise from north.
    #[arg(long, default_value_t = 180.0, allow_negative_numbers = true)]
    pub sun_azimuth: f64,
    /// Zenith luminance in cd/m^2 (default: see skycore::sky::default_zenith_luminance).
    #[arg(long, allow_negative_numbers = true)]
    pub zenith_luminance: Option<f64>,
    /// Reflectance: lambert:ALBEDO, gltf:BASE,METALLIC,ROUGHNESS or aluminium:SLOPE.
    #[arg(long, default_value = "lambert:0.6")]
    pub brdf: String,
    /// Wavelength in nm (used by aluminium's complex index).
    #[arg(long, default_value_t = 675.0, allow_negative_numbers = true)]
    pub wavelength: f64,
    /// Degrees N to evaluate, comma separated.
    #[arg(long, value_delimiter = ',', default_values_t = [4, 10, 16, 32], value_parser = degree)]
    pub degree: Vec<usize>,
    /// Weight grid M (default: the documented rule from N and the lobe width).
    #[arg(long, allow_negative_numbers = true)]
    pub grid: Option<usize>,
    /// Number of band sources.
    #[arg(long, default_value_t = 32, allow_negative_numbers = true)]
    pub bands: usize,
    /// An occluding wall: the horizon is blocked below this elevation (degrees) over the
    /// azimuths facing the normal, as a street canyon would (0: open sky).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub canyon_deg: f64,
}

/// `K` finite comma-separated numbers, or `None`.
fn finite_numbers<const K: usize>(s: &str) -> Option<[f64; K]> {
    let v: Vec<f64> = s
        .split(',')
        .map(|p| p.trim().parse::<f64>().ok().filter(|x| x.is_finite()))
        .collect::<Option<_>>()?;
    v.try_into().ok()
}

/// A vector flag's value: three finite numbers `X,Y,Z`. Checked as the flag is read, so that a
/// missing value (`--eye --target`, where `--eye` would take `--target`) is named at once.
fn xyz(s: &str) -> Result<DVec3, String> {
    finite_numbers::<3>(s)
        .map(DVec3::from_array)
        .ok_or_else(|| format!("expected three finite numbers X,Y,Z, got '{s}'"))
}

/// `--region`: four finite numbers `X0,Z0,X1,Z1` (their order is checked with the scene).
fn region(s: &str) -> Result<[f64; 4], String> {
    finite_numbers::<4>(s)
        .ok_or_else(|| format!("expected four finite numbers X0,Z0,X1,Z1, got '{s}'"))
}

/// `--sky` as written, checked as it is read: `perez` (whose irradiances other flags give) or
/// a model or HDR sky ([`SkySpec::parse`]; an HDR image is read only when the sky is built).
#[derive(Clone, Debug, PartialEq)]
pub struct SkyArg {
    /// The text given, for messages.
    pub text: String,
    /// `None` for `perez`.
    pub spec: Option<SkySpec>,
}

fn sky_arg(s: &str) -> Result<SkyArg, String> {
    let spec = if s.trim().eq_ignore_ascii_case("perez") {
        None
    } else {
        Some(SkySpec::parse(s).map_err(|e| e.to_string())?)
    };
    Ok(SkyArg {
        text: s.trim().to_string(),
        spec,
    })
}

/// `skycli point --sky`: a sky model.
fn sky_model(s: &str) -> Result<SkyModel, String> {
    SkyModel::parse(s).map_err(|e| e.to_string())
}

/// `--spectral-samples`: `seed` or a count.
fn sampling_mode(s: &str) -> Result<SamplingMode, String> {
    SamplingMode::parse(s).map_err(|e| e.to_string())
}

/// `--false-color`: `auto` or `MIN:MAX` in cd/m^2.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FalseColorArg {
    /// Whole decades around the image's luminances.
    Auto,
    Range(FalseColor),
}

fn false_color(s: &str) -> Result<FalseColorArg, String> {
    match s.trim() {
        "auto" => Ok(FalseColorArg::Auto),
        t => FalseColor::parse(t)
            .map(FalseColorArg::Range)
            .map_err(|e| e.to_string()),
    }
}

/// `--material NAME=PRESET`: the preset is checked as the flag is read, the name against the
/// scene once it is loaded.
#[derive(Clone, Debug, PartialEq)]
pub struct MaterialOverride {
    /// The flag's text, for messages.
    pub text: String,
    pub name: String,
    pub shading: Shading,
}

fn material_override(s: &str) -> Result<MaterialOverride, String> {
    let (name, preset) = s
        .split_once('=')
        .ok_or_else(|| format!("expected NAME=PRESET, got '{s}'"))?;
    let shading = Shading::parse_preset(preset.trim()).map_err(|e| e.to_string())?;
    Ok(MaterialOverride {
        text: s.to_string(),
        name: name.trim().to_string(),
        shading,
    })
}

/// `skycli point --degree`: one degree of a comma-separated list.
fn degree(s: &str) -> Result<usize, String> {
    s.trim()
        .parse::<usize>()
        .ok()
        .filter(|n| (1..=skycore::MAX_DEGREE).contains(n))
        .ok_or_else(|| {
            format!(
                "each degree must be an integer in 1..={}, got '{s}'",
                skycore::MAX_DEGREE
            )
        })
}

/// `--lobes`: `sampled` or `table`.
fn parse_lobe_mode(s: &str) -> std::result::Result<LobeMode, String> {
    match s {
        "sampled" => Ok(LobeMode::Sampled),
        "table" => Ok(LobeMode::Table),
        _ => Err(format!("'{s}' is not a lobe mode: use sampled or table")),
    }
}

/// `--lobe-rule`: `auto` or `direct`.
fn parse_lobe_rule(s: &str) -> std::result::Result<LobeRule, String> {
    match s {
        "auto" => Ok(LobeRule::Auto),
        "direct" => Ok(LobeRule::Direct),
        _ => Err(format!("'{s}' is not a lobe rule: use auto or direct")),
    }
}

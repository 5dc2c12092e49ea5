//! `oresight simulate`: writes synthetic recordings with truth.

use anyhow::{bail, Result};
use clap::{Args, Subcommand, ValueEnum};
use indicatif::ProgressBar;
use oresight::record::RecordingWriter;
use oresight::recording::{BoardMeta, FrameEntry, RgbPixelFormat, TruthBoardPose, TruthFrame};
use oresight::sim::board::{Board, BoardKind};
use oresight::sim::render::{Dust, Imaging, Look, SensorNoise};
use oresight::sim::{self, Rig, SceneParams};
use std::path::PathBuf;

#[derive(Subcommand, Debug)]
pub enum SimulateCommand {
    /// A winze scene: floor, ore and piles, seen by both cameras.
    Scene(SceneArgs),
    /// A calibration recording: a circle-grid board at random poses, seen by both cameras.
    Calibration(CalibrationArgs),
    /// A GigE Vision camera on a network address, streaming a recording (Aravis' fake camera).
    Camera(super::fake_camera::FakeCameraArgs),
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum DustArg {
    None,
    Light,
    Heavy,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum TofLensArg {
    /// Drawn per rig: k1 within +-0.08, k2 +-0.04, p1 and p2 +-0.0015,
    /// k3 +-0.01, centre within 4 px of the sensor's, focal within 1%.
    Distorted,
    /// Undistorted and centred, as builds before commit 08a68a3 rendered it.
    Pinhole,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum RgbK3Arg {
    /// Drawn per rig within +-0.02.
    Drawn,
    /// Zero, as builds before commit 08a68a3 drew it (sim-frames/ was made so).
    Zero,
}

/// The lens flags both recordings share.
#[derive(Args, Debug, Clone, Copy)]
pub struct LensArgs {
    /// The ToF camera's lens.
    #[arg(long, value_enum, default_value_t = TofLensArg::Distorted)]
    pub tof_lens: TofLensArg,
    /// The RGB lens's sixth-order radial term.
    #[arg(long, value_enum, default_value_t = RgbK3Arg::Drawn)]
    pub rgb_k3: RgbK3Arg,
}

impl LensArgs {
    /// What the description of a recording adds for non-default lenses.
    fn describe(&self) -> String {
        let mut s = String::new();
        if self.tof_lens == TofLensArg::Pinhole {
            s += " --tof-lens pinhole";
        }
        if self.rgb_k3 == RgbK3Arg::Zero {
            s += " --rgb-k3 zero";
        }
        s
    }
}

/// A range of values on the command line: `LO..HI`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Span(pub f64, pub f64);

impl std::str::FromStr for Span {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Span, String> {
        let (lo, hi) = s
            .split_once("..")
            .ok_or_else(|| format!("'{s}' is not a range: write LO..HI, e.g. 0.2..2.5"))?;
        let num = |t: &str| {
            t.trim()
                .parse::<f64>()
                .map_err(|_| format!("'{t}' in '{s}' is not a number"))
        };
        let (lo, hi) = (num(lo)?, num(hi)?);
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo < hi) {
            return Err(format!("'{s}' must be a positive range with LO < HI"));
        }
        Ok(Span(lo, hi))
    }
}

impl std::fmt::Display for Span {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}..{}", self.0, self.1)
    }
}

/// What the scene's piles and rocks are drawn from (`docs/cli.md` gives
/// the ranges of `--wide`).
#[derive(Args, Debug, Clone, Copy)]
pub struct ShapeArgs {
    /// Pile diameters, metres [default: 1.0..1.6, or 0.2..2.5 with --wide].
    #[arg(long)]
    pub pile_diameter_m: Option<Span>,
    /// Pile flank slopes, degrees: conical heaps whose height follows from
    /// their width [default: paraboloid mounds 0.18-0.35 m high, or 5..40
    /// with --wide].
    #[arg(long)]
    pub pile_slope_deg: Option<Span>,
    /// Spacing of a pile's pieces, metres [default: 0.04..0.07, or
    /// 0.01..0.15 with --wide].
    #[arg(long)]
    pub piece_m: Option<Span>,
    /// Rock diameters, metres [default: 0.3..1.2, or 0.15..1.5 with --wide].
    #[arg(long)]
    pub rock_diameter_m: Option<Span>,
    /// Rock albedo as a multiple of the floor's, 1 being the floor's own
    /// colour [default: half 0.5..0.75, half 1.3..1.6].
    #[arg(long)]
    pub rock_shade: Option<Span>,
    /// Draw every shape from the wide ranges above instead of the narrow
    /// ones the first recordings used.
    #[arg(long)]
    pub wide: bool,
    /// Colour each rock and pile as a mineral: pale limestone, dark
    /// basalt, oxidised ore, sulphide-bearing ore or the floor's own rock,
    /// one in five each (instead of --rock-shade's shades of the floor).
    #[arg(long)]
    pub minerals: bool,
    /// Share of the rocks drawn as rounded boulders (the top of an
    /// ellipsoid) instead of faceted blocks, 0-1 [default: 0].
    #[arg(long, default_value_t = 0.0)]
    pub boulders: f64,
    /// Share of the rocks with a smaller rock (0.35-0.6 of their size)
    /// lying on top of them, 0-1 [default: 0].
    #[arg(long, default_value_t = 0.0)]
    pub stacked: f64,
}

impl ShapeArgs {
    fn shapes(&self) -> sim::Shapes {
        let narrow = sim::Shapes::default();
        let pick = |given: Option<Span>, wide: (f64, f64), default: (f64, f64)| match given {
            Some(Span(a, b)) => (a, b),
            None if self.wide => wide,
            None => default,
        };
        sim::Shapes {
            pile_diameter_m: pick(self.pile_diameter_m, (0.2, 2.5), narrow.pile_diameter_m),
            pile_slope_deg: match (self.pile_slope_deg, self.wide) {
                (Some(Span(a, b)), _) => Some((a, b)),
                (None, true) => Some((5.0, 40.0)),
                (None, false) => None,
            },
            piece_m: pick(self.piece_m, (0.01, 0.15), narrow.piece_m),
            rock_diameter_m: pick(self.rock_diameter_m, (0.15, 1.5), narrow.rock_diameter_m),
            rock_shade: self.rock_shade.map(|Span(a, b)| (a, b)),
            minerals: self.minerals,
            boulders: self.boulders,
            stacked: self.stacked,
        }
    }

    /// What the description of a recording adds for non-default shapes.
    fn describe(&self) -> String {
        let mut s = String::new();
        if self.wide {
            s += " --wide";
        }
        if self.minerals {
            s += " --minerals";
        }
        if self.boulders != 0.0 {
            s += &format!(" --boulders {}", self.boulders);
        }
        if self.stacked != 0.0 {
            s += &format!(" --stacked {}", self.stacked);
        }
        for (flag, v) in [
            ("--pile-diameter-m", self.pile_diameter_m),
            ("--pile-slope-deg", self.pile_slope_deg),
            ("--piece-m", self.piece_m),
            ("--rock-diameter-m", self.rock_diameter_m),
            ("--rock-shade", self.rock_shade),
        ] {
            if let Some(v) = v {
                s += &format!(" {flag} {v}");
            }
        }
        s
    }
}

/// What the floor looks like and what the RGB camera and the recording do
/// to the scene's light (`docs/cli.md`): floor grain and spilt gravel, lamp
/// level and sensor noise, focus, JPEG.
#[derive(Args, Debug, Clone, Copy)]
pub struct ImageArgs {
    /// Lamp light as a share of what fills the sensor's wells; the camera's
    /// gain makes up the rest, so below 1 the image keeps its brightness
    /// and gains shot noise (IMX265 photon model: 10,500 e- full well, 2.2
    /// e- read noise). Without it: the first recordings' low noise.
    #[arg(long)]
    pub lamp_level: Option<f64>,
    /// Contrast of the floor's 4-12 mm grain (grit, fines), a share of its
    /// albedo: 0.3 is a gravelly floor [default: 0, no grain].
    #[arg(long, default_value_t = 0.0)]
    pub floor_grain: f64,
    /// Gravel spilt on the floor: loose pebbles 1-6 cm across, half as
    /// high, per square metre; they are floor in the truth [default: 0].
    #[arg(long, default_value_t = 0.0)]
    pub gravel_spill: f64,
    /// Soft focus: Gaussian blur sigma, RGB pixels [default: 0, sharp].
    #[arg(long, default_value_t = 0.0)]
    pub focus_blur_px: f64,
    /// Store the RGB frames as a JPEG of this quality (1-100) decodes.
    #[arg(long, value_parser = clap::value_parser!(u8).range(1..=100))]
    pub jpeg_quality: Option<u8>,
    /// Lamps lighting the floor, 1-4: the rig's own lamp and others on the
    /// walls 1.5-4 m from the cameras and 0.2-2 m below them, sharing the
    /// light [default: 1].
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u8).range(1..=4))]
    pub lamps: u8,
    /// Wet sheen, 0-1: the specular share of rock and pile surfaces (the
    /// floor a third of it), which darkens them as water does; 0.5 is
    /// freshly sprayed rock [default: 0, dry].
    #[arg(long, default_value_t = 0.0)]
    pub wet: f64,
}

impl ImageArgs {
    fn check(&self) -> Result<()> {
        if let Some(l) = self.lamp_level {
            if !(l > 0.0 && l <= 4.0) {
                bail!(
                    "--lamp-level {l}: give a share of the full-well light above 0 and at most 4"
                );
            }
        }
        if !(0.0..=0.8).contains(&self.floor_grain) {
            bail!(
                "--floor-grain {}: give a contrast from 0 to 0.8",
                self.floor_grain
            );
        }
        if !(0.0..=400.0).contains(&self.gravel_spill) {
            bail!(
                "--gravel-spill {}: give pebbles per square metre from 0 to 400",
                self.gravel_spill
            );
        }
        if !(0.0..=1.0).contains(&self.wet) {
            bail!("--wet {}: give a specular share from 0 to 1", self.wet);
        }
        if !(0.0..=10.0).contains(&self.focus_blur_px) {
            bail!(
                "--focus-blur-px {}: give a sigma from 0 to 10 pixels",
                self.focus_blur_px
            );
        }
        Ok(())
    }

    fn imaging(&self) -> Imaging {
        Imaging {
            focus_blur_px: self.focus_blur_px,
            noise: match self.lamp_level {
                Some(lamp_level) => SensorNoise::Photons { lamp_level },
                None => SensorNoise::Legacy,
            },
            jpeg_quality: self.jpeg_quality,
        }
    }

    /// What the description of a recording adds for non-default imaging.
    fn describe(&self) -> String {
        let mut s = String::new();
        if let Some(l) = self.lamp_level {
            s += &format!(" --lamp-level {l}");
        }
        if self.floor_grain != 0.0 {
            s += &format!(" --floor-grain {}", self.floor_grain);
        }
        if self.gravel_spill != 0.0 {
            s += &format!(" --gravel-spill {}", self.gravel_spill);
        }
        if self.focus_blur_px != 0.0 {
            s += &format!(" --focus-blur-px {}", self.focus_blur_px);
        }
        if let Some(q) = self.jpeg_quality {
            s += &format!(" --jpeg-quality {q}");
        }
        if self.lamps != 1 {
            s += &format!(" --lamps {}", self.lamps);
        }
        if self.wet != 0.0 {
            s += &format!(" --wet {}", self.wet);
        }
        s
    }
}

/// The camera rig the flags ask for.
fn rig_of(rig_seed: u64, height_m: f64, lens: LensArgs) -> Rig {
    let mut rig = Rig::from_seed(rig_seed, height_m);
    if lens.tof_lens == TofLensArg::Pinhole {
        rig = rig.with_pinhole_tof();
    }
    if lens.rgb_k3 == RgbK3Arg::Zero {
        rig = rig.without_rgb_k3();
    }
    rig
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum BoardArg {
    /// Symmetric 7x5, 60 mm spacing, 30 mm circles.
    Circles,
    /// Asymmetric 4x11, 40 mm spacing (OpenCV's convention), 30 mm circles.
    Acircles,
}

#[derive(Args, Debug)]
pub struct CalibrationArgs {
    /// Output recording directory (created).
    #[arg(long)]
    pub out: PathBuf,
    /// Board poses to record.
    #[arg(long, default_value_t = 15)]
    pub views: u64,
    /// Seed of the poses, the floor and the noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Seed of the camera rig: use the scene recordings' rig seed.
    #[arg(long, default_value_t = 1)]
    pub rig_seed: u64,
    #[arg(long, value_enum, default_value_t = BoardArg::Circles)]
    pub board: BoardArg,
    /// Camera height above the floor, metres.
    #[arg(long, default_value_t = 5.0)]
    pub height_m: f64,
    /// How the RGB frames are stored.
    #[arg(long, value_enum, default_value_t = PixelFormat::Rgb8)]
    pub pixel_format: PixelFormat,
    #[command(flatten)]
    pub lens: LensArgs,
    /// Site-quality views: boards 2.5-5 m away (else 1.5-5 m), a dim lamp
    /// (a quarter of the light) and a soft focus (Gaussian blur, sigma 1.2 px).
    #[arg(long)]
    pub site: bool,
    /// Record the true ToF lens as the camera's factory calibration
    /// (`calib_focal_length_px`, `calib_optical_center_px`, `calib_lens_distortion`).
    #[arg(long)]
    pub factory_lens: bool,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Light {
    Harsh,
    Even,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum PixelFormat {
    #[value(name = "RGB8")]
    Rgb8,
    #[value(name = "BayerRG8")]
    BayerRg8,
}

#[derive(Args, Debug)]
pub struct SceneArgs {
    /// Output recording directory (created).
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, default_value_t = 3)]
    pub frames: u64,
    /// Seed of the scenes and the noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Seed of the camera rig: recordings with the same rig seed share one calibration.
    #[arg(long, default_value_t = 1)]
    pub rig_seed: u64,
    /// Ore rocks per frame.
    #[arg(long, default_value_t = 5)]
    pub ore: usize,
    /// Piles of small pieces per frame.
    #[arg(long, default_value_t = 1)]
    pub piles: usize,
    /// Camera height above the floor, metres.
    #[arg(long, default_value_t = 5.0)]
    pub height_m: f64,
    #[arg(long, value_enum, default_value_t = Light::Harsh)]
    pub light: Light,
    /// Airborne dust: haze and specks in RGB, spurious near returns and dropouts in the ToF.
    #[arg(long, value_enum, default_value_t = DustArg::None)]
    pub dust: DustArg,
    /// Show the dark opening of the winze with its grizzly bars.
    #[arg(long)]
    pub winze: bool,
    /// How the RGB frames are stored.
    #[arg(long, value_enum, default_value_t = PixelFormat::Rgb8)]
    pub pixel_format: PixelFormat,
    /// Frame period, milliseconds.
    #[arg(long, default_value_t = 100)]
    pub period_ms: u64,
    #[command(flatten)]
    pub lens: LensArgs,
    #[command(flatten)]
    pub shapes: ShapeArgs,
    #[command(flatten)]
    pub image: ImageArgs,
}

pub fn simulate(cmd: SimulateCommand) -> Result<()> {
    match cmd {
        SimulateCommand::Scene(a) => scene(&a),
        SimulateCommand::Calibration(a) => calibration(&a),
        SimulateCommand::Camera(a) => super::fake_camera::serve(&a),
    }
}

fn check_height(h: f64) -> Result<()> {
    if !(3.0..=8.0).contains(&h) {
        bail!("--height-m {h} is outside the supported 3 to 8 m");
    }
    Ok(())
}

fn pixel_format(p: PixelFormat) -> RgbPixelFormat {
    match p {
        PixelFormat::Rgb8 => RgbPixelFormat::RGB8,
        PixelFormat::BayerRg8 => RgbPixelFormat::BayerRG8,
    }
}

fn progress(len: u64, what: &str) -> ProgressBar {
    super::progress::bar(Some(len), "rendering", what)
}

const T0_NS: u64 = 1_765_540_000_000_000_000;

fn entry(i: u64, period_ms: u64) -> FrameEntry {
    let rgb_ts_ns = T0_NS + i * period_ms * 1_000_000;
    FrameEntry {
        index: i,
        rgb_ts_ns,
        tof_ts_ns: rgb_ts_ns + 4_000_000,
    }
}

fn scene(a: &SceneArgs) -> Result<()> {
    check_height(a.height_m)?;
    a.image.check()?;
    for (flag, share) in [
        ("--boulders", a.shapes.boulders),
        ("--stacked", a.shapes.stacked),
    ] {
        if !(0.0..=1.0).contains(&share) {
            bail!("{flag} {share}: give a share of the rocks from 0 to 1");
        }
    }
    if a.frames == 0 {
        bail!("--frames must be at least 1");
    }
    let rig = rig_of(a.rig_seed, a.height_m, a.lens);
    let params = SceneParams {
        ore: a.ore,
        piles: a.piles,
        height_m: a.height_m,
        harsh_light: matches!(a.light, Light::Harsh),
        dust: match a.dust {
            DustArg::None => Dust::None,
            DustArg::Light => Dust::Light,
            DustArg::Heavy => Dust::Heavy,
        },
        winze: a.winze,
        shapes: a.shapes.shapes(),
        floor_grain: a.image.floor_grain,
        gravel_spill_per_m2: a.image.gravel_spill,
        imaging: a.image.imaging(),
        lamps: a.image.lamps as usize,
        wet: a.image.wet,
    };
    let desc = format!(
        "oresight simulate scene --frames {} --seed {} --rig-seed {} --ore {} --piles {} --height-m {} --light {:?} --dust {:?}{}{}{}{}",
        a.frames, a.seed, a.rig_seed, a.ore, a.piles, a.height_m, a.light, a.dust,
        if a.winze { " --winze" } else { "" },
        a.lens.describe(),
        a.shapes.describe(),
        a.image.describe()
    );
    let mut w = RecordingWriter::create(
        &a.out,
        sim::recording_meta(&desc, pixel_format(a.pixel_format), a.rig_seed),
    )?;
    w.write_truth_calibration(&rig.calibration)?;
    let bar = progress(a.frames, "frame pairs");
    for i in 0..a.frames {
        let start = std::time::Instant::now();
        let f = sim::simulate_scene_frame(&rig, &params, a.seed, i);
        w.write_pair(entry(i, a.period_ms), &f.pair.rgb, &f.pair.tof)?;
        w.write_truth(i, &f.pair.truth, &f.truth)?;
        tracing::info!(
            "frame {i}: {} instances, rendered in {:.1} s",
            f.truth.instances.len(),
            start.elapsed().as_secs_f64()
        );
        bar.inc(1);
    }
    bar.finish_and_clear();
    let layout = w.finish()?;
    eprintln!(
        "wrote {} frame pairs to {}",
        a.frames,
        layout.root.display()
    );
    Ok(())
}

fn calibration(a: &CalibrationArgs) -> Result<()> {
    check_height(a.height_m)?;
    if a.views == 0 {
        bail!("--views must be at least 1");
    }
    let rig = rig_of(a.rig_seed, a.height_m, a.lens);
    let board = Board::standard(match a.board {
        BoardArg::Circles => BoardKind::Circles,
        BoardArg::Acircles => BoardKind::Acircles,
    });
    let desc = format!(
        "oresight simulate calibration --views {} --seed {} --rig-seed {} --board {}{}",
        a.views,
        a.seed,
        a.rig_seed,
        board.kind.name(),
        a.lens.describe() + if a.site { " --site" } else { "" }
    );
    let mut meta = sim::recording_meta(&desc, pixel_format(a.pixel_format), a.rig_seed);
    if a.factory_lens {
        let (k, d) = (rig.tof.k, rig.tof.dist);
        meta.tof.calib_focal_length_px = Some([k[(0, 0)], k[(1, 1)]]);
        meta.tof.calib_optical_center_px = Some([k[(0, 2)], k[(1, 2)]]);
        meta.tof.calib_lens_distortion = Some(d.to_array());
    }
    meta.board = Some(BoardMeta {
        kind: board.kind.name().into(),
        cols: board.cols,
        rows: board.rows,
        spacing_mm: board.spacing_m * 1000.0,
        diameter_mm: board.diameter_m * 1000.0,
        dark_on_light: true,
    });
    let mut w = RecordingWriter::create(&a.out, meta)?;
    w.write_truth_calibration(&rig.calibration)?;
    let bar = progress(a.views, "views");
    let (distance, look) = if a.site {
        (
            2.5..5.0,
            Look {
                gain: 0.25,
                imaging: Imaging {
                    focus_blur_px: 1.2,
                    ..Imaging::default()
                },
                ..Look::calibration()
            },
        )
    } else {
        (sim::board::DISTANCE_M, Look::calibration())
    };
    for (i, pose) in sim::board::poses(&board, &rig, a.views as usize, distance, a.seed)
        .into_iter()
        .enumerate()
    {
        let i = i as u64;
        let start = std::time::Instant::now();
        let v = sim::simulate_calibration_view(&rig, &board, pose, look, a.seed, i);
        // One view every two seconds: the technician moves the board between views.
        w.write_pair(entry(i, 2000), &v.pair.rgb, &v.pair.tof)?;
        let r = v.pose.rotation.to_rotation_matrix();
        let t = v.pose.translation.vector * 1000.0;
        let truth = TruthFrame {
            board_pose: Some(TruthBoardPose {
                r: std::array::from_fn(|i| std::array::from_fn(|j| r[(i, j)])),
                t_mm: [t.x, t.y, t.z],
            }),
            ..Default::default()
        };
        w.write_truth_toml(i, &truth)?;
        tracing::info!(
            "view {i}: board {:.2} m away, rendered in {:.1} s",
            v.pose.translation.vector.norm(),
            start.elapsed().as_secs_f64()
        );
        bar.inc(1);
    }
    bar.finish_and_clear();
    let layout = w.finish()?;
    eprintln!(
        "wrote {} calibration views to {}",
        a.views,
        layout.root.display()
    );
    Ok(())
}

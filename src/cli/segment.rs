//! `oresight segment`: the mean-shift stage alone on one image file.

use anyhow::{bail, Context, Result};
use clap::{Args, ValueEnum};
use image::{ImageBuffer, Luma, Rgb, RgbImage};
use oresight::config::Config;
use oresight::segment::edges::EdgeMap;
use oresight::segment::{
    mean_shift, segment_merged, MeanShiftParams, MergeParams, Mode, Segmented,
};
use std::path::{Path, PathBuf};

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ModeArg {
    Fast,
    Exact,
}

#[derive(Clone, Copy, Debug, ValueEnum, PartialEq, Eq)]
pub enum StageArg {
    /// Mean-shift regions alone.
    Meanshift,
    /// After edge-supported merging (the paper's segmentation).
    Merged,
}

#[derive(Args, Debug)]
pub struct SegmentArgs {
    /// An 8-bit PNG or JPEG image (RGB, RGBA or grey), or a recording
    /// directory: then every RGB frame is segmented.
    pub image: PathBuf,
    /// Write the 16-bit label image here (region ids from 1); for a
    /// recording, a directory that receives NNNNNN.png per frame.
    #[arg(long)]
    pub labels_out: Option<PathBuf>,
    /// Write the image with region boundaries drawn on it here; for a
    /// recording, a directory.
    #[arg(long)]
    pub overlay_out: Option<PathBuf>,
    /// Spatial bandwidth, pixels [default: segment.hs of the config, 7].
    #[arg(long, allow_negative_numbers = true)]
    pub hs: Option<f64>,
    /// Range bandwidth, L*u*v* [default: segment.hr, 1.25].
    #[arg(long, allow_negative_numbers = true)]
    pub hr: Option<f64>,
    /// The range bandwidth is at least this many times the image's L*
    /// noise [default: segment.hr_per_noise; 0 = hr alone].
    #[arg(long, allow_negative_numbers = true)]
    pub hr_per_noise: Option<f64>,
    /// Smallest region, pixels [default: segment.min_region, 50].
    #[arg(long)]
    pub min_region: Option<u32>,
    #[arg(long, value_enum)]
    pub mode: Option<ModeArg>,
    /// Merging threshold: two regions merge when the edge support of their
    /// boundary p_r <= t_c [default: edges.t_c, 0.3]. Lower keeps more
    /// outlines, higher merges more facets and pile pieces.
    #[arg(long = "t-c", allow_negative_numbers = true)]
    pub t_c: Option<f64>,
    /// Configuration whose [segment] gives the defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Which stage's regions to write [default: merged].
    #[arg(long, value_enum, default_value_t = StageArg::Merged)]
    pub stage: StageArg,
    /// Write the edge map here (edge pixels at their confidence as grey
    /// level, the rest black); for a recording, a directory.
    #[arg(long)]
    pub edges_out: Option<PathBuf>,
    /// Write the filtered image (every pixel in its mode's colour) here.
    #[arg(long)]
    pub filtered_out: Option<PathBuf>,
    /// Segment the image this many times and report the median time (for
    /// benchmarks: the first run also pays for thread start-up and page
    /// faults).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub repeat: u32,
}

/// Loads an 8-bit image as RGB; anything else is refused by name.
pub fn load_rgb(path: &Path) -> Result<RgbImage> {
    let img = image::open(path)
        .with_context(|| format!("{}: cannot read as PNG or JPEG", path.display()))?;
    use image::DynamicImage::*;
    Ok(match img {
        ImageRgb8(i) => i,
        ImageRgba8(_) | ImageLuma8(_) | ImageLumaA8(_) => img.to_rgb8(),
        other => bail!("{}: a {:?} image; segment takes 8-bit RGB, RGBA or grey (convert 16-bit or float images first)", path.display(), other.color()),
    })
}

fn boundaries(img: &RgbImage, labels: &[u32]) -> RgbImage {
    let (w, h) = img.dimensions();
    let mut out = img.clone();
    for y in 0..h {
        for x in 0..w {
            let i = (y * w + x) as usize;
            let edge = (x + 1 < w && labels[i + 1] != labels[i])
                || (y + 1 < h && labels[i + w as usize] != labels[i]);
            if edge {
                out.put_pixel(x, y, Rgb([255, 40, 40]));
            }
        }
    }
    out
}

fn save_labels(p: &Path, seg: &oresight::segment::Segmentation) -> Result<()> {
    if seg.regions > u16::MAX as u32 {
        bail!(
            "{} regions do not fit a 16-bit label image; raise --min-region or --hr",
            seg.regions
        );
    }
    let buf: ImageBuffer<Luma<u16>, Vec<u16>> = ImageBuffer::from_raw(
        seg.width,
        seg.height,
        seg.labels.iter().map(|&l| l as u16).collect(),
    )
    .expect("sized");
    buf.save(p)
        .with_context(|| format!("cannot write {}", p.display()))
}

/// One image through the chosen stage: its segmentation (with the edges
/// when the merged stage ran) and the region count before merging.
fn run_stage(
    img: &RgbImage,
    a: &SegmentArgs,
    params: &MeanShiftParams,
    merge: &MergeParams,
) -> Result<(Segmented, u32)> {
    Ok(match a.stage {
        StageArg::Meanshift => {
            let s = mean_shift(img, params)?;
            let n = s.segmentation.regions;
            (s, n)
        }
        StageArg::Merged => {
            let m = segment_merged(img, params, merge)?;
            (m.segmented, m.regions_before)
        }
    })
}

/// ", hr H for L* noise N" when the noise was measured for the range
/// bandwidth, and ", N edge pixels, edge spread S px" when edges were
/// detected.
fn stage_summary(s: &Segmented) -> String {
    let noise = s.noise.map_or(String::new(), |n| {
        format!(", hr {:.2} for L* noise {:.2}", s.hr, n)
    });
    noise
        + &edges_of(s).map_or(String::new(), |e| {
            format!(
                ", {} edge pixels, edge spread {:.2} px",
                e.edge_pixels(),
                e.blur_px
            )
        })
}

fn edges_of(s: &Segmented) -> Option<&EdgeMap> {
    s.segmentation.edges.as_ref().map(|e| &e.map)
}

fn save_edges(p: &Path, e: &EdgeMap, w: u32, h: u32) -> Result<()> {
    oresight::segment::edges::to_image(e, w, h)
        .save(p)
        .with_context(|| format!("cannot write {}", p.display()))
}

/// Segments every RGB frame of a recording into `DIR/NNNNNN.png`.
fn segment_recording(a: &SegmentArgs, params: &MeanShiftParams, merge: &MergeParams) -> Result<()> {
    let src = oresight::source::ReplaySource::open(&a.image, false, false)?;
    let out = a
        .labels_out
        .as_ref()
        .context("a recording needs --labels-out DIR")?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    for d in [&a.edges_out, &a.overlay_out].into_iter().flatten() {
        std::fs::create_dir_all(d).with_context(|| format!("cannot create {}", d.display()))?;
    }
    for e in oresight::recording::read_frames_csv(src.layout())? {
        let pair = match src.read(&e) {
            Ok(p) => p,
            Err(err) => {
                tracing::warn!("skipped {err}");
                continue;
            }
        };
        let t = std::time::Instant::now();
        let (segmented, before) = run_stage(&pair.rgb.image, a, params, merge)?;
        let seg = &segmented.segmentation;
        eprintln!(
            "frame {}: {} regions ({} before merging{}) in {:.3} s",
            e.index,
            seg.regions,
            before,
            stage_summary(&segmented),
            t.elapsed().as_secs_f64()
        );
        save_labels(
            &out.join(oresight::recording::frame_file(e.index, "png")),
            seg,
        )?;
        if let (Some(d), Some(edges)) = (&a.edges_out, edges_of(&segmented)) {
            save_edges(
                &d.join(oresight::recording::frame_file(e.index, "png")),
                edges,
                seg.width,
                seg.height,
            )?;
        }
        if let Some(d) = &a.overlay_out {
            let p = d.join(oresight::recording::frame_file(e.index, "png"));
            boundaries(&pair.rgb.image, &seg.labels)
                .save(&p)
                .with_context(|| format!("cannot write {}", p.display()))?;
        }
    }
    Ok(())
}

pub fn segment(a: &SegmentArgs) -> Result<()> {
    let config = match &a.config {
        Some(p) => Some(Config::load(p)?),
        None => {
            let p = super::default_config_path();
            p.exists().then(|| Config::load(&p)).transpose()?
        }
    };
    let defaults = config
        .as_ref()
        .map(|c| c.segment.clone())
        .unwrap_or_default();
    let mut merge = config
        .as_ref()
        .map(|c| c.edges.clone())
        .unwrap_or_default()
        .merge_params();
    if a.edges_out.is_some() && a.stage != StageArg::Merged {
        bail!("--edges-out needs --stage merged (edges are detected for merging)");
    }
    if let Some(t_c) = a.t_c {
        if a.stage != StageArg::Merged {
            bail!("--t-c needs --stage merged (mean-shift alone does not merge)");
        }
        merge.t_c = t_c;
    }
    let mode = match a.mode {
        Some(ModeArg::Fast) => Mode::Fast,
        Some(ModeArg::Exact) => Mode::Exact,
        None => defaults.mode.into(),
    };
    let params = MeanShiftParams {
        hs: a.hs.unwrap_or(defaults.hs),
        hr: a.hr.unwrap_or(defaults.hr),
        min_region: a.min_region.unwrap_or(defaults.min_region),
        mode,
        hr_per_noise: a.hr_per_noise.unwrap_or(defaults.hr_per_noise),
    };
    // The flags keep to the config's ranges.
    oresight::config::SegmentConfig {
        hs: params.hs,
        hr: params.hr,
        hr_per_noise: params.hr_per_noise,
        min_region: params.min_region,
        ..defaults.clone()
    }
    .validate(Path::new("(command line)"))
    .context("--hs, --hr, --hr-per-noise and --min-region keep to the config's ranges")?;
    if a.image.is_dir() {
        return segment_recording(a, &params, &merge);
    }
    let img = load_rgb(&a.image)?;
    let mut times = Vec::new();
    let mut out = None;
    for _ in 0..a.repeat {
        let t = std::time::Instant::now();
        let run = run_stage(&img, a, &params, &merge)
            .with_context(|| format!("cannot segment {}", a.image.display()))?;
        times.push(t.elapsed());
        // The previous run's output is freed here, outside the timing: what
        // is timed is segmenting, as the benches time it.
        out = Some(run);
    }
    times.sort();
    let took = times[times.len() / 2];
    let (out, before) = out.expect("repeat >= 1");
    let seg = &out.segmentation;
    eprintln!(
        "{}: {}x{}, {} regions ({} before merging{}; {}, hs {}, hr {}, min region {}{}) in {:.3} s",
        a.image.display(),
        seg.width,
        seg.height,
        seg.regions,
        before,
        stage_summary(&out),
        seg.method,
        params.hs,
        params.hr,
        params.min_region,
        match a.stage {
            StageArg::Merged => format!(", t_c {}", merge.t_c),
            StageArg::Meanshift => String::new(),
        },
        took.as_secs_f64()
    );
    if let Some(p) = &a.labels_out {
        save_labels(p, seg)?;
    }
    if let (Some(p), Some(e)) = (&a.edges_out, edges_of(&out)) {
        save_edges(p, e, seg.width, seg.height)?;
    }
    if let Some(p) = &a.filtered_out {
        out.filtered
            .to_image(seg.width, seg.height)
            .save(p)
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    if let Some(p) = &a.overlay_out {
        boundaries(&img, &seg.labels)
            .save(p)
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    Ok(())
}

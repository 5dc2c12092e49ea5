//! `oresight evaluate`: scores a replay run against a recording's truth, or
//! an estimated calibration against the true one.

use anyhow::{bail, Context, Result};
use clap::Args;
use oresight::evaluate::scene::FrameInput;
use oresight::evaluate::{score_calibration, score_frame, FrameScore, Overall, TruthObject};
use oresight::recording::{self, Layout};
use oresight::result::{FrameResult, RockClass};
use serde::Serialize;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

#[derive(Args, Debug)]
pub struct EvaluateArgs {
    /// The recording that was replayed (its truth/ is the reference).
    #[arg(long, requires = "labels", conflicts_with_all = ["calibration_truth", "calibration"])]
    pub recording: Option<PathBuf>,
    /// The replay's results (JSON Lines). Without it only the label images
    /// are scored (segmentation figures), e.g. those of `oresight segment`.
    #[arg(long)]
    pub results: Option<PathBuf>,
    /// The replay's label images directory.
    #[arg(long)]
    pub labels: Option<PathBuf>,
    /// True instances smaller than this many pixels are not scored.
    #[arg(long, default_value_t = 500)]
    pub min_truth_px: u64,
    /// True calibration (for example a recording's truth/calibration.toml).
    #[arg(long, requires = "calibration")]
    pub calibration_truth: Option<PathBuf>,
    /// Estimated calibration to score.
    #[arg(long)]
    pub calibration: Option<PathBuf>,
    /// Also write the report as JSON.
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Also detect edges on the recording's RGB frames (the config's
    /// `[edges]`) and report how well edge_short_ratio, computed on each
    /// true instance, separates ore from piles.
    #[arg(long, requires = "recording")]
    pub edge_feature: bool,
    /// Also report how much of the true outlines the RGB frames show: the
    /// share with a colour step of at least hr across it (the config's
    /// segment.hr; mean-shift smooths smaller steps away) and the share with
    /// an edge pixel within the config's boundary tolerance (merging removes
    /// boundaries without). They bound the boundary recall of the
    /// mean-shift and merged stages.
    #[arg(long, requires = "recording")]
    pub outline_visibility: bool,
    /// With --outline-visibility: write NNNNNN.png per frame here, the image
    /// at half size with the true outline in green where the labels found
    /// it, yellow where they missed a colour step of hr, red where the image
    /// shows none.
    #[arg(long, requires = "outline_visibility")]
    pub visibility_out: Option<PathBuf>,
    /// Chains shorter than this are short, for --edge-feature [default:
    /// the config's edges.edge_length_px].
    #[arg(long)]
    pub edge_length_px: Option<u32>,
    /// Configuration whose [edges] and segment.hr --edge-feature and
    /// --outline-visibility use [default: as `run`].
    #[arg(long)]
    pub config: Option<PathBuf>,
}

pub fn evaluate(a: &EvaluateArgs) -> Result<()> {
    if let (Some(t), Some(e)) = (&a.calibration_truth, &a.calibration) {
        return calibration(a, t, e);
    }
    match (&a.recording, &a.results, &a.labels) {
        (Some(rec), res, Some(lab)) => scene(a, rec, res.as_ref(), lab),
        _ => bail!("give either --recording, --results and --labels (a replay run), or --calibration-truth and --calibration"),
    }
}

fn write_json<T: Serialize>(path: &Option<PathBuf>, value: &T) -> Result<()> {
    if let Some(p) = path {
        std::fs::write(p, serde_json::to_string_pretty(value)?)
            .with_context(|| format!("cannot write {}", p.display()))?;
    }
    Ok(())
}

fn calibration(a: &EvaluateArgs, truth: &Path, est: &Path) -> Result<()> {
    let t = oresight::calib::load_calibration(truth)?;
    let e = oresight::calib::load_calibration(est)?;
    let size = t.image_size.or(e.image_size).unwrap_or((2048, 1536));
    let s = score_calibration(&t, &e, size);
    println!("rotation error      {:.4} deg", s.rotation_err_deg);
    println!("translation error   {:.2} mm", s.translation_err_mm);
    println!(
        "fx, fy rel. error   {:.5}, {:.5}",
        s.fx_rel_err, s.fy_rel_err
    );
    println!("principal point err {:.2} px", s.principal_point_err_px);
    for (z, px) in &s.misalignment_rms_px {
        println!("ToF points at {z:.1} m: RMS misalignment {px:.3} px");
    }
    write_json(&a.json, &s)
}

#[derive(Serialize)]
struct Report {
    recording: String,
    frames: Vec<FrameScore>,
    missing_results: Vec<u64>,
    overall: Overall,
    #[serde(skip_serializing_if = "Option::is_none")]
    outline_visibility: Option<Visibility>,
}

/// Shares of true outline, over all objects, ore and piles.
#[derive(Serialize, Default, Clone, Copy)]
struct Shares {
    all: Option<f64>,
    ore: Option<f64>,
    piles: Option<f64>,
}

/// `--outline-visibility`: per-frame shares averaged over the frames.
#[derive(Serialize)]
struct Visibility {
    hr: f64,
    tolerance_px: usize,
    colour_step: Shares,
    edge: Shares,
}

impl Visibility {
    fn over(frames: &[(Shares, Shares)], hr: f64, tolerance_px: usize) -> Visibility {
        let mean = |f: &dyn Fn(&(Shares, Shares)) -> Option<f64>| {
            let v: Vec<f64> = frames.iter().filter_map(f).collect();
            (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
        };
        Visibility {
            hr,
            tolerance_px,
            colour_step: Shares {
                all: mean(&|f| f.0.all),
                ore: mean(&|f| f.0.ore),
                piles: mean(&|f| f.0.piles),
            },
            edge: Shares {
                all: mean(&|f| f.1.all),
                ore: mean(&|f| f.1.ore),
                piles: mean(&|f| f.1.piles),
            },
        }
    }
}

/// One frame's shares of true outline with a colour step of at least `hr`
/// and with an edge pixel within `tolerance` px, and with the predicted
/// labels the picture of what they found.
fn outline_visibility(
    rgb: &image::RgbImage,
    truth_labels: &[u16],
    truth: &[TruthObject],
    edges: &oresight::segment::edges::EdgeMap,
    hr: f64,
    tolerance: usize,
    pred: Option<&[u16]>,
) -> ((Shares, Shares), Option<image::RgbImage>) {
    use oresight::evaluate::scene::{
        near_boundaries, outline_pixels, share_of, BOUNDARY_TOLERANCE_PX,
    };
    use oresight::evaluate::visibility::picture;
    let w = rgb.width() as usize;
    let luv = oresight::segment::luv::image_to_luv(rgb);
    let step = oresight::evaluate::visibility::colour_step_mask(w, truth_labels, &luv, hr);
    let near = oresight::segment::merge::near_edges(edges, tolerance, w, truth_labels.len() / w);
    let of_class = |c: RockClass| -> Vec<u16> {
        truth
            .iter()
            .filter(|t| t.class == c)
            .map(|t| t.id as u16)
            .collect()
    };
    let (ore, piles) = (of_class(RockClass::Ore), of_class(RockClass::Pile));
    // Each class's outline once, for both masks.
    let outline = [
        outline_pixels(w, truth_labels, |id| id > 0),
        outline_pixels(w, truth_labels, |id| ore.contains(&id)),
        outline_pixels(w, truth_labels, |id| piles.contains(&id)),
    ];
    let shares = |mask: &[bool]| Shares {
        all: share_of(&outline[0], mask),
        ore: share_of(&outline[1], mask),
        piles: share_of(&outline[2], mask),
    };
    let pic = pred.map(|p| {
        let found = near_boundaries(w, p, BOUNDARY_TOLERANCE_PX);
        picture(rgb, truth_labels, &found, &step)
    });
    ((shares(&step), shares(&near)), pic)
}

/// `edge_short_ratio` of every true instance of at least `min_px` pixels,
/// measured on its own true mask.
fn edge_short_ratios(
    truth_img: &image::ImageBuffer<image::Luma<u16>, Vec<u16>>,
    truth: &[TruthObject],
    edges: &oresight::segment::edges::EdgeMap,
    length: u32,
    min_px: u64,
) -> Vec<(RockClass, f64)> {
    // Truth instances as regions: id + 1 (the floor is region 1).
    let regions: Vec<u32> = truth_img.as_raw().iter().map(|&t| t as u32 + 1).collect();
    let n = regions.iter().copied().max().unwrap_or(1);
    let f = oresight::segment::merge::edge_lengths(
        &regions,
        truth_img.width() as usize,
        n,
        edges,
        length,
    );
    truth
        .iter()
        .filter(|t| {
            let area = truth_img
                .as_raw()
                .iter()
                .filter(|&&v| v as u32 == t.id)
                .count();
            area as u64 >= min_px
        })
        .filter_map(|t| {
            let r = f.get(t.id as usize).and_then(|e| e.short_ratio())?;
            Some((t.class, r))
        })
        .collect()
}

fn class_of(name: &str, path: &std::path::Path) -> Result<RockClass> {
    match name {
        "ore" => Ok(RockClass::Ore),
        "pile" => Ok(RockClass::Pile),
        other => bail!(
            "{}: instance class {other:?} is neither \"ore\" nor \"pile\"",
            path.display()
        ),
    }
}

fn opt(v: Option<f64>, scale: f64, digits: usize) -> String {
    v.map_or("-".into(), |v| format!("{:.*}", digits, v * scale))
}

fn scene(a: &EvaluateArgs, rec: &Path, res: Option<&PathBuf>, lab: &Path) -> Result<()> {
    let layout = Layout::new(rec);
    let entries = recording::read_frames_csv(&layout)?;
    let labels_only = res.is_none();
    let text = match res {
        Some(res) => std::fs::read_to_string(res)
            .with_context(|| format!("cannot read results {}", res.display()))?,
        None => String::new(),
    };
    let res_name = res.map_or(String::new(), |p| p.display().to_string());
    let mut results: HashMap<u64, FrameResult> = HashMap::new();
    for (n, line) in text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
    {
        let r: FrameResult = serde_json::from_str(line).with_context(|| {
            format!("{}: line {} is not an ore-result/1 object", res_name, n + 1)
        })?;
        if r.schema != oresight::result::SCHEMA {
            bail!(
                "{}: line {}: schema {:?}; this oresight scores {:?}",
                res_name,
                n + 1,
                r.schema,
                oresight::result::SCHEMA
            );
        }
        results.insert(r.frame, r);
    }
    if !lab.is_dir() {
        bail!(
            "--labels {}: no such directory (it should hold NNNNNN.png label images)",
            lab.display()
        );
    }
    let mut frames = Vec::new();
    let mut missing = Vec::new();
    let needs_rgb = a.edge_feature || a.outline_visibility;
    let (segment_cfg, edge_cfg) = {
        let path = a.config.clone().unwrap_or_else(super::default_config_path);
        if needs_rgb && path.exists() {
            let c = oresight::config::Config::load(&path)?;
            (c.segment, c.edges)
        } else {
            Default::default()
        }
    };
    let length = a.edge_length_px.unwrap_or(edge_cfg.edge_length_px);
    let merge = edge_cfg.merge_params();
    let source = if needs_rgb {
        Some(oresight::source::ReplaySource::open(rec, false, false)?)
    } else {
        None
    };
    let (mut ore_esr, mut pile_esr) = (Vec::new(), Vec::new());
    let mut visible = Vec::new();
    println!(
        "{:>6} {:>6} {:>6} {:>9} {:>9} {:>5} {:>6} {:>7} {:>7} {:>7} {:>7}",
        "frame",
        "ARI",
        "VI",
        "ore P/R",
        "pile P/R",
        "match",
        "IoU",
        "h err",
        "vol err",
        "floor°",
        "floor d"
    );
    for e in &entries {
        let truth_path = layout.truth_labels(e.index);
        let truth_img = recording::read_label_png(&truth_path)?;
        let tf = recording::read_truth(&layout, e.index)?;
        // The labels to score, read once. One that cannot be read, or is
        // not the truth's size, is named and scored as finding nothing.
        let lab_path = lab.join(recording::frame_file(e.index, "png"));
        let pred_img = match recording::read_label_png(&lab_path) {
            Ok(p) if p.dimensions() == truth_img.dimensions() => Some(p),
            Ok(p) => {
                tracing::warn!(
                    "{}: {}x{}, the truth is {}x{}; frame {} scored as finding nothing",
                    lab_path.display(),
                    p.width(),
                    p.height(),
                    truth_img.width(),
                    truth_img.height(),
                    e.index
                );
                None
            }
            Err(err) => {
                tracing::warn!(
                    "{}; frame {} scored as finding nothing",
                    oresight::errors::chain(&err),
                    e.index
                );
                None
            }
        };
        if let (Some(r), Some(img)) = (results.get(&e.index), &pred_img) {
            let present: std::collections::HashSet<u16> = img.as_raw().iter().copied().collect();
            let absent: Vec<u32> = r
                .regions
                .iter()
                .map(|g| g.id)
                .filter(|id| !present.contains(&(*id as u16)))
                .collect();
            if !absent.is_empty() {
                tracing::warn!(
                    "frame {}: region ids {absent:?} of {} are not in {} (results and labels of different runs?)",
                    e.index,
                    res_name,
                    lab_path.display()
                );
            }
        }
        let truth: Vec<TruthObject> = tf
            .instances
            .iter()
            .map(|i| {
                Ok(TruthObject {
                    id: i.id,
                    class: class_of(&i.class, &layout.truth_instances(e.index))?,
                    height_m: i.height_m,
                    volume_m3: i.volume_m3,
                    centroid_m: i.centroid_m,
                })
            })
            .collect::<Result<_>>()?;
        if let Some(src) = &source {
            let rgb = src.read(e)?.rgb.image;
            if rgb.dimensions() != truth_img.dimensions() {
                bail!(
                    "frame {}: RGB is {:?}, but the truth is {:?}",
                    e.index,
                    rgb.dimensions(),
                    truth_img.dimensions()
                );
            }
            let (half, hw, hh) = oresight::segment::edges::half_grey(&rgb);
            let mut edges = oresight::segment::edges::detect(&half, hw, hh, &merge.edges);
            edges.scale = 2;
            if a.outline_visibility {
                let (shares, picture) = outline_visibility(
                    &rgb,
                    truth_img.as_raw(),
                    &truth,
                    &edges,
                    segment_cfg.hr,
                    merge.tolerance,
                    pred_img.as_ref().map(|p| p.as_raw().as_slice()),
                );
                visible.push(shares);
                if let (Some(dir), Some(pic)) = (&a.visibility_out, picture) {
                    std::fs::create_dir_all(dir)
                        .with_context(|| format!("cannot create {}", dir.display()))?;
                    let path = dir.join(recording::frame_file(e.index, "png"));
                    pic.save(&path)
                        .with_context(|| format!("cannot write {}", path.display()))?;
                }
            }
            if a.edge_feature {
                for (class, r) in
                    edge_short_ratios(&truth_img, &truth, &edges, length, a.min_truth_px)
                {
                    match class {
                        RockClass::Ore => ore_esr.push(r),
                        RockClass::Pile => pile_esr.push(r),
                    }
                }
            }
        }
        let empty = FrameResult {
            schema: oresight::result::SCHEMA.into(),
            build: String::new(),
            frame: e.index,
            rgb_ts_ns: e.rgb_ts_ns,
            tof_ts_ns: e.tof_ts_ns,
            latency_ms: 0.0,
            floor: None,
            regions: Vec::new(),
            warnings: Vec::new(),
        };
        let (result, pred) = match (results.get(&e.index), pred_img) {
            (Some(r), Some(img)) => (r, img.into_raw()),
            // Labels alone (oresight segment): score the partition only.
            (None, Some(img)) if labels_only => (&empty, img.into_raw()),
            _ => {
                // No result for this frame: score it as found nothing.
                missing.push(e.index);
                (&empty, vec![0u16; truth_img.len()])
            }
        };
        let s = score_frame(&FrameInput {
            width: truth_img.width() as usize,
            truth_labels: truth_img.as_raw(),
            pred_labels: &pred,
            truth: &truth,
            truth_floor: tf
                .floor
                .as_ref()
                .map(|f| (nalgebra::Vector3::from(f.normal), f.d_m)),
            result,
            min_truth_px: a.min_truth_px,
        });
        let ore: Vec<_> = s
            .matches
            .iter()
            .filter(|m| m.truth_class == RockClass::Ore)
            .collect();
        let m = |f: &dyn Fn(&&oresight::evaluate::scene::Match) -> f64| {
            (!ore.is_empty()).then(|| ore.iter().map(f).sum::<f64>() / ore.len() as f64)
        };
        println!(
            "{:>6} {:>6.3} {:>6.3} {:>4.2}/{:<4.2} {:>4.2}/{:<4.2} {:>5} {:>6} {:>7} {:>7} {:>7} {:>7}",
            e.index,
            s.ari,
            s.vi_bits,
            s.ore.precision(),
            s.ore.recall(),
            s.pile.precision(),
            s.pile.recall(),
            s.matches.len(),
            opt(m(&|x| x.iou), 1.0, 3),
            opt(m(&|x| x.height_err_m), 100.0, 1) + "cm",
            opt(m(&|x| x.volume_rel_err), 100.0, 1) + "%",
            opt(s.floor_angle_deg, 1.0, 3),
            opt(s.floor_dist_m, 1000.0, 1) + "mm",
        );
        frames.push(s);
    }
    let o = Overall::from_frames(&frames);
    println!();
    println!(
        "overall over {} frames{}:",
        o.frames,
        if missing.is_empty() {
            String::new()
        } else {
            format!(" ({} without a result: {:?})", missing.len(), missing)
        }
    );
    println!(
        "  segmentation   ARI {:.3}, VI {:.3} bits",
        o.mean_ari, o.mean_vi_bits
    );
    println!(
        "  rocks          {} regions per rock (>= 5% of it), largest region covers {} of a rock, boundary recall within 3 px {}",
        opt(o.mean_regions_per_rock, 1.0, 2),
        opt(o.mean_largest_region_cover, 1.0, 3),
        opt(o.mean_boundary_recall, 1.0, 3)
    );
    for (name, k) in [("ore", &o.ore_outlines), ("piles", &o.pile_outlines)] {
        println!(
            "    {name:<12} {} regions per object, largest region covers {}, boundary recall {}",
            opt(k.regions_per_rock, 1.0, 2),
            opt(k.largest_region_cover, 1.0, 3),
            opt(k.boundary_recall, 1.0, 3)
        );
    }
    if a.edge_feature {
        use oresight::evaluate::feature::{best_threshold, Distribution};
        let show = |name: &str, v: &[f64]| {
            match Distribution::of(v) {
            Some(d) => println!(
                "  edge_short_ratio of true {name}: n {}, min {:.2}, p25 {:.2}, median {:.2}, p75 {:.2}, max {:.2}",
                d.n, d.min, d.p25, d.median, d.p75, d.max
            ),
            None => println!("  edge_short_ratio of true {name}: none"),
        }
        };
        show("ore", &ore_esr);
        show("piles", &pile_esr);
        if let Some((t, acc)) = best_threshold(&ore_esr, &pile_esr) {
            println!("  best threshold (pile when >=) {t:.3}: balanced accuracy {acc:.3} (L = {length} px)");
        }
    }
    let visibility = a
        .outline_visibility
        .then(|| Visibility::over(&visible, segment_cfg.hr, merge.tolerance));
    if let Some(v) = &visibility {
        println!(
            "  outline shown  colour step >= hr {} on {} of true outlines (ore {}, piles {}); edge pixel within {} px on {} (ore {}, piles {})",
            v.hr,
            opt(v.colour_step.all, 1.0, 3),
            opt(v.colour_step.ore, 1.0, 3),
            opt(v.colour_step.piles, 1.0, 3),
            v.tolerance_px,
            opt(v.edge.all, 1.0, 3),
            opt(v.edge.ore, 1.0, 3),
            opt(v.edge.piles, 1.0, 3),
        );
        println!("                 (about the most boundary recall mean-shift at this hr, and merging, can reach)");
    }
    if labels_only {
        println!("  (labels only: detection, class and measurement figures need --results)");
    } else {
        print_detection(&o);
    }
    write_json(
        &a.json,
        &Report {
            recording: rec.display().to_string(),
            frames,
            missing_results: missing,
            overall: o,
            outline_visibility: visibility,
        },
    )
}

fn print_detection(o: &Overall) {
    println!(
        "  ore            P {:.3} R {:.3} F1 {:.3} ({} true, {} found, {} right)",
        o.ore_precision, o.ore_recall, o.ore_f1, o.ore.truth, o.ore.predicted, o.ore.true_positives
    );
    println!(
        "  pile           P {:.3} R {:.3} F1 {:.3} ({} true, {} found, {} right)",
        o.pile_precision,
        o.pile_recall,
        o.pile_f1,
        o.pile.truth,
        o.pile.predicted,
        o.pile.true_positives
    );
    println!(
        "  matched        {} regions, class accuracy {:.3}, mean IoU of matched ore {}",
        o.matched,
        o.class_accuracy,
        opt(o.mean_iou_matched_ore, 1.0, 3)
    );
    println!(
        "  matched ore    height MAE {} cm, volume error {} %, centroid error {} mm (3D), {} mm (along the floor)",
        opt(o.ore_height_mae_m, 100.0, 2),
        opt(o.ore_volume_mean_rel_err, 100.0, 1),
        opt(o.ore_centroid_mean_err_m, 1000.0, 1),
        opt(o.ore_centroid_floor_mean_err_m, 1000.0, 1)
    );
    println!(
        "  floor          normal {} deg, distance {} mm",
        opt(o.floor_mean_angle_deg, 1.0, 3),
        opt(o.floor_mean_dist_m, 1000.0, 1)
    );
    let bins: Vec<String> = o
        .reliability
        .iter()
        .map(|b| {
            format!(
                "{:.1}-{:.1}: {} of {}",
                b.lo, b.hi, b.class_right, b.matched
            )
        })
        .collect();
    println!("  confidence     class right per bin {}", bins.join(", "));
}

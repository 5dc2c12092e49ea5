//! `oresight evaluate`: scores a replay run against a recording's truth, or
//! an estimated calibration against the true one.

use anyhow::{bail, Context, Result};
use clap::Args;
use oresight::evaluate::run::{run_scene, ImageChecks, SceneReport, SceneRun};
use oresight::evaluate::{score_calibration, FrameScore, Overall};
use oresight::result::RockClass;
use serde::Serialize;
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

fn opt(v: Option<f64>, scale: f64, digits: usize) -> String {
    v.map_or("-".into(), |v| format!("{:.*}", digits, v * scale))
}

fn scene(a: &EvaluateArgs, rec: &Path, res: Option<&PathBuf>, lab: &Path) -> Result<()> {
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
    let run = SceneRun {
        recording: rec,
        results: res.map(PathBuf::as_path),
        labels: lab,
        min_truth_px: a.min_truth_px,
        image: needs_rgb.then(|| ImageChecks {
            merge: &merge,
            edge_feature_length_px: a.edge_feature.then_some(length),
            outline_hr: a.outline_visibility.then_some(segment_cfg.hr),
            pictures: a.visibility_out.as_deref(),
        }),
    };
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
    let report = run_scene(&run, print_frame)?;
    print_overall(&report, res.is_none(), length);
    write_json(&a.json, &report)
}

/// One frame's row of the table.
fn print_frame(index: u64, s: &FrameScore) {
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
        index,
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
}

/// The summary under the table.
fn print_overall(report: &SceneReport, labels_only: bool, length: u32) {
    let (o, missing) = (&report.overall, &report.missing_results);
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
    let n = &o.no_depth;
    println!(
        "  no depth       {} patches ({} on no rock); missed objects: {} inside a patch, {} in silence",
        n.patches, n.on_nothing, n.missed_flagged, n.missed_silent
    );
    for (name, k) in [("ore", &o.ore_outlines), ("piles", &o.pile_outlines)] {
        println!(
            "    {name:<12} {} regions per object, largest region covers {}, boundary recall {}",
            opt(k.regions_per_rock, 1.0, 2),
            opt(k.largest_region_cover, 1.0, 3),
            opt(k.boundary_recall, 1.0, 3)
        );
    }
    if let Some((ore_esr, pile_esr)) = &report.edge_short_ratios {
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
        show("ore", ore_esr);
        show("piles", pile_esr);
        if let Some((t, acc)) = best_threshold(ore_esr, pile_esr) {
            println!("  best threshold (pile when >=) {t:.3}: balanced accuracy {acc:.3} (L = {length} px)");
        }
    }
    if let Some(v) = &report.outline_visibility {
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
        println!(
            "  edges          {:.0} edge pixels per frame, {} of them off every true boundary (farther than {} px)",
            v.edge_pixels,
            opt(v.edge_off_outline, 1.0, 3),
            v.tolerance_px
        );
    }
    if labels_only {
        println!("  (labels only: detection, class and measurement figures need --results)");
    } else {
        print_detection(o);
    }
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

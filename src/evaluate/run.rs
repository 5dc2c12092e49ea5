//! A replay run scored frame by frame against its recording: reads the
//! truth, the label images, the results and (for the image checks) the
//! RGB frames, and hands each frame to `scene::score_frame`. The files are
//! read here; the scoring stays pure.

use super::feature::edge_short_ratios;
use super::scene::{score_frame, FrameInput, FrameScore, Overall, TruthObject};
use super::visibility::{outline_visibility, Visibility};
use crate::recording::{self, Layout, RecordingError};
use crate::result::{FrameResult, RockClass};
use crate::segment::MergeParams;
use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum EvaluateError {
    #[error(transparent)]
    Recording(#[from] RecordingError),
    #[error(transparent)]
    Results(#[from] crate::result::ResultsError),
    #[error("--labels {0}: no such directory (it should hold NNNNNN.png label images)")]
    NoLabels(PathBuf),
    #[error("{path}: instance class {class:?} is neither \"ore\" nor \"pile\"")]
    TruthClass { path: PathBuf, class: String },
    #[error("frame {index}: RGB is {rgb:?}, but the truth is {truth:?}")]
    RgbSize {
        index: u64,
        rgb: (u32, u32),
        truth: (u32, u32),
    },
    #[error("cannot write {path}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot write {path}")]
    Picture {
        path: PathBuf,
        source: image::ImageError,
    },
}

/// What to score: the run's files, and which checks need the RGB frames.
pub struct SceneRun<'a> {
    pub recording: &'a Path,
    /// The run's results; `None` scores the label images alone.
    pub results: Option<&'a Path>,
    pub labels: &'a Path,
    /// True instances smaller than this are not scored.
    pub min_truth_px: u64,
    pub image: Option<ImageChecks<'a>>,
}

/// Checks on the RGB frames, with the edges detected as the edge stage does.
pub struct ImageChecks<'a> {
    pub merge: &'a MergeParams,
    /// `edge_short_ratio` of every true instance, with chains shorter than
    /// this short.
    pub edge_feature_length_px: Option<u32>,
    /// Outline visibility at this colour step (the segmentation's hr).
    pub outline_hr: Option<f64>,
    /// Where to write each frame's outline picture.
    pub pictures: Option<&'a Path>,
}

/// Every frame's scores and their summary.
#[derive(Debug, serde::Serialize)]
pub struct SceneReport {
    pub recording: String,
    pub frames: Vec<FrameScore>,
    pub missing_results: Vec<u64>,
    pub overall: Overall,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub outline_visibility: Option<Visibility>,
    /// `edge_short_ratio` of the true ore and of the true piles.
    #[serde(skip)]
    pub edge_short_ratios: Option<(Vec<f64>, Vec<f64>)>,
}

/// Scores every frame of the recording, calling `on_frame` as each is done.
pub fn run_scene(
    run: &SceneRun,
    mut on_frame: impl FnMut(u64, &FrameScore),
) -> Result<SceneReport, EvaluateError> {
    let layout = Layout::new(run.recording);
    let entries = recording::read_frames_csv(&layout)?;
    let results: HashMap<u64, FrameResult> = match run.results {
        Some(path) => crate::result::read_jsonl(path)?
            .into_iter()
            .map(|r| (r.frame, r))
            .collect(),
        None => HashMap::new(),
    };
    if !run.labels.is_dir() {
        return Err(EvaluateError::NoLabels(run.labels.to_path_buf()));
    }
    let source = match &run.image {
        Some(_) => Some(crate::source::ReplaySource::open(
            run.recording,
            false,
            false,
        )?),
        None => None,
    };
    let res_name = run
        .results
        .map_or(String::new(), |p| p.display().to_string());
    let (mut frames, mut missing, mut visible) = (Vec::new(), Vec::new(), Vec::new());
    let (mut ore_esr, mut pile_esr) = (Vec::new(), Vec::new());
    for e in &entries {
        let truth_img = recording::read_label_png(&layout.truth_labels(e.index))?;
        let tf = recording::read_truth(&layout, e.index)?;
        let lab_path = run.labels.join(recording::frame_file(e.index, "png"));
        let pred_img = read_labels(&lab_path, truth_img.dimensions(), e.index);
        if let (Some(r), Some(img)) = (results.get(&e.index), &pred_img) {
            warn_absent_ids(r, img.as_raw(), &res_name, &lab_path);
        }
        let truth = truth_objects(&tf, &layout.truth_instances(e.index))?;
        if let (Some(src), Some(checks)) = (&source, &run.image) {
            let rgb = src.read(e)?.rgb.image;
            if rgb.dimensions() != truth_img.dimensions() {
                return Err(EvaluateError::RgbSize {
                    index: e.index,
                    rgb: rgb.dimensions(),
                    truth: truth_img.dimensions(),
                });
            }
            let (half, hw, hh) = crate::segment::edges::half_grey(&rgb);
            let mut edges = crate::segment::edges::detect(&half, hw, hh, &checks.merge.edges);
            edges.scale = 2;
            if let Some(hr) = checks.outline_hr {
                let pred = pred_img.as_ref().map(|p| p.as_raw().as_slice());
                let (shares, picture) = outline_visibility(
                    &rgb,
                    truth_img.as_raw(),
                    &truth,
                    &edges,
                    hr,
                    checks.merge.tolerance,
                    pred,
                );
                visible.push(shares);
                if let (Some(dir), Some(pic)) = (checks.pictures, picture) {
                    write_picture(dir, e.index, &pic)?;
                }
            }
            if let Some(length) = checks.edge_feature_length_px {
                for (class, r) in
                    edge_short_ratios(&truth_img, &truth, &edges, length, run.min_truth_px)
                {
                    match class {
                        RockClass::Ore => ore_esr.push(r),
                        RockClass::Pile => pile_esr.push(r),
                    }
                }
            }
        }
        let empty = FrameResult::empty(e.index, e.rgb_ts_ns, e.tof_ts_ns);
        let (result, pred) = match (results.get(&e.index), pred_img) {
            (Some(r), Some(img)) => (r, img.into_raw()),
            // Labels alone (oresight segment): score the partition only.
            (None, Some(img)) if run.results.is_none() => (&empty, img.into_raw()),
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
            min_truth_px: run.min_truth_px,
        });
        on_frame(e.index, &s);
        frames.push(s);
    }
    let checks = run.image.as_ref();
    Ok(SceneReport {
        recording: run.recording.display().to_string(),
        overall: Overall::from_frames(&frames),
        frames,
        missing_results: missing,
        outline_visibility: checks
            .and_then(|c| c.outline_hr.map(|hr| (hr, c.merge.tolerance)))
            .map(|(hr, tolerance)| Visibility::over(&visible, hr, tolerance)),
        edge_short_ratios: checks
            .and_then(|c| c.edge_feature_length_px)
            .map(|_| (ore_esr, pile_esr)),
    })
}

/// The labels to score, read once. One that cannot be read, or is not the
/// truth's size, is named and scored as finding nothing.
fn read_labels(path: &Path, size: (u32, u32), index: u64) -> Option<Vec16Image> {
    match recording::read_label_png(path) {
        Ok(p) if p.dimensions() == size => Some(p),
        Ok(p) => {
            tracing::warn!(
                "{}: {}x{}, the truth is {}x{}; frame {index} scored as finding nothing",
                path.display(),
                p.width(),
                p.height(),
                size.0,
                size.1,
            );
            None
        }
        Err(err) => {
            tracing::warn!(
                "{}; frame {index} scored as finding nothing",
                crate::errors::chain(&err),
            );
            None
        }
    }
}

type Vec16Image = image::ImageBuffer<image::Luma<u16>, Vec<u16>>;

/// Results and labels of different runs give regions no pixel holds: said,
/// since every figure would be wrong.
fn warn_absent_ids(r: &FrameResult, labels: &[u16], results: &str, path: &Path) {
    let present: HashSet<u16> = labels.iter().copied().collect();
    let absent: Vec<u32> = r
        .regions
        .iter()
        .map(|g| g.id)
        .filter(|id| !present.contains(&(*id as u16)))
        .collect();
    if !absent.is_empty() {
        tracing::warn!(
            "frame {}: region ids {absent:?} of {results} are not in {} (results and labels of different runs?)",
            r.frame,
            path.display()
        );
    }
}

/// A frame's true instances, with their class names checked.
fn truth_objects(
    tf: &recording::TruthFrame,
    path: &Path,
) -> Result<Vec<TruthObject>, EvaluateError> {
    tf.instances
        .iter()
        .map(|i| {
            let class = match i.class.as_str() {
                "ore" => RockClass::Ore,
                "pile" => RockClass::Pile,
                other => {
                    return Err(EvaluateError::TruthClass {
                        path: path.to_path_buf(),
                        class: other.to_string(),
                    })
                }
            };
            Ok(TruthObject {
                id: i.id,
                class,
                height_m: i.height_m,
                volume_m3: i.volume_m3,
                centroid_m: i.centroid_m,
            })
        })
        .collect()
}

fn write_picture(dir: &Path, index: u64, pic: &image::RgbImage) -> Result<(), EvaluateError> {
    std::fs::create_dir_all(dir).map_err(|source| EvaluateError::Write {
        path: dir.to_path_buf(),
        source,
    })?;
    let path = dir.join(recording::frame_file(index, "png"));
    pic.save(&path)
        .map_err(|source| EvaluateError::Picture { path, source })
}

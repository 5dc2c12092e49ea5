//! `oresight.toml`: every threshold and setting of the daemon, typed.
//!
//! Unknown keys and wrong types are rejected by serde (the error names the
//! key and its line); `validate` then checks every value against its allowed
//! range and names the key in dotted form (`segment.hs`). Relative paths are
//! resolved against the folder of the config file, so an installed
//! `/etc/oresight/oresight.toml` can say `calibration = "calibration.toml"`.

mod cameras;
mod publish;

pub use cameras::{CameraConfig, CameraRole, CameraSettings, LinkConfig, TimestampMode};
pub use publish::{HttpConfig, MqttConfig, MqttTls, PublishConfig, TcpConfig};

use crate::classify::ClassifyParams;
use crate::segment::edges::{Curve, EdgeParams};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The shipped config/oresight.toml, built in: `run` without any config file.
pub const BUILTIN: &str = include_str!("../config/oresight.toml");

#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("config {path}: cannot read")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("config {path}: {msg}")]
    Parse { path: PathBuf, msg: String },
    #[error("config {path}: `{key}` = {value}: {msg}")]
    Range {
        path: PathBuf,
        key: String,
        value: String,
        msg: String,
    },
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Config {
    /// Calibration file (K, dist, R, t_mm), relative to this file's folder.
    pub calibration: PathBuf,
    pub source: SourceConfig,
    #[serde(default)]
    pub pipeline: PipelineConfig,
    #[serde(default)]
    pub segment: SegmentConfig,
    #[serde(default)]
    pub edges: EdgeConfig,
    #[serde(default)]
    pub floor: FloorConfig,
    #[serde(default)]
    pub classify: ClassifyParams,
    #[serde(default)]
    pub publish: PublishConfig,
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum SourceKind {
    Replay,
    Cameras,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct SourceConfig {
    pub kind: SourceKind,
    /// Recording directory for `kind = "replay"`.
    #[serde(default)]
    pub replay: Option<PathBuf>,
    /// Pace replayed frames by their timestamps, as the cameras would.
    #[serde(default)]
    pub realtime: bool,
    /// Start the recording again when it ends (a demo daemon).
    #[serde(default, rename = "loop")]
    pub loop_forever: bool,
    /// The Triton, for `kind = "cameras"`.
    #[serde(default)]
    pub rgb: CameraConfig,
    /// The Helios2, for `kind = "cameras"`.
    #[serde(default)]
    pub tof: CameraConfig,
    /// Pairing and recovery of the two cameras.
    #[serde(default)]
    pub link: LinkConfig,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PipelineConfig {
    /// Capacity of the capture -> segmentation channel, in frame pairs.
    pub queue_pairs: usize,
    /// Threads of the segmentation pool; 0 = one per core.
    pub segment_threads: usize,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        PipelineConfig {
            queue_pairs: 2,
            segment_threads: 0,
        }
    }
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum SegmentMode {
    Fast,
    Exact,
}

impl From<SegmentMode> for crate::segment::Mode {
    fn from(m: SegmentMode) -> Self {
        match m {
            SegmentMode::Fast => crate::segment::Mode::Fast,
            SegmentMode::Exact => crate::segment::Mode::Exact,
        }
    }
}

/// What the pipeline's segmentation stage runs.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "kebab-case")]
pub enum SegmentMethod {
    /// The whole frame as one region; rocks come from height alone.
    WholeFrame,
    /// Mean-shift with edge-supported merging; rocks from image regions.
    MeanShift,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct SegmentConfig {
    /// The pipeline's segmenter (`oresight segment` always runs mean-shift).
    pub method: SegmentMethod,
    /// Mean-shift spatial bandwidth, pixels.
    pub hs: f64,
    /// Mean-shift range bandwidth, L*u*v* units. The paper's (and EDISON's)
    /// 6.5 fuses away every outline whose colour steps by less: on winze
    /// scenes, where ore looks like the ground, most of them (see
    /// ARCHITECTURE.md, "What bounds boundary recall").
    pub hr: f64,
    /// The range bandwidth is at least this many times the frame's own L*
    /// noise, measured on it (a dim lamp's shot noise, grit); 0 = hr alone.
    pub hr_per_noise: f64,
    /// Regions smaller than this (pixels) merge into their closest neighbour.
    pub min_region: u32,
    pub mode: SegmentMode,
}

impl SegmentConfig {
    /// The `[segment]` ranges, also applied to `oresight segment`'s flags
    /// (an `--hs` of 20000 takes 19 GB).
    pub fn validate(&self, path: &Path) -> Result<(), ConfigError> {
        let c = Checker { path };
        c.range("segment.hs", self.hs, 0.5, 64.0)?;
        c.range("segment.hr", self.hr, 0.5, 100.0)?;
        c.range("segment.hr_per_noise", self.hr_per_noise, 0.0, 20.0)?;
        c.range("segment.min_region", self.min_region, 1, 1_000_000)
    }
}

impl Default for SegmentConfig {
    fn default() -> Self {
        SegmentConfig {
            method: SegmentMethod::MeanShift,
            hs: 7.0,
            hr: 1.25,
            hr_per_noise: 0.0,
            min_region: 50,
            mode: SegmentMode::Fast,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct EdgeConfig {
    /// Radius of the differentiation window (2 = 5x5, EDISON's reference).
    pub gradient_window: u32,
    /// Merge two regions when the edge support of their boundary p_r <= t_c.
    pub t_c: f64,
    /// Edge chains shorter than this (pixels, full resolution) count as short.
    pub edge_length_px: u32,
    /// Chains shorter than this are dropped as noise.
    pub min_edge_px: u32,
    /// A boundary pixel is edge-supported with an edge this close (pixels).
    pub boundary_tolerance_px: u32,
    /// Ridge pixels under this (rank, confidence) curve are no edge
    /// candidates; kinds: line, vertical, horizontal, arc, box.
    pub nms: Curve,
    /// Hysteresis: edges start above this curve...
    pub hysteresis_high: Curve,
    /// ...and grow through pixels above this one.
    pub hysteresis_low: Curve,
}

impl EdgeConfig {
    /// The merging stage's parameters.
    pub fn merge_params(&self) -> crate::segment::MergeParams {
        crate::segment::MergeParams {
            edges: EdgeParams {
                radius: self.gradient_window as usize,
                nms: self.nms,
                high: self.hysteresis_high,
                low: self.hysteresis_low,
                min_length: self.min_edge_px as usize,
            },
            tolerance: self.boundary_tolerance_px as usize,
            t_c: self.t_c,
            length: self.edge_length_px,
        }
    }
}

impl Default for EdgeConfig {
    fn default() -> Self {
        EdgeConfig {
            gradient_window: 2,
            t_c: 0.3,
            edge_length_px: 50,
            min_edge_px: 5,
            boundary_tolerance_px: 2,
            nms: EdgeParams::default().nms,
            hysteresis_high: EdgeParams::default().high,
            hysteresis_low: EdgeParams::default().low,
        }
    }
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum FloorMode {
    Auto,
    Fixed,
    Points,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct FloorConfig {
    pub mode: FloorMode,
    /// `fixed`: unit normal (RGB frame, towards the cameras) and distance of
    /// the camera from the floor, metres: height(X) = normal . X + d_m.
    #[serde(deserialize_with = "crate::serde_exact::option_array")]
    pub normal: Option<[f64; 3]>,
    pub d_m: Option<f64>,
    /// `points`: ToF pixel positions `[col, row]` of the floor marks.
    pub marks_px: Vec<[u32; 2]>,
    /// `points`: 3D positions of floor marks in the RGB frame, metres
    /// (surveyed, or read off a cloud); used with or instead of `marks_px`.
    pub marks_m: Vec<[f64; 3]>,
    /// `auto`: a point within this distance of the plane is an inlier.
    pub ransac_threshold_m: f64,
    pub ransac_iterations: u32,
}

impl FloorConfig {
    /// The `[floor]` section of a fixed plane, as `oresight fit-floor`
    /// writes it for a config.
    pub fn fixed_section(normal: [f64; 3], d_m: f64) -> Result<String, toml::ser::Error> {
        #[derive(Serialize)]
        struct Fixed {
            mode: FloorMode,
            normal: [f64; 3],
            d_m: f64,
        }
        #[derive(Serialize)]
        struct Section {
            floor: Fixed,
        }
        toml::to_string(&Section {
            floor: Fixed {
                mode: FloorMode::Fixed,
                normal,
                d_m,
            },
        })
    }
}

impl Default for FloorConfig {
    fn default() -> Self {
        FloorConfig {
            mode: FloorMode::Auto,
            normal: None,
            d_m: None,
            marks_px: Vec::new(),
            marks_m: Vec::new(),
            ransac_threshold_m: 0.02,
            ransac_iterations: 200,
        }
    }
}

struct Checker<'a> {
    path: &'a Path,
}

impl Checker<'_> {
    fn range<T: PartialOrd + std::fmt::Display + Copy>(
        &self,
        key: &str,
        v: T,
        lo: T,
        hi: T,
    ) -> Result<(), ConfigError> {
        // NaN fails both comparisons, so it is out of range too.
        if v >= lo && v <= hi {
            Ok(())
        } else {
            Err(ConfigError::Range {
                path: self.path.to_path_buf(),
                key: key.to_string(),
                value: v.to_string(),
                msg: format!("allowed range is {lo} to {hi}"),
            })
        }
    }
    fn fail(&self, key: &str, value: String, msg: &str) -> ConfigError {
        ConfigError::Range {
            path: self.path.to_path_buf(),
            key: key.to_string(),
            value,
            msg: msg.into(),
        }
    }
}

impl Config {
    fn validate_cameras(&self, c: &Checker) -> Result<(), ConfigError> {
        for (role, cam) in [
            (CameraRole::Rgb, &self.source.rgb),
            (CameraRole::Tof, &self.source.tof),
        ] {
            let k = |f: &str| format!("{}.{f}", role.key());
            let s = cam.resolve(role);
            if s.camera.trim().is_empty() {
                return Err(c.fail(&k("camera"), "\"\"".into(), "kind = \"cameras\" needs the camera's serial number, Aravis device id or IP address (`oresight cameras` lists them)"));
            }
            let formats: &[&str] = match role {
                CameraRole::Rgb => &["BayerRG8", "RGB8"],
                CameraRole::Tof => &["Coord3D_ABCY16"],
            };
            if !formats.contains(&s.pixel_format.as_str()) {
                return Err(c.fail(
                    &k("pixel_format"),
                    format!("{:?}", s.pixel_format),
                    &format!("must be one of {formats:?}"),
                ));
            }
            c.range(&k("width"), s.width, 16, 8192)?;
            c.range(&k("height"), s.height, 16, 8192)?;
            c.range(&k("offset_x"), s.offset_x, 0, 8192)?;
            c.range(&k("offset_y"), s.offset_y, 0, 8192)?;
            if let Some(e) = s.exposure_us {
                c.range(&k("exposure_us"), e, 1.0, 10_000_000.0)?;
            }
            if let Some(g) = s.gain_db {
                c.range(&k("gain_db"), g, 0.0, 48.0)?;
            }
            c.range(&k("frame_rate_hz"), s.frame_rate_hz, 0.1, 200.0)?;
            c.range(&k("packet_size"), s.packet_size, 576, 65000)?;
            c.range(&k("packet_delay_ns"), s.packet_delay_ns, 0, 1_000_000_000)?;
            c.range(
                &k("socket_buffer_bytes"),
                s.socket_buffer_bytes,
                65536,
                1 << 30,
            )?;
            c.range(&k("buffers"), s.buffers, 2, 256)?;
        }
        let l = &self.source.link;
        c.range(
            "source.link.pair_tolerance_ms",
            l.pair_tolerance_ms,
            0.1,
            1000.0,
        )?;
        c.range("source.link.lost_after_ms", l.lost_after_ms, 100, 600_000)?;
        c.range("source.link.retry_min_ms", l.retry_min_ms, 10, 600_000)?;
        c.range(
            "source.link.retry_max_ms",
            l.retry_max_ms,
            l.retry_min_ms,
            3_600_000,
        )?;
        Ok(())
    }

    pub fn parse(path: &Path, text: &str) -> Result<Config, ConfigError> {
        let mut cfg: Config = toml::from_str(text).map_err(|e| ConfigError::Parse {
            path: path.to_path_buf(),
            msg: e.to_string(),
        })?;
        cfg.validate(path)?;
        let base = path.parent().unwrap_or(Path::new("."));
        cfg.resolve_paths(base);
        Ok(cfg)
    }

    /// The configuration built into the binary (config/oresight.toml as
    /// shipped), its relative paths resolved against the first folder that
    /// holds its calibration: `$ORESIGHT_DATA_DIR/config` as packaged, the
    /// source tree's `config/` otherwise. What `run` uses when no file exists.
    pub fn builtin() -> Result<Config, ConfigError> {
        let dirs = [
            option_env!("ORESIGHT_DATA_DIR").map(|d| Path::new(d).join("config")),
            Some(Path::new(env!("CARGO_MANIFEST_DIR")).join("config")),
            Some(PathBuf::from("/usr/share/oresight/config")),
        ];
        let base = dirs
            .iter()
            .flatten()
            .find(|d| d.join("calibration.toml").is_file())
            .or(dirs[1].as_ref())
            .cloned()
            .unwrap_or_default();
        Config::parse(&base.join("oresight.toml"), BUILTIN)
    }

    /// What is allowed but unwise, for the log: a password in a file that
    /// others can read, a listener open beyond this machine.
    pub fn warnings(&self, path: &Path) -> Vec<String> {
        let mut w = Vec::new();
        if let Some(m) = &self.publish.mqtt {
            if m.password.is_some() {
                use std::os::unix::fs::PermissionsExt;
                if let Ok(meta) = std::fs::metadata(path) {
                    let mode = meta.permissions().mode();
                    if mode & 0o077 != 0 {
                        w.push(format!(
                            "config {}: publish.mqtt.password is in a file others can read (mode {:o}); chmod 600 it, or move the password to publish.mqtt.password_file",
                            path.display(),
                            mode & 0o777
                        ));
                    }
                }
            }
        }
        let open = |a: &std::net::SocketAddr| !a.ip().is_loopback();
        for (key, addr) in [
            (
                "publish.tcp.listen",
                self.publish
                    .tcp
                    .as_ref()
                    .filter(|c| c.enabled)
                    .map(|c| c.listen),
            ),
            (
                "publish.http.listen",
                self.publish
                    .http
                    .as_ref()
                    .filter(|c| c.enabled)
                    .map(|c| c.listen),
            ),
        ] {
            if let Some(a) = addr.filter(open) {
                w.push(format!("{key} = {a}: reachable from the network (read-only, no authentication); keep it on the control network"));
            }
        }
        w
    }

    pub fn load(path: &Path) -> Result<Config, ConfigError> {
        let text = crate::textfile::read_bounded(path, crate::textfile::MAX_TOML_BYTES).map_err(
            |source| ConfigError::Io {
                path: path.to_path_buf(),
                source,
            },
        )?;
        Config::parse(path, &text)
    }

    fn resolve_paths(&mut self, base: &Path) {
        let fix = |p: &mut PathBuf| {
            if p.is_relative() {
                *p = base.join(&*p);
            }
        };
        fix(&mut self.calibration);
        if let Some(p) = self.source.replay.as_mut() {
            fix(p);
        }
        if let Some(p) = self.publish.results_file.as_mut() {
            fix(p);
        }
        if let Some(p) = self.publish.recording.as_mut() {
            fix(p);
        }
        if let Some(m) = self.publish.mqtt.as_mut() {
            if let Some(p) = m.password_file.as_mut() {
                fix(p);
            }
            if let Some(t) = m.tls.as_mut() {
                fix(&mut t.ca_file);
                for p in [t.client_cert.as_mut(), t.client_key.as_mut()]
                    .into_iter()
                    .flatten()
                {
                    fix(p);
                }
            }
        }
    }

    pub fn validate(&self, path: &Path) -> Result<(), ConfigError> {
        let c = Checker { path };
        if self.source.kind == SourceKind::Replay && self.source.replay.is_none() {
            return Err(c.fail(
                "source.replay",
                "(missing)".into(),
                "kind = \"replay\" needs a recording directory",
            ));
        }
        if self.source.kind == SourceKind::Cameras {
            self.validate_cameras(&c)?;
        }
        c.range("pipeline.queue_pairs", self.pipeline.queue_pairs, 1, 64)?;
        c.range(
            "pipeline.segment_threads",
            self.pipeline.segment_threads,
            0,
            256,
        )?;
        self.segment.validate(path)?;
        self.validate_edges(&c)?;
        self.validate_floor(&c)?;
        self.validate_classify(&c)?;
        self.validate_publish(&c)
    }

    /// `[edges]`: the detector's window and curves, and merging.
    fn validate_edges(&self, c: &Checker) -> Result<(), ConfigError> {
        c.range("edges.gradient_window", self.edges.gradient_window, 1, 5)?;
        c.range("edges.t_c", self.edges.t_c, 0.0, 1.0)?;
        for (keys, curve) in [
            (["edges.nms.rank", "edges.nms.confidence"], &self.edges.nms),
            (
                [
                    "edges.hysteresis_high.rank",
                    "edges.hysteresis_high.confidence",
                ],
                &self.edges.hysteresis_high,
            ),
            (
                [
                    "edges.hysteresis_low.rank",
                    "edges.hysteresis_low.confidence",
                ],
                &self.edges.hysteresis_low,
            ),
        ] {
            // Zero would make a line or arc degenerate.
            c.range(keys[0], curve.rank, 0.001, 1.0)?;
            c.range(keys[1], curve.confidence, 0.001, 1.0)?;
        }
        c.range("edges.edge_length_px", self.edges.edge_length_px, 1, 10_000)?;
        c.range("edges.min_edge_px", self.edges.min_edge_px, 1, 10_000)?;
        c.range(
            "edges.boundary_tolerance_px",
            self.edges.boundary_tolerance_px,
            0,
            5,
        )?;
        Ok(())
    }

    /// `[floor]`: each mode has what it needs.
    fn validate_floor(&self, c: &Checker) -> Result<(), ConfigError> {
        let f = &self.floor;
        c.range("floor.ransac_threshold_m", f.ransac_threshold_m, 0.001, 0.5)?;
        c.range("floor.ransac_iterations", f.ransac_iterations, 10, 100_000)?;
        if let Some(n) = f.normal {
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            // Written so that NaN fails it too.
            if !(n.iter().all(|v| v.is_finite()) && (len - 1.0).abs() <= 1e-3) {
                return Err(c.fail(
                    "floor.normal",
                    format!("{n:?}"),
                    "must be a unit vector of finite numbers",
                ));
            }
        }
        if let Some(d) = f.d_m {
            c.range("floor.d_m", d, 0.1, 50.0)?;
        }
        if f.mode == FloorMode::Fixed {
            f.normal.ok_or_else(|| {
                c.fail(
                    "floor.normal",
                    "(missing)".into(),
                    "mode = \"fixed\" needs a normal",
                )
            })?;
            let d = f.d_m.ok_or_else(|| {
                c.fail(
                    "floor.d_m",
                    "(missing)".into(),
                    "mode = \"fixed\" needs d_m",
                )
            })?;
            c.range("floor.d_m", d, 0.1, 50.0)?;
        }
        if f.mode == FloorMode::Points && f.marks_px.len() + f.marks_m.len() < 3 {
            return Err(c.fail(
                "floor.marks_px",
                format!("{} + {} marks", f.marks_px.len(), f.marks_m.len()),
                "mode = \"points\" needs at least 3 marked floor points (marks_px and marks_m together)",
            ));
        }
        if f.marks_m.iter().flatten().any(|v| !v.is_finite()) {
            return Err(c.fail(
                "floor.marks_m",
                format!("{:?}", f.marks_m),
                "every coordinate must be a finite number",
            ));
        }
        Ok(())
    }

    /// `[classify]`: the thresholds, and the flanks under the height threshold.
    fn validate_classify(&self, c: &Checker) -> Result<(), ConfigError> {
        let k = &self.classify;
        c.range(
            "classify.height_threshold_m",
            k.height_threshold_m,
            0.01,
            5.0,
        )?;
        c.range(
            "classify.height_per_floor_rms",
            k.height_per_floor_rms,
            0.0,
            50.0,
        )?;
        c.range(
            "classify.flank_min_height_m",
            k.flank_min_height_m,
            0.0,
            5.0,
        )?;
        if k.flank_min_height_m >= k.height_threshold_m {
            return Err(c.fail(
                "classify.flank_min_height_m",
                k.flank_min_height_m.to_string(),
                "must be below classify.height_threshold_m: flanks are the part of a rock under the threshold",
            ));
        }
        c.range(
            "classify.height_percentile",
            k.height_percentile,
            50.0,
            100.0,
        )?;
        c.range("classify.min_points", k.min_points, 1, 1_000_000)?;
        c.range("classify.grid_px", k.grid_px, 1, 64)?;
        c.range("classify.pile_relief_ratio", k.pile_relief_ratio, 1.0, 20.0)?;
        c.range(
            "classify.edge_short_ratio_pile",
            k.edge_short_ratio_pile,
            0.0,
            1.0,
        )?;
        if let Some(a) = k.grizzly_aperture_m {
            c.range("classify.grizzly_aperture_m", a, 0.01, 5.0)?;
        }
        c.range(
            "classify.no_depth_min_area_m2",
            k.no_depth_min_area_m2,
            0.0,
            25.0,
        )?;
        for b in &k.no_depth_ignore_px {
            if b[0] >= b[2] || b[1] >= b[3] {
                return Err(c.fail(
                    "classify.no_depth_ignore_px",
                    format!("{b:?}"),
                    "each box is [x0, y0, x1, y1] with x0 < x1 and y0 < y1 (RGB pixels, inclusive-exclusive)",
                ));
            }
        }
        Ok(())
    }

    fn validate_publish(&self, c: &Checker) -> Result<(), ConfigError> {
        let p = &self.publish;
        if let Some(t) = &p.tcp {
            c.range("publish.tcp.client_queue", t.client_queue, 1, 100_000)?;
            c.range(
                "publish.tcp.client_timeout_ms",
                t.client_timeout_ms,
                100,
                3_600_000,
            )?;
            if t.send_buffer_bytes != 0 {
                c.range(
                    "publish.tcp.send_buffer_bytes",
                    t.send_buffer_bytes,
                    1024,
                    1 << 28,
                )?;
            }
        }
        if let Some(h) = &p.http {
            c.range(
                "publish.http.stale_after_ms",
                h.stale_after_ms,
                100,
                3_600_000,
            )?;
            c.range("publish.http.client_queue", h.client_queue, 1, 100_000)?;
            c.range("publish.http.overlay_shrink", h.overlay_shrink, 1, 16)?;
        }
        if let Some(m) = &p.mqtt {
            if m.broker.trim().is_empty() {
                return Err(c.fail(
                    "publish.mqtt.broker",
                    "\"\"".into(),
                    "needs the broker's host name or address",
                ));
            }
            c.range("publish.mqtt.port", m.port, 1, 65535)?;
            c.range("publish.mqtt.qos", m.qos, 0, 2)?;
            c.range("publish.mqtt.keep_alive_s", m.keep_alive_s, 5, 3600)?;
            c.range("publish.mqtt.queue", m.queue, 1, 100_000)?;
            c.range("publish.mqtt.retry_ms", m.retry_ms, 10, 600_000)?;
            let t = &m.topic_prefix;
            if t.is_empty()
                || t.contains(['#', '+', '\0'])
                || t.starts_with('/')
                || t.ends_with('/')
            {
                return Err(c.fail(
                    "publish.mqtt.topic_prefix",
                    format!("{t:?}"),
                    "must be a topic path such as \"oresight/<site>/<winze>\": no wildcards (# +), no leading or trailing /",
                ));
            }
            if m.password.is_some() && m.password_file.is_some() {
                return Err(c.fail(
                    "publish.mqtt.password",
                    "(set)".into(),
                    "set password or password_file, not both",
                ));
            }
            if (m.password.is_some() || m.password_file.is_some()) && m.username.is_none() {
                return Err(c.fail(
                    "publish.mqtt.username",
                    "(missing)".into(),
                    "a password needs a username",
                ));
            }
        }
        Ok(())
    }

    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("config serialises")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str =
        "calibration = \"c.toml\"\n[source]\nkind = \"replay\"\nreplay = \"rec\"\n";

    #[test]
    fn minimal_config_gets_defaults_and_resolved_paths() {
        let c = Config::parse(Path::new("/etc/oresight/oresight.toml"), MINIMAL).unwrap();
        assert_eq!(c.segment.hs, 7.0);
        assert_eq!(c.calibration, PathBuf::from("/etc/oresight/c.toml"));
        assert_eq!(c.source.replay, Some(PathBuf::from("/etc/oresight/rec")));
    }

    #[test]
    fn unknown_key_is_named() {
        let text = format!("{MINIMAL}[segment]\nhss = 7.0\n");
        let e = Config::parse(Path::new("x.toml"), &text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("hss") && e.contains("x.toml"), "{e}");
    }

    #[test]
    fn out_of_range_value_names_key_and_range() {
        let text = format!("{MINIMAL}[segment]\nhs = -1.0\n");
        let e = Config::parse(Path::new("x.toml"), &text)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("`segment.hs`") && e.contains("allowed range"),
            "{e}"
        );
        let text = format!("{MINIMAL}[edges]\nt_c = 1.5\n");
        let e = Config::parse(Path::new("x.toml"), &text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`edges.t_c`"), "{e}");
    }

    #[test]
    fn no_depth_boxes_must_have_their_corners_in_order() {
        let parse = |keys: &str| {
            Config::parse(
                Path::new("x.toml"),
                &format!("{MINIMAL}[classify]\n{keys}\n"),
            )
            .map(|c| c.classify.no_depth_ignore_px)
            .map_err(|e| e.to_string())
        };
        assert_eq!(
            parse("no_depth_ignore_px = [[40, 600, 540, 950]]"),
            Ok(vec![[40, 600, 540, 950]])
        );
        let e = parse("no_depth_ignore_px = [[40, 600, 540, 950], [540, 10, 40, 20]]").unwrap_err();
        assert!(
            e.contains("`classify.no_depth_ignore_px`") && e.contains("x0 < x1"),
            "{e}"
        );
        let e = parse("no_depth_ignore_px = [[1, 2, 3]]").unwrap_err();
        assert!(e.contains("no_depth_ignore_px"), "{e}");
        let e = parse("no_depth_min_area_m2 = -1").unwrap_err();
        assert!(e.contains("`classify.no_depth_min_area_m2`"), "{e}");
    }

    #[test]
    fn flank_height_must_lie_below_the_rock_threshold() {
        let parse = |keys: &str| {
            Config::parse(
                Path::new("x.toml"),
                &format!("{MINIMAL}[classify]\n{keys}\n"),
            )
            .map(|c| c.classify.flank_min_height_m)
            .map_err(|e| e.to_string())
        };
        assert_eq!(parse("flank_min_height_m = 0.025"), Ok(0.025));
        let e = parse("flank_min_height_m = 0.08").unwrap_err();
        assert!(
            e.contains("`classify.flank_min_height_m`") && e.contains("height_threshold_m"),
            "{e}"
        );
        assert_eq!(
            parse("height_threshold_m = 0.1\nflank_min_height_m = 0.08"),
            Ok(0.08)
        );
        let e = parse("flank_min_height_m = -0.01").unwrap_err();
        assert!(e.contains("allowed range"), "{e}");
    }

    #[test]
    fn decision_curves_are_validated() {
        let parse = |curve: &str| {
            Config::parse(Path::new("x.toml"), &format!("{MINIMAL}[edges]\n{curve}\n"))
                .map(|c| c.edges)
                .map_err(|e| e.to_string())
        };
        let ok =
            parse(r#"hysteresis_low = { kind = "line", rank = 0.8, confidence = 0.7 }"#).unwrap();
        assert_eq!(
            ok.hysteresis_low.kind,
            crate::segment::edges::CurveKind::Line
        );
        let e = parse(r#"nms = { kind = "box", rank = 0.0, confidence = 0.5 }"#).unwrap_err();
        assert!(
            e.contains("`edges.nms.rank`") && e.contains("allowed range"),
            "{e}"
        );
        let e = parse(r#"hysteresis_high = { kind = "ellipse", rank = 0.9, confidence = 0.9 }"#)
            .unwrap_err();
        assert!(e.contains("ellipse") && e.contains("arc"), "{e}");
        let e = parse(r#"hysteresis_high = { kind = "box", rank = 0.9 }"#).unwrap_err();
        assert!(e.contains("confidence"), "{e}");
    }

    #[test]
    fn wrong_type_is_named() {
        let text = format!("{MINIMAL}[classify]\nmin_points = \"many\"\n");
        let e = Config::parse(Path::new("x.toml"), &text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("min_points"), "{e}");
    }

    #[test]
    fn fixed_floor_needs_a_plane() {
        let text = format!("{MINIMAL}[floor]\nmode = \"fixed\"\n");
        let e = Config::parse(Path::new("x.toml"), &text)
            .unwrap_err()
            .to_string();
        assert!(e.contains("floor.normal"), "{e}");
    }
}

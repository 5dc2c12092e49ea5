//! The calibration file (`config/calibration.toml`, or a recording's
//! `truth/calibration.toml` as it is): top-level `K`, `dist`, `R`, `t_mm`
//! in the recording format's units, plus oresight's own optional fields.
//! Loading validates it, and every error names the field at fault.

use super::model::Calibration;
use nalgebra::{Matrix3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    #[error("calibration file {path}: cannot read")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("calibration file {path}: {msg}")]
    Parse { path: PathBuf, msg: String },
    #[error("calibration file {path}: field `{field}`: {msg}")]
    Field {
        path: PathBuf,
        field: &'static str,
        msg: String,
    },
}

/// The file as written and read. Unknown fields are allowed (writers may add).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CalibrationFile {
    #[serde(rename = "K", deserialize_with = "crate::serde_exact::matrix3")]
    pub k: [[f64; 3]; 3],
    #[serde(deserialize_with = "crate::serde_exact::distortion5")]
    pub dist: [f64; 5],
    #[serde(rename = "R", deserialize_with = "crate::serde_exact::matrix3")]
    pub r: [[f64; 3]; 3],
    #[serde(deserialize_with = "crate::serde_exact::array")]
    pub t_mm: [f64; 3],
    /// RGB image size `[width, height]` the intrinsics were estimated for.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "crate::serde_exact::option_array"
    )]
    pub image_size: Option<[u32; 2]>,
    /// How `calibrate` made it; absent in hand-written and truth files.
    #[serde(default, flatten, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<Provenance>,
}

/// What `oresight calibrate` adds: the evidence behind the numbers.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Provenance {
    /// RMS reprojection error of the RGB intrinsics, pixels.
    pub rms_px: f64,
    /// RMS error of the ToF circle centres mapped into the RGB image, pixels.
    pub rig_rms_px: f64,
    pub views_used: usize,
    pub points_used: usize,
    /// ToF-RGB correspondences the rig pose rests on.
    pub rig_points_used: usize,
    /// UTC, RFC 3339.
    pub created: String,
    /// The build that made it (`build_info::BUILD`); absent in older files.
    #[serde(default)]
    pub build: String,
    pub rgb_serial: String,
    pub tof_serial: String,
    pub board: String,
    /// One standard deviation of each estimate.
    pub sigma: Sigmas,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Sigmas {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub dist: [f64; 5],
    pub rotation_deg: f64,
    pub translation_mm: f64,
}

fn mat3(m: &[[f64; 3]; 3]) -> Matrix3<f64> {
    Matrix3::from_fn(|r, c| m[r][c])
}

/// A matrix as its rows, as the calibration's files write it.
pub(crate) fn rows(m: &Matrix3<f64>) -> [[f64; 3]; 3] {
    std::array::from_fn(|r| std::array::from_fn(|c| m[(r, c)]))
}

impl CalibrationFile {
    pub fn from_calibration(c: &Calibration) -> Self {
        let r = c.tof_to_rgb.rotation.to_rotation_matrix();
        let t = c.tof_to_rgb.translation.vector * 1000.0;
        CalibrationFile {
            k: rows(&c.rgb.k),
            dist: c.rgb.dist.to_array(),
            r: rows(r.matrix()),
            t_mm: [t.x, t.y, t.z],
            image_size: c.image_size.map(|(w, h)| [w, h]),
            provenance: None,
        }
    }

    /// Checks the values and builds the model; `path` only names the file in errors.
    pub fn validate(&self, path: &Path) -> Result<Calibration, CalibrationError> {
        let bad = |field: &'static str, msg: String| CalibrationError::Field {
            path: path.to_path_buf(),
            field,
            msg,
        };
        let k = mat3(&self.k);
        let r = mat3(&self.r);
        for (field, values) in [
            ("K", k.as_slice()),
            ("dist", &self.dist[..]),
            ("R", r.as_slice()),
            ("t_mm", &self.t_mm[..]),
        ] {
            if let Some(v) = values.iter().find(|v| !v.is_finite()) {
                return Err(bad(
                    field,
                    format!("holds {v}: every value must be a finite number"),
                ));
            }
        }
        if k[(0, 0)] <= 0.0 || k[(1, 1)] <= 0.0 {
            return Err(bad(
                "K",
                format!(
                    "focal lengths fx={} and fy={} must be positive",
                    k[(0, 0)],
                    k[(1, 1)]
                ),
            ));
        }
        if k[(1, 0)] != 0.0 || k[(2, 0)] != 0.0 || k[(2, 1)] != 0.0 || k[(2, 2)] != 1.0 {
            return Err(bad(
                "K",
                "must be upper triangular with K[2] = [0, 0, 1]".into(),
            ));
        }
        if let Some([w, h]) = self.image_size {
            if w == 0 || h == 0 {
                return Err(bad(
                    "image_size",
                    "width and height must be positive".into(),
                ));
            }
            let (cx, cy) = (k[(0, 2)], k[(1, 2)]);
            if cx < 0.0 || cy < 0.0 || cx > w as f64 || cy > h as f64 {
                return Err(bad(
                    "K",
                    format!("principal point ({cx}, {cy}) lies outside the {w}x{h} image"),
                ));
            }
        }
        let ortho = (r.transpose() * r - Matrix3::identity()).abs().max();
        if ortho > 1e-4 || (r.determinant() - 1.0).abs() > 1e-4 {
            return Err(bad(
                "R",
                format!(
                    "not a rotation (|R^T R - I| = {ortho:.2e}, det = {:.6})",
                    r.determinant()
                ),
            ));
        }
        let rot = Rotation3::from_matrix_eps(&r, 1e-9, 100, Rotation3::identity());
        let mut cal = Calibration::new(k, self.dist, rot, Vector3::from(self.t_mm) / 1000.0);
        cal.image_size = self.image_size.map(|[w, h]| (w, h));
        Ok(cal)
    }
}

pub fn parse_calibration(path: &Path, text: &str) -> Result<Calibration, CalibrationError> {
    // The package installs a placeholder of comments only: say what to do.
    if text
        .lines()
        .all(|l| l.trim().is_empty() || l.trim_start().starts_with('#'))
    {
        return Err(CalibrationError::Parse {
            path: path.to_path_buf(),
            msg: "holds no calibration yet (only comments): calibrate the rig with `oresight calibrate` (docs/service.md, \"Calibrate\") and write its output here".into(),
        });
    }
    let file: CalibrationFile = toml::from_str(text).map_err(|e| CalibrationError::Parse {
        path: path.to_path_buf(),
        msg: e.to_string(),
    })?;
    file.validate(path)
}

pub fn load_calibration(path: &Path) -> Result<Calibration, CalibrationError> {
    let text =
        crate::textfile::read_bounded(path, crate::textfile::MAX_TOML_BYTES).map_err(|source| {
            CalibrationError::Io {
                path: path.to_path_buf(),
                source,
            }
        })?;
    parse_calibration(path, &text)
}

pub fn calibration_toml(c: &Calibration) -> String {
    toml::to_string(&CalibrationFile::from_calibration(c)).expect("calibration serialises")
}

/// Writes a calibration file; a file that would not load back is an error.
pub fn write_calibration(path: &Path, file: &CalibrationFile) -> Result<(), CalibrationError> {
    let text = toml::to_string(file).map_err(|e| CalibrationError::Parse {
        path: path.to_path_buf(),
        msg: e.to_string(),
    })?;
    parse_calibration(path, &text)?;
    std::fs::write(path, text).map_err(|source| CalibrationError::Io {
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
K = [[1740.0, 0.0, 1024.0], [0.0, 1740.0, 768.0], [0.0, 0.0, 1.0]]
dist = [-0.12, 0.05, 0.0002, -0.0001, 0.0]
R = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
t_mm = [0.0, 65.0, 0.0]
rms_px = 0.3
"#;

    #[test]
    fn spec_example_loads_and_keeps_units() {
        let c = parse_calibration(Path::new("c.toml"), GOOD).unwrap();
        assert_eq!(c.tof_to_rgb.translation.vector.y, 0.065);
        let back = CalibrationFile::from_calibration(&c);
        assert!((back.t_mm[1] - 65.0).abs() < 1e-9);
    }

    #[test]
    fn bad_fields_are_named() {
        let not_rotation =
            GOOD.replace("[[1.0, 0.0, 0.0], [0.0, 1.0", "[[2.0, 0.0, 0.0], [0.0, 1.0");
        let e = parse_calibration(Path::new("c.toml"), &not_rotation)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`R`") && e.contains("c.toml"), "{e}");
        let neg_f = GOOD.replace("[[1740.0", "[[-1740.0");
        let e = parse_calibration(Path::new("c.toml"), &neg_f)
            .unwrap_err()
            .to_string();
        assert!(e.contains("`K`"), "{e}");
        let missing = GOOD.replace("t_mm", "t_m");
        let e = parse_calibration(Path::new("c.toml"), &missing)
            .unwrap_err()
            .to_string();
        assert!(e.contains("t_mm"), "{e}");
    }
}

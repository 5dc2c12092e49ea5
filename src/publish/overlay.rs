//! A picture of each result for people: the RGB frame shrunk, with the
//! outline of every region (ore green, pile orange), a cross at each crack
//! point (projected through the RGB intrinsics), a magenta box round each
//! patch the ToF camera returned nothing from and, for the operators'
//! view, each rock's height beside it.

use super::{Processed, PublishError, Sink};
use crate::calib::Intrinsics;
use crate::result::RockClass;
use image::{imageops, Rgb, RgbImage};
use nalgebra::Point3;
use std::path::{Path, PathBuf};

pub const ORE: Rgb<u8> = Rgb([40, 230, 60]);
pub const PILE: Rgb<u8> = Rgb([255, 150, 0]);
pub const CRACK: Rgb<u8> = Rgb([255, 30, 30]);
pub const NO_DEPTH: Rgb<u8> = Rgb([255, 40, 255]);

/// Draws the overlay of one processed frame at 1/`shrink` of full size.
pub fn draw(rgb: &RgbImage, frame: &Processed, intr: &Intrinsics, shrink: u32) -> RgbImage {
    let (w, h) = rgb.dimensions();
    let mut out = imageops::resize(rgb, w / shrink, h / shrink, imageops::FilterType::Triangle);
    let class_of: std::collections::HashMap<u16, RockClass> = frame
        .result
        .regions
        .iter()
        .map(|r| (r.id as u16, r.class))
        .collect();
    let at = |x: u32, y: u32| frame.labels.at(x, y);
    let (ow, oh) = out.dimensions();
    for y in 0..oh {
        for x in 0..ow {
            // An output pixel is on an outline when its block of source
            // pixels holds more than one label.
            let (x0, y0) = (x * shrink, y * shrink);
            let first = at(x0, y0);
            let mut edge_label = None;
            'block: for dy in 0..=shrink {
                for dx in 0..=shrink {
                    let (sx, sy) = ((x0 + dx).min(w - 1), (y0 + dy).min(h - 1));
                    let l = at(sx, sy);
                    if l != first {
                        edge_label = Some(if first > 0 { first } else { l });
                        break 'block;
                    }
                }
            }
            if let Some(l) = edge_label {
                let c = if class_of.get(&l) == Some(&RockClass::Pile) {
                    PILE
                } else {
                    ORE
                };
                out.put_pixel(x, y, c);
            }
        }
    }
    for n in &frame.result.no_depth {
        let [x0, y0, x1, y1] = n.bbox_px.map(|v| v as f64 / shrink as f64);
        for (a, b, c, d) in [
            (x0, y0, x1, y0),
            (x1, y0, x1, y1),
            (x1, y1, x0, y1),
            (x0, y1, x0, y0),
        ] {
            crate::draw::line(&mut out, a, b, c, d, NO_DEPTH);
        }
        crate::draw::text(
            &mut out,
            x0 as i64 + 2,
            y0 as i64 + 2,
            "no depth",
            1,
            NO_DEPTH,
        );
    }
    for r in &frame.result.regions {
        let p = Point3::from(r.crack_point_m).cast::<f64>();
        if let Some(px) = intr.project(&p) {
            let (cx, cy) = ((px.x / shrink as f64) as i64, (px.y / shrink as f64) as i64);
            for d in -6i64..=6 {
                for (x, y) in [(cx + d, cy), (cx, cy + d)] {
                    if x >= 0 && y >= 0 && x < ow as i64 && y < oh as i64 {
                        out.put_pixel(x as u32, y as u32, CRACK);
                    }
                }
            }
        }
    }
    out
}

/// `draw`, with each rock's height in metres written at its crack point:
/// what the operators' live page shows.
pub fn draw_with_heights(
    rgb: &RgbImage,
    frame: &Processed,
    intr: &Intrinsics,
    shrink: u32,
) -> RgbImage {
    let mut out = draw(rgb, frame, intr, shrink);
    for r in &frame.result.regions {
        let p = Point3::from(r.crack_point_m).cast::<f64>();
        if let Some(px) = intr.project(&p) {
            let (x, y) = (px.x / shrink as f64, px.y / shrink as f64);
            let colour = if r.class == RockClass::Pile {
                PILE
            } else {
                ORE
            };
            let label = format!("{:.2} m", r.height_m);
            crate::draw::text(&mut out, x as i64 + 9, y as i64 - 4, &label, 1, colour);
        }
    }
    out
}

/// `DIR/NNNNNN.jpg`: the overlay of every frame.
pub struct OverlayDir {
    dir: PathBuf,
    intrinsics: Intrinsics,
}

impl OverlayDir {
    pub fn create(dir: &Path, intrinsics: Intrinsics) -> Result<Self, PublishError> {
        std::fs::create_dir_all(dir).map_err(|e| {
            PublishError::caused(
                format!("overlay directory {}", dir.display()),
                "cannot create",
                e,
            )
        })?;
        Ok(OverlayDir {
            dir: dir.to_path_buf(),
            intrinsics,
        })
    }
}

impl Sink for OverlayDir {
    fn name(&self) -> String {
        format!("overlay directory {}", self.dir.display())
    }
    fn kind(&self) -> &'static str {
        "overlays"
    }
    fn publish(&mut self, frame: &std::sync::Arc<Processed>) -> Result<(), PublishError> {
        let Some(pair) = &frame.pair else {
            return Ok(());
        };
        let rgb = &pair.rgb.image;
        let img = draw(rgb, frame, &self.intrinsics, 2);
        let path = self
            .dir
            .join(crate::recording::frame_file(frame.result.frame, "jpg"));
        super::save_whole(&path, |p| img.save(p))
            .map_err(|e| PublishError::caused(self.name(), "cannot write", e))
    }
}

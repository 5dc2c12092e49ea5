//! The calibration's evidence as pictures: each view's detected and
//! reprojected circle centres, the residuals across the image, and the ToF
//! cloud laid over an RGB image with the result. Pure: images in, images out.
//!
//! Colours: green rings = detected centres; red crosses = centres
//! reprojected by the intrinsics; blue crosses = ToF circle centres mapped
//! into the RGB image by the rig transform; orange rings = where the
//! calibration puts the circles of a board the detector missed.

use super::model::Calibration;
use crate::draw::{cross, line, ramp, ring};
use crate::frame::TofCloud;
use image::{imageops, GrayImage, Rgb, RgbImage};
use nalgebra::{Point2, Point3};

pub const DETECTED: Rgb<u8> = Rgb([40, 220, 60]);
pub const REPROJECTED: Rgb<u8> = Rgb([235, 40, 40]);
pub const FROM_TOF: Rgb<u8> = Rgb([40, 110, 255]);
pub const MISSED: Rgb<u8> = Rgb([255, 170, 0]);

fn grey_to_rgb(g: &GrayImage) -> RgbImage {
    RgbImage::from_fn(g.width(), g.height(), |x, y| {
        let v = g.get_pixel(x, y)[0];
        Rgb([v, v, v])
    })
}

/// The board's neighbourhood in one view, enlarged so a circle is tens of
/// pixels across, with the marks of every point set given.
pub fn view_picture(
    grey: &GrayImage,
    detected: &[Point2<f64>],
    radius_px: f64,
    marks: &[(&[Point2<f64>], Rgb<u8>)],
) -> RgbImage {
    ringed_picture(grey, (detected, DETECTED), radius_px, marks)
}

/// A view whose board the detector missed, around where the calibration
/// puts its circles (rings in `MISSED`): what a person looks at to see
/// why it was missed.
pub fn missed_board_picture(
    grey: &GrayImage,
    predicted: &[Point2<f64>],
    radius_px: f64,
) -> RgbImage {
    ringed_picture(grey, (predicted, MISSED), radius_px, &[])
}

fn ringed_picture(
    grey: &GrayImage,
    (detected, colour): (&[Point2<f64>], Rgb<u8>),
    radius_px: f64,
    marks: &[(&[Point2<f64>], Rgb<u8>)],
) -> RgbImage {
    let (w, h) = (grey.width() as f64, grey.height() as f64);
    let (mut x0, mut y0, mut x1, mut y1) = (w, h, 0.0f64, 0.0f64);
    for p in detected {
        x0 = x0.min(p.x);
        y0 = y0.min(p.y);
        x1 = x1.max(p.x);
        y1 = y1.max(p.y);
    }
    let m = 4.0 * radius_px + 10.0;
    let (x0, y0) = ((x0 - m).max(0.0).floor(), (y0 - m).max(0.0).floor());
    let (x1, y1) = ((x1 + m).min(w - 1.0).ceil(), (y1 + m).min(h - 1.0).ceil());
    let (cw, ch) = (
        (x1 - x0 + 1.0).max(1.0) as u32,
        (y1 - y0 + 1.0).max(1.0) as u32,
    );
    let crop = imageops::crop_imm(grey, x0 as u32, y0 as u32, cw, ch).to_image();
    let scale = (900 / cw.max(ch)).clamp(1, 12);
    let mut out = grey_to_rgb(&imageops::resize(
        &crop,
        cw * scale,
        ch * scale,
        imageops::FilterType::Nearest,
    ));
    let s = scale as f64;
    // Pixel centres sit at integer coordinates; the enlarged pixel's centre
    // is at (i + 0.5) s - 0.5.
    let to = |p: &Point2<f64>| ((p.x - x0 + 0.5) * s - 0.5, (p.y - y0 + 0.5) * s - 0.5);
    for p in detected {
        let (x, y) = to(p);
        ring(&mut out, x, y, (radius_px * s).max(4.0), colour);
    }
    for (pts, c) in marks {
        for p in pts.iter() {
            let (x, y) = to(p);
            cross(&mut out, x, y, 5, *c);
        }
    }
    out
}

/// Detected and reprojected centres of one view.
pub type ViewPoints = (Vec<Point2<f64>>, Vec<Point2<f64>>);

/// The magnification that draws the 95th-percentile residual 20 px long.
pub fn residual_gain(views: &[ViewPoints]) -> f64 {
    let mut r: Vec<f64> = views
        .iter()
        .flat_map(|(d, p)| d.iter().zip(p).map(|(a, b)| (b - a).norm()))
        .filter(|v| v.is_finite())
        .collect();
    if r.is_empty() {
        return 100.0;
    }
    r.sort_by(f64::total_cmp);
    let p95 = r[(r.len() * 95 / 100).min(r.len() - 1)];
    (20.0 / p95.max(1e-6)).clamp(10.0, 10_000.0).round()
}

/// Residual vectors (reprojected - detected), magnified by `gain`, drawn
/// at their place in an image of `size`, one colour per view.
pub fn residual_plot(size: (u32, u32), views: &[ViewPoints], gain: f64) -> RgbImage {
    let shrink = (size.0.max(size.1) as f64 / 1024.0).max(1.0);
    let (w, h) = (
        (size.0 as f64 / shrink) as u32,
        (size.1 as f64 / shrink) as u32,
    );
    let mut out = RgbImage::from_pixel(w, h, Rgb([255, 255, 255]));
    for k in 1..8 {
        let (gx, gy) = (w as f64 * k as f64 / 8.0, h as f64 * k as f64 / 8.0);
        line(&mut out, gx, 0.0, gx, h as f64, Rgb([225, 225, 225]));
        line(&mut out, 0.0, gy, w as f64, gy, Rgb([225, 225, 225]));
    }
    let n = views.len().max(2) as f64 - 1.0;
    for (v, (det, rep)) in views.iter().enumerate() {
        let c = ramp(v as f64 / n);
        for (d, r) in det.iter().zip(rep) {
            let (x, y) = (d.x / shrink, d.y / shrink);
            let e = (r - d) * gain / shrink;
            line(&mut out, x, y, x + e.x, y + e.y, c);
            cross(&mut out, x, y, 1, Rgb([0, 0, 0]));
        }
    }
    out
}

/// Where the ToF camera saw dark: the board's circles in its own eyes.
pub const TOF_DARK: Rgb<u8> = Rgb([255, 0, 255]);

/// The ToF cloud projected into the RGB image by `cal`, within `region`
/// (x0, y0, x1, y1 in RGB pixels, scaled to 1000 px wide) or the whole
/// image. Points the ToF camera saw as dark (the board's circles) are
/// magenta crosses: on a good calibration they sit on the RGB image's
/// circles. Of the others every fourth is drawn, by depth (blue near, red far).
pub fn cloud_overlay(
    rgb: &RgbImage,
    cloud: &TofCloud,
    cal: &Calibration,
    region: Option<[f64; 4]>,
) -> RgbImage {
    let (w, h) = (rgb.width() as f64, rgb.height() as f64);
    let [x0, y0, x1, y1] = region
        .map(|[a, b, c, d]| {
            [
                a.max(0.0).floor(),
                b.max(0.0).floor(),
                c.min(w - 1.0).ceil(),
                d.min(h - 1.0).ceil(),
            ]
        })
        .unwrap_or([0.0, 0.0, w - 1.0, h - 1.0]);
    let (cw, ch) = (
        (x1 - x0 + 1.0).max(1.0) as u32,
        (y1 - y0 + 1.0).max(1.0) as u32,
    );
    let scale = 1000.0 / cw as f64;
    let crop = imageops::crop_imm(rgb, x0 as u32, y0 as u32, cw, ch).to_image();
    let (ow, oh) = (
        (cw as f64 * scale).round().max(1.0) as u32,
        (ch as f64 * scale).round().max(1.0) as u32,
    );
    let filter = if scale > 1.0 {
        imageops::FilterType::Nearest
    } else {
        imageops::FilterType::Triangle
    };
    let mut out = imageops::resize(&crop, ow, oh, filter);
    let top = super::tof::bright_level(&cloud.intensity);
    let pts: Vec<(usize, Point3<f64>)> = cloud
        .valid_points()
        .map(|(i, p)| (i, p.cast::<f64>()))
        .collect();
    let (mut lo, mut hi) = (f64::MAX, f64::MIN);
    for (_, p) in &pts {
        lo = lo.min(p.z);
        hi = hi.max(p.z);
    }
    for (n, (i, p)) in pts.iter().enumerate() {
        let dark = (cloud.intensity[*i] as f64) < 0.4 * top;
        if !dark && n % 4 != 0 {
            continue;
        }
        let Some(px) = cal.rgb.project(&cal.to_rgb(p)) else {
            continue;
        };
        let (x, y) = (
            (px.x - x0 + 0.5) * scale - 0.5,
            (px.y - y0 + 0.5) * scale - 0.5,
        );
        if dark {
            cross(
                &mut out,
                x,
                y,
                (scale / 2.0).clamp(1.0, 4.0) as i64,
                TOF_DARK,
            );
        } else if x >= 0.0 && y >= 0.0 && x < ow as f64 && y < oh as f64 {
            out.put_pixel(x as u32, y as u32, ramp((p.z - lo) / (hi - lo).max(1e-6)));
        }
    }
    out
}

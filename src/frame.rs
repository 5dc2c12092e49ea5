//! Frame types: what the cameras deliver, decoded just enough for the stages.
//!
//! An RGB frame is 8-bit RGB at full resolution; a ToF frame keeps the raw
//! Coord3D_ABCY16 counts as the camera sent them (so a recording stays
//! bit-exact) together with the scale, offset and invalid marker needed to
//! turn them into points. Decoding follows the recording format contract:
//! `mm = raw * scale + offset`, and a C (z) count equal to `invalid_raw`
//! means the pixel has no depth.

use image::RgbImage;
use nalgebra::Point3;
use std::time::Instant;

pub use crate::meta::TofScale;

/// One RGB image as delivered by the Triton (after demosaicing if needed).
#[derive(Clone, Debug)]
pub struct RgbFrame {
    pub frame_id: u64,
    pub ts_ns: u64,
    pub image: RgbImage,
}

impl TofScale {
    /// Raw count of coordinate `axis` (0 = A/x, 1 = B/y, 2 = C/z) for `mm`,
    /// rounded and clamped to the 16-bit range; the inverse of decoding.
    pub fn encode_mm(&self, axis: usize, mm: f32) -> u16 {
        let raw = ((mm - self.offset_mm[axis]) / self.scale_mm[axis]).round();
        raw.clamp(0.0, 65535.0) as u16
    }
}

/// One raw Coord3D_ABCY16 pixel: A (x), B (y), C (z) counts and Y intensity.
pub type Abcy = [u16; 4];

/// One ToF frame: raw counts per pixel, row-major.
#[derive(Clone, Debug)]
pub struct TofFrame {
    pub frame_id: u64,
    pub ts_ns: u64,
    pub width: u32,
    pub height: u32,
    pub raw: Vec<Abcy>,
    pub scale: TofScale,
}

/// A decoded ToF cloud in the ToF camera frame, metres, one entry per pixel.
#[derive(Clone, Debug)]
pub struct TofCloud {
    pub width: u32,
    pub height: u32,
    /// `None` where the camera reported no depth.
    pub points: Vec<Option<Point3<f32>>>,
    /// The Y (intensity) channel, unchanged.
    pub intensity: Vec<u16>,
}

impl TofCloud {
    pub fn valid_points(&self) -> impl Iterator<Item = (usize, Point3<f32>)> + '_ {
        self.points
            .iter()
            .enumerate()
            .filter_map(|(i, p)| p.map(|p| (i, p)))
    }

    pub fn valid_count(&self) -> usize {
        self.points.iter().filter(|p| p.is_some()).count()
    }
}

impl TofFrame {
    /// The point of one raw pixel in metres, or `None` if it has no depth.
    pub fn decode_pixel(&self, px: Abcy) -> Option<Point3<f32>> {
        if px[2] == self.scale.invalid_raw {
            return None;
        }
        let mm =
            |axis: usize| px[axis] as f32 * self.scale.scale_mm[axis] + self.scale.offset_mm[axis];
        Some(Point3::new(mm(0), mm(1), mm(2)) / 1000.0)
    }

    /// Decodes every pixel to metres in the ToF frame (in parallel: 300k
    /// pixels a frame).
    pub fn decode(&self) -> TofCloud {
        use rayon::prelude::*;
        let (mut points, mut intensity) = (Vec::new(), Vec::new());
        self.raw
            .par_iter()
            .map(|&px| (self.decode_pixel(px), px[3]))
            .unzip_into_vecs(&mut points, &mut intensity);
        TofCloud {
            width: self.width,
            height: self.height,
            points,
            intensity,
        }
    }
}

/// A synchronised RGB + ToF pair, the unit every stage works on.
#[derive(Clone, Debug)]
pub struct FramePair {
    /// Sequence number of the pair (the recording's frame index in replay).
    pub index: u64,
    pub rgb: RgbFrame,
    pub tof: TofFrame,
    /// When the later of the two frames reached the daemon: latency is
    /// measured from here to publication.
    pub arrived: Instant,
    /// The cameras' metadata and settings when the pair was taken (shared:
    /// one allocation per camera (re)connection or recording).
    pub meta: std::sync::Arc<crate::meta::RecordingMeta>,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(raw: Vec<Abcy>) -> TofFrame {
        TofFrame {
            frame_id: 0,
            ts_ns: 0,
            width: raw.len() as u32,
            height: 1,
            raw,
            scale: TofScale::default(),
        }
    }

    #[test]
    fn decode_follows_the_recording_format() {
        // mm = raw * 0.25 + offset: A 32768 -> 0 mm, B 30000 -> -692 mm,
        // C 16000 -> 4000 mm; then metres.
        let f = frame(vec![[32768, 30000, 16000, 1234], [1, 2, 65535, 9]]);
        let c = f.decode();
        let p = c.points[0].unwrap();
        assert_eq!(p, Point3::new(0.0, -0.692, 4.0));
        assert!(c.points[1].is_none(), "C == invalid_raw means no depth");
        assert_eq!(c.intensity, vec![1234, 9]);
        assert_eq!(c.valid_count(), 1);
    }

    #[test]
    fn custom_scale_and_offset_are_used() {
        let mut f = frame(vec![[100, 200, 300, 0]]);
        f.scale = TofScale {
            scale_mm: [0.5, 1.0, 2.0],
            offset_mm: [10.0, -20.0, 30.0],
            invalid_raw: 0,
        };
        let p = f.decode().points[0].unwrap();
        assert_eq!(p, Point3::new(0.060, 0.180, 0.630));
    }

    #[test]
    fn encode_inverts_decode_within_a_count() {
        let s = TofScale::default();
        for mm in [-3000.0f32, -0.3, 0.0, 4567.8] {
            let raw = s.encode_mm(0, mm);
            let back = raw as f32 * s.scale_mm[0] + s.offset_mm[0];
            assert!((back - mm).abs() <= 0.125 + 1e-3, "{mm} -> {raw} -> {back}");
        }
    }
}

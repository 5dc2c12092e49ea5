//! RGB segmentation: turns an image into regions (a label per pixel).
//!
//! The mean-shift segmenter and the edge-supported merging land here with
//! their issues. Until then `whole_frame` stands in and says so: it returns
//! the frame as one region, and `classify` splits it by height above the
//! floor, so every result comes from the frame's own data.
//! This module never touches the ToF cloud, the network or the disk.

use image::RgbImage;

/// Regions of one RGB image: `labels[y * width + x]` in `1..=regions`.
#[derive(Clone, Debug, PartialEq)]
pub struct Segmentation {
    pub width: u32,
    pub height: u32,
    pub labels: Vec<u32>,
    pub regions: u32,
    /// Which segmenter produced it (for logs and results).
    pub method: &'static str,
}

impl Segmentation {
    pub fn label(&self, x: u32, y: u32) -> u32 {
        self.labels[(y * self.width + x) as usize]
    }
}

/// The stand-in segmenter: the whole frame as region 1.
pub fn whole_frame(image: &RgbImage) -> Segmentation {
    let (width, height) = image.dimensions();
    Segmentation {
        width,
        height,
        labels: vec![1; (width * height) as usize],
        regions: 1,
        method: "whole-frame",
    }
}

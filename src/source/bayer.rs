//! Bilinear demosaicing of the Triton's BayerRG8 mosaic (R at (0,0), G at
//! (1,0) and (0,1), B at (1,1)).

use image::{GrayImage, RgbImage};
use rayon::prelude::*;

/// The colour a BayerRG8 site records: 0 = R, 1 = G, 2 = B.
pub fn rg8_channel(x: u32, y: u32) -> usize {
    match (x & 1, y & 1) {
        (0, 0) => 0,
        (1, 1) => 2,
        _ => 1,
    }
}

/// Interpolates the two missing channels of every site from the mean of the
/// neighbours (3x3, clamped at the border) that record them.
pub fn demosaic_rg8(raw: &GrayImage) -> RgbImage {
    let (w, h) = raw.dimensions();
    let src = raw.as_raw();
    let mut out = vec![0u8; (w * h * 3) as usize];
    out.par_chunks_mut((w * 3) as usize)
        .enumerate()
        .for_each(|(y, row)| {
            let y = y as u32;
            for x in 0..w {
                let mut sum = [0u32; 3];
                let mut n = [0u32; 3];
                for dy in -1i32..=1 {
                    for dx in -1i32..=1 {
                        let (sx, sy) = (x as i32 + dx, y as i32 + dy);
                        if sx < 0 || sy < 0 || sx >= w as i32 || sy >= h as i32 {
                            continue;
                        }
                        let c = rg8_channel(sx as u32, sy as u32);
                        sum[c] += src[(sy as u32 * w + sx as u32) as usize] as u32;
                        n[c] += 1;
                    }
                }
                let own = rg8_channel(x, y);
                for c in 0..3 {
                    row[(x * 3) as usize + c] = if c == own {
                        src[(y * w + x) as usize]
                    } else if n[c] > 0 {
                        ((sum[c] + n[c] / 2) / n[c]) as u8
                    } else {
                        0
                    };
                }
            }
        });
    RgbImage::from_raw(w, h, out).expect("buffer sized w*h*3")
}

/// Samples an RGB image into a BayerRG8 mosaic (what the camera would send).
pub fn mosaic_rg8(rgb: &RgbImage) -> GrayImage {
    GrayImage::from_fn(rgb.width(), rgb.height(), |x, y| {
        image::Luma([rgb.get_pixel(x, y).0[rg8_channel(x, y)]])
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flat_colour_survives_mosaic_and_demosaic() {
        let rgb = RgbImage::from_pixel(8, 6, image::Rgb([200, 100, 30]));
        let back = demosaic_rg8(&mosaic_rg8(&rgb));
        assert!(back.pixels().all(|p| p.0 == [200, 100, 30]));
    }

    #[test]
    fn sites_keep_their_own_sample() {
        let raw = GrayImage::from_fn(4, 4, |x, y| image::Luma([(x * 10 + y * 40) as u8]));
        let rgb = demosaic_rg8(&raw);
        assert_eq!(rgb.get_pixel(0, 0).0[0], 0);
        assert_eq!(rgb.get_pixel(1, 0).0[1], 10);
        assert_eq!(rgb.get_pixel(1, 1).0[2], 50);
    }
}

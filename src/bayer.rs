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
///
/// Inside the image every site of one parity has the same neighbours: two
/// or four of each missing colour, so the means are fixed sums and shifts
/// (the same rounding as the general mean, `(sum + n/2) / n`). Only the
/// border sites take the general path; it was a quarter of a replay's CPU
/// time when every site did.
pub fn demosaic_rg8(raw: &GrayImage) -> RgbImage {
    let (w, h) = (raw.width() as usize, raw.height() as usize);
    let src = raw.as_raw();
    let mut out = vec![0u8; w * h * 3];
    out.par_chunks_mut(w * 3).enumerate().for_each(|(y, row)| {
        if y == 0 || y + 1 >= h || w < 3 {
            for x in 0..w {
                row[x * 3..x * 3 + 3].copy_from_slice(&site(src, w, h, x, y));
            }
            return;
        }
        let (up, mid, down) = (
            &src[(y - 1) * w..y * w],
            &src[y * w..(y + 1) * w],
            &src[(y + 1) * w..(y + 2) * w],
        );
        let mean2 = |a: u8, b: u8| ((a as u32 + b as u32 + 1) >> 1) as u8;
        let mean4 = |a: u8, b: u8, c: u8, d: u8| {
            ((a as u32 + b as u32 + c as u32 + d as u32 + 2) >> 2) as u8
        };
        for x in 1..w - 1 {
            let own = mid[x];
            let cross = || mean4(up[x], down[x], mid[x - 1], mid[x + 1]);
            let diagonal = || mean4(up[x - 1], up[x + 1], down[x - 1], down[x + 1]);
            let across = || mean2(mid[x - 1], mid[x + 1]);
            let along = || mean2(up[x], down[x]);
            let rgb = match (x & 1, y & 1) {
                (0, 0) => [own, cross(), diagonal()],
                (1, 1) => [diagonal(), cross(), own],
                // G on an R row: R left and right, B above and below.
                (1, 0) => [across(), own, along()],
                // G on a B row: B left and right, R above and below.
                _ => [along(), own, across()],
            };
            row[x * 3..x * 3 + 3].copy_from_slice(&rgb);
        }
        for x in [0, w - 1] {
            row[x * 3..x * 3 + 3].copy_from_slice(&site(src, w, h, x, y));
        }
    });
    RgbImage::from_raw(w as u32, h as u32, out).expect("buffer sized w*h*3")
}

/// One site: its own sample, and for each missing colour the rounded mean
/// of the 3x3 neighbours (clamped at the border) that record it.
fn site(src: &[u8], w: usize, h: usize, x: usize, y: usize) -> [u8; 3] {
    let mut sum = [0u32; 3];
    let mut n = [0u32; 3];
    for sy in y.saturating_sub(1)..(y + 2).min(h) {
        for sx in x.saturating_sub(1)..(x + 2).min(w) {
            let c = rg8_channel(sx as u32, sy as u32);
            sum[c] += src[sy * w + sx] as u32;
            n[c] += 1;
        }
    }
    let own = rg8_channel(x as u32, y as u32);
    std::array::from_fn(|c| {
        if c == own {
            src[y * w + x]
        } else {
            (sum[c] + n[c] / 2).checked_div(n[c]).unwrap_or(0) as u8
        }
    })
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
    fn every_site_is_the_mean_of_its_neighbours_of_each_colour() {
        // Odd and even sizes, and strips too thin for an inside.
        for (w, h) in [(9, 7), (10, 8), (2, 5), (5, 2), (1, 1)] {
            let raw = GrayImage::from_fn(w, h, |x, y| {
                image::Luma([((x * 7919 + y * 104_729) % 256) as u8])
            });
            let rgb = demosaic_rg8(&raw);
            for y in 0..h {
                for x in 0..w {
                    // The neighbours of each colour in the 3x3 window.
                    let mut seen: [Vec<u32>; 3] = Default::default();
                    for sy in y.saturating_sub(1)..(y + 2).min(h) {
                        for sx in x.saturating_sub(1)..(x + 2).min(w) {
                            seen[rg8_channel(sx, sy)].push(raw.get_pixel(sx, sy).0[0] as u32);
                        }
                    }
                    for (c, v) in seen.iter().enumerate() {
                        let want = if c == rg8_channel(x, y) {
                            raw.get_pixel(x, y).0[0]
                        } else if v.is_empty() {
                            0
                        } else {
                            let n = v.len() as u32;
                            ((v.iter().sum::<u32>() + n / 2) / n) as u8
                        };
                        assert_eq!(
                            rgb.get_pixel(x, y).0[c],
                            want,
                            "{w}x{h} ({x}, {y}) channel {c}"
                        );
                    }
                }
            }
        }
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

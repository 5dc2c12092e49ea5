//! 2x2 block means of an RGB image: the half-size image fast mean-shift and
//! the edge detector work on (a lone last row or column averages what it
//! has). A leaf of `segment`: an image in, one value per block out.

use image::RgbImage;
use rayon::prelude::*;

/// `f(mean RGB on the 0-255 scale)` for every 2x2 block, with the half-size
/// width and height.
pub fn map_blocks<T: Send + Copy + Default>(
    img: &RgbImage,
    f: impl Fn([f32; 3]) -> T + Sync,
) -> (Vec<T>, usize, usize) {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let (hw, hh) = (w.div_ceil(2), h.div_ceil(2));
    let mut out = vec![T::default(); hw * hh];
    out.par_chunks_mut(hw).enumerate().for_each(|(hy, row)| {
        block_means(img, hy, |x, c| row[x] = f(c));
    });
    (out, hw, hh)
}

/// `put(x, mean RGB on the 0-255 scale)` for every 2x2 block of half-size
/// row `hy`, left to right.
#[inline]
pub fn block_means(img: &RgbImage, hy: usize, mut put: impl FnMut(usize, [f32; 3])) {
    let (w, h) = (img.width() as usize, img.height() as usize);
    let raw = img.as_raw();
    let line = |y: usize| &raw[y * w * 3..(y + 1) * w * 3];
    let (top, bottom) = (line(2 * hy), line((2 * hy + 1).min(h - 1)));
    // Whole 2x2 blocks six bytes a row at a time; a lone last column
    // (odd width) averages its two pixels with themselves.
    let pairs = top.chunks_exact(6).zip(bottom.chunks_exact(6));
    for (x, (a, b)) in pairs.enumerate() {
        let c: [f32; 3] = std::array::from_fn(|k| {
            (a[k] as u32 + a[k + 3] as u32 + b[k] as u32 + b[k + 3] as u32) as f32
        });
        put(x, c.map(|v| v * 0.25));
    }
    if w % 2 == 1 {
        let (a, b) = (&top[(w - 1) * 3..], &bottom[(w - 1) * 3..]);
        let c: [f32; 3] = std::array::from_fn(|k| 2.0 * (a[k] as f32 + b[k] as f32));
        put(w / 2, c.map(|v| v * 0.25));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn blocks_average_and_odd_edges_repeat() {
        // 3x3: the last column and row are blocks of their own.
        let img = RgbImage::from_fn(3, 3, |x, y| image::Rgb([(10 * x + 100 * y) as u8, 0, 0]));
        let (m, hw, hh) = map_blocks(&img, |c| c[0]);
        assert_eq!((hw, hh), (2, 2));
        assert_eq!(m, vec![55.0, 70.0, 205.0, 220.0]);
    }
}

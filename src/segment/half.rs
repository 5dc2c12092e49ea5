//! The half-size image fast mean-shift and the edge detector work on: the
//! mean RGB of every 2x2 block (a lone last row or column averages what it
//! has), mapped to whatever the stage needs.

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
    let raw = img.as_raw();
    let mut out = vec![T::default(); hw * hh];
    out.par_chunks_mut(hw).enumerate().for_each(|(hy, row)| {
        let ys = [2 * hy, (2 * hy + 1).min(h - 1)];
        for (hx, o) in row.iter_mut().enumerate() {
            let xs = [2 * hx, (2 * hx + 1).min(w - 1)];
            let mut c = [0.0f32; 3];
            for y in ys {
                for x in xs {
                    let p = &raw[(y * w + x) * 3..(y * w + x) * 3 + 3];
                    c[0] += p[0] as f32;
                    c[1] += p[1] as f32;
                    c[2] += p[2] as f32;
                }
            }
            *o = f(c.map(|v| v * 0.25));
        }
    });
    (out, hw, hh)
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

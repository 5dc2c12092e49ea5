//! sRGB <-> CIE L*u*v*, exactly as EDISON converts: the 8-bit RGB values go
//! through EDISON's RGB->XYZ matrix without gamma linearisation, D65-like
//! white (Yn = 1, u'n = 0.19784977571475, v'n = 0.46834507665248). Using
//! EDISON's transform, not a textbook sRGB one, keeps hr meaning the same as
//! in EDISON and in the paper.

use image::RgbImage;
use rayon::prelude::*;

/// One pixel in L*u*v*.
pub type Luv = [f32; 3];

const XYZ: [[f32; 3]; 3] = [
    [0.4125, 0.3576, 0.1804],
    [0.2125, 0.7154, 0.0721],
    [0.0193, 0.1192, 0.9502],
];
const RGB: [[f32; 3]; 3] = [
    [3.2405, -1.5371, -0.4985],
    [-0.9693, 1.8760, 0.0416],
    [0.0556, -0.2040, 1.0573],
];
const UN: f32 = 0.197_849_78;
const VN: f32 = 0.468_345_08;
const LT: f32 = 0.008856;

/// Cube root of y in (0, 1]: a bit-level first guess refined by two Newton
/// steps (relative error below 3e-6, under a thousandth of an L* unit), several
/// times cheaper than libm's, which dominated the conversion.
#[inline]
fn cbrt(y: f32) -> f32 {
    let mut r = f32::from_bits(y.to_bits() / 3 + 709_921_077);
    r -= (r - y / (r * r)) * (1.0 / 3.0);
    r -= (r - y / (r * r)) * (1.0 / 3.0);
    r
}

pub fn rgb_to_luv(rgb: [u8; 3]) -> Luv {
    rgbf_to_luv(rgb.map(|v| v as f32))
}

/// The same for RGB values on the 0-255 scale that need not be integers
/// (block means).
#[inline(always)]
pub fn rgbf_to_luv(c: [f32; 3]) -> Luv {
    let x = XYZ[0][0] * c[0] + XYZ[0][1] * c[1] + XYZ[0][2] * c[2];
    let y = XYZ[1][0] * c[0] + XYZ[1][1] * c[1] + XYZ[1][2] * c[2];
    let z = XYZ[2][0] * c[0] + XYZ[2][1] * c[1] + XYZ[2][2] * c[2];
    let l0 = y / 255.0;
    let l = if l0 > LT {
        116.0 * cbrt(l0) - 16.0
    } else {
        903.3 * l0
    };
    let d = x + 15.0 * y + 3.0 * z;
    let (up, vp) = if d != 0.0 {
        (4.0 * x / d, 9.0 * y / d)
    } else {
        (4.0, 9.0 / 15.0)
    };
    [l, 13.0 * l * (up - UN), 13.0 * l * (vp - VN)]
}

pub fn luv_to_rgb(luv: Luv) -> [u8; 3] {
    let [l, u, v] = luv;
    if l < 0.1 {
        return [0, 0, 0];
    }
    let y = if l <= 7.9996 {
        l / 903.3
    } else {
        ((l + 16.0) / 116.0).powi(3)
    };
    let up = u / (13.0 * l) + UN;
    let vp = v / (13.0 * l) + VN;
    let x = 9.0 * up * y / (4.0 * vp);
    let z = (12.0 - 3.0 * up - 20.0 * vp) * y / (4.0 * vp);
    let ch = |k: usize| {
        ((RGB[k][0] * x + RGB[k][1] * y + RGB[k][2] * z) * 255.0)
            .round()
            .clamp(0.0, 255.0) as u8
    };
    [ch(0), ch(1), ch(2)]
}

/// Converts, in place, samples held as three planes of RGB on the 0-255
/// scale (R in `l`, G in `u`, B in `v`) into L*u*v*: the same values as
/// `rgbf_to_luv`, to the bit. (An AVX2 build of this loop measured no
/// faster: fast mode's modes 11.5-12.6 ms with it, 11.8-13.0 without.)
pub fn rgb_planes_to_luv(l: &mut [f32], u: &mut [f32], v: &mut [f32]) {
    for ((a, b), c) in l.iter_mut().zip(u.iter_mut()).zip(v.iter_mut()) {
        [*a, *b, *c] = rgbf_to_luv([*a, *b, *c]);
    }
}

/// Converts a whole image, rows in parallel.
pub fn image_to_luv(img: &RgbImage) -> Vec<Luv> {
    img.as_raw()
        .par_chunks_exact(3)
        .map(|p| rgb_to_luv([p[0], p[1], p[2]]))
        .collect()
}

/// The image at half resolution in L*u*v*: each 2x2 block's mean RGB,
/// converted.
pub fn half_image_to_luv(img: &RgbImage) -> (Vec<Luv>, usize, usize) {
    super::blocks::map_blocks(img, rgbf_to_luv)
}

pub fn luv_to_image(width: u32, height: u32, luv: &[Luv]) -> RgbImage {
    let raw: Vec<u8> = luv.par_iter().flat_map_iter(|&c| luv_to_rgb(c)).collect();
    RgbImage::from_raw(width, height, raw).expect("luv has width*height pixels")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_cube_root_is_accurate_over_the_luminance_range() {
        let mut y = LT;
        while y <= 1.0 {
            let (a, b) = (cbrt(y), (y as f64).cbrt());
            assert!(
                ((a as f64 - b) / b).abs() < 3e-6,
                "cbrt({y}) = {a}, not {b}"
            );
            y *= 1.0007;
        }
    }

    #[test]
    fn known_values() {
        let w = rgb_to_luv([255, 255, 255]);
        assert!(
            (w[0] - 100.0).abs() < 1e-3 && w[1].abs() < 0.05 && w[2].abs() < 0.05,
            "{w:?}"
        );
        assert_eq!(rgb_to_luv([0, 0, 0]), [0.0, 0.0, 0.0]);
        // Pure red: L = 116 * 0.2125^(1/3) - 16 = 53.24; u* large positive.
        let r = rgb_to_luv([255, 0, 0]);
        assert!((r[0] - 53.24).abs() < 0.02, "{r:?}");
        assert!(r[1] > 170.0 && r[2] > 30.0, "{r:?}");
        // A dark grey below the linear threshold: L = 903.3 * Y.
        let g = rgb_to_luv([2, 2, 2]);
        assert!((g[0] - 903.3 * 2.0 * 0.9999 / 255.0).abs() < 0.01, "{g:?}");
    }

    #[test]
    fn round_trip_within_one_level() {
        for r in (0..=255).step_by(15) {
            for g in (0..=255).step_by(15) {
                for b in (0..=255).step_by(15) {
                    let back = luv_to_rgb(rgb_to_luv([r as u8, g as u8, b as u8]));
                    for (x, y) in back.iter().zip([r, g, b]) {
                        assert!((*x as i32 - y).abs() <= 1, "{:?} -> {back:?}", [r, g, b]);
                    }
                }
            }
        }
    }
}

//! How noisy an image is: the standard deviation of its pixel noise in L*,
//! measured on the image itself, so that mean-shift's range bandwidth can
//! follow the camera (a dim lamp's shot noise, a gritty floor) instead of
//! one simulator's noise.
//!
//! Immerkaer's estimator (CVIU 1996) made robust: the mask
//! [1 -2 1; -2 4 -2; 1 -2 1] cancels every plane and ramp, so on a smooth
//! surface it leaves 6 sigma of noise; its median absolute response over
//! the image, / (6 x 0.6745), ignores the outlines and facets where it
//! responds to the scene. Pure: an image in, a number out.

use super::blocks::block_means;
use super::luv::rgbf_to_luv;
use image::RgbImage;
use rayon::prelude::*;

/// Rows of the half-size image between two measured bands: a sample of an
/// eighth of the image is as good as the whole for a median.
const BAND_STEP: usize = 8;

/// The noise sigma, in L* units, of the image's 2x2 block means (the
/// half-size image fast mean-shift climbs); 0 for an image under 3x3
/// blocks.
pub fn half_luminance_noise(img: &RgbImage) -> f32 {
    let (hw, hh) = (
        (img.width() as usize).div_ceil(2),
        (img.height() as usize).div_ceil(2),
    );
    if hw < 3 || hh < 3 {
        return 0.0;
    }
    let lightness = |hy: usize| {
        let mut row = vec![0.0f32; hw];
        block_means(img, hy, |x, c| row[x] = rgbf_to_luv(c)[0]);
        row
    };
    let mut responses: Vec<f32> = (1..hh - 1)
        .step_by(BAND_STEP)
        .collect::<Vec<_>>()
        .into_par_iter()
        .flat_map_iter(|y| {
            let (a, b, c) = (lightness(y - 1), lightness(y), lightness(y + 1));
            (1..hw - 1)
                .map(|x| {
                    let edge = a[x - 1] + a[x + 1] + c[x - 1] + c[x + 1];
                    let cross = a[x] + c[x] + b[x - 1] + b[x + 1];
                    (edge - 2.0 * cross + 4.0 * b[x]).abs()
                })
                .collect::<Vec<_>>()
        })
        .collect();
    let mid = responses.len() / 2;
    let median = *responses.select_nth_unstable_by(mid, f32::total_cmp).1;
    median / (6.0 * 0.6745)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// A grey ramp with an outline through it, plus uniform noise of
    /// standard deviation `sigma` grey levels per pixel (the mask's sum of
    /// nine is close to Gaussian whatever the pixels' noise).
    fn noisy(sigma: f64, seed: u64) -> RgbImage {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        RgbImage::from_fn(400, 300, |x, _| {
            let base = 60.0 + 0.2 * x as f64 + if x > 200 { 60.0 } else { 0.0 };
            let a = sigma * 3f64.sqrt();
            let v = base + if a > 0.0 { rng.gen_range(-a..a) } else { 0.0 };
            image::Rgb([v.round().clamp(0.0, 255.0) as u8; 3])
        })
    }

    #[test]
    fn the_estimate_follows_the_noise_and_ignores_ramps_and_outlines() {
        let quiet = half_luminance_noise(&noisy(0.0, 1));
        assert!(quiet < 0.2, "a noiseless ramp reads {quiet}");
        // Grey level 100-160: one grey level is about 0.4 L* there; the
        // 2x2 mean halves the noise.
        let a = half_luminance_noise(&noisy(4.0, 2));
        let b = half_luminance_noise(&noisy(8.0, 3));
        assert!((0.5..1.3).contains(&a), "sigma 4 reads {a} L*");
        let ratio = b / a;
        assert!(
            (1.8..2.2).contains(&ratio),
            "twice the noise reads {ratio} times"
        );
    }

    #[test]
    fn a_tiny_image_has_no_estimate() {
        assert_eq!(half_luminance_noise(&RgbImage::new(4, 4)), 0.0);
    }
}

//! The half-size image fast mean-shift climbs: the 2x2 block means
//! (`blocks`) in L*u*v*, in the planes its windows read.

use super::blocks::block_means;
use super::luv;
use super::meanshift::{Planes, Window};
use image::RgbImage;

/// The half-size image in L*u*v*, written straight into the planes the
/// mean-shift climbs read (one pass instead of a colour image and a copy;
/// the same values as `Planes::new` over `luv::half_image_to_luv`), with
/// its width and height.
pub fn luv_planes(img: &RgbImage, win: &Window) -> (Planes, usize, usize) {
    let (hw, hh) = (
        (img.width() as usize).div_ceil(2),
        (img.height() as usize).div_ceil(2),
    );
    let planes = Planes::from_rows(hw, hh, win, |y, [l, u, v]| {
        block_means(img, y, |x, c| (l[x], u[x], v[x]) = (c[0], c[1], c[2]));
        luv::rgb_planes_to_luv(l, u, v);
    });
    (planes, hw, hh)
}

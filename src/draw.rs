//! Marks drawn on report pictures and overlays: crosses, rings and line
//! segments, clipped to the image. Nothing here reads or writes files.

use image::{Rgb, RgbImage};

fn put(img: &mut RgbImage, x: i64, y: i64, c: Rgb<u8>) {
    if x >= 0 && y >= 0 && x < img.width() as i64 && y < img.height() as i64 {
        img.put_pixel(x as u32, y as u32, c);
    }
}

/// A `+` of half-size `r` at (x, y).
pub fn cross(img: &mut RgbImage, x: f64, y: f64, r: i64, c: Rgb<u8>) {
    let (cx, cy) = (x.round() as i64, y.round() as i64);
    for d in -r..=r {
        put(img, cx + d, cy, c);
        put(img, cx, cy + d, c);
    }
}

/// A one-pixel ring of radius `r`.
pub fn ring(img: &mut RgbImage, x: f64, y: f64, r: f64, c: Rgb<u8>) {
    let steps = (r * 8.0).ceil().max(16.0) as usize;
    for k in 0..steps {
        let a = k as f64 / steps as f64 * std::f64::consts::TAU;
        put(
            img,
            (x + r * a.cos()).round() as i64,
            (y + r * a.sin()).round() as i64,
            c,
        );
    }
}

/// A straight segment from (x0, y0) to (x1, y1).
pub fn line(img: &mut RgbImage, x0: f64, y0: f64, x1: f64, y1: f64, c: Rgb<u8>) {
    let n = (x1 - x0).abs().max((y1 - y0).abs()).ceil().max(1.0) as usize;
    for k in 0..=n {
        let t = k as f64 / n as f64;
        put(
            img,
            (x0 + t * (x1 - x0)).round() as i64,
            (y0 + t * (y1 - y0)).round() as i64,
            c,
        );
    }
}

/// A colour that tells `t` in 0..1 apart along a blue-green-red ramp.
pub fn ramp(t: f64) -> Rgb<u8> {
    let t = t.clamp(0.0, 1.0);
    let r = (2.0 * t - 1.0).clamp(0.0, 1.0);
    let b = (1.0 - 2.0 * t).clamp(0.0, 1.0);
    let g = 1.0 - r - b;
    Rgb([(255.0 * r) as u8, (255.0 * g) as u8, (255.0 * b) as u8])
}

/// Text in the 8x8 bitmap font (font8x8), each font pixel `scale` pixels
/// wide, on a dark box so it reads over rock and floor alike; (x, y) is the
/// top left corner.
pub fn text(img: &mut RgbImage, x: i64, y: i64, s: &str, scale: u32, c: Rgb<u8>) {
    use font8x8::UnicodeFonts;
    let scale = scale.max(1) as i64;
    let (w, h) = (img.width() as i64, img.height() as i64);
    let mut put = |px: i64, py: i64, col: Rgb<u8>| {
        if px >= 0 && py >= 0 && px < w && py < h {
            img.put_pixel(px as u32, py as u32, col);
        }
    };
    let len = s.chars().count() as i64;
    for py in y - 1..y + 8 * scale + 1 {
        for px in x - 1..x + 8 * scale * len + 1 {
            put(px, py, Rgb([0, 0, 0]));
        }
    }
    for (i, ch) in s.chars().enumerate() {
        let Some(glyph) = font8x8::BASIC_FONTS.get(ch) else {
            continue;
        };
        for (row, bits) in glyph.iter().enumerate() {
            for col in 0..8 {
                if bits & (1 << col) != 0 {
                    let gx = x + (i as i64 * 8 + col) * scale;
                    let gy = y + row as i64 * scale;
                    for dy in 0..scale {
                        for dx in 0..scale {
                            put(gx + dx, gy + dy, c);
                        }
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn marks_clip_at_the_border() {
        let mut img = RgbImage::new(10, 10);
        cross(&mut img, 0.0, 0.0, 3, Rgb([255, 0, 0]));
        line(&mut img, -5.0, 5.0, 20.0, 5.0, Rgb([0, 255, 0]));
        ring(&mut img, 5.0, 5.0, 30.0, Rgb([0, 0, 255]));
        assert_eq!(img.get_pixel(3, 0), &Rgb([255, 0, 0]));
        assert!((0..10).all(|x| img.get_pixel(x, 5) == &Rgb([0, 255, 0])));
    }

    #[test]
    fn a_ring_is_a_closed_one_pixel_circle_of_its_radius() {
        let (c, r) = (20.0, 10.0);
        let mut img = RgbImage::new(41, 41);
        ring(&mut img, c, c, r, Rgb([0, 0, 255]));
        let lit: Vec<(i64, i64)> = img
            .enumerate_pixels()
            .filter(|p| p.2 .0 == [0, 0, 255])
            .map(|p| (p.0 as i64, p.1 as i64))
            .collect();
        // Every pixel lies on the circle (to rounding), and the circle's
        // four extreme points are drawn.
        for &(x, y) in &lit {
            let d = ((x as f64 - c).powi(2) + (y as f64 - c).powi(2)).sqrt();
            assert!(
                (d - r).abs() <= 0.71,
                "({x}, {y}) is {d:.2} from the centre"
            );
        }
        for p in [(30, 20), (10, 20), (20, 30), (20, 10)] {
            assert!(lit.contains(&p), "{p:?} missing");
        }
        // Closed: every lit pixel has at least two lit 8-neighbours; and
        // thin: about 2 pi r pixels, not a filled disc.
        for &(x, y) in &lit {
            let n = lit
                .iter()
                .filter(|&&(u, v)| (u, v) != (x, y) && (u - x).abs() <= 1 && (v - y).abs() <= 1)
                .count();
            assert!(n >= 2, "({x}, {y}) has {n} neighbours: a gap");
        }
        assert!((40..=80).contains(&lit.len()), "{} pixels", lit.len());
    }
}

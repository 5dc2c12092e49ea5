//! Ray-marching the world into what the cameras deliver: an RGB image with
//! lamp shading, shadows, crevice darkening, vignetting, blur and sensor
//! noise; a Coord3D_ABCY16 ToF frame with range noise, flying pixels at depth
//! edges and dropouts on weak returns; and the truth label image.

pub use super::dust::Dust;
use super::rig::{Rig, RGB_SIZE, TOF_SIZE};
use super::world::World;
use crate::frame::{Abcy, TofScale};
use image::{ImageBuffer, Luma, RgbImage};
use nalgebra::{Point2, Point3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr_lite::normal;
use rayon::prelude::*;

/// Gaussian samples without another dependency: Box-Muller on ChaCha.
mod rand_distr_lite {
    use rand::Rng;
    pub fn normal<R: Rng>(rng: &mut R) -> f64 {
        let u1: f64 = rng.gen_range(1e-12..1.0);
        let u2: f64 = rng.gen_range(0.0..1.0);
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

/// What a camera ray sees first.
#[derive(Clone, Copy, Debug)]
pub struct Hit {
    pub p: Point3<f64>,
    pub normal: Vector3<f64>,
    /// Linear RGB reflectance (also the IR reflectance, as their mean).
    pub albedo: [f32; 3],
    /// Crevice darkening, 0..1.
    pub occlusion: f32,
    /// Truth instance id, 0 = floor (and calibration board).
    pub id: u16,
    /// Multiplier of the ToF range noise (dark board circles are noisier).
    pub range_noise: f64,
    /// Specular share of a wet surface's reflection, 0 for a dry one: a
    /// white highlight of the lamps on top of the diffuse colour.
    pub sheen: f32,
}

/// How sharp a wet surface's highlight is (Blinn-Phong exponent): a film
/// of water on rough rock, a highlight a few degrees wide.
const SHEEN_EXPONENT: i32 = 60;

/// Anything the cameras can look at.
pub trait Surface: Sync {
    /// First hit of a ray; `pixel_rad` is the angular size of the pixel, for
    /// anti-aliasing of sharp albedo edges.
    fn hit(&self, origin: Point3<f64>, dir: Vector3<f64>, pixel_rad: f64) -> Option<Hit>;
    /// Whether the lamp lights a surface point.
    fn lit(&self, p: Point3<f64>, lamp: Point3<f64>) -> bool;
}

impl Surface for World {
    fn hit(&self, origin: Point3<f64>, dir: Vector3<f64>, _pixel_rad: f64) -> Option<Hit> {
        let p = self.intersect(origin, dir)?;
        let (mut albedo, occlusion) = self.albedo_at(p.x, p.y);
        let sheen = self.sheen_at(p.x, p.y);
        if sheen > 0.0 {
            // Water darkens rock: less light scatters back out of a wet surface.
            albedo = albedo.map(|a| a * (1.0 - 0.6 * sheen));
        }
        // Below the floor (the winze opening) light dies within 30 cm, so
        // the grizzly bars read as beams over a dark pit.
        // (Floor hits land a hair under z = 0 after bisection: leave them be.)
        if p.z < -0.005 {
            let fade = (1.0 + p.z / 0.3).clamp(0.03, 1.0) as f32;
            albedo = albedo.map(|a| a * fade);
        }
        Some(Hit {
            p,
            normal: self.normal_at(p.x, p.y),
            albedo,
            occlusion,
            id: self.id_at(p.x, p.y),
            range_noise: 1.0,
            sheen,
        })
    }
    fn lit(&self, p: Point3<f64>, lamp: Point3<f64>) -> bool {
        World::lit(self, p, lamp)
    }
}

pub struct RenderedPair {
    pub rgb: RgbImage,
    pub tof: Vec<Abcy>,
    pub truth: ImageBuffer<Luma<u16>, Vec<u16>>,
}

#[derive(Clone, Copy, Debug)]
pub struct Look {
    /// Lamp strength relative to ambient: harsh light casts hard shadows.
    pub harsh: bool,
    pub dust: Dust,
    /// All light times this: below 1 a dim scene, where shot noise and
    /// the 8-bit steps weigh more.
    pub gain: f64,
    /// Lamps lighting the scene (`Rig::lamps`), their light shared so the
    /// exposure stays.
    pub lamps: usize,
    pub imaging: Imaging,
}

/// What the RGB camera and the recording do to the light: focus, sensor
/// noise, compression.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Imaging {
    /// Gaussian blur of a soft focus, sigma in pixels (0: sharp).
    pub focus_blur_px: f64,
    /// How the sensor's noise is drawn.
    pub noise: SensorNoise,
    /// Store the RGB frame as this JPEG quality would (1-100; None: as rendered).
    pub jpeg_quality: Option<u8>,
}

impl Default for Imaging {
    /// Sharp, the first recordings' noise, uncompressed.
    fn default() -> Self {
        Imaging {
            focus_blur_px: 0.0,
            noise: SensorNoise::Legacy,
            jpeg_quality: None,
        }
    }
}

/// The RGB sensor's noise model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SensorNoise {
    /// The first recordings' noise: 0.004 + 0.002 sqrt(v) of full scale,
    /// far less shot noise than a real sensor shows.
    Legacy,
    /// Photon counting on the Triton's IMX265 (full well 10,500 e-, read
    /// noise 2.2 e-) with the lamp at `lamp_level` of the light that fills
    /// the well, and the camera's gain raised by 1 / `lamp_level` to bring
    /// the image back up: a dim lamp gives a noisier image, not a darker one.
    Photons { lamp_level: f64 },
}

impl SensorNoise {
    const FULL_WELL_E: f64 = 10_500.0;
    const READ_NOISE_E: f64 = 2.2;

    /// The standard deviation of the recorded value at linear level `v`
    /// (full scale 1).
    fn sigma(self, v: f64) -> f64 {
        match self {
            SensorNoise::Legacy => 0.004 + 0.02 * v.max(0.0).sqrt() * 0.1,
            SensorNoise::Photons { lamp_level } => {
                let well = Self::FULL_WELL_E * lamp_level;
                let electrons = v.max(0.0) * well;
                (electrons + Self::READ_NOISE_E * Self::READ_NOISE_E).sqrt() / well
            }
        }
    }
}

impl Look {
    /// A sharp, well-lit view.
    pub fn plain(harsh: bool, dust: Dust) -> Look {
        Look {
            harsh,
            dust,
            gain: 1.0,
            lamps: 1,
            imaging: Imaging::default(),
        }
    }

    /// How a calibration board is recorded: even light, no dust, sharp.
    pub fn calibration() -> Look {
        Look::plain(false, Dust::None)
    }
}

fn srgb_encode(linear: f64) -> u8 {
    let c = linear.clamp(0.0, 1.0);
    let s = if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0).round() as u8
}

pub fn render_rgb_linear(world: &dyn Surface, rig: &Rig, look: Look) -> (Vec<[f32; 3]>, Vec<u16>) {
    let (w, h) = RGB_SIZE;
    let origin = Point3::from(rig.rgb_to_world.translation.vector);
    let rot = rig.rgb_to_world.rotation;
    let intr = rig.calibration.rgb;
    let (lamp_gain, ambient) = if look.harsh { (1.0, 0.06) } else { (0.55, 0.4) };
    let lamps = rig.lamps(look.lamps);
    let exposure = 0.9 * (origin.z * origin.z) / 25.0;
    let mut colour = vec![[0.0f32; 3]; (w * h) as usize];
    let mut ids = vec![0u16; (w * h) as usize];
    colour
        .par_chunks_mut(w as usize)
        .zip(ids.par_chunks_mut(w as usize))
        .enumerate()
        .for_each(|(v, (crow, irow))| {
            for u in 0..w as usize {
                // OpenCV's convention: pixel (u, v) is centred on image coordinate (u, v).
                let n = intr.unproject(&Point2::new(u as f64, v as f64));
                let dir = rot * Vector3::new(n.x, n.y, 1.0).normalize();
                let Some(hit) = world.hit(origin, dir, 1.0 / intr.k[(0, 0)]) else {
                    continue;
                };
                let (p, albedo, occl, normal) = (hit.p, hit.albedo, hit.occlusion, hit.normal);
                irow[u] = hit.id;
                let direct: f64 = lamps
                    .iter()
                    .filter(|&&lamp| world.lit(p, lamp))
                    .map(|&lamp| {
                        let to_lamp = lamp - p;
                        let r2 = to_lamp.norm_squared();
                        normal.dot(&(to_lamp / r2.sqrt())).max(0.0) * exposure * 25.0 / r2
                    })
                    .sum::<f64>()
                    / lamps.len() as f64;
                let vignette = 1.0 / (1.0 + 0.25 * (n.x * n.x + n.y * n.y)).powi(2);
                let e = (lamp_gain * direct + ambient * occl as f64)
                    * occl as f64
                    * vignette
                    * look.gain;
                for c in 0..3 {
                    crow[u][c] = (albedo[c] as f64 * e) as f32;
                }
                if hit.sheen > 0.0 {
                    let glint = highlight(world, &lamps, &hit, -dir) * exposure * 25.0;
                    let g = (hit.sheen as f64 * lamp_gain * glint * vignette * look.gain) as f32;
                    for c in crow[u].iter_mut() {
                        *c += g;
                    }
                }
            }
        });
    (colour, ids)
}

/// The lamps' specular highlight at a hit seen from direction `to_eye`
/// (unit), before the surface's sheen and the exposure: Blinn-Phong, each
/// lamp's share falling with its distance squared, unlit lamps left out.
fn highlight(world: &dyn Surface, lamps: &[Point3<f64>], hit: &Hit, to_eye: Vector3<f64>) -> f64 {
    lamps
        .iter()
        .filter(|&&lamp| world.lit(hit.p, lamp))
        .map(|&lamp| {
            let to_lamp = lamp - hit.p;
            let r2 = to_lamp.norm_squared();
            let half = (to_lamp / r2.sqrt() + to_eye).normalize();
            hit.normal.dot(&half).max(0.0).powi(SHEEN_EXPONENT) / r2
        })
        .sum::<f64>()
        / lamps.len() as f64
}

/// A separable Gaussian blur of `sigma` pixels, in place, edges clamped.
fn gaussian_blur<const C: usize>(img: &mut [[f32; C]], width: usize, sigma: f64) {
    let r = (3.0 * sigma).ceil() as i64;
    let k: Vec<f32> = (-r..=r)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp() as f32)
        .collect();
    let sum: f32 = k.iter().sum();
    let k: Vec<f32> = k.iter().map(|v| v / sum).collect();
    let height = img.len() / width;
    let pass = |src: &[[f32; C]], dst: &mut [[f32; C]], along_x: bool| {
        dst.par_chunks_mut(width).enumerate().for_each(|(y, row)| {
            for (x, out) in row.iter_mut().enumerate() {
                let mut acc = [0.0f32; C];
                for (j, w) in k.iter().enumerate() {
                    let d = j as i64 - r;
                    let (sx, sy) = if along_x {
                        ((x as i64 + d).clamp(0, width as i64 - 1), y as i64)
                    } else {
                        (x as i64, (y as i64 + d).clamp(0, height as i64 - 1))
                    };
                    let p = src[sy as usize * width + sx as usize];
                    for c in 0..C {
                        acc[c] += w * p[c];
                    }
                }
                *out = acc;
            }
        });
    };
    let mut tmp = vec![[0.0f32; C]; img.len()];
    pass(img, &mut tmp, true);
    pass(&tmp, img, false);
}

/// A slight 3x3 optical blur, then shot and read noise, then sRGB encoding.
pub fn finish_rgb(linear: &[[f32; 3]], dust: Dust, noise: SensorNoise, seed: u64) -> RgbImage {
    let (w, h) = (RGB_SIZE.0 as usize, RGB_SIZE.1 as usize);
    let mut out = vec![0u8; w * h * 3];
    out.par_chunks_mut(w * 3).enumerate().for_each(|(y, row)| {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ (y as u64).wrapping_mul(0x9E37_79B9));
        for x in 0..w {
            let mut acc = [0.0f64; 3];
            let mut wsum = 0.0;
            for dy in -1i64..=1 {
                for dx in -1i64..=1 {
                    let (sx, sy) = (x as i64 + dx, y as i64 + dy);
                    if sx < 0 || sy < 0 || sx >= w as i64 || sy >= h as i64 {
                        continue;
                    }
                    let k = [1.0, 2.0, 1.0][(dx + 1) as usize] * [1.0, 2.0, 1.0][(dy + 1) as usize];
                    let px = linear[sy as usize * w + sx as usize];
                    for c in 0..3 {
                        acc[c] += k * px[c] as f64;
                    }
                    wsum += k;
                }
            }
            let speck = if rng.gen_range(0.0..1.0) < dust.rgb_specks() {
                rng.gen_range(0.2..0.8)
            } else {
                0.0
            };
            for c in 0..3 {
                let v = (acc[c] / wsum) * (1.0 - dust.haze()) + dust.haze() * 0.35 + speck;
                let noisy = v + normal(&mut rng) * noise.sigma(v);
                row[x * 3 + c] = srgb_encode(noisy);
            }
        }
    });
    RgbImage::from_raw(w as u32, h as u32, out).expect("sized")
}

pub fn render_tof(
    world: &dyn Surface,
    rig: &Rig,
    look: Look,
    scale: &TofScale,
    seed: u64,
) -> Vec<Abcy> {
    let (w, h) = TOF_SIZE;
    let tof_to_world = rig.tof_to_world();
    let origin = Point3::from(tof_to_world.translation.vector);
    let rot = tof_to_world.rotation;
    let mut out = vec![[0u16; 4]; (w * h) as usize];
    // The light each pixel gathers, before the lens blurs it over its
    // neighbours.
    let mut light = vec![[0.0f32]; (w * h) as usize];
    let invalid = [0u16, 0, scale.invalid_raw, 0];
    out.par_chunks_mut(w as usize)
        .zip(light.par_chunks_mut(w as usize))
        .enumerate()
        .for_each(|(v, (row, light_row))| {
            let mut rng =
                ChaCha8Rng::seed_from_u64(seed ^ 0x70F ^ (v as u64).wrapping_mul(0x2545_F491));
            for (u, px) in row.iter_mut().enumerate() {
                let ray = |du: f64, dv: f64| {
                    let n = rig
                        .tof
                        .unproject(&Point2::new(u as f64 + du, v as f64 + dv));
                    Vector3::new(n.x, n.y, 1.0).normalize()
                };
                let centre = ray(0.0, 0.0);
                let pixel_rad = 1.0 / rig.tof.k[(0, 0)];
                // Airborne dust returns light from close to the camera.
                if rng.gen_range(0.0..1.0) < look.dust.tof_specks() {
                    let r = rng.gen_range(0.5..3.0);
                    let q = centre * r * 1000.0;
                    *px = [
                        scale.encode_mm(0, q.x as f32),
                        scale.encode_mm(1, q.y as f32),
                        scale.encode_mm(2, q.z as f32),
                        rng.gen_range(50..400),
                    ];
                    continue;
                }
                let Some(hit) = world.hit(origin, rot * centre, pixel_rad) else {
                    *px = invalid;
                    continue;
                };
                let p = hit.p;
                let mut range = (p - origin).norm();
                // A pixel straddling a depth edge mixes both returns.
                let mut lo = range;
                let mut hi = range;
                for &(du, dv) in &[(-0.45, -0.45), (0.45, -0.45), (-0.45, 0.45), (0.45, 0.45)] {
                    if let Some(q) = world.hit(origin, rot * ray(du, dv), pixel_rad) {
                        let r = (q.p - origin).norm();
                        lo = lo.min(r);
                        hi = hi.max(r);
                    }
                }
                if hi - lo > 0.05 {
                    range = lo + (hi - lo) * rng.gen_range(0.0..1.0);
                }
                let cos_i = hit.normal.dot(&(origin - p).normalize()).abs();
                let ir = (hit.albedo[0] + hit.albedo[1] + hit.albedo[2]) as f64 / 3.0;
                let strength = ir * cos_i * 25.0 / (range * range);
                light_row[u] = [strength as f32];
                if strength < 0.04 || rng.gen_range(0.0..1.0) < 0.002 + look.dust.tof_dropouts() {
                    *px = invalid;
                    continue;
                }
                range += normal(&mut rng) * (0.001 + 0.0008 * range) * hit.range_noise;
                let q = centre * range * 1000.0;
                *px = [
                    scale.encode_mm(0, q.x as f32),
                    scale.encode_mm(1, q.y as f32),
                    scale.encode_mm(2, q.z as f32),
                    intensity_raw(strength),
                ];
            }
        });
    // The lens spreads each pixel's light over its neighbours: a returned
    // pixel's intensity is the blurred light (its range is its own).
    if rig.tof_blur_px > 0.0 {
        // Dust specks and misses gathered no light from a surface: they
        // keep what they have.
        let surface: Vec<bool> = light.iter().map(|l| l[0] > 0.0).collect();
        gaussian_blur(&mut light, w as usize, rig.tof_blur_px);
        for ((px, l), &lit) in out.iter_mut().zip(&light).zip(&surface) {
            if lit && *px != invalid {
                px[3] = intensity_raw(l[0] as f64);
            }
        }
    }
    out
}

/// A ToF pixel's recorded intensity for the light `strength` it gathers.
fn intensity_raw(strength: f64) -> u16 {
    (strength * 2000.0).clamp(0.0, 65535.0) as u16
}

/// `img` as a JPEG of quality `q` decodes: the blocks and ringing of a
/// compressed recording.
fn jpeg_round_trip(img: &RgbImage, q: u8) -> RgbImage {
    let mut bytes = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut bytes, q.clamp(1, 100))
        .encode_image(img)
        .expect("an RGB image encodes in memory");
    image::load_from_memory_with_format(&bytes, image::ImageFormat::Jpeg)
        .expect("the encoder's own JPEG decodes")
        .to_rgb8()
}

/// Renders one frame pair of `world` as seen by `rig`; `seed` drives noise.
pub fn render_pair(
    world: &dyn Surface,
    rig: &Rig,
    look: Look,
    scale: &TofScale,
    seed: u64,
) -> RenderedPair {
    let (mut linear, ids) = render_rgb_linear(world, rig, look);
    let im = look.imaging;
    if im.focus_blur_px > 0.0 {
        gaussian_blur(&mut linear, RGB_SIZE.0 as usize, im.focus_blur_px);
    }
    let mut rgb = finish_rgb(&linear, look.dust, im.noise, seed);
    if let Some(q) = im.jpeg_quality {
        rgb = jpeg_round_trip(&rgb, q);
    }
    let tof = render_tof(world, rig, look, scale, seed);
    let truth = ImageBuffer::from_raw(RGB_SIZE.0, RGB_SIZE.1, ids).expect("sized");
    RenderedPair { rgb, tof, truth }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::world::{SceneParams, World};

    /// Green of the pixels of instance `id`, sorted.
    fn greens(lin: &[[f32; 3]], ids: &[u16], keep: impl Fn(u16) -> bool) -> Vec<f32> {
        let mut g: Vec<f32> = lin
            .iter()
            .zip(ids)
            .filter(|(_, &i)| keep(i))
            .map(|(c, _)| c[1])
            .collect();
        g.sort_by(f32::total_cmp);
        g
    }

    /// The ToF pixels with a return (board and floor), a board 3-3.5 m
    /// away in view: (index, intensity).
    fn returned_intensity(rig: &Rig, pose: nalgebra::Isometry3<f64>) -> Vec<(usize, f64)> {
        use crate::sim::board::{Board, BoardKind, BoardScene};
        let board = Board::standard(BoardKind::Circles);
        let floor = World::generate(
            1,
            &SceneParams {
                ore: 0,
                piles: 0,
                ..SceneParams::default()
            },
            rig,
        );
        let scene = BoardScene {
            board: &board,
            pose_world: rig.rgb_to_world * pose,
            floor: &floor,
        };
        let tof = render_tof(
            &scene,
            rig,
            Look::plain(true, Dust::None),
            &TofScale::default(),
            1,
        );
        let invalid = TofScale::default().invalid_raw;
        tof.iter()
            .enumerate()
            .filter(|(_, p)| p[2] != invalid)
            .map(|(i, p)| (i, p[3] as f64))
            .collect()
    }

    #[test]
    fn the_tof_lens_spreads_a_circles_darkness_over_its_neighbours() {
        use crate::sim::board::{random_pose, Board, BoardKind};
        let sharp = Rig {
            tof_blur_px: 0.0,
            ..Rig::from_seed(3, 5.0)
        };
        let blurred = Rig {
            tof_blur_px: 0.6,
            ..sharp.clone()
        };
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let pose = random_pose(
            &Board::standard(BoardKind::Circles),
            &sharp,
            3.0..3.5,
            &mut rng,
        );
        let (a, b) = (
            returned_intensity(&sharp, pose),
            returned_intensity(&blurred, pose),
        );
        assert_eq!(a.len(), b.len(), "the blur moves light, not returns");
        // Along each row, the largest step between returned neighbours: the
        // rims of the circles, softened by the lens.
        let steepest = |px: &[(usize, f64)]| {
            px.windows(2)
                .filter(|w| w[1].0 == w[0].0 + 1)
                .map(|w| (w[1].1 - w[0].1).abs())
                .fold(0.0, f64::max)
        };
        let (sa, sb) = (steepest(&a), steepest(&b));
        assert!(
            sb < 0.8 * sa,
            "steepest step {sb} blurred against {sa} sharp"
        );
        // Light is spread, not lost: the board's sum stays within 2%.
        let sum = |px: &[(usize, f64)]| px.iter().map(|p| p.1).sum::<f64>();
        assert!(
            (sum(&b) / sum(&a) - 1.0).abs() < 0.02,
            "{} against {}",
            sum(&b),
            sum(&a)
        );
    }

    #[test]
    fn more_lamps_pale_the_shadows_and_wet_rock_glints() {
        let rig = Rig::from_seed(1, 5.0);
        let params = SceneParams {
            ore: 4,
            piles: 0,
            ..SceneParams::default()
        };
        let mut world = World::generate(2, &params, &rig);
        let harsh = Look::plain(true, Dust::None);
        let (one, ids) = render_rgb_linear(&world, &rig, harsh);
        let (four, _) = render_rgb_linear(&world, &rig, Look { lamps: 4, ..harsh });
        // Per floor pixel, four lamps' light over one's. The rig's own lamp
        // hangs by the cameras, so its shadows hide behind the rocks: a
        // few hundred pixels where only ambient light reached now get the
        // other lamps'. Those lamps stand on the walls and cast shadows the
        // cameras do see, where a quarter of the light is missing.
        let mut gain: Vec<f32> = one
            .iter()
            .zip(&four)
            .zip(&ids)
            .filter(|(_, &i)| i == 0)
            .map(|((a, b), _)| b[1] / a[1].max(1e-6))
            .collect();
        gain.sort_by(f32::total_cmp);
        let q = |q: f64| gain[((gain.len() - 1) as f64 * q) as usize];
        let lit = q(0.5);
        assert!(
            (0.5..2.0).contains(&lit),
            "four lamps light the floor {lit} times as bright"
        );
        assert!(
            q(0.9999) > 3.0 * lit,
            "the one lamp's shadows: {} times",
            q(0.9999)
        );
        assert!(
            q(0.005) < 0.8 * lit,
            "the other lamps' shadows: {} times",
            q(0.005)
        );
        let median = |g: &[f32]| g[g.len() / 2];

        world.wet = 0.5;
        let (wet, _) = render_rgb_linear(&world, &rig, harsh);
        let rock_dry = greens(&one, &ids, |i| i > 0);
        let rock_wet = greens(&wet, &ids, |i| i > 0);
        // Water darkens the rock and puts the lamp's highlight on the
        // facets that face it: pixels brighter wet than dry.
        assert!(median(&rock_wet) < 0.8 * median(&rock_dry));
        let glints = one
            .iter()
            .zip(&wet)
            .zip(&ids)
            .filter(|((d, w), &i)| i > 0 && w[1] > d[1] + 0.05)
            .count();
        assert!(
            glints * 1000 > rock_dry.len(),
            "{glints} of {} rock pixels glint",
            rock_dry.len()
        );
    }
}

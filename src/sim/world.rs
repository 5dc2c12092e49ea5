//! The scene: a heightfield over the winze floor (world z = 0, z up) holding
//! faceted ore rocks and mounds of small pieces, with albedo texture and the
//! exact truth of every instance.
//!
//! Cameras look down from 4-6 m, so a heightfield (one surface height per
//! floor point) loses only overhangs, which neither camera would see anyway.

use super::noise;
use super::rig::Rig;
use nalgebra::{Point2, Point3, Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

/// Heightfield cell size, metres: 4 mm is finer than one ToF pixel at 4 m.
pub const CELL_M: f64 = 0.004;

#[derive(Clone, Debug)]
pub struct SceneParams {
    pub ore: usize,
    pub piles: usize,
    pub height_m: f64,
    pub harsh_light: bool,
    pub dust: super::dust::Dust,
    /// Put the dark opening of the winze, crossed by grizzly bars, in view.
    pub winze: bool,
    pub shapes: Shapes,
    /// Contrast of the floor's fine grain (gravel fines and grit, 4-12 mm):
    /// the albedo varies by up to this share from cell to cell (0: none,
    /// the first recordings' floor).
    pub floor_grain: f64,
    /// Gravel spilt on the floor, pebbles per square metre (0: none): loose
    /// pieces 1-6 cm across, as high as half their width, that are floor,
    /// not rocks (they pass any grizzly and no breaker strikes them).
    pub gravel_spill_per_m2: f64,
    /// Focus, sensor noise and compression of the RGB frames.
    pub imaging: super::render::Imaging,
    /// Lamps lighting the floor (1-4, `Rig::lamps`).
    pub lamps: usize,
    /// Wet sheen: the specular share of rock and pile surfaces (0: dry,
    /// 0.5: freshly sprayed), which also darkens them as water does.
    pub wet: f64,
}

impl Default for SceneParams {
    fn default() -> Self {
        SceneParams {
            ore: 5,
            piles: 1,
            height_m: 5.0,
            harsh_light: true,
            dust: super::dust::Dust::None,
            winze: false,
            shapes: Shapes::default(),
            floor_grain: 0.0,
            gravel_spill_per_m2: 0.0,
            imaging: Default::default(),
            lamps: 1,
            wet: 0.0,
        }
    }
}

/// The ranges each pile's and rock's size and shape are drawn from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shapes {
    /// Pile diameter on the floor, metres.
    pub pile_diameter_m: (f64, f64),
    /// Flank slope of a pile, degrees: a cone whose height follows from its
    /// radius (angle of repose 25-40 degrees, a flat spread below).
    /// `None`: a paraboloid mound 0.18-0.35 m high whatever its size.
    pub pile_slope_deg: Option<(f64, f64)>,
    /// Spacing of a pile's pieces, metres (a piece is 0.9-1.9 spacings
    /// across); never over a quarter of the pile's diameter.
    pub piece_m: (f64, f64),
    /// Rock diameter (longest axis), metres.
    pub rock_diameter_m: (f64, f64),
    /// Rock albedo as a multiple of the floor's (1: the floor's colour).
    /// `None`: half 0.5-0.75 (wet, sulphides), half 1.3-1.6 (clean faces).
    pub rock_shade: Option<(f64, f64)>,
    /// Colour each rock and pile as one of `MINERALS` instead of a shade of
    /// the floor's own colour (then `rock_shade` is not used).
    pub minerals: bool,
    /// Share of the rocks drawn as rounded boulders rather than faceted
    /// blocks (0: none, the first recordings' rocks).
    pub boulders: f64,
    /// Share of the rocks with a smaller rock lying on top of them (0:
    /// none). The rest of the layout is the same whatever the share.
    pub stacked: f64,
}

/// What a winze's broken rock can be, as linear RGB albedo: the colour a
/// rock or pile takes with `Shapes::minerals`, one of these at random.
pub const MINERALS: [(&str, [f32; 3]); 5] = [
    ("pale limestone", [0.60, 0.57, 0.50]),
    ("dark basalt", [0.08, 0.08, 0.09]),
    ("oxidised ore (haematite, limonite)", [0.42, 0.22, 0.12]),
    ("sulphide-bearing ore", [0.26, 0.24, 0.17]),
    ("the floor's own rock", NOMINAL_FLOOR),
];

/// The middle of the floor's drawn colour: minerals are tints of it, so a
/// mineral keeps its colour on any floor to within the floor's own spread.
const NOMINAL_FLOOR: [f32; 3] = [0.46, 0.41, 0.35];

/// A mineral's colour as a tint of the floor's (what `World::at` multiplies
/// by the floor's colour), drawn from an object's own seed so that the
/// scene's layout is the same with and without minerals.
fn mineral_tint(object_seed: u64) -> [f32; 3] {
    let mut rng = ChaCha8Rng::seed_from_u64(object_seed ^ 0x4D49_4E45);
    let (_, c) = MINERALS[rng.gen_range(0..MINERALS.len())];
    let bright = rng.gen_range(0.9..1.1f32);
    std::array::from_fn(|i| c[i] / NOMINAL_FLOOR[i] * bright)
}

impl Default for Shapes {
    /// The ranges of the recordings made before these were options.
    fn default() -> Self {
        Shapes {
            pile_diameter_m: (1.0, 1.6),
            pile_slope_deg: None,
            piece_m: (0.04, 0.07),
            rock_diameter_m: (0.3, 1.2),
            rock_shade: None,
            minerals: false,
            boulders: 0.0,
            stacked: 0.0,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Class {
    Ore,
    Pile,
}

impl Class {
    pub fn name(self) -> &'static str {
        match self {
            Class::Ore => "ore",
            Class::Pile => "pile",
        }
    }
}

#[derive(Clone, Debug)]
pub struct Instance {
    pub id: u16,
    pub class: Class,
    pub height_m: f64,
    pub volume_m3: f64,
    /// Centroid of the solid above the floor, world frame.
    pub centroid_world: Point3<f64>,
}

/// The heightfield and what lies on it.
pub struct World {
    pub origin: Point2<f64>,
    pub nx: usize,
    pub ny: usize,
    pub height: Vec<f32>,
    /// Instance id per cell, 0 = floor.
    pub id: Vec<u16>,
    /// Linear RGB reflectance per cell.
    pub albedo: Vec<[f32; 3]>,
    /// Local darkening of crevices (ambient occlusion), 0..1.
    pub occlusion: Vec<f32>,
    pub max_height: f32,
    /// Lowest surface: below the floor inside the winze opening.
    pub min_height: f32,
    pub instances: Vec<Instance>,
    /// Specular share of the rocks' and piles' reflection (0: dry).
    pub wet: f32,
}

/// The winze opening: a rectangle of the floor that drops away into the
/// dark, crossed by steel grizzly bars flush with the floor.
#[derive(Clone, Copy, Debug)]
struct Winze {
    lo: Vector2<f64>,
    hi: Vector2<f64>,
    bar_pitch: f64,
    bar_width: f64,
}

const WINZE_DEPTH_M: f32 = -1.5;

impl Winze {
    fn random(rng: &mut ChaCha8Rng, lo: Point2<f64>, hi: Point2<f64>) -> Winze {
        let (w, h) = (rng.gen_range(1.2..1.8), rng.gen_range(1.0..1.6));
        let x0 = if rng.gen_bool(0.5) {
            lo.x + 0.5
        } else {
            hi.x - 0.5 - w
        };
        let y0 = rng.gen_range(lo.y + 0.5..hi.y - 0.5 - h);
        Winze {
            lo: Vector2::new(x0, y0),
            hi: Vector2::new(x0 + w, y0 + h),
            bar_pitch: rng.gen_range(0.35..0.5),
            bar_width: 0.10,
        }
    }

    /// Surface height and reflectance inside the opening, `None` outside.
    fn at(&self, p: Vector2<f64>) -> Option<(f32, f32)> {
        if p.x < self.lo.x || p.y < self.lo.y || p.x > self.hi.x || p.y > self.hi.y {
            return None;
        }
        let along = (p.x - self.lo.x) % self.bar_pitch;
        Some(if along < self.bar_width {
            (0.0, 0.12)
        } else {
            (WINZE_DEPTH_M, 0.02)
        })
    }

    fn keeps_clear(&self, c: Vector2<f64>, r: f64) -> bool {
        c.x + r < self.lo.x || c.x - r > self.hi.x || c.y + r < self.lo.y || c.y - r > self.hi.y
    }
}

/// A rock: a convex polytope (a freshly broken block, top surface = min
/// over its facet planes) or a rounded boulder.
struct Rock {
    centre: Vector2<f64>,
    radius: f64,
    /// (normal x, normal y, normal z, support distance), rock-centred.
    planes: Vec<[f64; 4]>,
    tint: [f32; 3],
    seed: u64,
    /// Semi-axes (along its yaw, across, up) and yaw of the ellipsoid the
    /// facets were cut to fit.
    axes: [f64; 3],
    yaw: f64,
    /// A weathered boulder: the top of that ellipsoid, not the facets.
    rounded: bool,
    /// Height of its underside above the floor: 0 on the floor, the
    /// surface it rests on for a rock lying on another.
    base: f64,
}

impl Rock {
    fn random(
        rng: &mut ChaCha8Rng,
        centre: Vector2<f64>,
        diameter: f64,
        shade: Option<(f64, f64)>,
    ) -> Rock {
        let a = diameter / 2.0;
        let b = a * rng.gen_range(0.6..1.0);
        let c = a * rng.gen_range(0.45..0.8);
        let yaw: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
        let (s, co) = yaw.sin_cos();
        let n_planes = rng.gen_range(14..24);
        let planes = (0..n_planes)
            .map(|_| {
                let phi: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
                let nz: f64 = rng.gen_range(0.12..1.0);
                let r = (1.0 - nz * nz).sqrt();
                let (lx, ly) = (r * phi.cos(), r * phi.sin());
                let support = ((a * lx).powi(2) + (b * ly).powi(2) + (c * nz).powi(2)).sqrt();
                // Rotate the local normal by the rock's yaw into the world.
                [
                    co * lx - s * ly,
                    s * lx + co * ly,
                    nz,
                    support * rng.gen_range(0.82..1.0),
                ]
            })
            .collect();
        // Freshly broken ore is darker (wet, sulphides) or paler (clean
        // faces) than the dusty, compacted floor; rarely its twin.
        let shade = match shade {
            Some((lo, hi)) => rng.gen_range(lo..hi) as f32,
            None if rng.gen_bool(0.5) => rng.gen_range(0.5..0.75),
            None => rng.gen_range(1.3..1.6),
        };
        Rock {
            centre,
            radius: a * 1.05,
            planes,
            tint: [
                shade * rng.gen_range(0.95..1.05),
                shade,
                shade * rng.gen_range(0.92..1.04),
            ],
            seed: rng.gen(),
            axes: [a, b, c],
            yaw,
            rounded: false,
            base: 0.0,
        }
    }

    /// The smaller rock lying on top of this one, if this is one of the
    /// `share` with one, drawn from this rock's own seed (so the rest of
    /// the scene's layout does not change with the share): 0.35-0.6 of its
    /// diameter, off its centre by up to a third of its radius, seated a
    /// little into its top (a fifth of the height there: it rests in a
    /// hollow between facets, not on a point).
    fn rock_on_top(&self, share: f64, shade: Option<(f64, f64)>) -> Option<Rock> {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ 0x5_7AC4);
        if share <= 0.0 || !rng.gen_bool(share.min(1.0)) {
            return None;
        }
        let d = 2.0 * self.axes[0] * rng.gen_range(0.35..0.6);
        let ang: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
        let off = self.axes[1] * rng.gen_range(0.0..1.0 / 3.0);
        let c = self.centre + Vector2::new(ang.cos(), ang.sin()) * off;
        let mut top = Rock::random(&mut rng, c, d, shade);
        top.base = 0.8 * self.height_at(c);
        Some(top)
    }

    /// The rock as `shapes` colour and round it (a mineral's tint, a
    /// boulder's top), each from its own seed.
    fn dressed(mut self, shapes: &Shapes) -> Rock {
        if shapes.minerals {
            self.tint = mineral_tint(self.seed);
        }
        self.rounded = self.drawn_rounded(shapes.boulders);
        self
    }

    /// Whether a rock is drawn rounded when `share` of them are, from its
    /// own seed (so the scene's layout does not change with the share).
    fn drawn_rounded(&self, share: f64) -> bool {
        share > 0.0 && ChaCha8Rng::seed_from_u64(self.seed ^ 0xB0_7D3E).gen_bool(share.min(1.0))
    }

    /// Height of the boulder's top: the upper half of its ellipsoid, a
    /// little smaller than the facets' (they were cut inside it), with the
    /// few millimetres of relief of a weathered surface.
    fn dome_height(&self, p: Vector2<f64>) -> f64 {
        let d = p - self.centre;
        let (s, c) = self.yaw.sin_cos();
        let (u, v) = (c * d.x + s * d.y, -s * d.x + c * d.y);
        let [a, b, h] = self.axes.map(|x| x * 0.92);
        let q = 1.0 - (u / a).powi(2) - (v / b).powi(2);
        if q <= 0.0 {
            return 0.0;
        }
        let rough = noise::fbm(self.seed, p.x as f32, p.y as f32, 0.08, 4) as f64 * 0.004;
        (h * q.sqrt() + rough).max(0.0)
    }

    fn height_at(&self, p: Vector2<f64>) -> f64 {
        let own = self.own_height_at(p);
        if own > 0.0 {
            self.base + own
        } else {
            0.0
        }
    }

    /// Height above its own underside.
    fn own_height_at(&self, p: Vector2<f64>) -> f64 {
        if self.rounded {
            return self.dome_height(p);
        }
        let d = p - self.centre;
        let top = self
            .planes
            .iter()
            .map(|pl| (pl[3] - pl[0] * d.x - pl[1] * d.y) / pl[2])
            .fold(f64::INFINITY, f64::min);
        if top <= 0.0 {
            return 0.0;
        }
        // Rough, chipped surface on top of the facets, a centimetre or so.
        let rough = noise::fbm(self.seed, p.x as f32, p.y as f32, 0.08, 4) as f64 * 0.012;
        (top + rough).max(0.0)
    }
}

/// A mound of small pieces: an irregular paraboloid or conical envelope
/// covered by stones on a jittered lattice.
struct Pile {
    centre: Vector2<f64>,
    radius: f64,
    top: f64,
    /// The envelope falls linearly from the top (a heap at its angle of
    /// repose), else as a paraboloid.
    cone: bool,
    spacing: f64,
    seed: u64,
    /// Colour of its pieces as a tint of the floor's (1, 1, 1 but for
    /// `Shapes::minerals`).
    tint: [f32; 3],
}

impl Pile {
    const FINES: u64 = u64::MAX;

    fn envelope(&self, p: Vector2<f64>) -> f64 {
        let d = p - self.centre;
        let theta = d.y.atan2(d.x) as f32;
        let wobble =
            1.0 + 0.25 * noise::fbm(self.seed, theta.cos() * 2.0, theta.sin() * 2.0, 1.0, 3) as f64;
        let r = d.norm() / (self.radius * wobble);
        if r >= 1.0 {
            0.0
        } else if self.cone {
            self.top * (1.0 - r)
        } else {
            self.top * (1.0 - r * r)
        }
    }

    /// Height of the pile at `p` and the index of the stone on top
    /// (`FINES` between stones).
    ///
    /// Fines fill the mound up to a stone's lower third, and at least a
    /// centimetre wherever the envelope stands: a heap of broken rock shows
    /// no floor between its pieces, so the pile is one solid instance.
    fn height_at(&self, p: Vector2<f64>) -> (f64, u64) {
        let g = p / self.spacing;
        let (gx, gy) = (g.x.floor() as i64, g.y.floor() as i64);
        let env = self.envelope(p);
        let fines = (env - 0.35 * self.spacing).max(env.min(0.01));
        let mut best = (fines, Self::FINES);
        for j in gy - 1..=gy + 1 {
            for i in gx - 1..=gx + 1 {
                let jx = noise::hash2(self.seed, i, j) as f64;
                let jy = noise::hash2(self.seed ^ 1, i, j) as f64;
                let c = Vector2::new(
                    (i as f64 + jx) * self.spacing,
                    (j as f64 + jy) * self.spacing,
                );
                let r = self.spacing * (0.45 + 0.5 * noise::hash2(self.seed ^ 2, i, j) as f64);
                let q = (p - c).norm_squared() / (r * r);
                if q >= 1.0 {
                    continue;
                }
                let base = self.envelope(c);
                if base <= 0.0 {
                    continue;
                }
                let h = base - 0.35 * r + 0.8 * r * (1.0 - q).sqrt();
                if h > best.0 {
                    best = (h, (i as u64) << 32 ^ (j as u64 & 0xffff_ffff));
                }
            }
        }
        best
    }
}

enum Object {
    Rock(Rock),
    Pile(Pile),
}

impl Object {
    fn centre(&self) -> Vector2<f64> {
        match self {
            Object::Rock(r) => r.centre,
            Object::Pile(p) => p.centre,
        }
    }
    fn reach(&self) -> f64 {
        match self {
            Object::Rock(r) => r.radius,
            Object::Pile(p) => p.radius * 1.3,
        }
    }
}

/// The floor rectangle the RGB camera sees, with a margin, in world x, y.
fn footprint(rig: &Rig) -> (Point2<f64>, Point2<f64>) {
    let intr = &rig.calibration.rgb;
    let (w, h) = super::rig::RGB_SIZE;
    let mut lo = Point2::new(f64::INFINITY, f64::INFINITY);
    let mut hi = Point2::new(f64::NEG_INFINITY, f64::NEG_INFINITY);
    let origin = rig.rgb_to_world.translation.vector;
    for &(u, v) in &[
        (0.0, 0.0),
        (w as f64, 0.0),
        (0.0, h as f64),
        (w as f64, h as f64),
    ] {
        let n = intr.unproject(&Point2::new(u, v));
        let dir = rig.rgb_to_world.rotation * Vector3::new(n.x, n.y, 1.0);
        let t = -origin.z / dir.z;
        let p = origin + dir * t;
        lo = Point2::new(lo.x.min(p.x), lo.y.min(p.y));
        hi = Point2::new(hi.x.max(p.x), hi.y.max(p.y));
    }
    let m = 0.3;
    (
        Point2::new(lo.x - m, lo.y - m),
        Point2::new(hi.x + m, hi.y + m),
    )
}

fn place_objects(
    rng: &mut ChaCha8Rng,
    params: &SceneParams,
    lo: Point2<f64>,
    hi: Point2<f64>,
    winze: Option<&Winze>,
) -> Vec<Object> {
    let inner = 0.6;
    let mut objects: Vec<Object> = Vec::new();
    let overlaps = |objs: &[Object], c: Vector2<f64>, r: f64, slack: f64| {
        objs.iter()
            .any(|o| (o.centre() - c).norm() < (o.reach() + r) * slack)
            || winze.is_some_and(|w| !w.keeps_clear(c, r))
    };
    let shapes = &params.shapes;
    for _ in 0..params.piles {
        for _attempt in 0..50 {
            let (d0, d1) = shapes.pile_diameter_m;
            let radius = rng.gen_range(d0 / 2.0..d1 / 2.0);
            // A pile wider than the view (a low camera) is not placed.
            if hi.x - lo.x < 2.0 * (inner + radius) || hi.y - lo.y < 2.0 * (inner + radius) {
                continue;
            }
            let c = Vector2::new(
                rng.gen_range(lo.x + inner + radius..hi.x - inner - radius),
                rng.gen_range(lo.y + inner + radius..hi.y - inner - radius),
            );
            if !overlaps(&objects, c, radius * 1.3, 1.0) {
                let (top, cone) = match shapes.pile_slope_deg {
                    None => (rng.gen_range(0.18..0.35), false),
                    Some((a0, a1)) => {
                        let slope: f64 = rng.gen_range(a0..a1);
                        (radius * slope.to_radians().tan(), true)
                    }
                };
                let (p0, p1) = shapes.piece_m;
                let spacing = rng.gen_range(p0..p1).min(radius / 2.0);
                let seed = rng.gen();
                objects.push(Object::Pile(Pile {
                    centre: c,
                    radius,
                    top,
                    cone,
                    spacing,
                    seed,
                    tint: if shapes.minerals {
                        mineral_tint(seed)
                    } else {
                        [1.0; 3]
                    },
                }));
                break;
            }
        }
    }
    for _ in 0..params.ore {
        for _attempt in 0..80 {
            let d = rng.gen_range(shapes.rock_diameter_m.0..shapes.rock_diameter_m.1);
            // Half of the rocks lean on a neighbour, as they do in a winze.
            let c = match objects.iter().rev().find(|o| matches!(o, Object::Rock(_))) {
                Some(prev) if rng.gen_bool(0.5) => {
                    let ang: f64 = rng.gen_range(0.0..std::f64::consts::TAU);
                    prev.centre()
                        + Vector2::new(ang.cos(), ang.sin()) * (prev.reach() + d / 2.0) * 0.92
                }
                _ => Vector2::new(
                    rng.gen_range(lo.x + inner + d / 2.0..hi.x - inner - d / 2.0),
                    rng.gen_range(lo.y + inner + d / 2.0..hi.y - inner - d / 2.0),
                ),
            };
            let inside = c.x - d / 2.0 > lo.x + inner
                && c.x + d / 2.0 < hi.x - inner
                && c.y - d / 2.0 > lo.y + inner
                && c.y + d / 2.0 < hi.y - inner;
            if inside && !overlaps(&objects, c, d / 2.0, 0.85) {
                let rock = Rock::random(rng, c, d, shapes.rock_shade).dressed(shapes);
                objects.push(Object::Rock(rock));
                break;
            }
        }
    }
    // After every other object, so that their ids and places stay.
    let on_top: Vec<Object> = objects
        .iter()
        .filter_map(|o| match o {
            Object::Rock(r) => r.rock_on_top(shapes.stacked, shapes.rock_shade),
            Object::Pile(_) => None,
        })
        .map(|rock| Object::Rock(rock.dressed(shapes)))
        .collect();
    objects.extend(on_top);
    objects
}

/// Mean over a (2r+1)^2 window, clamped at the borders: rows, then columns.
fn box_blur(src: &[f32], nx: usize, ny: usize, r: usize) -> Vec<f32> {
    let mut rows = vec![0.0f32; src.len()];
    rows.par_chunks_mut(nx).enumerate().for_each(|(j, out)| {
        let line = &src[j * nx..(j + 1) * nx];
        for (i, o) in out.iter_mut().enumerate() {
            let (lo, hi) = (i.saturating_sub(r), (i + r).min(nx - 1));
            *o = line[lo..=hi].iter().sum::<f32>() / (hi - lo + 1) as f32;
        }
    });
    let mut out = vec![0.0f32; src.len()];
    out.par_chunks_mut(nx).enumerate().for_each(|(j, o)| {
        let (lo, hi) = (j.saturating_sub(r), (j + r).min(ny - 1));
        for jj in lo..=hi {
            for (v, s) in o.iter_mut().zip(&rows[jj * nx..(jj + 1) * nx]) {
                *v += s;
            }
        }
        let n = (hi - lo + 1) as f32;
        o.iter_mut().for_each(|v| *v /= n);
    });
    out
}

/// What the world is made of, for the value of one heightfield cell.
struct Surfaces<'a> {
    winze: Option<&'a Winze>,
    objects: &'a [Object],
    floor_seed: u64,
    floor_tint: [f32; 3],
    floor_grain: f32,
    gravel_spill_per_m2: f64,
}

/// Lattice pitch of the spilt gravel: at most one pebble a cell, and a
/// pebble (at most 3 cm in radius) reaches only the cells next to its own.
const SPILL_PITCH_M: f64 = 0.05;

impl Surfaces<'_> {
    /// The floor's fine grain at `p`: one grit per 4 mm cell, on a coarser
    /// 12 mm mottle, around 1.
    fn grain(&self, p: Vector2<f64>) -> f32 {
        if self.floor_grain == 0.0 {
            return 1.0;
        }
        let (i, j) = ((p.x / CELL_M).floor() as i64, (p.y / CELL_M).floor() as i64);
        let grit = noise::hash2(self.floor_seed ^ 0x6752_6974, i, j) * 2.0 - 1.0;
        let mottle = noise::value(
            self.floor_seed ^ 0x4d6f_7474,
            p.x as f32 / 0.012,
            p.y as f32 / 0.012,
        ) * 2.0
            - 1.0;
        1.0 + self.floor_grain * (0.6 * grit + 0.4 * mottle)
    }

    /// The spilt pebble at `p`, if any: its height and its shade (a
    /// multiple of the floor's tint). Each lattice cell holds a pebble with
    /// the chance that gives `gravel_spill_per_m2`, at a hashed place and
    /// radius, so no random draw is spent and scenes without spill keep
    /// their bytes.
    fn pebble(&self, p: Vector2<f64>) -> Option<(f64, f32)> {
        if self.gravel_spill_per_m2 <= 0.0 {
            return None;
        }
        let chance = (self.gravel_spill_per_m2 * SPILL_PITCH_M * SPILL_PITCH_M).min(1.0) as f32;
        let seed = self.floor_seed ^ 0x5370_696c_6c00;
        let (ci, cj) = (
            (p.x / SPILL_PITCH_M).floor() as i64,
            (p.y / SPILL_PITCH_M).floor() as i64,
        );
        let mut best: Option<(f64, f32)> = None;
        for (i, j) in (ci - 1..=ci + 1).flat_map(|i| (cj - 1..=cj + 1).map(move |j| (i, j))) {
            if noise::hash2(seed, i, j) >= chance {
                continue;
            }
            let h = |k: u64| noise::hash2(seed ^ k, i, j) as f64;
            let centre = Vector2::new(
                (i as f64 + h(1)) * SPILL_PITCH_M,
                (j as f64 + h(2)) * SPILL_PITCH_M,
            );
            let r = 0.005 + 0.025 * h(3);
            let d2 = (p - centre).norm_squared() / (r * r);
            if d2 >= 1.0 {
                continue;
            }
            let height = r * (1.0 - d2).sqrt();
            if best.is_none_or(|(b, _)| height > b) {
                best = Some((height, 0.8 + 0.4 * h(4) as f32));
            }
        }
        best
    }

    /// The highest surface at floor position `p`: its height, its object's
    /// id (0 for the floor and the winze) and its albedo.
    fn at(&self, p: Vector2<f64>) -> (f64, u16, [f32; 3]) {
        let (px, py) = (p.x as f32, p.y as f32);
        // Floor: rock-coloured texture at several scales, stains, cracks.
        let tex = 1.0 + 0.35 * noise::fbm(self.floor_seed, px, py, 0.6, 6);
        let stain = 1.0 - 0.35 * (noise::fbm(self.floor_seed ^ 9, px, py, 1.5, 3) - 0.2).max(0.0);
        let crack_field = noise::fbm(self.floor_seed ^ 77, px, py, 0.9, 4).abs();
        let crack = if crack_field < 0.006 { 0.55 } else { 1.0 };
        let f = tex * stain * crack * self.grain(p);
        let mut best = (
            0.0f64,
            0u16,
            [
                self.floor_tint[0] * f,
                self.floor_tint[1] * f,
                self.floor_tint[2] * f,
            ],
        );
        if let Some((h, shade)) = self.pebble(p) {
            let t = tex * shade;
            best = (h, 0, self.floor_tint.map(|c| c * t));
        }
        if let Some((h, a)) = self.winze.and_then(|w| w.at(p)) {
            best = (h as f64, 0, [a, a, a * 1.05]);
        }
        for (k, obj) in self.objects.iter().enumerate() {
            if (p - obj.centre()).norm() > obj.reach() {
                continue;
            }
            let (h, tint, tex_seed) = match obj {
                Object::Rock(r) => (r.height_at(p), r.tint, r.seed),
                Object::Pile(pl) => {
                    let (h, stone) = pl.height_at(p);
                    let s = if stone == Pile::FINES {
                        0.7
                    } else {
                        0.8 + 0.4 * noise::hash2(pl.seed, stone as i64, 3)
                    };
                    let t = pl.tint;
                    (h, [s * t[0], s * 0.98 * t[1], s * 0.95 * t[2]], pl.seed)
                }
            };
            if h > best.0 {
                let t = 1.0 + 0.3 * noise::fbm(tex_seed, px, py, 0.15, 5);
                best = (
                    h,
                    (k + 1) as u16,
                    [
                        self.floor_tint[0] * tint[0] * t,
                        self.floor_tint[1] * tint[1] * t,
                        self.floor_tint[2] * tint[2] * t,
                    ],
                );
            }
        }
        best
    }
}

/// The true instances: each object's highest cell, the volume of its cells
/// and the centroid of that solid (objects that show no cell are none).
/// A cell's volume is its column down to the floor: for a rock lying on
/// another, what a camera above can measure of it.
fn instances(
    objects: &[Object],
    height: &[f32],
    id: &[u16],
    nx: usize,
    lo: Point2<f64>,
) -> Vec<Instance> {
    let ny = height.len() / nx;
    let cell_area = CELL_M * CELL_M;
    let mut acc = vec![(0.0f64, 0.0f64, Vector3::zeros()); objects.len()];
    for j in 0..ny {
        for i in 0..nx {
            let k = id[j * nx + i] as usize;
            if k == 0 {
                continue;
            }
            let h = height[j * nx + i] as f64;
            let v = h * cell_area;
            let a = &mut acc[k - 1];
            a.0 = a.0.max(h);
            a.1 += v;
            a.2 += Vector3::new(
                lo.x + (i as f64 + 0.5) * CELL_M,
                lo.y + (j as f64 + 0.5) * CELL_M,
                h / 2.0,
            ) * v;
        }
    }
    objects
        .iter()
        .zip(&acc)
        .enumerate()
        .filter(|(_, (_, a))| a.1 > 0.0)
        .map(|(k, (obj, a))| Instance {
            id: (k + 1) as u16,
            class: if matches!(obj, Object::Rock(_)) {
                Class::Ore
            } else {
                Class::Pile
            },
            height_m: a.0,
            volume_m3: a.1,
            centroid_world: Point3::from(a.2 / a.1),
        })
        .collect()
}

impl World {
    pub fn generate(seed: u64, params: &SceneParams, rig: &Rig) -> World {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let (lo, hi) = footprint(rig);
        let nx = ((hi.x - lo.x) / CELL_M).ceil() as usize;
        let ny = ((hi.y - lo.y) / CELL_M).ceil() as usize;
        // Drawn only when asked for, so scenes without it keep their bytes.
        let winze = params.winze.then(|| Winze::random(&mut rng, lo, hi));
        let objects = place_objects(&mut rng, params, lo, hi, winze.as_ref());
        let floor_seed: u64 = rng.gen();
        let floor_tint = [
            rng.gen_range(0.42..0.5f32),
            rng.gen_range(0.38..0.44f32),
            rng.gen_range(0.32..0.38f32),
        ];

        let scene = Surfaces {
            winze: winze.as_ref(),
            objects: &objects,
            floor_seed,
            floor_tint,
            floor_grain: params.floor_grain as f32,
            gravel_spill_per_m2: params.gravel_spill_per_m2,
        };
        let n = nx * ny;
        let mut height = vec![0.0f32; n];
        let mut id = vec![0u16; n];
        let mut albedo = vec![[0.0f32; 3]; n];
        height
            .par_chunks_mut(nx)
            .zip(id.par_chunks_mut(nx))
            .zip(albedo.par_chunks_mut(nx))
            .enumerate()
            .for_each(|(j, ((hrow, irow), arow))| {
                for i in 0..nx {
                    let p = Vector2::new(
                        lo.x + (i as f64 + 0.5) * CELL_M,
                        lo.y + (j as f64 + 0.5) * CELL_M,
                    );
                    let best = scene.at(p);
                    hrow[i] = best.0 as f32;
                    irow[i] = best.1;
                    arow[i] = best.2.map(|c| c.clamp(0.02, 0.95));
                }
            });
        // Crevices between and under rocks receive less lamp light.
        let blurred = box_blur(&height, nx, ny, 12);
        let occlusion = height
            .iter()
            .zip(&blurred)
            .map(|(&h, &b)| (1.0 - 4.0 * (b - h).max(0.0)).clamp(0.35, 1.0))
            .collect();
        let max_height = height.iter().copied().fold(0.0f32, f32::max);
        let min_height = height.iter().copied().fold(0.0f32, f32::min);

        let instances = instances(&objects, &height, &id, nx, lo);
        World {
            origin: lo,
            nx,
            ny,
            height,
            id,
            albedo,
            occlusion,
            max_height,
            min_height,
            instances,
            wet: params.wet as f32,
        }
    }

    /// How wet the surface at a floor position looks: rocks and piles as
    /// sprayed, the floor between them a third as glossy (puddles dry
    /// first where the floor is trodden).
    pub fn sheen_at(&self, x: f64, y: f64) -> f32 {
        if self.wet == 0.0 {
            return 0.0;
        }
        if self.id_at(x, y) > 0 {
            self.wet
        } else {
            self.wet / 3.0
        }
    }

    fn cell(&self, x: f64, y: f64) -> Option<(usize, usize)> {
        let i = ((x - self.origin.x) / CELL_M).floor();
        let j = ((y - self.origin.y) / CELL_M).floor();
        if i < 0.0 || j < 0.0 || i >= self.nx as f64 || j >= self.ny as f64 {
            None
        } else {
            Some((i as usize, j as usize))
        }
    }

    /// Bilinear surface height at a world x, y (0 outside the field).
    pub fn height_at(&self, x: f64, y: f64) -> f64 {
        let fx = (x - self.origin.x) / CELL_M - 0.5;
        let fy = (y - self.origin.y) / CELL_M - 0.5;
        let (i0, j0) = (fx.floor(), fy.floor());
        if i0 < 0.0 || j0 < 0.0 || i0 + 1.0 >= self.nx as f64 || j0 + 1.0 >= self.ny as f64 {
            return 0.0;
        }
        let (i, j) = (i0 as usize, j0 as usize);
        let (tx, ty) = ((fx - i0) as f32, (fy - j0) as f32);
        let h = |i: usize, j: usize| self.height[j * self.nx + i];
        let top = h(i, j) + (h(i + 1, j) - h(i, j)) * tx;
        let bot = h(i, j + 1) + (h(i + 1, j + 1) - h(i, j + 1)) * tx;
        (top + (bot - top) * ty) as f64
    }

    pub fn id_at(&self, x: f64, y: f64) -> u16 {
        self.cell(x, y).map_or(0, |(i, j)| self.id[j * self.nx + i])
    }

    pub fn albedo_at(&self, x: f64, y: f64) -> ([f32; 3], f32) {
        self.cell(x, y).map_or(([0.3; 3], 1.0), |(i, j)| {
            let k = j * self.nx + i;
            (self.albedo[k], self.occlusion[k])
        })
    }

    pub fn normal_at(&self, x: f64, y: f64) -> Vector3<f64> {
        let e = CELL_M * 1.5;
        let dx = (self.height_at(x + e, y) - self.height_at(x - e, y)) / (2.0 * e);
        let dy = (self.height_at(x, y + e) - self.height_at(x, y - e)) / (2.0 * e);
        Vector3::new(-dx, -dy, 1.0).normalize()
    }

    /// First intersection of a ray with the surface (floor included).
    pub fn intersect(&self, origin: Point3<f64>, dir: Vector3<f64>) -> Option<Point3<f64>> {
        if dir.z >= 0.0 && origin.z > self.max_height as f64 {
            return None;
        }
        let top = self.max_height as f64 + 0.01;
        let mut t = if origin.z > top {
            (origin.z - top) / -dir.z
        } else {
            0.0
        };
        let horiz = (dir.x * dir.x + dir.y * dir.y).sqrt().max(1e-9);
        let dt = (CELL_M / horiz).min(0.004 / dir.z.abs().max(1e-9));
        let mut prev = t;
        for _ in 0..20_000 {
            let p = origin + dir * t;
            if p.z <= self.height_at(p.x, p.y) {
                // Bisect between the last point above and this one.
                let (mut a, mut b) = (prev, t);
                for _ in 0..10 {
                    let m = 0.5 * (a + b);
                    let q = origin + dir * m;
                    if q.z <= self.height_at(q.x, q.y) {
                        b = m;
                    } else {
                        a = m;
                    }
                }
                return Some(origin + dir * b);
            }
            if p.z < self.min_height as f64 - 0.01 || (dir.z > 0.0 && p.z > top) {
                return None;
            }
            prev = t;
            // Far above the surface, stride by the vertical clearance.
            let clearance = p.z - self.max_height as f64;
            t += if clearance > 0.02 {
                (clearance / -dir.z.min(-1e-3)).max(dt)
            } else {
                dt
            };
        }
        None
    }

    /// Is a world point lit by a lamp (no surface between them)?
    pub fn lit(&self, p: Point3<f64>, lamp: Point3<f64>) -> bool {
        let d = (lamp - p).normalize();
        let start = p + d * 0.006 + Vector3::z() * 0.002;
        let top = self.max_height as f64 + 0.01;
        let horiz = (d.x * d.x + d.y * d.y).sqrt().max(1e-9);
        let dt = (CELL_M * 1.5 / horiz).min(0.006 / d.z.max(1e-9));
        let mut t = 0.0;
        loop {
            let q = start + d * t;
            if q.z > top {
                return true;
            }
            if q.z < self.height_at(q.x, q.y) {
                return false;
            }
            t += dt;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Mean green albedo of the cells of instance `id` (0: the floor).
    fn mean_albedo(w: &World, id: u16) -> f64 {
        let (s, n) =
            w.id.iter()
                .zip(&w.albedo)
                .filter(|(i, _)| **i == id)
                .fold((0.0, 0usize), |(s, n), (_, a)| (s + a[1] as f64, n + 1));
        s / n.max(1) as f64
    }

    #[test]
    fn rocks_drawn_at_shade_one_have_the_floors_colour() {
        let rig = Rig::from_seed(1, 5.0);
        let params = SceneParams {
            ore: 3,
            piles: 0,
            shapes: Shapes {
                rock_shade: Some((0.99, 1.01)),
                ..Shapes::default()
            },
            ..SceneParams::default()
        };
        let w = World::generate(4, &params, &rig);
        let floor = mean_albedo(&w, 0);
        for id in 1..=3 {
            let ratio = mean_albedo(&w, id) / floor;
            assert!(
                (0.85..1.15).contains(&ratio),
                "rock {id}: {ratio} of the floor's albedo"
            );
        }
        // The default draw keeps them clearly darker or paler.
        let w = World::generate(
            4,
            &SceneParams {
                ore: 3,
                piles: 0,
                ..SceneParams::default()
            },
            &rig,
        );
        let floor = mean_albedo(&w, 0);
        for id in 1..=3 {
            let ratio = mean_albedo(&w, id) / floor;
            assert!(
                !(0.85..1.15).contains(&ratio),
                "rock {id}: {ratio} of the floor's albedo"
            );
        }
    }

    #[test]
    fn a_boulder_is_the_top_of_its_ellipsoid_where_a_block_is_cut_in_facets() {
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut rock = Rock::random(&mut rng, Vector2::zeros(), 0.6, None);
        let [a, _, c] = rock.axes.map(|x| x * 0.92);
        let along = Vector2::new(rock.yaw.cos(), rock.yaw.sin());
        // The profile along the rock's long axis against the ellipse's.
        let off = |r: &Rock| {
            (-20..=20)
                .map(|k| {
                    let u = k as f64 / 20.0 * 0.98 * a;
                    let dome = c * (1.0 - (u / a).powi(2)).sqrt();
                    (r.height_at(along * u) - dome).abs()
                })
                .fold(0.0, f64::max)
        };
        let block = off(&rock);
        rock.rounded = true;
        let boulder = off(&rock);
        // A weathered surface's few millimetres, against facets centimetres off.
        assert!(
            boulder < 0.005,
            "the boulder is {boulder} m off its ellipsoid"
        );
        assert!(
            block > 0.01,
            "the block is only {block} m off the ellipsoid"
        );
        assert_eq!(rock.height_at(along * (1.01 * a)), 0.0, "past its rim");
    }

    /// Seed 3's scene of 6 rocks and `piles` piles with the default
    /// shapes, and with `shapes` instead.
    fn the_scene_and_with(shapes: Shapes, piles: usize) -> (World, World) {
        let rig = Rig::from_seed(1, 5.0);
        let default = SceneParams {
            ore: 6,
            piles,
            ..SceneParams::default()
        };
        let changed = SceneParams {
            shapes,
            ..default.clone()
        };
        (
            World::generate(3, &default, &rig),
            World::generate(3, &changed, &rig),
        )
    }

    #[test]
    fn boulders_keep_the_layout_of_the_blocks_they_replace() {
        let (a, b) = the_scene_and_with(
            Shapes {
                boulders: 1.0,
                ..Shapes::default()
            },
            0,
        );
        assert_eq!(a.instances.len(), b.instances.len());
        for (x, y) in a.instances.iter().zip(&b.instances) {
            let d = (x.centroid_world.xy() - y.centroid_world.xy()).norm();
            assert!(d < 0.1, "rock {} moved {d} m", x.id);
        }
        assert_ne!(a.height, b.height, "the rocks' shapes changed");
    }

    #[test]
    fn a_rock_on_top_stands_above_the_one_it_lies_on_and_the_rest_stays() {
        let (a, b) = the_scene_and_with(
            Shapes {
                stacked: 1.0,
                ..Shapes::default()
            },
            1,
        );
        // The first objects keep their ids and places; each rock has one
        // more on top, after them.
        let n = a.instances.len();
        assert_eq!(b.instances.len(), n + 6, "one rock on top of each of the 6");
        for (x, y) in a.instances.iter().zip(&b.instances) {
            assert_eq!(x.id, y.id);
            let d = (x.centroid_world.xy() - y.centroid_world.xy()).norm();
            assert!(d < 0.15, "object {} moved {d} m", x.id);
        }
        for top in &b.instances[n..] {
            assert_eq!(top.class, Class::Ore);
            // The rock below: the nearest of the first objects.
            let below = b.instances[..n]
                .iter()
                .min_by(|p, q| {
                    let d = |i: &Instance| (i.centroid_world.xy() - top.centroid_world.xy()).norm();
                    d(p).total_cmp(&d(q))
                })
                .unwrap();
            assert_eq!(below.class, Class::Ore);
            let was = a.instances.iter().find(|i| i.id == below.id).unwrap();
            assert!(
                top.height_m > was.height_m,
                "rock {} on top of {}: {:.3} m high, the one below {:.3} m",
                top.id,
                below.id,
                top.height_m,
                was.height_m
            );
        }
    }

    #[test]
    fn minerals_colour_rocks_from_basalt_to_limestone_on_the_same_layout() {
        let rig = Rig::from_seed(1, 5.0);
        let plain = SceneParams {
            ore: 8,
            piles: 2,
            ..SceneParams::default()
        };
        let coloured = SceneParams {
            shapes: Shapes {
                minerals: true,
                ..Shapes::default()
            },
            ..plain
        };
        let (mut darkest, mut palest, mut reddest) = (f64::MAX, 0.0f64, 0.0f64);
        for seed in 1..=4 {
            let a = World::generate(seed, &plain, &rig);
            let b = World::generate(seed, &coloured, &rig);
            // Colour is drawn apart from the layout: the same rocks, the same place.
            assert_eq!(a.height, b.height, "seed {seed}");
            assert_eq!(a.id, b.id, "seed {seed}");
            for inst in &b.instances {
                let cells: Vec<&[f32; 3]> =
                    b.id.iter()
                        .zip(&b.albedo)
                        .filter(|(i, _)| **i == inst.id)
                        .map(|(_, a)| a)
                        .collect();
                let mean = |c: usize| {
                    cells.iter().map(|a| a[c] as f64).sum::<f64>() / cells.len().max(1) as f64
                };
                darkest = darkest.min(mean(1));
                palest = palest.max(mean(1));
                reddest = reddest.max(mean(0) / mean(2).max(1e-6));
            }
        }
        // Basalt (0.08) is a fifth of the floor's green, limestone (0.57)
        // 1.4 times it, oxidised ore (0.42, 0.22, 0.12) over three times
        // as red as blue; the floor's own shades stay within 0.5-1.6 of it.
        assert!(darkest < 0.12, "darkest rock green {darkest}");
        assert!(palest > 0.48, "palest rock green {palest}");
        assert!(reddest > 3.0, "reddest rock red/blue {reddest}");
    }

    #[test]
    fn spilt_gravel_is_floor_as_dense_as_asked_and_at_most_3_cm_high() {
        let rig = Rig::from_seed(1, 5.0);
        let bare = SceneParams {
            ore: 0,
            piles: 0,
            ..SceneParams::default()
        };
        let w = World::generate(4, &bare, &rig);
        assert_eq!(w.max_height, 0.0);
        let spilt = SceneParams {
            gravel_spill_per_m2: 100.0,
            ..bare
        };
        let w = World::generate(4, &spilt, &rig);
        assert!(w.instances.is_empty() && w.id.iter().all(|&i| i == 0));
        assert!(
            w.max_height > 0.02 && w.max_height <= 0.03,
            "{}",
            w.max_height
        );
        // Pebble tops: raised cells higher than their 8 neighbours.
        let (nx, ny) = (w.nx, w.ny);
        let mut tops = 0;
        for j in 1..ny - 1 {
            for i in 1..nx - 1 {
                let h = w.height[j * nx + i];
                let higher = (-1i64..=1).all(|dj| {
                    (-1i64..=1).all(|di| {
                        let k = (j as i64 + dj) as usize * nx + (i as i64 + di) as usize;
                        (di, dj) == (0, 0) || w.height[k] < h
                    })
                });
                tops += (h > 0.0 && higher) as usize;
            }
        }
        let area = (nx * ny) as f64 * CELL_M * CELL_M;
        let per_m2 = tops as f64 / area;
        // Touching pebbles hide a few tops.
        assert!((80.0..=105.0).contains(&per_m2), "{per_m2} pebbles per m2");
    }
}

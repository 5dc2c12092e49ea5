//! The simulator's imaging options do what a camera and a recording do to
//! the light (a dim lamp, a soft focus, JPEG), and the 2D stages read them
//! back off the frames: the L* noise mean-shift can follow, and the edge
//! spread the edge confidence is read through.

use oresight::frame::TofScale;
use oresight::segment::{detect_edges, noise::half_luminance_noise, MergeParams};
use oresight::sim::render::{Imaging, Look, SensorNoise};
use oresight::sim::{render_pair, Rig, SceneParams, World};

/// One scene for every test: building it costs more than rendering it.
fn world() -> &'static (Rig, World) {
    static SCENE: std::sync::OnceLock<(Rig, World)> = std::sync::OnceLock::new();
    SCENE.get_or_init(|| {
        let rig = Rig::from_seed(2, 5.0);
        let world = World::generate(31, &SceneParams::default(), &rig);
        (rig, world)
    })
}

fn render(rig: &Rig, world: &World, imaging: Imaging) -> image::RgbImage {
    let look = Look {
        imaging,
        ..Look::plain(true, oresight::sim::render::Dust::None)
    };
    render_pair(world, rig, look, &TofScale::default(), 7).rgb
}

fn mean_green(img: &image::RgbImage) -> f64 {
    img.pixels().map(|p| p.0[1] as f64).sum::<f64>() / (img.width() * img.height()) as f64
}

#[test]
fn a_dim_lamp_keeps_the_brightness_and_adds_shot_noise() {
    let (rig, world) = world();
    let at = |lamp_level| {
        render(
            rig,
            world,
            Imaging {
                noise: SensorNoise::Photons { lamp_level },
                ..Imaging::default()
            },
        )
    };
    let (bright, dim) = (at(1.0), at(0.05));
    let (b, d) = (mean_green(&bright), mean_green(&dim));
    assert!(
        (d / b - 1.0).abs() < 0.03,
        "mean green {b:.1} at full light, {d:.1} dim"
    );
    // Shot noise grows as 1 / sqrt(light): sqrt(20) = 4.5 where the read
    // noise and the 8-bit steps do not weigh.
    let (nb, nd) = (half_luminance_noise(&bright), half_luminance_noise(&dim));
    assert!(
        (3.0..6.0).contains(&(nd / nb)),
        "L* noise {nb:.3} at full light, {nd:.3} dim"
    );
}

#[test]
fn a_soft_focus_is_read_back_as_the_edge_spread_and_keeps_its_edges() {
    let (rig, world) = world();
    let at = |focus_blur_px| {
        let img = render(
            rig,
            world,
            Imaging {
                focus_blur_px,
                ..Imaging::default()
            },
        );
        detect_edges(&img, &MergeParams::default())
    };
    let (sharp, soft) = (at(0.0), at(2.0));
    // Edges are detected on the 2x2 means: a 2 px blur is 1 px there,
    // with the renderer's own slight optical blur beside it.
    assert!(
        sharp.blur_px < 0.45,
        "sharp frame's spread {}",
        sharp.blur_px
    );
    assert!(
        (0.8..1.3).contains(&soft.blur_px),
        "soft frame's spread {}",
        soft.blur_px
    );
    // Read against a sharp step, a soft lens's edges fall under EDISON's
    // curves (an eighth of them were left at 1.5 px); read through the
    // measured spread, they stay.
    let (ns, nf) = (sharp.edge_pixels(), soft.edge_pixels());
    assert!(
        nf * 10 >= ns * 6,
        "{nf} edge pixels through a soft lens, {ns} sharp"
    );
}

#[test]
fn jpeg_quality_stores_what_a_jpeg_decodes() {
    let (rig, world) = world();
    let raw = render(rig, world, Imaging::default());
    let jpeg = render(
        rig,
        world,
        Imaging {
            jpeg_quality: Some(50),
            ..Imaging::default()
        },
    );
    let diff: Vec<f64> = raw
        .as_raw()
        .iter()
        .zip(jpeg.as_raw())
        .map(|(a, b)| (*a as f64 - *b as f64).abs())
        .collect();
    let mean = diff.iter().sum::<f64>() / diff.len() as f64;
    assert!(
        mean > 0.2 && mean < 4.0,
        "mean difference {mean:.2} grey levels"
    );
    // Quantised blocks lose the pixel noise.
    assert!(half_luminance_noise(&jpeg) < half_luminance_noise(&raw));
}

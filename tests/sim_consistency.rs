//! The simulator's two cameras agree with its truth: ToF points well above
//! the floor, projected with the true calibration, land on object pixels.

use oresight::frame::{TofFrame, TofScale};
use oresight::sim::{self, Rig, SceneParams};

#[test]
fn raised_tof_points_land_on_rgb_objects() {
    let rig = Rig::from_seed(3, 5.0);
    let f = sim::simulate_scene_frame(&rig, &SceneParams::default(), 11, 0);
    let tof = TofFrame {
        frame_id: 0,
        ts_ns: 0,
        width: 640,
        height: 480,
        raw: f.pair.tof.clone(),
        scale: TofScale::default(),
    };
    let cloud = tof.decode();
    let cal = rig.calibration;
    let (n, d) = rig.floor_in_rgb();
    let (mut on, mut total, mut dx, mut dy) = (0, 0, 0.0, 0.0);
    for (_, p) in cloud.valid_points() {
        let x = cal.to_rgb(&p.cast::<f64>());
        if n.dot(&x.coords) + d < 0.10 {
            continue;
        }
        let Some(px) = cal.rgb.project(&x) else {
            continue;
        };
        if px.x < 0.0 || px.y < 0.0 || px.x >= 2048.0 || px.y >= 1536.0 {
            continue;
        }
        total += 1;
        if f.pair.truth.get_pixel(px.x as u32, px.y as u32).0[0] > 0 {
            on += 1;
        } else {
            dx += px.x;
            dy += px.y;
        }
    }
    assert!(total > 1000, "the scene has raised points: {total}");
    let share = on as f64 / total as f64;
    assert!(
        share > 0.99,
        "{on} of {total} raised ToF points land on objects; misses centre ({:.0}, {:.0})",
        dx / (total - on).max(1) as f64,
        dy / (total - on).max(1) as f64
    );
}

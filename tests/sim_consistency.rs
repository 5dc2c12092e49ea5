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
        if f.pair
            .truth
            .get_pixel(
                (px.x + 0.5).min(2047.0) as u32,
                (px.y + 0.5).min(1535.0) as u32,
            )
            .0[0]
            > 0
        {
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

/// Darkness-weighted centroid of the circle imaged around `c` (radius `r` px).
fn imaged_centre(img: &image::RgbImage, c: nalgebra::Point2<f64>, r: f64) -> nalgebra::Point2<f64> {
    let grey = |x: i64, y: i64| {
        let p = img.get_pixel(x as u32, y as u32).0;
        (p[0] as f64 + p[1] as f64 + p[2] as f64) / 3.0
    };
    let win = (r * 1.6).ceil() as i64;
    let (cx, cy) = (c.x.round() as i64, c.y.round() as i64);
    // The white of the board just outside the circle, and the black inside.
    let mut ring = Vec::new();
    let mut core = Vec::new();
    for y in cy - win..=cy + win {
        for x in cx - win..=cx + win {
            let d = ((x as f64 - c.x).powi(2) + (y as f64 - c.y).powi(2)).sqrt();
            if d > r * 1.3 && d < r * 1.6 {
                ring.push(grey(x, y));
            } else if d < r * 0.5 {
                core.push(grey(x, y));
            }
        }
    }
    let med = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (white, black) = (med(&mut ring), med(&mut core));
    let (mut sx, mut sy, mut sw) = (0.0, 0.0, 0.0);
    for y in cy - win..=cy + win {
        for x in cx - win..=cx + win {
            let d = ((x as f64 - c.x).powi(2) + (y as f64 - c.y).powi(2)).sqrt();
            if d > r * 1.3 {
                continue;
            }
            let w = ((white - grey(x, y)) / (white - black)).clamp(0.0, 1.0);
            sx += w * x as f64;
            sy += w * y as f64;
            sw += w;
        }
    }
    nalgebra::Point2::new(sx / sw, sy / sw)
}

#[test]
fn board_circle_centres_project_onto_the_rendered_circles() {
    use oresight::sim::board::{poses, Board, BoardKind};
    for (kind, seed) in [(BoardKind::Circles, 5), (BoardKind::Acircles, 6)] {
        let rig = Rig::from_seed(2, 5.0);
        let board = Board::standard(kind);
        let pose = poses(&board, &rig, 1, oresight::sim::board::DISTANCE_M, seed)[0];
        let view = sim::simulate_calibration_view(
            &rig,
            &board,
            pose,
            sim::render::Look::calibration(),
            seed,
            0,
        );
        let intr = rig.calibration.rgb;
        let mut worst: f64 = 0.0;
        for c in board.centres() {
            let centre = pose * nalgebra::Point3::new(c.x, c.y, 0.0);
            let edge = pose * nalgebra::Point3::new(c.x + board.diameter_m / 2.0, c.y, 0.0);
            // OpenCV's convention, as the renderer's: pixel centres on integers.
            let px = intr.project(&centre).unwrap();
            let r = (intr.project(&edge).unwrap() - intr.project(&centre).unwrap()).norm();
            let seen = imaged_centre(&view.pair.rgb, px, r);
            // What a dark disc's centroid should be: the area centroid of
            // its projected outline (perspective and the lens move it off
            // the projected centre by up to a tenth of a pixel near a corner).
            let outline: Vec<nalgebra::Point2<f64>> = (0..64)
                .map(|k| {
                    let a = k as f64 / 64.0 * std::f64::consts::TAU;
                    let q = nalgebra::Point3::new(
                        c.x + board.diameter_m / 2.0 * a.cos(),
                        c.y + board.diameter_m / 2.0 * a.sin(),
                        0.0,
                    );
                    intr.project(&(pose * q)).unwrap()
                })
                .collect();
            let (mut area, mut mx, mut my) = (0.0, 0.0, 0.0);
            for k in 0..64 {
                let (p, q) = (outline[k], outline[(k + 1) % 64]);
                let cr = p.x * q.y - q.x * p.y;
                area += cr;
                mx += (p.x + q.x) * cr;
                my += (p.y + q.y) * cr;
            }
            let expected = nalgebra::Point2::new(mx / (3.0 * area), my / (3.0 * area));
            worst = worst.max((seen - expected).norm());
        }
        eprintln!("{kind:?}: worst centre offset {worst:.4} px");
        // Boards now reach the image corners, where the lamp's fall-off and
        // the vignetting shade one side of a circle more than the other and
        // move this grey-weighted measurement by up to a tenth of a pixel; a
        // renderer off by half a pixel (a convention error) still fails.
        assert!(
            worst < 0.15,
            "{kind:?} board at {:.2} m: worst centre offset {worst:.3} px",
            pose.translation.vector.norm()
        );
    }
}

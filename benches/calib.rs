//! Board detection on a simulated 2048x1536 RGB view and its 640x480 ToF
//! view, and the whole solve (intrinsics + rig pose) on 15 views of
//! projected board points, with a plain grey conversion of the frame as the
//! reference in the same run (the machine is shared: compare ratios).

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::{Point2, Point3};
use oresight::calib::blobs::{detect_blobs, BlobParams};
use oresight::calib::board::BoardSpec;
use oresight::calib::rays::fit_rays;
use oresight::calib::rig::{detect_board, detect_view, solve_rig, ViewDetection};
use oresight::calib::tof::{intensity_image, BoardPoints};
use oresight::calib::zhang::K3;
use oresight::plane::Plane;
use oresight::sim::{self, board::Board, board::BoardKind, Rig};

fn bench(c: &mut Criterion) {
    // The daemon's allocator settings (src/memory.rs), so the figures are its.
    oresight::memory::keep_freed_memory();
    let rig = Rig::from_seed(1, 5.0);
    let sboard = Board::standard(BoardKind::Circles);
    let poses = sim::board::poses(&sboard, &rig, 15, sim::board::DISTANCE_M, 1);
    let view = sim::simulate_calibration_view(
        &rig,
        &sboard,
        poses[0],
        sim::render::Look::calibration(),
        1,
        0,
    );
    let grey = image::DynamicImage::ImageRgb8(view.pair.rgb.clone()).to_luma8();
    let cloud = oresight::frame::TofFrame {
        frame_id: 0,
        ts_ns: 0,
        width: 640,
        height: 480,
        raw: view.pair.tof.clone(),
        scale: oresight::frame::TofScale::default(),
    }
    .decode();
    let board = BoardSpec::parse("circles:7x5:60").unwrap();
    let mut g = c.benchmark_group("calib");
    g.sample_size(10);
    g.bench_function("grey conversion 2048x1536 (reference)", |b| {
        b.iter(|| image::DynamicImage::ImageRgb8(view.pair.rgb.clone()).to_luma8())
    });
    g.bench_function("blobs 2048x1536", |b| {
        b.iter(|| detect_blobs(&grey, &BlobParams::default()))
    });
    g.bench_function("detect board RGB 2048x1536", |b| {
        b.iter(|| detect_board(&grey, &board).unwrap())
    });
    g.bench_function("detect board ToF 640x480 (intensity, rays, plane)", |b| {
        b.iter(|| {
            let _ = fit_rays(&cloud).unwrap();
            detect_board(&intensity_image(&cloud), &board).unwrap()
        })
    });
    g.bench_function("detect view (RGB + ToF)", |b| {
        b.iter(|| detect_view(&grey, &cloud, &board, 0.015))
    });
    // 15 views of exactly projected points with 0.1 px of deterministic jitter.
    let cal = rig.calibration;
    let tof_of_rgb = cal.tof_to_rgb.inverse();
    let object = board.object_points();
    let views: Vec<ViewDetection> = poses
        .iter()
        .enumerate()
        .map(|(v, pose)| {
            let world: Vec<Point3<f64>> = object
                .iter()
                .map(|o| pose * Point3::new(o.x, o.y, 0.0))
                .collect();
            let centres: Vec<Point2<f64>> = world
                .iter()
                .enumerate()
                .map(|(i, p)| {
                    let q = cal.rgb.project(p).unwrap();
                    let j = ((v * 31 + i * 17) % 11) as f64 / 50.0 - 0.1;
                    Point2::new(q.x + j, q.y - j)
                })
                .collect();
            let det = oresight::calib::grid::GridDetection {
                centres,
                radius_px: 10.0,
                step_px: 30.0,
                homography: oresight::calib::homography::Homography::from_matrix(
                    nalgebra::Matrix3::identity(),
                ),
                completed: Vec::new(),
            };
            ViewDetection {
                rgb: Ok(det),
                tof: Ok(BoardPoints {
                    centres: world.iter().map(|p| tof_of_rgb * p).collect(),
                    pixels: Vec::new(),
                    plane: Plane {
                        normal: nalgebra::Vector3::z(),
                        d: 1.0,
                    },
                    plane_rms_m: 0.001,
                    plane_points: 100,
                }),
                tof_grid: None,
                rays: None,
                rgb_clipped: 0,
            }
        })
        .collect();
    g.bench_function("solve 15 views (Zhang + LM + bias correction + PnP)", |b| {
        b.iter(|| solve_rig(&board, &views, (2048, 1536), 0.015, K3::Fixed, None).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

//! Mean-shift segmentation, both modes, at 640x480, 1024x768 and 2048x1536,
//! on crops of a simulated winze frame (rocks, a pile, textured floor), at
//! the paper's hs 7, hr 6.5 (the EDISON comparison's); and the full frame at
//! the config's default bandwidths.

use criterion::{criterion_group, criterion_main, Criterion};
use oresight::segment::{mean_shift, MeanShiftParams, Mode};
use oresight::sim::{self, Rig, SceneParams};

fn bench(c: &mut Criterion) {
    // The daemon's allocator settings (src/memory.rs), so the figures are its.
    oresight::memory::keep_freed_memory();
    let rig = Rig::from_seed(1, 5.0);
    let frame = sim::simulate_scene_frame(&rig, &SceneParams::default(), 3, 0)
        .pair
        .rgb;
    let mut g = c.benchmark_group("segment");
    g.sample_size(10);
    for (w, h) in [(640u32, 480u32), (1024, 768), (2048, 1536)] {
        let img =
            image::imageops::crop_imm(&frame, (2048 - w) / 2, (1536 - h) / 2, w, h).to_image();
        for mode in [Mode::Fast, Mode::Exact] {
            if mode == Mode::Exact && w > 1024 {
                continue; // several seconds a run: measured once by benches/compare/run.sh
            }
            let p = MeanShiftParams {
                hs: 7.0,
                hr: 6.5,
                min_region: 50,
                mode,
                hr_per_noise: 0.0,
            };
            g.bench_function(format!("{mode:?} {w}x{h}"), |b| {
                b.iter(|| mean_shift(&img, &p).unwrap())
            });
        }
    }
    // What the daemon runs: the config's default bandwidths (finer hr, more
    // regions), full frame.
    let d = oresight::config::SegmentConfig::default();
    let p = MeanShiftParams {
        hs: d.hs,
        hr: d.hr,
        min_region: d.min_region,
        mode: Mode::Fast,
        hr_per_noise: 0.0,
    };
    g.bench_function(format!("Fast 2048x1536 at the default hr {}", d.hr), |b| {
        b.iter(|| mean_shift(&frame, &p).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

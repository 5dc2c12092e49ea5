//! Embedded-confidence edges and edge-supported merging on a full
//! 2048x1536 simulated winze frame (the stage after mean-shift), with the
//! mean-shift fast mode alone alongside as the reference in the same run;
//! mean-shift and merging at the config's default hr and at the paper's.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use oresight::segment::{self, edges, mean_shift, MeanShiftParams, MergeParams, Mode};
use oresight::sim::{self, Rig, SceneParams};

fn bench(c: &mut Criterion) {
    // The daemon's allocator settings (src/memory.rs), so the figures are its.
    oresight::memory::keep_freed_memory();
    let rig = Rig::from_seed(1, 5.0);
    let img = sim::simulate_scene_frame(&rig, &SceneParams::default(), 3, 0)
        .pair
        .rgb;
    // The daemon's defaults, and the paper's hr 6.5 as the reference:
    // merging's work grows with mean-shift's regions.
    let d = oresight::config::SegmentConfig::default();
    let mp = MergeParams::default();
    let mut g = c.benchmark_group("edges");
    g.sample_size(10);
    g.bench_function("edges 2048x1536", |b| {
        b.iter(|| {
            let (half, hw, hh) = edges::half_grey(&img);
            edges::detect(&half, hw, hh, &mp.edges)
        })
    });
    for (name, hr) in [("paper's", 6.5), ("default", d.hr)] {
        let ms = MeanShiftParams {
            hs: d.hs,
            hr,
            min_region: d.min_region,
            mode: Mode::Fast,
            hr_per_noise: 0.0,
        };
        let seg = mean_shift(&img, &ms).unwrap();
        g.bench_function(
            format!("mean-shift fast 2048x1536, {name} hr {hr} (reference)"),
            |b| b.iter(|| mean_shift(&img, &ms).unwrap()),
        );
        g.bench_function(
            format!("edges + merging + feature 2048x1536, {name} hr {hr} (segment_merged minus mean-shift)"),
            // The copy of the mean-shift result it consumes is made outside
            // the timing: the daemon hands it over, it does not copy it.
            |b| {
                b.iter_batched(
                    || seg.clone(),
                    |s| segment::merge_by_edges(&img, s, &mp),
                    BatchSize::LargeInput,
                )
            },
        );
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

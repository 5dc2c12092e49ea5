//! The whole per-pair work on one sim-frames pair: reading and decoding the
//! recording, segmentation, the analysis (projection + floor +
//! classification) for both segmenters and step by step, and the full
//! threaded pipeline over the three committed pairs.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use oresight::config::Config;
use oresight::pipeline::{self, Analyser, FloorSource, PipelineOptions};
use oresight::source::{ReplaySource, Source};
use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

fn setup() -> (Config, ReplaySource) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let cfg = Config::load(&root.join("config/oresight.toml")).expect("default config");
    let src =
        ReplaySource::open(&root.join("sim-frames/winze-a"), false, false).expect("sim-frames");
    (cfg, src)
}

fn analyser(cfg: &Config) -> Analyser {
    let cal = oresight::calib::load_calibration(&cfg.calibration).expect("calibration");
    Analyser::new(
        cal,
        FloorSource::from_config(&cfg.floor),
        cfg.classify.clone(),
    )
}

fn bench(c: &mut Criterion) {
    // The daemon's allocator settings (src/memory.rs), so the figures are its.
    oresight::memory::keep_freed_memory();
    let (cfg, mut src) = setup();
    let pair = src
        .next_pair(&oresight::source::Stop::new())
        .unwrap()
        .unwrap();
    let mut g = c.benchmark_group("pipeline");
    g.sample_size(10);
    g.bench_function("read+decode one pair (BayerRG8 + ToF PNG)", |b| {
        let (_, s) = setup();
        let e = oresight::recording::read_frames_csv(s.layout()).unwrap()[0];
        b.iter(|| s.read(&e).unwrap())
    });
    let segmenter = pipeline::Segmenter::from_config(&cfg);
    g.bench_function("segment one pair (mean-shift + edges + merging)", |b| {
        b.iter(|| segmenter.run(&pair.rgb.image).unwrap())
    });
    let seg = segmenter.run(&pair.rgb.image).unwrap();
    g.bench_function(
        "analyse one pair (project + floor + classify regions)",
        |b| {
            let mut a = analyser(&cfg);
            b.iter(|| a.process(&pair, &seg))
        },
    );
    // The analysis step by step, each on the previous step's output.
    let (w, h) = pair.rgb.image.dimensions();
    g.bench_function("analysis step: decode ToF", |b| {
        b.iter(|| pair.tof.decode())
    });
    let decoded = pair.tof.decode();
    g.bench_function("analysis step: drop isolated returns", |b| {
        b.iter_batched(
            || decoded.clone(),
            |mut c| oresight::cloud::speckle::drop_isolated(&mut c),
            BatchSize::LargeInput,
        )
    });
    let mut tof = decoded.clone();
    oresight::cloud::speckle::drop_isolated(&mut tof);
    let cal = oresight::calib::load_calibration(&cfg.calibration).expect("calibration");
    g.bench_function("analysis step: into the RGB frame and image", |b| {
        b.iter(|| oresight::cloud::view_from_rgb(&tof, &cal, w, h))
    });
    let view = oresight::cloud::view_from_rgb(&tof, &cal, w, h);
    g.bench_function("analysis step: floor plane (config's mode)", |b| {
        let mut a = analyser(&cfg);
        b.iter(|| a.floor_plane(&pair, &tof, &view.floor_sample).unwrap())
    });
    let floor = analyser(&cfg)
        .floor_plane(&pair, &tof, &view.floor_sample)
        .unwrap();
    // The thresholds as the pipeline sets them for this frame's floor.
    let params = cfg.classify.on_floor(floor.rms_m);
    g.bench_function("analysis step: rocks from regions", |b| {
        b.iter(|| oresight::classify::classify(&seg, &view.projected, &floor.plane, &params))
    });
    let rays = oresight::calib::rays::fit_rays(&tof).expect("rays");
    g.bench_function("analysis step: patches without depth", |b| {
        let p = oresight::cloud::no_depth::NoDepthParams::default();
        b.iter(|| {
            oresight::cloud::no_depth::no_depth_patches(&tof, &rays, &floor.plane, &cal, (w, h), &p)
        })
    });
    g.bench_function("analysis step: ToF rays (once per run)", |b| {
        b.iter(|| oresight::calib::rays::fit_rays(&tof).unwrap())
    });
    let whole = oresight::segment::whole_frame(&pair.rgb.image);
    g.bench_function(
        "analyse one pair, whole-frame (project + floor + cells)",
        |b| {
            let mut a = analyser(&cfg);
            b.iter(|| a.process(&pair, &whole))
        },
    );
    g.bench_function("threaded pipeline, 3 pairs from disk", |b| {
        b.iter(|| {
            let (cfg, src) = setup();
            let opts = PipelineOptions {
                queue_pairs: 2,
                segment_threads: 0,
                segmenter: pipeline::Segmenter::from_config(&cfg),
            };
            let s = pipeline::run(
                Box::new(src),
                analyser(&cfg),
                Vec::new(),
                &opts,
                Arc::new(AtomicBool::new(false)),
                Box::new(|_| {}),
            );
            assert_eq!(s.published, 3);
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

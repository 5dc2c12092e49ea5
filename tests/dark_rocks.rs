//! Rocks the ToF camera cannot see: dark rock at range returns no depth,
//! so it gets no points and no region. The result must say so
//! (`no_depth`, a warning) rather than leave it out in silence; a box of
//! `classify.no_depth_ignore_px` (the winze opening) silences it on purpose.

mod common;

use common::*;
use std::path::Path;

/// Two rocks 0.4-0.5 m across, 6 m down, at a tenth of the floor's
/// brightness: too dark for the ToF camera at that range.
const DARK_ROCKS: &str =
    "--seed 11 --ore 2 --piles 0 --height-m 6 --rock-shade 0.1..0.12 --rock-diameter-m 0.4..0.5";

/// A replay of `rec` with the default config, `extra` added to its
/// `[classify]` section, writing overlays to `dir/name`: the run, and the
/// first frame's result.
fn replay_with(dir: &Path, rec: &Path, extra: &str, name: &str) -> (ReplayRun, serde_json::Value) {
    let cal = rec.join("truth/calibration.toml");
    let config = config_with_floor(dir, Some(&cal), "mode = \"auto\"");
    let text = std::fs::read_to_string(&config).unwrap();
    let text = text.replacen("[classify]\n", &format!("[classify]\n{extra}\n"), 1);
    std::fs::write(&config, text).unwrap();
    let overlays = dir.join(name);
    let run = replay_to_temp_with(
        rec,
        &[
            "--config",
            config.to_str().unwrap(),
            "--overlay-out",
            overlays.to_str().unwrap(),
        ],
    );
    assert!(run.out.ok, "{}", run.out.stderr);
    let first = results(&run.results())[0].clone();
    (run, first)
}

#[test]
fn dark_rocks_without_depth_are_reported_where_they_lie_not_dropped_in_silence() {
    let tmp = tempfile::tempdir().unwrap();
    let rec = simulated_scene(tmp.path(), "dark", DARK_ROCKS);
    let (run, r) = replay_with(tmp.path(), &rec, "", "overlays");
    // The operators see a magenta box round each.
    assert!(
        magenta_px(&tmp.path().join("overlays")) > 200,
        "no box drawn"
    );
    let patches = r["no_depth"].as_array().expect("no_depth listed");
    assert_eq!(patches.len(), 2, "{r}");
    for p in patches {
        // Each is a rock's size on the floor, 6 m down.
        let size = p["size_m"].as_array().unwrap();
        let longest = size[0].as_f64().unwrap();
        assert!((0.25..0.6).contains(&longest), "{p}");
        assert!(
            (p["centroid_m"][2].as_f64().unwrap() - 6.0).abs() < 0.3,
            "{p}"
        );
    }
    let warnings = r["warnings"].as_array().unwrap();
    assert_eq!(
        warnings
            .iter()
            .filter(|w| w.as_str().unwrap().contains("no ToF return"))
            .count(),
        2,
        "{r}"
    );
    // The scorer: both rocks are missed (no region), each inside a patch,
    // and no patch lies on bare floor.
    let o = &run.score(&rec)["overall"];
    assert_eq!(o["ore"]["true_positives"], 0, "{o}");
    assert_eq!(o["no_depth"]["missed_flagged"], 2, "{o}");
    assert_eq!(o["no_depth"]["missed_silent"], 0, "{o}");
    assert_eq!(o["no_depth"]["on_nothing"], 0, "{o}");

    // A box over the whole image (as over a deep winze) silences them.
    let whole = "no_depth_ignore_px = [[0, 0, 2048, 1536]]";
    let (_, r) = replay_with(tmp.path(), &rec, whole, "ignored");
    assert!(r.get("no_depth").is_none(), "{r}");
    assert!(r.get("warnings").is_none(), "{r}");
    assert_eq!(magenta_px(&tmp.path().join("ignored")), 0);
}

/// Pixels of the first overlay in `dir` near the no-depth boxes' magenta
/// (JPEG blurs it a little); nothing else in a winze is that colour.
fn magenta_px(dir: &Path) -> usize {
    let img = image::open(dir.join("000000.jpg")).unwrap().to_rgb8();
    img.pixels()
        .filter(|p| p[0] > 190 && p[1] < 110 && p[2] > 190)
        .count()
}

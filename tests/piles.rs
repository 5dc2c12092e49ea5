//! Ore or pile at any size (issue 27): scenes simulated for the purpose,
//! replayed with their true calibration and scored by `oresight evaluate`.
//! No size enters the rule, so a small rock must stay ore and a small heap
//! and a wide, low spread must both be piles; and two rocks that touch
//! stay two.

mod common;

use common::*;
use std::path::Path;

/// The overall scores of replaying `rec` with its true calibration.
fn scored(rec: &Path) -> serde_json::Value {
    let cal = rec.join("truth/calibration.toml");
    let run = replay_to_temp_with(
        rec,
        &["--calibration", cal.to_str().unwrap(), "--floor", "auto"],
    );
    assert!(run.out.ok, "{}", run.out.stderr);
    run.score(rec)["overall"].clone()
}

fn count(o: &serde_json::Value, class: &str, what: &str) -> u64 {
    o[class][what].as_u64().unwrap()
}

/// A scene: its name, `simulate scene` arguments, and whether its one
/// object must come out as ore (else as one pile, mostly in one region).
const SCENES: [(&str, &str, bool); 4] = [
    // A rock 0.2 m across, alone, 5 m below the cameras.
    (
        "lone rock 0.2 m",
        "--seed 7 --ore 1 --piles 0 --rock-diameter-m 0.19..0.21",
        true,
    ),
    // A heap 0.25 m across at 30-35 degrees, of 3-5 cm pieces.
    (
        "heap 0.25 m",
        "--seed 8 --ore 0 --piles 1 --wide --pile-diameter-m 0.24..0.26 --pile-slope-deg 30..35 --piece-m 0.03..0.05",
        false,
    ),
    // A spread 2 m across and 8-10 degrees steep, of 4-8 cm pieces.
    (
        "spread 2 m",
        "--seed 9 --ore 0 --piles 1 --wide --pile-diameter-m 1.9..2.1 --pile-slope-deg 8..10 --piece-m 0.04..0.08",
        false,
    ),
    // A spread 1.6 m across of 8-15 cm stones, larger than the relief's
    // quadrics: its relief reads 1.28 (ore, before the tops rule), its
    // height map holds the stones' tops apart.
    (
        "spread of large stones",
        "--seed 10 --ore 0 --piles 1 --wide --pile-diameter-m 1.4..1.8 --pile-slope-deg 8..12 --piece-m 0.08..0.15",
        false,
    ),
];

#[test]
fn a_lone_small_rock_is_ore_and_a_small_heap_and_a_wide_spread_are_piles() {
    let tmp = tempfile::tempdir().unwrap();
    for (k, (what, args, ore)) in SCENES.iter().enumerate() {
        let o = scored(&simulated_scene(tmp.path(), &format!("scene{k}"), args));
        if *ore {
            assert_eq!(count(&o, "ore", "true_positives"), 1, "{what}: {o}");
            assert_eq!(count(&o, "pile", "predicted"), 0, "{what}: {o}");
        } else {
            assert_eq!(count(&o, "pile", "true_positives"), 1, "{what}: {o}");
            assert_eq!(
                count(&o, "ore", "predicted"),
                0,
                "{what}: no piece is ore: {o}"
            );
            // One region, down to the layer of pieces at its rim (before
            // piles grew past a rock's flank height: 0.82 and 0.66 on the
            // heap, 0.97 and 0.74 on the spread).
            let outline = &o["pile_outlines"];
            let cover = outline["largest_region_cover"].as_f64().unwrap();
            assert!(cover >= 0.88, "{what}: its largest region covers {cover}");
            let recall = outline["boundary_recall"].as_f64().unwrap();
            assert!(recall >= 0.85, "{what}: boundary recall {recall}");
        }
    }
}

/// A spread 1.5 m across of 8-15 cm stones that the height map cuts into
/// a heap and three pieces along its lit rim: the pieces that are heaps
/// themselves join it (before: three piles and an ore piece, the largest
/// covering 0.76). A 0.3 m piece on top, with one top and a smooth relief,
/// stays apart as ore: nothing tells it from a rock lying on the heap.
#[test]
fn touching_piles_are_one_heap() {
    let tmp = tempfile::tempdir().unwrap();
    let args = "--seed 13 --ore 0 --piles 1 --wide --pile-diameter-m 1.4..1.8 --pile-slope-deg 8..12 --piece-m 0.08..0.15";
    let o = scored(&simulated_scene(tmp.path(), "spread", args));
    assert_eq!(count(&o, "pile", "truth"), 1, "{o}");
    assert_eq!(count(&o, "pile", "predicted"), 1, "{o}");
    assert_eq!(count(&o, "pile", "true_positives"), 1, "{o}");
    let cover = o["pile_outlines"]["largest_region_cover"].as_f64().unwrap();
    assert!(cover >= 0.9, "its largest region covers {cover}");
}

/// Small rocks lying low: 0.15-0.2 m across and 4.2-5.3 cm high (seed 32's
/// truth), under the 7 cm that a threshold fitted to the first simulator's
/// rocks demanded. 5 m below the cameras the floor plane leaves about 5 mm
/// RMS, so the threshold is 4 cm: the three over 5 cm are rocks, and none
/// is a pile. The 4.2 cm one's 98th-percentile height reads under 4 cm.
#[test]
fn small_low_rocks_stand_out_of_the_floors_noise() {
    let tmp = tempfile::tempdir().unwrap();
    let args = "--seed 32 --ore 4 --piles 0 --rock-diameter-m 0.15..0.2";
    let o = scored(&simulated_scene(tmp.path(), "low", args));
    assert_eq!(count(&o, "ore", "truth"), 4, "{o}");
    assert!(count(&o, "ore", "true_positives") >= 3, "{o}");
    assert_eq!(count(&o, "pile", "predicted"), 0, "{o}");
}

/// Gravel spilt on the floor (pebbles 1-6 cm across, up to 3 cm high) is
/// floor: alone it gives no rock, and four rocks lying in it are found as
/// four ore, with no pebble among them.
#[test]
fn spilt_gravel_is_floor_and_rocks_in_it_are_found() {
    let tmp = tempfile::tempdir().unwrap();
    let bare = scored(&simulated_scene(
        tmp.path(),
        "spill",
        "--seed 40 --ore 0 --piles 0 --gravel-spill 200",
    ));
    for class in ["ore", "pile"] {
        assert_eq!(count(&bare, class, "predicted"), 0, "{bare}");
    }
    let rocks = scored(&simulated_scene(
        tmp.path(),
        "rocks",
        "--seed 41 --ore 4 --piles 0 --gravel-spill 150",
    ));
    assert_eq!(count(&rocks, "ore", "truth"), 4, "{rocks}");
    assert_eq!(count(&rocks, "ore", "true_positives"), 4, "{rocks}");
    assert_eq!(count(&rocks, "ore", "predicted"), 4, "{rocks}");
    assert_eq!(count(&rocks, "pile", "predicted"), 0, "{rocks}");
}

/// Two rocks of the floor's own colour lying against each other: colour
/// hardly parts them, so the height map's two tops must (issue 27, point 3).
#[test]
fn two_touching_rocks_of_the_floors_colour_are_two_rocks() {
    let tmp = tempfile::tempdir().unwrap();
    let args = "--seed 12 --ore 2 --piles 0 --rock-shade 0.97..1.03 --rock-diameter-m 0.3..0.6";
    let o = scored(&simulated_scene(tmp.path(), "touching", args));
    assert_eq!(count(&o, "ore", "truth"), 2, "{o}");
    assert_eq!(count(&o, "ore", "true_positives"), 2, "{o}");
    assert_eq!(count(&o, "ore", "predicted"), 2, "{o}");
}

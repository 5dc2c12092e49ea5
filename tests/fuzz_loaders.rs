//! Properties the loaders must keep whatever they are given: the config and
//! calibration loaders and the PNG readers never panic or hang, and every
//! refusal says where (a key, a line, a file). Random TOML values and
//! shapes, random bytes and truncations; kept small for CI.

use oresight::config::Config;
use proptest::prelude::*;
use std::path::Path;

/// A TOML value of any kind, nested a little.
fn toml_value() -> impl Strategy<Value = String> {
    let leaf = prop_oneof![
        any::<i64>().prop_map(|v| v.to_string()),
        any::<f64>().prop_map(|v| if v.is_finite() {
            format!("{v:?}")
        } else {
            "nan".into()
        }),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        any::<bool>().prop_map(|v| v.to_string()),
        "[a-z ]{0,8}".prop_map(|s| format!("{s:?}")),
    ];
    leaf.prop_recursive(2, 12, 4, |inner| {
        prop::collection::vec(inner, 0..5).prop_map(|v| format!("[{}]", v.join(", ")))
    })
}

const CONFIG_KEYS: &[(&str, &str)] = &[
    ("segment", "hs"),
    ("segment", "hr"),
    ("segment", "min_region"),
    ("edges", "t_c"),
    ("floor", "normal"),
    ("floor", "d_m"),
    ("floor", "mode"),
    ("classify", "height_threshold_m"),
    ("classify", "height_per_floor_rms"),
    ("pipeline", "queue_pairs"),
    ("source.rgb", "packet_size"),
    ("source.tof", "width"),
    ("source.link", "pair_tolerance_ms"),
];

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn the_config_loader_never_panics_and_names_what_it_refuses(
        k in 0..CONFIG_KEYS.len(),
        value in toml_value(),
        cameras in any::<bool>(),
    ) {
        let (table, key) = CONFIG_KEYS[k];
        let kind = if cameras { "cameras" } else { "replay" };
        let text = format!(
            "calibration = \"c.toml\"\n[source]\nkind = \"{kind}\"\nreplay = \"r\"\n[source.rgb]\ncamera = \"1\"\n[source.tof]\ncamera = \"2\"\n[{table}]\n{key} = {value}\n"
        );
        if let Err(e) = Config::parse(Path::new("fuzz.toml"), &text) {
            let msg = e.to_string();
            prop_assert!(msg.starts_with("config fuzz.toml:"), "{msg}");
            // Either a range check naming the key, or the TOML parser's
            // message, which gives the line and the key.
            prop_assert!(msg.contains('`') || msg.contains("line"), "{msg}");
        }
    }

    #[test]
    fn the_calibration_loader_never_panics_and_names_the_file(
        field in 0..5usize,
        value in toml_value(),
    ) {
        let mut fields = [("K", "[[1740.0, 0.0, 1024.0], [0.0, 1740.0, 768.0], [0.0, 0.0, 1.0]]".to_string()),
            ("dist", "[-0.12, 0.05, 0.0002, -0.0001, 0.0]".to_string()),
            ("R", "[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]".to_string()),
            ("t_mm", "[0.0, 65.0, 0.0]".to_string()),
            ("image_size", "[2048, 1536]".to_string())];
        fields[field].1 = value;
        let text: String = fields.iter().map(|(k, v)| format!("{k} = {v}\n")).collect();
        if let Err(e) = oresight::calib::file::parse_calibration(Path::new("fuzz-cal.toml"), &text) {
            prop_assert!(e.to_string().contains("fuzz-cal.toml"), "{e}");
        }
    }

    #[test]
    fn png_readers_skip_and_name_random_bytes_and_truncations(
        cut in 0usize..4000,
        noise in prop::collection::vec(any::<u8>(), 0..64),
        at in 0usize..4000,
    ) {
        // A real label PNG, cut short and with bytes overwritten.
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("000000.png");
        image::ImageBuffer::<image::Luma<u16>, _>::from_fn(64, 48, |x, y| image::Luma([(x * y) as u16])).save(&path).unwrap();
        let mut bytes = std::fs::read(&path).unwrap();
        bytes.truncate(cut.min(bytes.len()));
        for (i, b) in noise.iter().enumerate() {
            if let Some(slot) = bytes.get_mut(at + i) {
                *slot = *b;
            }
        }
        std::fs::write(&path, &bytes).unwrap();
        if let Err(e) = oresight::recording::read_label_png(&path) {
            prop_assert!(oresight::errors::chain(&e).contains("000000.png"), "{e}");
        }
        let meta = oresight::recording::TofMeta {
            camera: oresight::recording::CameraId { width: 64, height: 48, ..Default::default() },
            pixel_format: "Coord3D_ABCY16".into(), scale_mm: [0.25; 3], offset_mm: [0.0; 3], invalid_raw: 65535,
            calib_focal_length_px: None, calib_optical_center_px: None, calib_lens_distortion: None,
            operating_mode: None, settings: Default::default(),
        };
        if let Err(e) = oresight::recording::read_tof_png(&path, &meta) {
            prop_assert!(oresight::errors::chain(&e).contains("000000.png"), "{e}");
        }
        for pixel_format in [oresight::recording::RgbPixelFormat::RGB8, oresight::recording::RgbPixelFormat::BayerRG8] {
            let rgb = oresight::recording::RgbMeta {
                camera: oresight::recording::CameraId { width: 64, height: 48, ..Default::default() }, pixel_format, settings: Default::default(),
            };
            if let Err(e) = oresight::recording::read_rgb_png(&path, &rgb) {
                prop_assert!(oresight::errors::chain(&e).contains("000000.png"), "{e}");
            }
        }
    }
}

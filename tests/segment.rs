//! `oresight segment` on image files.

mod common;

use common::*;

#[test]
fn segment_writes_labels_and_overlay_and_refuses_16_bit() {
    let tmp = tempfile::tempdir().unwrap();
    let img = image::RgbImage::from_fn(120, 80, |x, _| {
        if x < 60 {
            image::Rgb([90, 80, 70])
        } else {
            image::Rgb([200, 190, 170])
        }
    });
    let input = tmp.path().join("in.png");
    img.save(&input).unwrap();
    let (labels, overlay) = (tmp.path().join("l.png"), tmp.path().join("o.png"));
    let out = oresight(&[
        "segment",
        input.to_str().unwrap(),
        "--labels-out",
        labels.to_str().unwrap(),
        "--overlay-out",
        overlay.to_str().unwrap(),
        "--mode",
        "exact",
    ]);
    assert!(out.ok, "{}", out.stderr);
    assert!(out.stderr.contains("2 regions"), "{}", out.stderr);
    let l = oresight::recording::read_label_png(&labels).unwrap();
    assert_ne!(l.get_pixel(10, 10), l.get_pixel(110, 10));
    assert_eq!(
        image::open(&overlay).unwrap().to_rgb8().get_pixel(59, 40).0,
        [255, 40, 40],
        "boundary drawn"
    );

    let deep = tmp.path().join("deep.png");
    image::ImageBuffer::<image::Rgb<u16>, Vec<u16>>::new(16, 16)
        .save(&deep)
        .unwrap();
    let out = oresight(&[
        "segment",
        deep.to_str().unwrap(),
        "--labels-out",
        labels.to_str().unwrap(),
    ]);
    assert!(!out.ok);
    assert!(
        out.stderr.contains("deep.png") && out.stderr.contains("8-bit"),
        "{}",
        out.stderr
    );

    let out = oresight(&["segment", input.to_str().unwrap(), "--hs", "-1"]);
    assert!(!out.ok);
    assert!(out.stderr.contains("hs = -1"), "{}", out.stderr);

    let broken = tmp.path().join("broken.png");
    std::fs::write(&broken, b"\x89PNG not really").unwrap();
    let out = oresight(&["segment", broken.to_str().unwrap()]);
    assert!(!out.ok);
    assert!(out.stderr.contains("broken.png"), "{}", out.stderr);
}

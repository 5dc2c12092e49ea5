//! `/metrics` in the Prometheus text format (0.0.4), and the same figures as
//! the JSON the live page reads (`/api/status`). Written out by hand: a
//! few dozen series over the daemon's own atomics, no registry needed.

use crate::telemetry::{Histogram, Telemetry};
use std::fmt::Write;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Duration;

/// Latency bucket bounds, seconds.
const BUCKETS_S: [f64; 12] = [
    0.01, 0.025, 0.05, 0.1, 0.2, 0.3, 0.5, 0.75, 1.0, 2.0, 5.0, 10.0,
];

/// Sink counters that are levels, not totals.
const GAUGES: [&str; 2] = ["clients", "connected"];

struct Out(String);

impl Out {
    fn head(&mut self, name: &str, kind: &str, help: &str) {
        let _ = writeln!(self.0, "# HELP {name} {help}\n# TYPE {name} {kind}");
    }
    fn value(&mut self, name: &str, labels: &str, v: impl std::fmt::Display) {
        if labels.is_empty() {
            let _ = writeln!(self.0, "{name} {v}");
        } else {
            let _ = writeln!(self.0, "{name}{{{labels}}} {v}");
        }
    }
    fn one(&mut self, name: &str, kind: &str, help: &str, v: impl std::fmt::Display) {
        self.head(name, kind, help);
        self.value(name, "", v);
    }
    fn histogram(&mut self, name: &str, labels: &str, h: &Histogram) {
        let bounds_ms: Vec<f64> = BUCKETS_S.iter().map(|s| s * 1000.0).collect();
        let sep = if labels.is_empty() { "" } else { "," };
        for (b, n) in BUCKETS_S.iter().zip(h.cumulative(&bounds_ms)) {
            self.value(
                &format!("{name}_bucket"),
                &format!("{labels}{sep}le=\"{b}\""),
                n,
            );
        }
        let count = h.count();
        self.value(
            &format!("{name}_bucket"),
            &format!("{labels}{sep}le=\"+Inf\""),
            count,
        );
        self.value(&format!("{name}_sum"), labels, h.sum_ms() / 1000.0);
        self.value(&format!("{name}_count"), labels, count);
    }
}

/// A label value with `\`, `"` and newlines escaped.
fn esc(s: &str) -> String {
    s.replace('\\', "\\\\")
        .replace('"', "\\\"")
        .replace('\n', "\\n")
}

fn l(a: &AtomicU64) -> u64 {
    a.load(Ordering::Relaxed)
}

pub fn render(t: &Telemetry, stale_after: Duration) -> String {
    let mut o = Out(String::new());
    let c = &t.counters;
    o.one(
        "oresight_uptime_seconds",
        "gauge",
        "Seconds since the daemon started.",
        t.uptime().as_secs_f64(),
    );
    let health = t.health(stale_after);
    o.one(
        "oresight_healthy",
        "gauge",
        "1 while the source delivers and results are fresh.",
        u8::from(health.ok),
    );
    o.one(
        "oresight_results_per_second",
        "gauge",
        "Results published per second, over the last 32.",
        t.results_per_s(),
    );
    for (name, help, v) in [
        (
            "oresight_frame_pairs_captured_total",
            "Frame pairs the source delivered.",
            l(&c.captured),
        ),
        (
            "oresight_frame_pairs_skipped_total",
            "Frame pairs skipped as unreadable (missing, corrupt, wrong size).",
            l(&c.skipped),
        ),
        (
            "oresight_frame_pairs_dropped_total",
            "Frame pairs dropped at capture because the pipeline was busy.",
            l(&c.dropped),
        ),
        (
            "oresight_frame_pairs_failed_total",
            "Frame pairs whose segmentation or analysis failed.",
            l(&c.failed),
        ),
        (
            "oresight_results_published_total",
            "Results handed to the publishers.",
            l(&c.published),
        ),
        (
            "oresight_publish_errors_total",
            "Results a sink failed to deliver.",
            t.publish_errors(),
        ),
        (
            "oresight_camera_losses_total",
            "Times a camera was lost.",
            l(&c.camera_losses),
        ),
    ] {
        o.one(name, "counter", help, v);
    }
    o.head(
        "oresight_rocks_total",
        "counter",
        "Rocks in published results, by class.",
    );
    o.value("oresight_rocks_total", "class=\"ore\"", l(&t.ore));
    o.value("oresight_rocks_total", "class=\"pile\"", l(&t.pile));
    o.head(
        "oresight_stage_latency_seconds",
        "histogram",
        "Time per frame pair: each stage's own work, and total from arrival to publication.",
    );
    for (stage, h) in [
        ("segmentation", &t.latency.segmentation),
        ("analysis", &t.latency.analysis),
        ("total", &t.latency.total),
    ] {
        o.histogram(
            "oresight_stage_latency_seconds",
            &format!("stage=\"{stage}\""),
            h,
        );
    }
    if let Some(cams) = t.cameras() {
        cameras(&mut o, cams);
    }
    sinks(&mut o, t);
    o.0
}

fn cameras(o: &mut Out, s: &crate::source::camera::SourceStats) {
    type Field = fn(&crate::source::camera::CameraStats) -> &AtomicU64;
    let series: [(&str, &str, Field); 10] = [
        ("frames", "Complete frames received.", |c| &c.frames),
        (
            "lost_frames",
            "Frames the camera sent that never arrived (frame id gaps).",
            |c| &c.lost_frames,
        ),
        (
            "incomplete_buffers",
            "Buffers Aravis returned incomplete.",
            |c| &c.failed_buffers,
        ),
        ("underruns", "Frames Aravis had no free buffer for.", |c| {
            &c.underruns
        }),
        ("missing_packets", "GVSP packets missing.", |c| {
            &c.missing_packets
        }),
        ("resent_packets", "GVSP packets resent.", |c| {
            &c.resent_packets
        }),
        ("dropped", "Frames dropped because pairing was busy.", |c| {
            &c.dropped
        }),
        (
            "connects",
            "Times the camera was opened and configured.",
            |c| &c.connects,
        ),
        (
            "failed_attempts",
            "Failed attempts to open or configure the camera.",
            |c| &c.failed_attempts,
        ),
        ("losses", "Times the camera was lost.", |c| &c.losses),
    ];
    for (name, help, field) in series {
        let metric = format!("oresight_camera_{name}_total");
        o.head(&metric, "counter", help);
        for (cam, st) in [("rgb", &s.rgb), ("tof", &s.tof)] {
            o.value(&metric, &format!("camera=\"{cam}\""), l(field(st)));
        }
    }
    o.head(
        "oresight_camera_streaming",
        "gauge",
        "1 while the camera streams.",
    );
    for (cam, st) in [("rgb", &s.rgb), ("tof", &s.tof)] {
        o.value(
            "oresight_camera_streaming",
            &format!("camera=\"{cam}\""),
            u8::from(st.streaming.load(Ordering::Relaxed)),
        );
    }
    o.one(
        "oresight_camera_pairs_total",
        "counter",
        "Frame pairs made from the two cameras.",
        l(&s.paired),
    );
    o.head(
        "oresight_camera_unmatched_total",
        "counter",
        "Frames that found no partner in time.",
    );
    o.value(
        "oresight_camera_unmatched_total",
        "camera=\"rgb\"",
        l(&s.unmatched_rgb),
    );
    o.value(
        "oresight_camera_unmatched_total",
        "camera=\"tof\"",
        l(&s.unmatched_tof),
    );
}

fn sinks(o: &mut Out, t: &Telemetry) {
    let sinks = t.sinks();
    let label =
        |s: &crate::telemetry::SinkStats| format!("sink=\"{}\",name=\"{}\"", s.kind, esc(&s.name));
    for (metric, help, field) in [
        (
            "oresight_sink_delivered_total",
            "Results a sink delivered.",
            (|s| &s.delivered) as fn(&crate::telemetry::SinkStats) -> &AtomicU64,
        ),
        (
            "oresight_sink_dropped_total",
            "Results dropped from a sink's queue because it fell behind.",
            |s| &s.dropped,
        ),
        (
            "oresight_sink_errors_total",
            "Results a sink failed on.",
            |s| &s.errors,
        ),
    ] {
        o.head(metric, "counter", help);
        for s in &sinks {
            o.value(metric, &label(s), l(field(s)));
        }
    }
    o.head(
        "oresight_sink_latency_seconds",
        "histogram",
        "From the later frame's arrival to a sink having delivered the result.",
    );
    for s in &sinks {
        o.histogram("oresight_sink_latency_seconds", &label(s), &s.latency);
    }
    // Each sink's own counters, one family per name.
    let mut names: Vec<&'static str> = sinks
        .iter()
        .flat_map(|s| s.extras())
        .map(|(n, _)| n)
        .collect();
    names.sort_unstable();
    names.dedup();
    for n in names {
        let gauge = GAUGES.contains(&n);
        let metric = if gauge {
            format!("oresight_sink_{n}")
        } else {
            format!("oresight_sink_{n}_total")
        };
        o.head(
            &metric,
            if gauge { "gauge" } else { "counter" },
            &format!("Sink counter `{n}` (see docs/publishing.md)."),
        );
        for s in &sinks {
            for (en, v) in s.extras() {
                if en == n {
                    o.value(&metric, &label(s), v);
                }
            }
        }
    }
}

/// The live page's figures: health, source, rates, counters, sinks.
pub fn status_json(t: &Telemetry, stale_after: Duration, source: &str) -> serde_json::Value {
    let c = &t.counters;
    let h = t.health(stale_after);
    let ms = |h: &Histogram, p: f64| h.percentile_ms(p);
    let cameras = t.cameras().map(|s| {
        let cam = |c: &crate::source::camera::CameraStats| {
            serde_json::json!({
                "streaming": c.streaming.load(Ordering::Relaxed),
                "frames": l(&c.frames),
                "lost_frames": l(&c.lost_frames),
                "losses": l(&c.losses),
                "connects": l(&c.connects),
            })
        };
        serde_json::json!({"rgb": cam(&s.rgb), "tof": cam(&s.tof), "paired": l(&s.paired)})
    });
    serde_json::json!({
        "healthy": h.ok,
        "health": h.reason,
        "source": source,
        "uptime_s": t.uptime().as_secs_f64(),
        "results_per_s": t.results_per_s(),
        "latency_ms": {
            "p50": ms(&t.latency.total, 50.0),
            "p99": ms(&t.latency.total, 99.0),
        },
        "frame_pairs": {
            "captured": l(&c.captured),
            "published": l(&c.published),
            "skipped": l(&c.skipped),
            "dropped": l(&c.dropped),
            "failed": l(&c.failed),
        },
        "rocks": {"ore": l(&t.ore), "pile": l(&t.pile)},
        "cameras": cameras,
        "sinks": t.sinks().iter().map(|s| serde_json::json!({
            "sink": s.kind,
            "name": s.name,
            "delivered": l(&s.delivered),
            "dropped": l(&s.dropped),
            "errors": l(&s.errors),
        })).collect::<Vec<_>>(),
    })
}

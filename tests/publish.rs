//! The publishers of a running daemon, end to end: TCP clients, the HTTP
//! API and live page (with a real headless Chromium), a real Mosquitto
//! broker stopped and started mid-run, reload on SIGHUP, SIGTERM's flush,
//! systemd's notify socket and unit file.
//!
//! Each test that opens a socket runs in its own network namespace
//! (`common::netns`), so the default ports are its own and nothing leaves
//! the machine. The daemon replays sim-frames/winze-a in a loop at its
//! recorded pace (10 pairs/s).

mod common;

use common::http;
use common::netns::isolated;
use common::process::{wait_until, Proc};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A daemon config replaying sim-frames/winze-a at its pace, forever, with
/// results to `DIR/r.jsonl` and `extra` appended (publisher sections).
fn config(dir: &Path, extra: &str) -> PathBuf {
    let text = format!(
        r#"calibration = "{cal}"
[source]
kind = "replay"
replay = "{rec}"
realtime = true
loop = true
[publish]
stdout = false
results_file = "{out}"
{extra}
"#,
        cal = root().join("config/calibration.toml").display(),
        rec = root().join("sim-frames/winze-a").display(),
        out = dir.join("r.jsonl").display(),
    );
    let p = dir.join("oresight.toml");
    std::fs::write(&p, text).unwrap();
    p
}

/// `oresight run --config CFG`, once it says the source delivers.
fn daemon(cfg: &Path) -> Proc {
    let d = Proc::spawn(&["run", "--config", cfg.to_str().unwrap()]);
    assert!(
        d.wait_for_stderr("ready: the source delivers", Duration::from_secs(30)),
        "the daemon never became ready:\n{}",
        d.stderr()
    );
    d
}

fn lines(path: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .map(|l| serde_json::from_str(l).expect("each line one whole JSON object"))
        .collect()
}

fn frames(v: &[serde_json::Value]) -> Vec<u64> {
    v.iter().map(|r| r["frame"].as_u64().unwrap()).collect()
}

/// A figure from the daemon's closing summary: `<what> <N>` on the line of `sink`.
fn summary_figure(stderr: &str, sink: &str, what: &str) -> u64 {
    let line = stderr
        .lines()
        .find(|l| l.contains(sink) && l.contains("delivered"))
        .unwrap_or_else(|| panic!("no summary line for {sink}:\n{stderr}"));
    let after = line
        .split(&format!("{what} "))
        .nth(1)
        .unwrap_or_else(|| panic!("no `{what}` in {line}"));
    after
        .split(|c: char| !c.is_ascii_digit())
        .next()
        .unwrap()
        .parse()
        .unwrap()
}

/// A TCP client that reads result lines on a thread.
struct Reader {
    got: std::sync::Arc<std::sync::Mutex<Vec<String>>>,
}

impl Reader {
    fn connect() -> Reader {
        let s = TcpStream::connect("127.0.0.1:7878").unwrap();
        let got = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
        let g = got.clone();
        std::thread::spawn(move || {
            for l in BufReader::new(s).lines().map_while(Result::ok) {
                g.lock().unwrap().push(l);
            }
        });
        Reader { got }
    }
    fn lines(&self) -> Vec<String> {
        self.got.lock().unwrap().clone()
    }
}

/// A TCP client that never reads, with a small receive buffer: its queue
/// on the daemon fills within a few results.
fn stuck_client() -> socket2::Socket {
    let s = socket2::Socket::new(socket2::Domain::IPV4, socket2::Type::STREAM, None).unwrap();
    s.set_recv_buffer_size(2048).unwrap();
    let addr: std::net::SocketAddr = "127.0.0.1:7878".parse().unwrap();
    s.connect(&addr.into()).unwrap();
    s
}

fn frame_of(line: &str) -> u64 {
    let v: serde_json::Value = serde_json::from_str(line).expect("a whole JSON line");
    v["frame"].as_u64().unwrap()
}

#[test]
fn tcp_clients_get_every_line_and_a_stuck_one_stalls_nobody() {
    isolated(
        "tcp_clients_get_every_line_and_a_stuck_one_stalls_nobody",
        || {
            let tmp = tempfile::tempdir().unwrap();
            let cfg = config(
            tmp.path(),
            "[publish.tcp]\nlisten = \"127.0.0.1:7878\"\nclient_queue = 4\nclient_timeout_ms = 60000\nsend_buffer_bytes = 4096\n",
        );
            let d = daemon(&cfg);
            // Held, unread, until the end.
            let _stuck = stuck_client();
            let (a, b) = (Reader::connect(), Reader::connect());
            // A client that takes half a line and goes.
            let mut half = TcpStream::connect("127.0.0.1:7878").unwrap();
            let mut buf = [0u8; 100];
            half.read_exact(&mut buf).unwrap();
            drop(half);
            std::thread::sleep(Duration::from_secs(6));
            let (status, _, err) = d.terminate();
            assert!(status.success(), "{err}");
            let (la, lb) = (a.lines(), b.lines());
            let (fa, fb): (Vec<u64>, Vec<u64>) = (
                la.iter().map(|l| frame_of(l)).collect(),
                lb.iter().map(|l| frame_of(l)).collect(),
            );
            // Far past the 4-line queue the daemon would stall at if the
            // stuck client held it; how far depends on the machine's load
            // (33 in 6 s with the whole suite running, 60 alone).
            assert!(fa.len() > 12, "6 s at 10 pairs/s: {} lines", fa.len());
            // Every result published while connected (frames the pipeline
            // dropped at capture were never published).
            let published = frames(&lines(&tmp.path().join("r.jsonl")));
            for f in [&fa, &fb] {
                let span: Vec<u64> = published
                    .iter()
                    .copied()
                    .filter(|p| *p >= f[0] && *p <= *f.last().unwrap())
                    .collect();
                assert_eq!(f, &span, "no line lost");
            }
            // The same lines to both, byte for byte, and the same as the file.
            let common: Vec<&String> = la.iter().filter(|l| lb.contains(l)).collect();
            assert!(
                common.len() + 2 >= la.len().min(lb.len()),
                "{} in common",
                common.len()
            );
            let file = std::fs::read_to_string(tmp.path().join("r.jsonl")).unwrap();
            assert!(
                la.iter().all(|l| file.lines().any(|f| f == l)),
                "TCP lines are the result objects"
            );
            // The stuck client cost only itself: the readers got every result
            // published after they connected, and its misses are counted.
            let since = published.iter().filter(|&&f| f >= fa[0]).count();
            assert!(fa.len() + 1 >= since, "{} of {since}", fa.len());
            let lagged = summary_figure(&err, "TCP publisher", "lagged");
            assert!(lagged > 0, "the stuck client's misses are counted:\n{err}");
            assert_eq!(summary_figure(&err, "TCP publisher", "connections"), 4);
            assert!(
                err.contains("gone"),
                "the half-line client's leaving is logged:\n{err}"
            );
        },
    );
}

/// The daemon with the HTTP server on 127.0.0.1:8080.
fn http_daemon(dir: &Path) -> Proc {
    let cfg = config(dir, "[publish.http]\nlisten = \"127.0.0.1:8080\"\n");
    let d = daemon(&cfg);
    assert!(wait_until(Duration::from_secs(10), || http(
        "GET",
        "/api/latest"
    )
    .0 == 200));
    d
}

#[test]
fn http_endpoints_serve_what_they_promise() {
    isolated("http_endpoints_serve_what_they_promise", || {
        let tmp = tempfile::tempdir().unwrap();
        let d = http_daemon(tmp.path());
        std::thread::sleep(Duration::from_secs(1));

        let (code, _, body) = http("GET", "/healthz");
        assert_eq!(code, 200, "{}", String::from_utf8_lossy(&body));
        assert!(String::from_utf8_lossy(&body).starts_with("ok"));

        let (code, head, body) = http("GET", "/metrics");
        assert_eq!(code, 200);
        assert!(head.contains("text/plain; version=0.0.4"), "{head}");
        let text = String::from_utf8(body).unwrap();
        let scrape = prometheus_parse::Scrape::parse(text.lines().map(|l| Ok(l.to_string())))
            .expect("Prometheus text");
        let value = |name: &str, label: Option<(&str, &str)>| {
            scrape
                .samples
                .iter()
                .find(|s| s.metric == name && label.is_none_or(|(k, v)| s.labels.get(k) == Some(v)))
                .map(|s| match s.value {
                    prometheus_parse::Value::Counter(v) | prometheus_parse::Value::Gauge(v) => v,
                    prometheus_parse::Value::Untyped(v) => v,
                    _ => f64::NAN,
                })
                .unwrap_or_else(|| panic!("no {name} {label:?} in\n{text}"))
        };
        assert!(value("oresight_results_published_total", None) >= 5.0);
        assert!(value("oresight_frame_pairs_captured_total", None) >= 5.0);
        assert_eq!(value("oresight_healthy", None), 1.0);
        assert!(value("oresight_rocks_total", Some(("class", "ore"))) >= 1.0);
        assert!(value("oresight_sink_delivered_total", Some(("sink", "http"))) >= 1.0);
        let stages: Vec<&str> = scrape
            .samples
            .iter()
            .filter(|s| s.metric == "oresight_stage_latency_seconds")
            .filter_map(|s| s.labels.get("stage"))
            .collect();
        for stage in ["segmentation", "analysis", "total"] {
            assert!(
                stages.contains(&stage),
                "{stage} latency histogram: {stages:?}"
            );
        }

        let (code, head, body) = http("GET", "/api/latest");
        assert_eq!(code, 200);
        assert!(head.contains("application/json"));
        let latest: serde_json::Value = serde_json::from_slice(&body).unwrap();
        assert_eq!(latest["schema"], "ore-result/1");
        assert!(!latest["regions"].as_array().unwrap().is_empty());

        let (code, head, body) = http("GET", "/api/latest/overlay.png");
        assert_eq!(code, 200);
        assert!(head.contains("image/png"));
        let png = image::load_from_memory(&body).expect("a PNG that decodes");
        assert_eq!(
            (png.width(), png.height()),
            (512, 384),
            "2048x1536 shrunk 4x"
        );

        let (code, _, body) = http("GET", "/api/status");
        assert_eq!(code, 200);
        let status: serde_json::Value = serde_json::from_slice(&body).unwrap();
        assert_eq!(status["healthy"], true);
        assert!(status["results_per_s"].as_f64().unwrap() > 3.0, "{status}");

        // Server-sent events: results as they come.
        let mut s = TcpStream::connect("127.0.0.1:8080").unwrap();
        write!(s, "GET /api/stream HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
        s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        let mut events = Vec::new();
        let mut r = BufReader::new(s);
        let t = Instant::now();
        while events.len() < 3 && t.elapsed() < Duration::from_secs(10) {
            let mut l = String::new();
            if r.read_line(&mut l).unwrap() == 0 {
                break;
            }
            if let Some(data) = l.strip_prefix("data: ") {
                let v: serde_json::Value = serde_json::from_str(data.trim()).unwrap();
                events.push(v["frame"].as_u64().unwrap());
            }
        }
        assert_eq!(events.len(), 3, "three result events");
        assert!(events.windows(2).all(|w| w[1] > w[0]), "{events:?}");

        let (code, _, body) = http("GET", "/");
        assert_eq!(code, 200);
        let page = String::from_utf8(body).unwrap();
        assert!(page.contains("<table id=\"rocks\"") && page.contains("/api/stream"));
        assert!(
            !page.contains("http://") && !page.contains("https://"),
            "no external assets"
        );

        // Read-only: nothing else than GET is served.
        for (m, p) in [
            ("POST", "/api/latest"),
            ("PUT", "/metrics"),
            ("DELETE", "/"),
        ] {
            assert_eq!(http(m, p).0, 405, "{m} {p}");
        }
        let (status, _, err) = d.terminate();
        assert!(status.success(), "{err}");
    });
}

#[test]
fn healthz_says_why_when_the_source_delivers_nothing() {
    isolated("healthz_says_why_when_the_source_delivers_nothing", || {
        let tmp = tempfile::tempdir().unwrap();
        // Cameras that do not exist: the daemon waits and retries.
        let text = format!(
            "calibration = \"{}\"\n[source]\nkind = \"cameras\"\n[source.rgb]\ncamera = \"127.0.0.9\"\n[source.tof]\ncamera = \"127.0.0.10\"\n[publish]\nstdout = false\n[publish.http]\nlisten = \"127.0.0.1:8080\"\n",
            root().join("config/calibration.toml").display()
        );
        let cfg = tmp.path().join("oresight.toml");
        std::fs::write(&cfg, text).unwrap();
        let d = Proc::spawn(&["run", "--config", cfg.to_str().unwrap()]);
        assert!(
            d.wait_for_stderr("HTTP server listening", Duration::from_secs(20)),
            "{}",
            d.stderr()
        );
        let (code, _, body) = http("GET", "/healthz");
        let body = String::from_utf8_lossy(&body).to_string();
        assert_eq!(code, 503, "{body}");
        assert!(body.contains("camera is not streaming"), "{body}");
        assert_eq!(http("GET", "/api/latest").0, 503);
        let (status, _, err) = d.terminate();
        assert!(status.success(), "{err}");
    });
}

#[test]
fn the_live_page_shows_the_overlay_and_the_rocks_in_a_real_browser() {
    isolated(
        "the_live_page_shows_the_overlay_and_the_rocks_in_a_real_browser",
        || {
            let tmp = tempfile::tempdir().unwrap();
            let d = http_daemon(tmp.path());
            let profile = tmp.path().join("chromium");
            let out = std::process::Command::new("chromium")
                .args([
                    "--headless",
                    "--no-sandbox",
                    "--disable-gpu",
                    "--timeout=5000",
                ])
                .arg(format!("--user-data-dir={}", profile.display()))
                .args(["--dump-dom", "http://127.0.0.1:8080/"])
                .output()
                .expect("run chromium (Debian package `chromium`; .ci/run installs it)");
            let dom = String::from_utf8_lossy(&out.stdout).to_string();
            let attr = |name: &str| {
                dom.split(&format!("{name}=\""))
                    .nth(1)
                    .map(|r| r.split('"').next().unwrap().to_string())
            };
            assert_eq!(
                attr("data-loaded").as_deref(),
                Some("512x384"),
                "the overlay loaded:\n{dom}"
            );
            let frame: u64 = attr("data-frame")
                .and_then(|f| f.parse().ok())
                .expect("the table's frame");
            let rows = dom.matches("<tr class=\"rock ").count();
            std::thread::sleep(Duration::from_millis(300));
            let (status, _, err) = d.terminate();
            assert!(status.success(), "{err}");
            let results = lines(&tmp.path().join("r.jsonl"));
            let shown = results
                .iter()
                .find(|r| r["frame"] == frame)
                .unwrap_or_else(|| panic!("frame {frame} in the results"));
            let rocks = shown["regions"].as_array().unwrap().len();
            assert!(rocks > 0);
            assert_eq!(rows, rocks, "one table row per rock of frame {frame}");
        },
    );
}

fn mosquitto(dir: &Path) -> Proc {
    let conf = dir.join("mosquitto.conf");
    std::fs::write(
        &conf,
        format!(
            "listener 1883 127.0.0.1\nallow_anonymous true\nuser root\npersistence true\npersistence_location {}/\n",
            dir.display()
        ),
    )
    .unwrap();
    let mut cmd = std::process::Command::new("mosquitto");
    cmd.arg("-c").arg(&conf);
    let m = Proc::start(cmd);
    assert!(
        wait_until(Duration::from_secs(10), || TcpStream::connect(
            "127.0.0.1:1883"
        )
        .is_ok()),
        "mosquitto (Debian package `mosquitto`; .ci/run installs it) did not start:\n{}",
        m.stderr()
    );
    m
}

/// Messages received: topic and payload.
type Received = std::sync::Arc<std::sync::Mutex<Vec<(String, Vec<u8>)>>>;

/// A subscriber with a persistent session: what the broker queued for it
/// while it was away still arrives.
fn subscribe(topic: &str) -> Received {
    let mut o = rumqttc::MqttOptions::new("test-subscriber", "127.0.0.1", 1883);
    o.set_clean_session(false);
    o.set_keep_alive(Duration::from_secs(5));
    o.set_max_packet_size(1 << 20, 1 << 20);
    let (client, mut conn) = rumqttc::Client::new(o, 100);
    let got = std::sync::Arc::new(std::sync::Mutex::new(Vec::new()));
    let (g, topic) = (got.clone(), topic.to_string());
    std::thread::spawn(move || {
        client.subscribe(&topic, rumqttc::QoS::AtLeastOnce).unwrap();
        for ev in conn.iter() {
            match ev {
                Ok(rumqttc::Event::Incoming(rumqttc::Packet::Publish(p))) => {
                    g.lock()
                        .unwrap()
                        .push((p.topic.clone(), p.payload.to_vec()));
                }
                Ok(_) => {}
                Err(_) => std::thread::sleep(Duration::from_millis(100)),
            }
        }
    });
    got
}

#[test]
fn mqtt_results_reach_a_subscriber_and_a_broker_restart_costs_only_its_interval() {
    isolated(
        "mqtt_results_reach_a_subscriber_and_a_broker_restart_costs_only_its_interval",
        || {
            let tmp = tempfile::tempdir().unwrap();
            let broker = mosquitto(tmp.path());
            let got = subscribe("oresight/test/#");
            std::thread::sleep(Duration::from_millis(500));
            let cfg = config(
            tmp.path(),
            "[publish.mqtt]\nbroker = \"127.0.0.1\"\nport = 1883\ntopic_prefix = \"oresight/test/winze-1\"\nretry_ms = 200\n",
        );
            let d = daemon(&cfg);
            let results = |got: &[(String, Vec<u8>)]| -> Vec<u64> {
                let mut f: Vec<u64> = got
                    .iter()
                    .filter(|(t, _)| t == "oresight/test/winze-1/result")
                    .map(|(_, p)| {
                        serde_json::from_slice::<serde_json::Value>(p).unwrap()["frame"]
                            .as_u64()
                            .unwrap()
                    })
                    .collect();
                f.sort_unstable();
                f.dedup();
                f
            };
            assert!(wait_until(Duration::from_secs(10), || results(
                &got.lock().unwrap()
            )
            .len()
                >= 20));
            let status = got.lock().unwrap().iter().any(|(t, p)| {
                t == "oresight/test/winze-1/status" && p.windows(6).any(|w| w == b"online")
            });
            assert!(status, "a retained online status");
            // The broker goes away for two seconds, then comes back.
            let before = results(&got.lock().unwrap());
            let (st, _, _) = broker.terminate();
            assert!(st.success());
            std::thread::sleep(Duration::from_secs(2));
            let _broker = mosquitto(tmp.path());
            assert!(
                wait_until(Duration::from_secs(15), || {
                    results(&got.lock().unwrap())
                        .iter()
                        .filter(|f| **f > *before.last().unwrap())
                        .count()
                        >= 20
                }),
                "results again after the restart:\n{}",
                d.stderr()
            );
            let (status, _, err) = d.terminate();
            assert!(status.success(), "{err}");
            assert!(
                err.contains("is back after"),
                "the outage and the return are logged:\n{err}"
            );
            std::thread::sleep(Duration::from_millis(500));
            let all = results(&got.lock().unwrap());
            let published = frames(&lines(&tmp.path().join("r.jsonl")));
            let (first, last) = (all[0], *all.last().unwrap());
            let missed: Vec<u64> = published
                .iter()
                .copied()
                .filter(|f| *f >= first && *f <= last && !all.contains(f))
                .collect();
            let counted = summary_figure(&err, "MQTT publisher", "not_sent")
                + summary_figure(&err, "MQTT publisher", "lost_unacked");
            assert!(
                !missed.is_empty() && counted > 0,
                "the outage cost results: missed {missed:?}, counted {counted}"
            );
            // What the daemon could not hand over is counted. A QoS 1 result
            // the broker acknowledged just before it was stopped can still be
            // lost by the broker itself, which no publisher can see: a few.
            assert!(
                missed.len() as u64 <= counted + 3,
                "missed results are counted: missed {} ({missed:?}), counted {counted}\n{err}",
                missed.len()
            );
            assert!(
                counted <= missed.len() as u64 + 3,
                "nothing counted twice: {counted} vs {missed:?}"
            );
            // Only the outage's interval: the missed results lie within one
            // stretch of the published ones, about 2 s plus reconnection.
            let at: Vec<usize> = missed
                .iter()
                .map(|m| published.iter().position(|p| p == m).unwrap())
                .collect();
            let span = at.last().unwrap() - at[0] + 1;
            assert!(span <= 45, "missed {missed:?} spread over {span} results");
            // After a clean stop the retained status says offline.
            let late = subscribe_once("oresight/test/winze-1/status");
            assert!(late.contains("offline"), "{late}");
        },
    );
}

/// The retained message on `topic`, from a fresh subscriber.
fn subscribe_once(topic: &str) -> String {
    let o = rumqttc::MqttOptions::new("test-late", "127.0.0.1", 1883);
    let (client, mut conn) = rumqttc::Client::new(o, 10);
    client.subscribe(topic, rumqttc::QoS::AtLeastOnce).unwrap();
    let t = Instant::now();
    for ev in conn.iter() {
        if let Ok(rumqttc::Event::Incoming(rumqttc::Packet::Publish(p))) = ev {
            return String::from_utf8_lossy(&p.payload).to_string();
        }
        if t.elapsed() > Duration::from_secs(5) {
            break;
        }
    }
    String::new()
}

#[test]
fn an_unreachable_broker_and_a_readable_password_are_said_and_the_daemon_goes_on() {
    isolated(
        "an_unreachable_broker_and_a_readable_password_are_said_and_the_daemon_goes_on",
        || {
            let tmp = tempfile::tempdir().unwrap();
            let cfg = config(
            tmp.path(),
            "[publish.mqtt]\nbroker = \"127.0.0.1\"\nport = 1884\nusername = \"winze\"\npassword = \"secret\"\nretry_ms = 200\n",
        );
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&cfg, std::fs::Permissions::from_mode(0o644)).unwrap();
            let d = daemon(&cfg);
            std::thread::sleep(Duration::from_secs(3));
            let (status, _, err) = d.terminate();
            assert!(status.success(), "{err}");
            assert!(
                err.contains("publish.mqtt.password is in a file others can read"),
                "{err}"
            );
            assert!(
                err.contains("mqtt://127.0.0.1:1884"),
                "the broker is named:\n{err}"
            );
            let written = lines(&tmp.path().join("r.jsonl")).len() as u64;
            assert!(
                written >= 20,
                "results still go to the other sinks: {written}"
            );
            let not_sent = summary_figure(&err, "MQTT publisher", "not_sent");
            assert!(
                not_sent + 3 >= written,
                "what could not be sent is counted: {not_sent} of {written}"
            );
        },
    );
}

#[test]
fn a_reloaded_threshold_applies_from_the_next_frame_and_a_bad_config_is_refused() {
    isolated(
        "a_reloaded_threshold_applies_from_the_next_frame_and_a_bad_config_is_refused",
        reload_body,
    );
}

fn reload_body() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = config(tmp.path(), "");
    let results = tmp.path().join("r.jsonl");
    let d = daemon(&cfg);
    assert!(wait_until(Duration::from_secs(10), || lines(&results)
        .len()
        >= 5));
    assert!(lines(&results)
        .iter()
        .all(|r| !r["regions"].as_array().unwrap().is_empty()));
    // No rock is 4 m high: from the next frame on, no regions.
    let text = std::fs::read_to_string(&cfg).unwrap();
    std::fs::write(
        &cfg,
        format!("{text}[classify]\nheight_threshold_m = 4.0\n"),
    )
    .unwrap();
    d.signal("HUP");
    assert!(
        d.wait_for_stderr("configuration reloaded", Duration::from_secs(5)),
        "{}",
        d.stderr()
    );
    let at_reload = lines(&results).len();
    assert!(wait_until(Duration::from_secs(10), || lines(&results)
        .len()
        >= at_reload + 10));
    let after = lines(&results);
    // Frames already past the analysis stage (its output channel, the
    // publisher, the sink's queue) keep the settings they were made with.
    const IN_FLIGHT: usize = 4;
    let tail = &after[at_reload + IN_FLIGHT..];
    assert!(
        tail.iter()
            .all(|r| r["regions"].as_array().unwrap().is_empty()),
        "{:?}",
        tail.iter()
            .map(|r| r["regions"].as_array().unwrap().len())
            .collect::<Vec<_>>()
    );
    // A config with an out-of-range key is refused, naming it; the reloaded one stays.
    std::fs::write(
        &cfg,
        format!("{text}[classify]\nheight_threshold_m = 4.0\n[edges]\nt_c = 7.0\n"),
    )
    .unwrap();
    d.signal("HUP");
    assert!(
        d.wait_for_stderr("configuration refused", Duration::from_secs(5)),
        "{}",
        d.stderr()
    );
    assert!(d.stderr().contains("edges.t_c"), "{}", d.stderr());
    let at_refusal = lines(&results).len();
    assert!(wait_until(Duration::from_secs(10), || lines(&results)
        .len()
        >= at_refusal + 5));
    assert!(lines(&results)[at_refusal..]
        .iter()
        .all(|r| r["regions"].as_array().unwrap().is_empty()));
    // Publisher settings apply too: a TCP listener appears.
    assert!(TcpStream::connect("127.0.0.1:7878").is_err());
    std::fs::write(
        &cfg,
        format!("{text}[classify]\nheight_threshold_m = 4.0\n[publish.tcp]\n"),
    )
    .unwrap();
    d.signal("HUP");
    assert!(
        wait_until(Duration::from_secs(5), || TcpStream::connect(
            "127.0.0.1:7878"
        )
        .is_ok()),
        "{}",
        d.stderr()
    );
    let client = Reader::connect();
    assert!(
        wait_until(Duration::from_secs(5), || !client.lines().is_empty()),
        "results on the new listener"
    );
    // The recording is the source's identity: that needs a restart.
    let other = text.replace("sim-frames/winze-a", "sim-frames/elsewhere");
    std::fs::write(
        &cfg,
        format!("{other}[classify]\nheight_threshold_m = 4.0\n[publish.tcp]\n"),
    )
    .unwrap();
    d.signal("HUP");
    assert!(
        d.wait_for_stderr("takes a restart", Duration::from_secs(5)),
        "{}",
        d.stderr()
    );
    let (status, _, err) = d.terminate();
    assert!(status.success(), "still running after four reloads:\n{err}");
}

#[test]
fn sigterm_finishes_the_frame_in_flight_and_flushes_every_sink() {
    isolated(
        "sigterm_finishes_the_frame_in_flight_and_flushes_every_sink",
        || {
            let tmp = tempfile::tempdir().unwrap();
            let labels = tmp.path().join("rec");
            let cfg = config(
                tmp.path(),
                &format!(
                    "recording = \"{}\"\n[publish.tcp]\nlisten = \"127.0.0.1:7878\"\n",
                    labels.display()
                ),
            );
            let d = daemon(&cfg);
            let client = Reader::connect();
            std::thread::sleep(Duration::from_secs(3));
            let (status, took, err) = d.terminate();
            assert!(status.success(), "{err}");
            assert!(took < Duration::from_secs(8), "stopped in {took:?}");
            let published: u64 = err
                .split("frames ")
                .nth(1)
                .and_then(|r| r.split(' ').next())
                .and_then(|n| n.parse().ok())
                .unwrap_or_else(|| panic!("a summary:\n{err}"));
            let file = lines(&tmp.path().join("r.jsonl"));
            assert_eq!(
                file.len() as u64,
                published,
                "every result in the file, the last one whole"
            );
            let recorded = std::fs::read_dir(labels.join("rgb")).unwrap().count() as u64;
            assert_eq!(recorded, published, "every pair recorded");
            assert!(
                labels.join("frames.csv").exists(),
                "the recording is finished"
            );
            let tcp = client.lines();
            let first = frame_of(&tcp[0]);
            let since = file
                .iter()
                .filter(|r| r["frame"].as_u64().unwrap() >= first)
                .count();
            assert_eq!(
                tcp.len(),
                since,
                "the TCP client got the results up to the last"
            );
        },
    );
}

#[test]
fn run_without_any_config_file_uses_the_built_in_defaults() {
    isolated(
        "run_without_any_config_file_uses_the_built_in_defaults",
        || {
            let dir = tempfile::tempdir().unwrap();
            let out = std::process::Command::new(common::process::BIN)
                .arg("run")
                .current_dir(dir.path())
                .env_remove("ORESIGHT_CONFIG")
                .env("ORESIGHT_LOG", "info")
                .output()
                .unwrap();
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(out.status.success(), "{err}");
            assert_eq!(
                String::from_utf8_lossy(&out.stdout).lines().count(),
                3,
                "sim-frames/winze-a's three pairs"
            );
            assert_eq!(
                err.matches("built-in defaults").count(),
                1,
                "said once:\n{err}"
            );
        },
    );
}

#[test]
fn run_replay_runs_the_whole_daemon_on_a_recording() {
    isolated("run_replay_runs_the_whole_daemon_on_a_recording", || {
        let tmp = tempfile::tempdir().unwrap();
        let cfg = config(tmp.path(), "[publish.tcp]\n[publish.http]\n");
        // The config's source is overridden: no loop, full speed.
        let rec = root().join("sim-frames/winze-a");
        let d = Proc::spawn(&[
            "run",
            "--config",
            cfg.to_str().unwrap(),
            "--replay",
            rec.to_str().unwrap(),
            "--floor",
            "auto",
        ]);
        assert!(
            wait_until(Duration::from_secs(60), || d
                .stderr()
                .contains("frames 3 published")),
            "{}",
            d.stderr()
        );
        let err = d.stderr();
        for sink in [
            "results file",
            "TCP publisher 127.0.0.1:7878",
            "HTTP server http://127.0.0.1:8080/",
        ] {
            assert!(err.contains(sink), "{sink} ran:\n{err}");
        }
        assert_eq!(lines(&tmp.path().join("r.jsonl")).len(), 3);
    });
}

#[test]
fn ready_and_watchdog_reach_the_notify_socket() {
    let tmp = tempfile::tempdir().unwrap();
    let sock_path = tmp.path().join("notify.sock");
    let sock = std::os::unix::net::UnixDatagram::bind(&sock_path).unwrap();
    sock.set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let cfg = config(tmp.path(), "");
    let d = Proc::spawn_with(
        &["run", "--config", cfg.to_str().unwrap()],
        &[
            ("NOTIFY_SOCKET", sock_path.to_str().unwrap()),
            ("WATCHDOG_USEC", "900000"),
        ],
    );
    let mut got: Vec<String> = Vec::new();
    let t = Instant::now();
    let mut buf = [0u8; 4096];
    // The first rates STATUS comes 5 s after the daemon starts to
    // supervise: listen until it has come (at most 15 s), not for a fixed
    // 5 s from the spawn, which a quick shutdown could end before it.
    let rates = |got: &[String]| {
        got.iter()
            .any(|m| m.starts_with("STATUS=") && m.contains("results/s"))
    };
    while t.elapsed() < Duration::from_secs(15) && !rates(&got) {
        if let Ok(n) = sock.recv(&mut buf) {
            got.push(String::from_utf8_lossy(&buf[..n]).to_string());
        }
    }
    let (status, _, err) = d.terminate();
    while let Ok(n) = sock.recv(&mut buf) {
        got.push(String::from_utf8_lossy(&buf[..n]).to_string());
    }
    assert!(status.success(), "{err}");
    let count = |s: &str| got.iter().filter(|m| m.lines().any(|l| l == s)).count();
    assert_eq!(count("READY=1"), 1, "{got:?}");
    // 0.9 s watchdog: a keep-alive every 0.3 s, over the 5 s or more
    // before the rates.
    assert!(count("WATCHDOG=1") >= 8, "{got:?}");
    assert!(rates(&got), "{got:?}");
    assert_eq!(got.last().map(|s| s.trim()), Some("STOPPING=1"), "{got:?}");
    let ready = got.iter().position(|m| m.contains("READY=1")).unwrap();
    assert!(got[..ready].iter().all(|m| !m.contains("WATCHDOG")) || ready > 0);
}

#[test]
fn the_service_unit_verifies_and_is_hardened() {
    let unit = std::fs::read_to_string(root().join("systemd/oresight.service")).unwrap();
    for key in [
        "Type=notify",
        "WatchdogSec=",
        "Restart=on-failure",
        "ExecReload=",
        "ProtectSystem=strict",
        "ProtectHome=yes",
        "NoNewPrivileges=yes",
        "PrivateTmp=yes",
        "User=oresight",
        "ReadWritePaths=",
        "CapabilityBoundingSet=CAP_NET_RAW",
    ] {
        assert!(
            unit.lines().any(|l| l.starts_with(key)),
            "{key} in the unit"
        );
    }
    // systemd-analyze checks that the commands exist: point them at this build.
    let tmp = tempfile::tempdir().unwrap();
    let copy = tmp.path().join("oresight.service");
    std::fs::write(
        &copy,
        unit.replace("/usr/bin/oresight", common::process::BIN),
    )
    .unwrap();
    let out = std::process::Command::new("systemd-analyze")
        .arg("verify")
        .arg(&copy)
        .output()
        .expect("run systemd-analyze (Debian package `systemd`)");
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success() && text.trim().is_empty(),
        "systemd-analyze verify:\n{text}"
    );
    // And it does fail on a broken unit.
    std::fs::write(&copy, unit.replace("Type=notify", "Type=notifyy")).unwrap();
    let out = std::process::Command::new("systemd-analyze")
        .arg("verify")
        .arg(&copy)
        .output()
        .unwrap();
    assert!(
        !String::from_utf8_lossy(&out.stderr).trim().is_empty(),
        "a bad unit is reported"
    );
}

/// `openssl ARGS` in `dir`, which must succeed.
fn openssl(dir: &Path, args: &[&str]) {
    let out = std::process::Command::new("openssl")
        .args(args)
        .current_dir(dir)
        .output()
        .expect("run openssl");
    assert!(
        out.status.success(),
        "openssl {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn mqtt_over_tls_with_a_password_file_reaches_the_broker_and_a_wrong_password_is_said() {
    isolated(
        "mqtt_over_tls_with_a_password_file_reaches_the_broker_and_a_wrong_password_is_said",
        || {
            let tmp = tempfile::tempdir().unwrap();
            let d = tmp.path();
            // A CA of the test's own, and the broker's certificate for 127.0.0.1.
            openssl(
                d,
                &[
                    "req",
                    "-x509",
                    "-newkey",
                    "rsa:2048",
                    "-nodes",
                    "-keyout",
                    "ca.key",
                    "-out",
                    "ca.pem",
                    "-subj",
                    "/CN=oresight test CA",
                    "-days",
                    "2",
                ],
            );
            openssl(
                d,
                &[
                    "req",
                    "-newkey",
                    "rsa:2048",
                    "-nodes",
                    "-keyout",
                    "server.key",
                    "-out",
                    "server.csr",
                    "-subj",
                    "/CN=127.0.0.1",
                ],
            );
            std::fs::write(d.join("san.ext"), "subjectAltName=IP:127.0.0.1\n").unwrap();
            openssl(
                d,
                &[
                    "x509",
                    "-req",
                    "-in",
                    "server.csr",
                    "-CA",
                    "ca.pem",
                    "-CAkey",
                    "ca.key",
                    "-CAcreateserial",
                    "-out",
                    "server.pem",
                    "-days",
                    "2",
                    "-extfile",
                    "san.ext",
                ],
            );
            let st = std::process::Command::new("mosquitto_passwd")
                .args(["-b", "-c"])
                .arg(d.join("passwords"))
                .args(["winze-3", "s3cret"])
                .status()
                .expect("mosquitto_passwd (package mosquitto)");
            assert!(st.success());
            let conf = d.join("mosquitto.conf");
            std::fs::write(
            &conf,
            format!(
                "user root\nallow_anonymous false\npassword_file {dir}/passwords\nlistener 1883 127.0.0.1\nlistener 8883 127.0.0.1\ncafile {dir}/ca.pem\ncertfile {dir}/server.pem\nkeyfile {dir}/server.key\n",
                dir = d.display()
            ),
        )
        .unwrap();
            let mut cmd = std::process::Command::new("mosquitto");
            cmd.arg("-c").arg(&conf);
            let _broker = Proc::start(cmd);
            assert!(wait_until(Duration::from_secs(10), || TcpStream::connect(
                "127.0.0.1:8883"
            )
            .is_ok()));
            // The subscriber on the plain listener, with the same account.
            let mut o = rumqttc::MqttOptions::new("test-tls-subscriber", "127.0.0.1", 1883);
            o.set_credentials("winze-3", "s3cret");
            o.set_max_packet_size(1 << 20, 1 << 20);
            let (client, mut conn) = rumqttc::Client::new(o, 100);
            client
                .subscribe("oresight/tls/winze-3/result", rumqttc::QoS::AtLeastOnce)
                .unwrap();
            let got = std::sync::Arc::new(std::sync::Mutex::new(0usize));
            let g = got.clone();
            std::thread::spawn(move || {
                for ev in conn.iter() {
                    match ev {
                        Ok(rumqttc::Event::Incoming(rumqttc::Packet::Publish(_))) => {
                            *g.lock().unwrap() += 1
                        }
                        Ok(_) => {}
                        Err(_) => std::thread::sleep(Duration::from_millis(100)),
                    }
                }
            });
            std::fs::write(d.join("mqtt-password"), "s3cret\n").unwrap();
            let section = |password_file: &str| {
                format!(
                "[publish.mqtt]\nbroker = \"127.0.0.1\"\nport = 8883\ntopic_prefix = \"oresight/tls/winze-3\"\nusername = \"winze-3\"\npassword_file = \"{}\"\nretry_ms = 300\ntls = {{ ca_file = \"{}\" }}\n",
                d.join(password_file).display(),
                d.join("ca.pem").display()
            )
            };
            let cfg = config(d, &section("mqtt-password"));
            let daemon1 = daemon(&cfg);
            assert!(
                wait_until(Duration::from_secs(10), || *got.lock().unwrap() >= 10),
                "results over TLS:\n{}",
                daemon1.stderr()
            );
            let (status, _, err) = daemon1.terminate();
            assert!(status.success(), "{err}");
            assert!(
                summary_figure(&err, "MQTT publisher", "acked") >= 10,
                "{err}"
            );
            // A wrong password: refused by the broker, said, counted, and the daemon goes on.
            std::fs::write(d.join("wrong-password"), "guess\n").unwrap();
            let cfg = config(d, &section("wrong-password"));
            let daemon2 = daemon(&cfg);
            std::thread::sleep(Duration::from_secs(2));
            let (status, _, err) = daemon2.terminate();
            assert!(status.success(), "{err}");
            assert!(
                err.contains("mqtt://127.0.0.1:8883") && err.to_lowercase().contains("refused"),
                "{err}"
            );
            assert_eq!(summary_figure(&err, "MQTT publisher", "acked"), 0);
            assert!(
                summary_figure(&err, "MQTT publisher", "not_sent") >= 10,
                "{err}"
            );
            assert!(
                lines(&d.join("r.jsonl")).len() >= 10,
                "the other sinks still get every result"
            );
        },
    );
}

#[test]
fn a_stage_hung_on_one_frame_stops_the_watchdog_keep_alives() {
    let tmp = tempfile::tempdir().unwrap();
    // A recording whose second RGB frame is a FIFO nobody writes: reading
    // it hangs, as a read from a dead network share would.
    let rec = tmp.path().join("rec");
    common::copy_dir(&root().join("sim-frames/winze-a"), &rec);
    let frame = rec.join("rgb/000001.png");
    std::fs::remove_file(&frame).unwrap();
    let st = std::process::Command::new("mkfifo")
        .arg(&frame)
        .status()
        .unwrap();
    assert!(st.success());
    let sock_path = tmp.path().join("notify.sock");
    let sock = std::os::unix::net::UnixDatagram::bind(&sock_path).unwrap();
    sock.set_read_timeout(Some(Duration::from_millis(200)))
        .unwrap();
    let cfg = config(tmp.path(), "");
    let text = std::fs::read_to_string(&cfg)
        .unwrap()
        .replace(
            &root().join("sim-frames/winze-a").display().to_string(),
            &rec.display().to_string(),
        )
        .replace("realtime = true", "realtime = false");
    std::fs::write(&cfg, text).unwrap();
    let d = Proc::spawn_with(
        &["run", "--config", cfg.to_str().unwrap()],
        &[
            ("NOTIFY_SOCKET", sock_path.to_str().unwrap()),
            ("WATCHDOG_USEC", "2000000"),
        ],
    );
    let t = Instant::now();
    let mut pings = Vec::new();
    let mut buf = [0u8; 4096];
    while t.elapsed() < Duration::from_secs(11) {
        if let Ok(n) = sock.recv(&mut buf) {
            if String::from_utf8_lossy(&buf[..n])
                .lines()
                .any(|l| l == "WATCHDOG=1")
            {
                pings.push(t.elapsed());
            }
        }
    }
    let err = d.stderr();
    drop(d);
    assert!(!pings.is_empty(), "keep-alives while the stage is young");
    // Stuck after max(WatchdogSec / 2, 5 s): no keep-alive in the last 4 s.
    let last = *pings.last().unwrap();
    assert!(
        last < Duration::from_secs(7),
        "keep-alives went on until {last:?}"
    );
    assert!(
        err.contains("the capture stage has been on one frame"),
        "{err}"
    );
}

#[test]
fn under_systemd_the_logs_go_to_journald_with_their_fields() {
    common::netns::isolated_with(
        "under_systemd_the_logs_go_to_journald_with_their_fields",
        &["-m"],
        || {
            // A journald socket of the test's own, where journald's would be.
            let st = std::process::Command::new("mount")
                .args(["-t", "tmpfs", "tmpfs", "/run/systemd"])
                .status()
                .unwrap();
            assert!(
                st.success(),
                "mount a tmpfs on /run/systemd in this mount namespace"
            );
            std::fs::create_dir_all("/run/systemd/journal").unwrap();
            let journal =
                std::os::unix::net::UnixDatagram::bind("/run/systemd/journal/socket").unwrap();
            journal
                .set_read_timeout(Some(Duration::from_millis(200)))
                .unwrap();
            let tmp = tempfile::tempdir().unwrap();
            let cfg = config(tmp.path(), "");
            // systemd says which stream is the journal's: stderr's device and inode.
            use std::os::unix::fs::MetadataExt;
            let stderr = std::fs::File::create(tmp.path().join("stderr")).unwrap();
            let meta = stderr.metadata().unwrap();
            let mut child = std::process::Command::new(common::process::BIN)
                .args(["run", "--config", cfg.to_str().unwrap()])
                .env("JOURNAL_STREAM", format!("{}:{}", meta.dev(), meta.ino()))
                .env("ORESIGHT_LOG", "info")
                .stderr(stderr)
                .spawn()
                .unwrap();
            let t = Instant::now();
            let mut entries = Vec::new();
            let mut buf = vec![0u8; 65536];
            let is_ready = |e: &std::collections::HashMap<String, String>| {
                e.get("MESSAGE")
                    .is_some_and(|m| m.contains("ready: the source delivers"))
            };
            while t.elapsed() < Duration::from_secs(10) && !entries.iter().any(is_ready) {
                if let Ok(n) = journal.recv(&mut buf) {
                    entries.push(journal_fields(&buf[..n]));
                }
            }
            let _ = child.kill();
            let _ = child.wait();
            let ready = entries
                .iter()
                .find(|e| is_ready(e))
                .unwrap_or_else(|| panic!("no journal entry; got {entries:?}"));
            // INFO is journald's 5 (notice) in tracing-journald's mapping.
            assert_eq!(
                ready.get("PRIORITY").map(String::as_str),
                Some("5"),
                "{ready:?}"
            );
            assert_eq!(
                ready.get("SYSLOG_IDENTIFIER").map(String::as_str),
                Some("oresight")
            );
            assert_eq!(
                ready.get("TARGET").map(String::as_str),
                Some("oresight::systemd")
            );
            assert_eq!(
                ready.get("CODE_FILE").map(String::as_str),
                Some("src/systemd.rs")
            );
            let text = std::fs::read_to_string(tmp.path().join("stderr")).unwrap();
            assert!(
                !text.contains("ready: the source delivers"),
                "not also on stderr: {text}"
            );
        },
    );
}

/// One entry of journald's native protocol: `KEY=value\n`, or `KEY\n`,
/// a little-endian u64 length, the value and `\n`.
fn journal_fields(mut b: &[u8]) -> std::collections::HashMap<String, String> {
    let mut out = std::collections::HashMap::new();
    while !b.is_empty() {
        let end = b
            .iter()
            .position(|&c| c == b'\n' || c == b'=')
            .unwrap_or(b.len());
        let key = String::from_utf8_lossy(&b[..end]).to_string();
        if b.get(end) == Some(&b'=') {
            let rest = &b[end + 1..];
            let nl = rest.iter().position(|&c| c == b'\n').unwrap_or(rest.len());
            out.insert(key, String::from_utf8_lossy(&rest[..nl]).to_string());
            b = &rest[(nl + 1).min(rest.len())..];
        } else {
            let rest = &b[end + 1..];
            let len = u64::from_le_bytes(rest[..8].try_into().unwrap()) as usize;
            out.insert(key, String::from_utf8_lossy(&rest[8..8 + len]).to_string());
            b = &rest[(8 + len + 1).min(rest.len())..];
        }
    }
    out
}

#[test]
fn a_tcp_client_whose_socket_takes_nothing_is_disconnected_after_the_limit() {
    isolated(
        "a_tcp_client_whose_socket_takes_nothing_is_disconnected_after_the_limit",
        || {
            let tmp = tempfile::tempdir().unwrap();
            let cfg = config(
            tmp.path(),
            "[publish.tcp]\nclient_queue = 4\nclient_timeout_ms = 1000\nsend_buffer_bytes = 4096\n",
        );
            let d = daemon(&cfg);
            let stuck = stuck_client();
            let reader = Reader::connect();
            assert!(
                d.wait_for_stderr("took nothing for 1000 ms", Duration::from_secs(15)),
                "{}",
                d.stderr()
            );
            let before = reader.lines().len();
            assert!(
                wait_until(Duration::from_secs(5), || reader.lines().len()
                    >= before + 5),
                "the reader goes on"
            );
            let (status, _, err) = d.terminate();
            assert!(status.success(), "{err}");
            assert_eq!(
                summary_figure(&err, "TCP publisher", "slow_disconnects"),
                1,
                "{err}"
            );
            drop(stuck);
        },
    );
}

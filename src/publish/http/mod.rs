//! The HTTP API and the operators' live page (axum), read-only: every route
//! is a GET and nothing a client sends changes the daemon.
//!
//! - `/healthz`: 200 while the source delivers and results are fresh, 503 with the reason;
//! - `/metrics`: Prometheus text (`metrics.rs`);
//! - `/api/latest`, `/api/latest/overlay.png`, `/api/status`, `/api/stream` (server-sent events);
//! - `/`: the live page (`page.html`, no external assets, no build step).

mod metrics;

use super::clients::Clients;
use super::{Processed, PublishError, Sink};
use crate::calib::Intrinsics;
use crate::config::HttpConfig;
use crate::telemetry::{SinkStats, Telemetry};
use axum::extract::{Query, State};
use axum::http::{header, StatusCode};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::watch;

pub use metrics::render as render_metrics;

const PAGE: &str = include_str!("page.html");

struct AppState {
    telemetry: Arc<Telemetry>,
    stream: Arc<Clients>,
    stale_after: Duration,
    shrink: u32,
    intrinsics: Intrinsics,
    /// The last few results, so that a page showing one frame's table gets
    /// that frame's picture even when a newer result came meanwhile.
    recent: Arc<Mutex<std::collections::VecDeque<Arc<Processed>>>>,
    /// The overlay last drawn, by frame (drawn once per frame when asked for).
    overlay: Mutex<Option<(u64, axum::body::Bytes)>>,
    /// What the daemon is (for the page): "replay of ...", "cameras ...".
    source: String,
    stream_clients: Arc<AtomicU64>,
}

/// Results kept for `overlay.png?frame=N` (each holds its RGB frame).
const RECENT: usize = 3;

pub struct HttpSink {
    addr: SocketAddr,
    recent: Arc<Mutex<std::collections::VecDeque<Arc<Processed>>>>,
    stream: Arc<Clients>,
    shutdown: watch::Sender<bool>,
    server: Option<tokio::task::JoinHandle<()>>,
    rt: tokio::runtime::Handle,
    stream_clients: Arc<AtomicU64>,
}

/// How long `finish` waits for open requests and event streams to end.
const DRAIN: Duration = Duration::from_secs(2);

impl HttpSink {
    /// Listens on `cfg.listen`; the error names the address.
    pub fn bind(
        cfg: &HttpConfig,
        telemetry: Arc<Telemetry>,
        intrinsics: Intrinsics,
        source: String,
        rt: &tokio::runtime::Handle,
    ) -> Result<Self, PublishError> {
        let what = format!("HTTP server (publish.http.listen = {})", cfg.listen);
        let (listener, addr) = super::tcp::listen(cfg.listen, &what, rt)?;
        let stream = Arc::new(Clients::new(cfg.client_queue));
        let stream_clients = Arc::default();
        let recent = Arc::new(Mutex::new(std::collections::VecDeque::new()));
        let state = Arc::new(AppState {
            recent: recent.clone(),
            telemetry,
            stream: stream.clone(),
            stale_after: Duration::from_millis(cfg.stale_after_ms),
            shrink: cfg.overlay_shrink.max(1),
            intrinsics,
            overlay: Mutex::new(None),
            source,
            stream_clients: Arc::clone(&stream_clients),
        });
        let (shutdown, mut stop) = watch::channel(false);
        let app = router(state);
        let server = rt.spawn(async move {
            let stopped = async move {
                let _ = stop.changed().await;
            };
            if let Err(e) = axum::serve(listener, app)
                .with_graceful_shutdown(stopped)
                .await
            {
                tracing::error!("HTTP server stopped: {e}");
            }
        });
        tracing::info!(
            "HTTP server listening on http://{addr}/ (live page, /api, /metrics, /healthz)"
        );
        Ok(HttpSink {
            addr,
            recent,
            stream,
            shutdown,
            server: Some(server),
            rt: rt.clone(),
            stream_clients,
        })
    }
}

fn router(state: Arc<AppState>) -> Router {
    Router::new()
        .route("/", get(page))
        .route("/healthz", get(healthz))
        .route("/metrics", get(metrics))
        .route("/api/latest", get(latest))
        .route("/api/latest/overlay.png", get(overlay))
        .route("/api/status", get(status))
        .route("/api/stream", get(stream))
        .with_state(state)
}

type St = State<Arc<AppState>>;

fn json(status: StatusCode, body: String) -> Response {
    (status, [(header::CONTENT_TYPE, "application/json")], body).into_response()
}

fn no_result() -> Response {
    (StatusCode::SERVICE_UNAVAILABLE, "no result yet\n").into_response()
}

/// The live page with the latest result already in it: useful at first
/// paint (and without script); the script then follows `/api/stream`.
async fn page(State(s): St) -> Html<String> {
    let latest = s.telemetry.latest();
    let health = s.telemetry.health(s.stale_after);
    let no_depth = latest
        .as_ref()
        .map_or(String::new(), |p| no_depth_text(p.result.no_depth.len()));
    let (frame, rows, overlay, empty) = match &latest {
        Some(p) => (
            p.result.frame.to_string(),
            p.result.regions.iter().map(row_html).collect::<String>(),
            format!("/api/latest/overlay.png?frame={}", p.result.frame),
            if p.result.regions.is_empty() {
                "No rocks in this frame."
            } else {
                ""
            },
        ),
        None => ("-".into(), String::new(), String::new(), "No result yet."),
    };
    Html(
        PAGE.replace("{{HEALTH_CLASS}}", if health.ok { "ok" } else { "bad" })
            .replace(
                "{{HEALTH}}",
                &html_escape(&if health.ok {
                    "healthy".to_string()
                } else {
                    format!("unhealthy: {}", health.reason)
                }),
            )
            .replace("{{SOURCE}}", &html_escape(&s.source))
            .replace("{{FRAME}}", &frame)
            .replace("{{OVERLAY}}", &overlay)
            .replace("{{ROWS}}", &rows)
            .replace("{{EMPTY}}", empty)
            .replace("{{NODEPTH}}", &no_depth),
    )
}

/// What the page says of the patches without depth (its script says the same).
fn no_depth_text(n: usize) -> String {
    match n {
        0 => String::new(),
        n => format!(
            "No depth at {n} place{} (magenta box): a dark or wet rock there is not measured.",
            if n == 1 { "" } else { "s" }
        ),
    }
}

/// One rock as a table row, the same columns as the page's script writes.
fn row_html(r: &crate::result::RegionResult) -> String {
    let class = match r.class {
        crate::result::RockClass::Ore => "ore",
        crate::result::RockClass::Pile => "pile",
    };
    let grizzly = match r.passes_grizzly {
        None => "-",
        Some(true) => "passes",
        Some(false) => "too big",
    };
    format!(
        "<tr class=\"rock {class}\"><td>{}</td><td class=\"class\">{class}</td><td>{:.2}</td><td>{:.2} x {:.2}</td><td>{:.3}</td><td>{grizzly}</td><td>{:.2}</td></tr>",
        r.id, r.height_m, r.size_m[0], r.size_m[1], r.volume_m3, r.confidence
    )
}

fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

async fn healthz(State(s): St) -> Response {
    let h = s.telemetry.health(s.stale_after);
    let code = if h.ok {
        StatusCode::OK
    } else {
        StatusCode::SERVICE_UNAVAILABLE
    };
    (
        code,
        format!("{}: {}\n", if h.ok { "ok" } else { "unhealthy" }, h.reason),
    )
        .into_response()
}

async fn metrics(State(s): St) -> Response {
    let body = metrics::render(&s.telemetry, s.stale_after);
    (
        [(
            header::CONTENT_TYPE,
            "text/plain; version=0.0.4; charset=utf-8",
        )],
        body,
    )
        .into_response()
}

async fn latest(State(s): St) -> Response {
    match s.telemetry.latest() {
        Some(p) => json(StatusCode::OK, p.json().to_string()),
        None => no_result(),
    }
}

#[derive(serde::Deserialize)]
struct OverlayQuery {
    frame: Option<u64>,
}

/// The overlay of `?frame=N` while it is among the last few results, else
/// of the latest.
async fn overlay(State(s): St, Query(q): Query<OverlayQuery>) -> Response {
    let wanted = q.frame.and_then(|f| {
        let recent = s.recent.lock().unwrap_or_else(|e| e.into_inner());
        recent.iter().find(|p| p.result.frame == f).cloned()
    });
    let Some(p) = wanted.or_else(|| s.telemetry.latest()) else {
        return no_result();
    };
    let frame = p.result.frame;
    let cached = s.overlay.lock().unwrap_or_else(|e| e.into_inner()).clone();
    let png = match cached {
        Some((f, png)) if f == frame => png,
        _ => {
            let st = s.clone();
            let drawn =
                tokio::task::spawn_blocking(move || overlay_png(&p, &st.intrinsics, st.shrink))
                    .await
                    .ok()
                    .flatten();
            let Some(png) = drawn else {
                return no_result();
            };
            *s.overlay.lock().unwrap_or_else(|e| e.into_inner()) = Some((frame, png.clone()));
            png
        }
    };
    (
        [
            (header::CONTENT_TYPE, "image/png"),
            (header::CACHE_CONTROL, "no-store"),
        ],
        png,
    )
        .into_response()
}

/// The operators' picture of `p`, as PNG bytes (`None` without its pair).
fn overlay_png(p: &Processed, intr: &Intrinsics, shrink: u32) -> Option<axum::body::Bytes> {
    let pair = p.pair.as_ref()?;
    let img = super::overlay::draw_with_heights(&pair.rgb.image, p, intr, shrink);
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png).ok()?;
    Some(out.into_inner().into())
}

async fn status(State(s): St) -> Response {
    json(
        StatusCode::OK,
        metrics::status_json(&s.telemetry, s.stale_after, &s.source).to_string(),
    )
}

async fn stream(State(s): St) -> Response {
    let queue = s.stream.join();
    let clients = s.stream_clients.clone();
    clients.fetch_add(1, Ordering::Relaxed);
    let guard = Gauge(clients);
    // Each result as a `result` event, from this client's own queue; the
    // stream ends when the daemon stops.
    let events = futures_util::stream::unfold((queue, guard), |(q, g)| async move {
        let line = q.next().await?;
        let event = Event::default().event("result").data(&*line);
        Some((Ok::<_, std::convert::Infallible>(event), (q, g)))
    });
    Sse::new(events)
        .keep_alive(KeepAlive::new().interval(Duration::from_secs(10)))
        .into_response()
}

/// Decrements a client gauge when the client's stream is dropped.
struct Gauge(Arc<AtomicU64>);

impl Drop for Gauge {
    fn drop(&mut self) {
        self.0.fetch_sub(1, Ordering::Relaxed);
    }
}

impl Sink for HttpSink {
    fn name(&self) -> String {
        format!("HTTP server http://{}/", self.addr)
    }

    fn kind(&self) -> &'static str {
        "http"
    }

    fn attach(&mut self, stats: &SinkStats) {
        stats.register("clients", &self.stream_clients);
        stats.register("lagged", &self.stream.lagged);
    }

    fn publish(&mut self, frame: &std::sync::Arc<Processed>) -> Result<(), PublishError> {
        {
            let mut recent = self.recent.lock().unwrap_or_else(|e| e.into_inner());
            if recent.len() == RECENT {
                recent.pop_front();
            }
            recent.push_back(frame.clone());
        }
        self.stream.send(frame.json());
        Ok(())
    }

    fn finish(&mut self) -> Result<(), PublishError> {
        // Event streams end once their queues are closed; then the server stops.
        self.stream.close();
        let _ = self.shutdown.send(true);
        if let Some(server) = self.server.take() {
            let _ = self
                .rt
                .block_on(async { tokio::time::timeout(DRAIN, server).await });
        }
        Ok(())
    }
}

//! The sinks a `[publish]` config asks for, built the same way for `run`,
//! `run --replay` and a reload; a reload rebuilds only the sinks whose
//! section changed (a listener keeps its clients when nothing about it did).

use super::fanout::{Overflow, Publishers};
use super::http::HttpSink;
use super::mqtt::MqttSink;
use super::tcp::TcpSink;
use super::{JsonLines, PublishError, RecordSink, Sink};
use crate::calib::Intrinsics;
use crate::config::PublishConfig;
use crate::telemetry::Telemetry;
use std::sync::Arc;

/// What sinks need besides their own section.
#[derive(Clone)]
pub struct SinkContext {
    pub telemetry: Arc<Telemetry>,
    /// The runtime the network publishers run on.
    pub rt: tokio::runtime::Handle,
    /// For the overlay's crack points.
    pub intrinsics: Intrinsics,
    /// What the daemon reads, for the live page ("recording ...", "cameras ...").
    pub source: String,
    /// A live source: file sinks drop their oldest too rather than slow the cameras.
    pub live: bool,
}

/// The runtime of the network publishers: two threads are plenty for a
/// few dozen clients at camera rate, and leave the cores to segmentation.
pub fn network_runtime() -> std::io::Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .thread_name("publish-net")
        .enable_all()
        .build()
}

/// The config sections that each make one sink.
pub const SECTIONS: [&str; 6] = [
    "publish.stdout",
    "publish.results_file",
    "publish.recording",
    "publish.tcp",
    "publish.http",
    "publish.mqtt",
];

/// Whether section `key` asks for a different sink in `new` than in `old`
/// (a section turned off compares as absent).
fn changed(old: &PublishConfig, new: &PublishConfig, key: &str) -> bool {
    match key {
        "publish.stdout" => old.stdout != new.stdout,
        "publish.results_file" => old.results_file != new.results_file,
        "publish.recording" => old.recording != new.recording,
        "publish.tcp" => {
            old.tcp.as_ref().filter(|c| c.enabled) != new.tcp.as_ref().filter(|c| c.enabled)
        }
        "publish.http" => {
            old.http.as_ref().filter(|c| c.enabled) != new.http.as_ref().filter(|c| c.enabled)
        }
        "publish.mqtt" => {
            old.mqtt.as_ref().filter(|c| c.enabled) != new.mqtt.as_ref().filter(|c| c.enabled)
        }
        _ => false,
    }
}

/// A sink and what its queue does when full.
type Built = (Box<dyn Sink>, Overflow);

/// Builds the sink of section `key`, if `cfg` asks for one.
fn build_one(
    key: &str,
    cfg: &PublishConfig,
    ctx: &SinkContext,
) -> Result<Option<Built>, PublishError> {
    // Files may make a replay wait; nothing may make cameras or the network wait.
    let files = if ctx.live {
        Overflow::DropOldest
    } else {
        Overflow::Wait
    };
    let net = Overflow::DropOldest;
    Ok(match key {
        "publish.stdout" if cfg.stdout => Some((Box::new(JsonLines::stdout()), files)),
        "publish.results_file" => match &cfg.results_file {
            Some(p) => Some((Box::new(JsonLines::create(p)?), files)),
            None => None,
        },
        "publish.recording" => match &cfg.recording {
            Some(d) => Some((Box::new(RecordSink::create(d)?), files)),
            None => None,
        },
        "publish.tcp" => match cfg.tcp.as_ref().filter(|c| c.enabled) {
            Some(c) => Some((Box::new(TcpSink::bind(c, &ctx.rt)?), net)),
            None => None,
        },
        "publish.http" => match cfg.http.as_ref().filter(|c| c.enabled) {
            Some(c) => {
                let s = HttpSink::bind(
                    c,
                    ctx.telemetry.clone(),
                    ctx.intrinsics,
                    ctx.source.clone(),
                    &ctx.rt,
                )?;
                Some((Box::new(s), net))
            }
            None => None,
        },
        "publish.mqtt" => match cfg.mqtt.as_ref().filter(|c| c.enabled) {
            Some(c) => Some((Box::new(MqttSink::start(c, &ctx.rt)?), net)),
            None => None,
        },
        _ => None,
    })
}

/// Every sink `cfg` asks for, started; the first that cannot start is the error.
pub fn start(cfg: &PublishConfig, ctx: &SinkContext) -> Result<Publishers, PublishError> {
    let mut p = Publishers::new();
    for key in SECTIONS {
        match build_one(key, cfg, ctx) {
            Ok(Some((sink, overflow))) => p.add(key, sink, overflow),
            Ok(None) => {}
            Err(e) => {
                p.finish();
                return Err(e);
            }
        }
    }
    if p.is_empty() {
        tracing::warn!("no publisher configured ([publish]): results go nowhere");
    }
    ctx.telemetry.set_sinks(p.stats());
    Ok(p)
}

/// Applies a reloaded `[publish]`: each sink whose section changed is
/// taken out, finished (flushed, its listener closed) and built again from
/// `new`. The publisher waits for none of it: the lock is held only to take
/// sinks out and put the new ones in. Returns the sections changed, and
/// the errors of sinks that could not be built again (those stay off until
/// the next reload).
pub fn reconfigure(
    publishers: &std::sync::Mutex<Option<Publishers>>,
    old: &PublishConfig,
    new: &PublishConfig,
    ctx: &SinkContext,
) -> (Vec<&'static str>, Vec<PublishError>) {
    let lock = || publishers.lock().unwrap_or_else(|e| e.into_inner());
    let changed: Vec<&'static str> = SECTIONS
        .into_iter()
        .filter(|k| changed(old, new, k))
        .collect();
    let detached: Vec<_> = match lock().as_mut() {
        Some(p) => changed.iter().filter_map(|k| p.detach(k)).collect(),
        None => return (changed, Vec::new()),
    };
    for d in detached {
        let stats = d.stats();
        // The old sink goes first: the new one may listen on its port.
        d.finish();
        ctx.telemetry.retire_sinks(&[stats]);
    }
    let mut errors = Vec::new();
    let mut built = Vec::new();
    for key in &changed {
        match build_one(key, new, ctx) {
            Ok(Some(s)) => built.push((*key, s)),
            Ok(None) => {}
            Err(e) => errors.push(e),
        }
    }
    if let Some(p) = lock().as_mut() {
        for (key, (sink, overflow)) in built {
            p.add(key, sink, overflow);
        }
        ctx.telemetry.set_sinks(p.stats());
    }
    (changed, errors)
}

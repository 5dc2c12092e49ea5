//! Results to the mine's MQTT broker (rumqttc): every result on
//! `<topic_prefix>/result` (QoS 1 by default), the daemon's state as a
//! retained `<topic_prefix>/status` whose last will is "offline".
//!
//! The broker is another machine and may go away: the connection is
//! retried every `retry_ms`, results are not queued while it is down (a
//! result from before the outage is stale for a breaker) but counted as
//! `not_sent`, and QoS 1 results the broker never acknowledged before a
//! connection died count as `lost_unacked`. Nothing here ever blocks the
//! pipeline: publishing is a `try_publish` into a bounded queue.

use super::{Cause, Processed, PublishError, Sink};
use crate::config::MqttConfig;
use crate::telemetry::SinkStats;
use rumqttc::{AsyncClient, Event, EventLoop, LastWill, MqttOptions, Outgoing, Packet, QoS};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// How long `finish` waits for outstanding acknowledgements.
const DRAIN: Duration = Duration::from_secs(2);

#[derive(Debug, Default)]
struct Counters {
    connected: Arc<AtomicU64>,
    connects: Arc<AtomicU64>,
    sent: Arc<AtomicU64>,
    acked: Arc<AtomicU64>,
    not_sent: Arc<AtomicU64>,
    lost_unacked: Arc<AtomicU64>,
}

pub struct MqttSink {
    client: AsyncClient,
    counters: Arc<Counters>,
    up: Arc<AtomicBool>,
    stopping: Arc<AtomicBool>,
    task: Option<tokio::task::JoinHandle<()>>,
    rt: tokio::runtime::Handle,
    broker: String,
    result_topic: String,
    status_topic: String,
    qos: QoS,
}

fn qos(q: u8) -> QoS {
    match q {
        0 => QoS::AtMostOnce,
        1 => QoS::AtLeastOnce,
        _ => QoS::ExactlyOnce,
    }
}

/// The retained status payloads.
fn status(state: &str) -> String {
    serde_json::json!({ "status": state }).to_string()
}

impl MqttSink {
    /// Starts connecting to the broker (in the background: a broker that is
    /// down at start is retried like one that went away).
    pub fn start(cfg: &MqttConfig, rt: &tokio::runtime::Handle) -> Result<Self, PublishError> {
        let broker = format!("mqtt://{}:{}", cfg.broker, cfg.port);
        let fail =
            |e: Cause| PublishError::caused(format!("MQTT publisher {broker}"), "cannot start", e);
        let mut opts = MqttOptions::new(cfg.client_id(), cfg.broker.clone(), cfg.port);
        opts.set_keep_alive(Duration::from_secs(cfg.keep_alive_s.max(5)));
        opts.set_clean_session(true);
        opts.set_max_packet_size(1 << 20, 1 << 20);
        opts.set_last_will(LastWill::new(
            cfg.status_topic(),
            status("offline"),
            QoS::AtLeastOnce,
            true,
        ));
        if let Some(user) = &cfg.username {
            opts.set_credentials(user.clone(), password(cfg).map_err(fail)?);
        }
        if let Some(tls) = &cfg.tls {
            let c = tls_config(tls).map_err(fail)?;
            opts.set_transport(rumqttc::Transport::tls_with_config(
                rumqttc::TlsConfiguration::Rustls(Arc::new(c)),
            ));
        }
        let (client, eventloop) = AsyncClient::new(opts, cfg.queue.max(1));
        let counters = Arc::new(Counters::default());
        let (up, stopping) = (
            Arc::new(AtomicBool::new(false)),
            Arc::new(AtomicBool::new(false)),
        );
        let task = rt.spawn(drive(
            eventloop,
            client.clone(),
            Link {
                counters: counters.clone(),
                up: up.clone(),
                stopping: stopping.clone(),
                retry: Duration::from_millis(cfg.retry_ms),
                status_topic: cfg.status_topic(),
                broker: broker.clone(),
            },
        ));
        tracing::info!(
            "MQTT publisher: results to {} on {broker}",
            cfg.result_topic()
        );
        Ok(MqttSink {
            client,
            counters,
            up,
            stopping,
            task: Some(task),
            rt: rt.clone(),
            broker,
            result_topic: cfg.result_topic(),
            status_topic: cfg.status_topic(),
            qos: qos(cfg.qos),
        })
    }
}

/// The password: `password`, or the first line of `password_file`.
fn password(cfg: &MqttConfig) -> Result<String, Cause> {
    if let Some(p) = &cfg.password {
        return Ok(p.clone());
    }
    let Some(file) = &cfg.password_file else {
        return Ok(String::new());
    };
    let text = crate::textfile::read_bounded(file, 4096)
        .map_err(|e| KeyFile::new("password_file", file, e))?;
    Ok(text.lines().next().unwrap_or("").to_string())
}

/// rustls with ring, trusting the configured CA (and presenting a client
/// certificate when one is configured).
fn tls_config(tls: &crate::config::MqttTls) -> Result<rustls::ClientConfig, Cause> {
    use rustls_pki_types::pem::PemObject;
    use rustls_pki_types::{CertificateDer, PrivateKeyDer};
    let named = |key: &'static str, p: &std::path::Path, e: Cause| -> Cause {
        Box::new(KeyFile::new(key, p, e))
    };
    let mut roots = rustls::RootCertStore::empty();
    let certs = CertificateDer::pem_file_iter(&tls.ca_file)
        .map_err(|e| named("tls.ca_file", &tls.ca_file, e.into()))?;
    for c in certs {
        let c = c.map_err(|e| named("tls.ca_file", &tls.ca_file, e.into()))?;
        roots
            .add(c)
            .map_err(|e| named("tls.ca_file", &tls.ca_file, e.into()))?;
    }
    if roots.is_empty() {
        return Err(named(
            "tls.ca_file",
            &tls.ca_file,
            "no certificate in the file".into(),
        ));
    }
    // ring (no cmake, no C++ toolchain to build) lacks post-quantum key
    // exchange, hence the deprecation; X25519 and the P curves remain, which
    // every broker accepts.
    #[allow(deprecated)]
    let provider = Arc::new(rustls::crypto::ring::default_provider());
    let builder = rustls::ClientConfig::builder_with_provider(provider)
        .with_safe_default_protocol_versions()
        .map_err(Cause::from)?
        .with_root_certificates(roots);
    match (&tls.client_cert, &tls.client_key) {
        (Some(cert), Some(key)) => {
            let chain = CertificateDer::pem_file_iter(cert)
                .and_then(|i| i.collect::<Result<Vec<_>, _>>())
                .map_err(|e| named("tls.client_cert", cert, e.into()))?;
            let k = PrivateKeyDer::from_pem_file(key)
                .map_err(|e| named("tls.client_key", key, e.into()))?;
            builder
                .with_client_auth_cert(chain, k)
                .map_err(|e| named("tls.client_cert", cert, e.into()))
        }
        (None, None) => Ok(builder.with_no_client_auth()),
        _ => Err("publish.mqtt.tls: client_cert and client_key go together".into()),
    }
}

/// A file `[publish.mqtt]` names that could not be used.
#[derive(Debug, thiserror::Error)]
#[error("publish.mqtt.{key} {path}")]
struct KeyFile {
    key: &'static str,
    path: std::path::PathBuf,
    #[source]
    source: Cause,
}

impl KeyFile {
    fn new(key: &'static str, path: &std::path::Path, source: impl Into<Cause>) -> Self {
        KeyFile {
            key,
            path: path.to_path_buf(),
            source: source.into(),
        }
    }
}

/// What the connection task shares with the sink.
struct Link {
    counters: Arc<Counters>,
    up: Arc<AtomicBool>,
    stopping: Arc<AtomicBool>,
    retry: Duration,
    status_topic: String,
    broker: String,
}

/// Polls the connection: (re)connects, counts acknowledgements, says
/// "online" on every connection; ends once the sink has disconnected.
async fn drive(mut eventloop: EventLoop, client: AsyncClient, link: Link) {
    let c = &link.counters;
    let mut down_since: Option<Instant> = Some(Instant::now());
    let mut reported = false;
    loop {
        match eventloop.poll().await {
            Ok(Event::Incoming(Packet::ConnAck(ack))) => {
                if !ack.session_present {
                    // A new session: what was sent and not acknowledged is gone.
                    let lost = c
                        .sent
                        .load(Ordering::Relaxed)
                        .saturating_sub(c.acked.load(Ordering::Relaxed));
                    c.lost_unacked.store(lost, Ordering::Relaxed);
                }
                c.connects.fetch_add(1, Ordering::Relaxed);
                c.connected.store(1, Ordering::Relaxed);
                link.up.store(true, Ordering::Relaxed);
                let _ =
                    client.try_publish(&link.status_topic, QoS::AtMostOnce, true, status("online"));
                match down_since.take() {
                    Some(t) if reported => tracing::info!(
                        "MQTT broker {} is back after {:.1} s",
                        link.broker,
                        t.elapsed().as_secs_f64()
                    ),
                    _ => tracing::info!("MQTT connected to {}", link.broker),
                }
                reported = false;
            }
            Ok(Event::Incoming(Packet::PubAck(_))) => {
                c.acked.fetch_add(1, Ordering::Relaxed);
            }
            Ok(Event::Outgoing(Outgoing::Disconnect)) => break,
            Ok(_) => {}
            Err(e) => {
                link.up.store(false, Ordering::Relaxed);
                c.connected.store(0, Ordering::Relaxed);
                if link.stopping.load(Ordering::Relaxed) {
                    break;
                }
                down_since.get_or_insert_with(Instant::now);
                if !reported {
                    tracing::warn!(
                        "MQTT broker {}: {e}; retrying every {} ms, results are not sent meanwhile (counted as not_sent)",
                        link.broker,
                        link.retry.as_millis()
                    );
                    reported = true;
                }
                tokio::time::sleep(link.retry).await;
            }
        }
    }
    link.up.store(false, Ordering::Relaxed);
    c.connected.store(0, Ordering::Relaxed);
}

impl Sink for MqttSink {
    fn name(&self) -> String {
        format!("MQTT publisher {} {}", self.broker, self.result_topic)
    }

    fn kind(&self) -> &'static str {
        "mqtt"
    }

    fn attach(&mut self, stats: &SinkStats) {
        let c = &self.counters;
        stats.register("connected", &c.connected);
        stats.register("connects", &c.connects);
        stats.register("sent", &c.sent);
        stats.register("acked", &c.acked);
        stats.register("not_sent", &c.not_sent);
        stats.register("lost_unacked", &c.lost_unacked);
    }

    fn publish(&mut self, frame: &std::sync::Arc<Processed>) -> Result<(), PublishError> {
        let c = &self.counters;
        if !self.up.load(Ordering::Relaxed) {
            c.not_sent.fetch_add(1, Ordering::Relaxed);
            return Ok(());
        }
        let payload = frame.json().as_bytes().to_vec();
        match self
            .client
            .try_publish(&self.result_topic, self.qos, false, payload)
        {
            Ok(()) => {
                if self.qos != QoS::AtMostOnce {
                    c.sent.fetch_add(1, Ordering::Relaxed);
                }
            }
            Err(_) => {
                c.not_sent.fetch_add(1, Ordering::Relaxed);
            }
        }
        Ok(())
    }

    fn finish(&mut self) -> Result<(), PublishError> {
        let c = self.counters.clone();
        let deadline = Instant::now() + DRAIN;
        while self.up.load(Ordering::Relaxed)
            && c.acked.load(Ordering::Relaxed) < c.sent.load(Ordering::Relaxed)
            && Instant::now() < deadline
        {
            std::thread::sleep(Duration::from_millis(10));
        }
        self.stopping.store(true, Ordering::Relaxed);
        if self.up.load(Ordering::Relaxed) {
            let _ = self.client.try_publish(
                &self.status_topic,
                QoS::AtLeastOnce,
                true,
                status("offline"),
            );
            let _ = self.client.try_disconnect();
        }
        if let Some(task) = self.task.take() {
            let done = self
                .rt
                .block_on(async { tokio::time::timeout(DRAIN, task).await });
            if done.is_err() {
                tracing::debug!("MQTT connection did not close within {DRAIN:?}");
            }
        }
        let unacked = c
            .sent
            .load(Ordering::Relaxed)
            .saturating_sub(c.acked.load(Ordering::Relaxed));
        c.lost_unacked.store(unacked, Ordering::Relaxed);
        Ok(())
    }
}

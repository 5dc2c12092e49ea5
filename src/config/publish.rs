//! `[publish]`: where results go. Files and standard output, and the
//! network publishers: `[publish.tcp]` (JSON Lines for the breaker's
//! controller), `[publish.http]` (the operators' live page and the API),
//! `[publish.mqtt]` (the mine's broker). Listeners default to loopback: a
//! site opens them to its network on purpose, in this file.

use serde::{Deserialize, Serialize};
use std::net::SocketAddr;
use std::path::PathBuf;

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PublishConfig {
    /// Print every result as a JSON line on standard output.
    pub stdout: bool,
    /// Append every result as a JSON line to this file.
    pub results_file: Option<PathBuf>,
    /// Record every processed frame pair into this directory (a new
    /// recording, replayable bit-exactly), for tuning in the office.
    pub recording: Option<PathBuf>,
    pub tcp: Option<TcpConfig>,
    pub http: Option<HttpConfig>,
    pub mqtt: Option<MqttConfig>,
}

impl Default for PublishConfig {
    fn default() -> Self {
        PublishConfig {
            stdout: true,
            results_file: None,
            recording: None,
            tcp: None,
            http: None,
            mqtt: None,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct TcpConfig {
    pub enabled: bool,
    /// Address and port to listen on (port 0: any free port, logged).
    pub listen: SocketAddr,
    /// Results waiting for one client; a client further behind misses the oldest.
    pub client_queue: usize,
    /// A client whose socket takes nothing for this long is disconnected.
    pub client_timeout_ms: u64,
    /// Kernel send buffer per client, bytes (0: the system's default):
    /// bounds what a stuck client holds in memory.
    pub send_buffer_bytes: usize,
}

impl Default for TcpConfig {
    fn default() -> Self {
        TcpConfig {
            enabled: true,
            listen: SocketAddr::from(([127, 0, 0, 1], 7878)),
            client_queue: 64,
            client_timeout_ms: 10_000,
            send_buffer_bytes: 0,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct HttpConfig {
    pub enabled: bool,
    pub listen: SocketAddr,
    /// `/healthz` says 503 when the latest result is older than this.
    pub stale_after_ms: u64,
    /// Results waiting for one `/api/stream` client.
    pub client_queue: usize,
    /// The overlay is the RGB frame shrunk by this factor (4: 512x384 of 2048x1536).
    pub overlay_shrink: u32,
}

impl Default for HttpConfig {
    fn default() -> Self {
        HttpConfig {
            enabled: true,
            listen: SocketAddr::from(([127, 0, 0, 1], 8080)),
            stale_after_ms: 5000,
            client_queue: 16,
            overlay_shrink: 4,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct MqttConfig {
    pub enabled: bool,
    /// Broker host name or address.
    pub broker: String,
    /// 1883, or 8883 with TLS.
    pub port: u16,
    /// Topics are `<topic_prefix>/result` and `<topic_prefix>/status`.
    pub topic_prefix: String,
    /// Must be unique on the broker; default `oresight-<last part of topic_prefix>`.
    pub client_id: Option<String>,
    pub qos: u8,
    pub keep_alive_s: u64,
    pub username: Option<String>,
    /// Prefer `password_file`: this file is readable by whoever reads the config.
    pub password: Option<String>,
    /// A file whose first line is the password (mode 0600, owned by the service user).
    pub password_file: Option<PathBuf>,
    /// Connect with TLS; the CA that signed the broker's certificate.
    pub tls: Option<MqttTls>,
    /// Results waiting for the broker connection.
    pub queue: usize,
    /// Wait between reconnection attempts while the broker is away.
    pub retry_ms: u64,
}

impl Default for MqttConfig {
    fn default() -> Self {
        MqttConfig {
            enabled: true,
            broker: "127.0.0.1".into(),
            port: 1883,
            topic_prefix: "oresight/site/winze".into(),
            client_id: None,
            qos: 1,
            keep_alive_s: 30,
            username: None,
            password: None,
            password_file: None,
            tls: None,
            queue: 64,
            retry_ms: 1000,
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct MqttTls {
    /// PEM file of the certificate authority (or authorities) to trust.
    pub ca_file: PathBuf,
    /// Client certificate and key (PEM), when the broker asks for one.
    #[serde(default)]
    pub client_cert: Option<PathBuf>,
    #[serde(default)]
    pub client_key: Option<PathBuf>,
}

impl MqttConfig {
    pub fn client_id(&self) -> String {
        self.client_id.clone().unwrap_or_else(|| {
            let last = self.topic_prefix.rsplit('/').next().unwrap_or("winze");
            format!("oresight-{last}")
        })
    }
    pub fn result_topic(&self) -> String {
        format!("{}/result", self.topic_prefix)
    }
    pub fn status_topic(&self) -> String {
        format!("{}/status", self.topic_prefix)
    }
}

//! Results as JSON Lines over TCP, to every connected client: the breaker's
//! controller reads one result object (`ore-result/1`) per line.
//!
//! Each client has its own bounded queue (`clients`): a client that reads
//! slowly misses its oldest results (counted as lagged), one
//! whose socket has taken nothing for `client_timeout` is disconnected, and
//! neither holds up the other clients or the pipeline. What a client sends
//! is read and thrown away: nothing on the network changes the daemon.

use super::clients::{ClientQueue, Clients};
use super::{Processed, PublishError, Sink};
use crate::config::TcpConfig;
use crate::telemetry::SinkStats;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::time::Duration;
use tokio::io::{AsyncReadExt, AsyncWriteExt};
use tokio::sync::watch;

/// How long `finish` lets clients take the results still queued for them.
const DRAIN: Duration = Duration::from_secs(2);

#[derive(Debug, Default)]
struct ClientCounters {
    /// Clients connected now.
    clients: Arc<AtomicU64>,
    connections: Arc<AtomicU64>,
    /// Clients disconnected because their socket took nothing for the timeout.
    slow_disconnects: Arc<AtomicU64>,
}

pub struct TcpSink {
    addr: SocketAddr,
    clients: Arc<Clients>,
    shutdown: watch::Sender<bool>,
    server: Option<tokio::task::JoinHandle<()>>,
    rt: tokio::runtime::Handle,
    counters: ClientCounters,
}

impl TcpSink {
    /// Listens on `cfg.listen`; the error names the address.
    pub fn bind(cfg: &TcpConfig, rt: &tokio::runtime::Handle) -> Result<Self, PublishError> {
        let what = format!("TCP publisher (publish.tcp.listen = {})", cfg.listen);
        let (listener, addr) = listen(cfg.listen, &what, rt)?;
        let clients = Arc::new(Clients::new(cfg.client_queue));
        let (shutdown, stop) = watch::channel(false);
        let counters = ClientCounters::default();
        let client = Client {
            timeout: Duration::from_millis(cfg.client_timeout_ms),
            send_buffer: cfg.send_buffer_bytes,
            clients: counters.clients.clone(),
            slow: counters.slow_disconnects.clone(),
        };
        let server = rt.spawn(accept(
            listener,
            clients.clone(),
            stop,
            client,
            counters.connections.clone(),
        ));
        tracing::info!("TCP publisher listening on {addr} (one JSON result per line)");
        Ok(TcpSink {
            addr,
            clients,
            shutdown,
            server: Some(server),
            rt: rt.clone(),
            counters,
        })
    }
}

/// A listener on `addr` for the runtime `rt`, bound now so that a taken
/// port is an error at start (or at reload) naming `what`.
pub(super) fn listen(
    addr: SocketAddr,
    what: &str,
    rt: &tokio::runtime::Handle,
) -> Result<(tokio::net::TcpListener, SocketAddr), PublishError> {
    let fail = |doing: &str, e: std::io::Error| PublishError::caused(what, doing, e);
    let std = std::net::TcpListener::bind(addr).map_err(|e| fail("cannot listen", e))?;
    std.set_nonblocking(true)
        .map_err(|e| fail("cannot make the socket non-blocking", e))?;
    let bound = std
        .local_addr()
        .map_err(|e| fail("cannot read the socket's address", e))?;
    let _rt = rt.enter();
    let listener = tokio::net::TcpListener::from_std(std)
        .map_err(|e| fail("cannot hand the socket over", e))?;
    Ok((listener, bound))
}

/// What every client task needs.
#[derive(Clone)]
struct Client {
    timeout: Duration,
    send_buffer: usize,
    clients: Arc<AtomicU64>,
    slow: Arc<AtomicU64>,
}

async fn accept(
    listener: tokio::net::TcpListener,
    queues: Arc<Clients>,
    mut stop: watch::Receiver<bool>,
    client: Client,
    connections: Arc<AtomicU64>,
) {
    let mut tasks = tokio::task::JoinSet::new();
    loop {
        tokio::select! {
            _ = stop.changed() => break,
            conn = listener.accept() => match conn {
                Ok((stream, peer)) => {
                    let rx = queues.join();
                    connections.fetch_add(1, Ordering::Relaxed);
                    tracing::info!("TCP client {peer} connected");
                    tasks.spawn(serve(stream, peer, rx, client.clone()));
                }
                // Out of file descriptors and the like: wait, do not spin.
                Err(e) => {
                    tracing::warn!("TCP publisher: cannot accept a client: {e}");
                    tokio::time::sleep(Duration::from_millis(100)).await;
                }
            },
            Some(_) = tasks.join_next(), if !tasks.is_empty() => {}
        }
    }
    drop(listener);
    // Clients take what is queued for them, within the drain time.
    let _ = tokio::time::timeout(DRAIN, async { while tasks.join_next().await.is_some() {} }).await;
    tasks.abort_all();
}

/// One client: its queued lines out, in order, until it goes or the sink ends.
async fn serve(stream: tokio::net::TcpStream, peer: SocketAddr, rx: Arc<ClientQueue>, c: Client) {
    if c.send_buffer > 0 {
        let _ = socket2::SockRef::from(&stream).set_send_buffer_size(c.send_buffer);
    }
    let _ = stream.set_nodelay(true);
    c.clients.fetch_add(1, Ordering::Relaxed);
    let (mut rd, mut wr) = stream.into_split();
    // Whatever the client sends is read and dropped, so its socket never
    // fills; a client that half-closes still gets its results.
    let reader = tokio::spawn(async move {
        let mut buf = [0u8; 1024];
        while matches!(rd.read(&mut buf).await, Ok(n) if n > 0) {}
    });
    let why = loop {
        let Some(line) = rx.next().await else {
            break "daemon stopping".to_string();
        };
        match tokio::time::timeout(c.timeout, wr.write_all(line.as_bytes())).await {
            Ok(Ok(())) => {}
            Ok(Err(e)) => break format!("gone ({e})"),
            Err(_) => {
                c.slow.fetch_add(1, Ordering::Relaxed);
                break format!(
                    "disconnected: took nothing for {} ms (publish.tcp.client_timeout_ms)",
                    c.timeout.as_millis()
                );
            }
        }
    };
    let _ = wr.shutdown().await;
    reader.abort();
    c.clients.fetch_sub(1, Ordering::Relaxed);
    tracing::info!("TCP client {peer}: {why}");
}

impl Sink for TcpSink {
    fn name(&self) -> String {
        format!("TCP publisher {}", self.addr)
    }

    fn kind(&self) -> &'static str {
        "tcp"
    }

    fn attach(&mut self, stats: &SinkStats) {
        let c = &self.counters;
        stats.register("clients", &c.clients);
        stats.register("connections", &c.connections);
        stats.register("lagged", &self.clients.lagged);
        stats.register("slow_disconnects", &c.slow_disconnects);
    }

    fn publish(&mut self, frame: &std::sync::Arc<Processed>) -> Result<(), PublishError> {
        let mut line = String::with_capacity(frame.json().len() + 1);
        line.push_str(&frame.json());
        line.push('\n');
        self.clients.send(line.into());
        Ok(())
    }

    fn finish(&mut self) -> Result<(), PublishError> {
        let _ = self.shutdown.send(true);
        self.clients.close();
        if let Some(server) = self.server.take() {
            let _ = self
                .rt
                .block_on(async { tokio::time::timeout(DRAIN * 2, server).await });
        }
        Ok(())
    }
}

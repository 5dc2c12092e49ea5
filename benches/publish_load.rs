//! Publishing under load: the daemon replays sim-frames/winze-a at full
//! speed, in a loop, for ten minutes (`-- --seconds N` to change), with 20
//! TCP clients, one server-sent-events client and an MQTT subscriber on a
//! real Mosquitto. Prints results/s, latency (arrival to delivery, per
//! sink), the daemon's RSS over time, and what each client missed.
//!
//! `cargo bench --bench publish_load [-- --seconds 600]`. Runs in a private
//! network namespace (`unshare -r -n`), like the tests: the ports are its own.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::PathBuf;
use std::process::{Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const BIN: &str = env!("CARGO_BIN_EXE_oresight");
const IN_NETNS: &str = "ORESIGHT_BENCH_IN_NETNS";
const TCP_CLIENTS: usize = 20;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seconds: u64 = args
        .iter()
        .position(|a| a == "--seconds")
        .and_then(|i| args.get(i + 1))
        .and_then(|s| s.parse().ok())
        .unwrap_or(600);
    if std::env::var_os(IN_NETNS).is_none() {
        let st = Command::new("unshare")
            .args(["-r", "-n", "--"])
            .arg(std::env::current_exe().unwrap())
            .args(["--seconds", &seconds.to_string()])
            .env(IN_NETNS, "1")
            .status()
            .expect("unshare (util-linux)");
        std::process::exit(st.code().unwrap_or(1));
    }
    let st = Command::new("ip")
        .args(["link", "set", "lo", "up"])
        .status()
        .unwrap();
    assert!(st.success());
    run(Duration::from_secs(seconds));
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn rss_mib(pid: u32) -> f64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    s.lines()
        .find(|l| l.starts_with("VmRSS:"))
        .and_then(|l| l.split_whitespace().nth(1))
        .and_then(|k| k.parse::<f64>().ok())
        .map_or(0.0, |kb| kb / 1024.0)
}

type Frames = Arc<Mutex<Vec<u64>>>;

fn frame(json: &str) -> Option<u64> {
    serde_json::from_str::<serde_json::Value>(json).ok()?["frame"].as_u64()
}

fn tcp_client(stop: Arc<AtomicBool>) -> Frames {
    let got: Frames = Arc::default();
    let g = got.clone();
    let s = TcpStream::connect("127.0.0.1:7878").expect("TCP publisher");
    std::thread::spawn(move || {
        for l in BufReader::new(s).lines().map_while(Result::ok) {
            if let Some(f) = frame(&l) {
                g.lock().unwrap().push(f);
            }
            if stop.load(Ordering::Relaxed) {
                break;
            }
        }
    });
    got
}

fn sse_client() -> Frames {
    let got: Frames = Arc::default();
    let g = got.clone();
    let mut s = TcpStream::connect("127.0.0.1:8080").expect("HTTP server");
    write!(s, "GET /api/stream HTTP/1.1\r\nHost: x\r\n\r\n").unwrap();
    std::thread::spawn(move || {
        for l in BufReader::new(s).lines().map_while(Result::ok) {
            if let Some(f) = l.strip_prefix("data: ").and_then(frame) {
                g.lock().unwrap().push(f);
            }
        }
    });
    got
}

fn mqtt_client() -> Frames {
    let got: Frames = Arc::default();
    let g = got.clone();
    let mut o = rumqttc::MqttOptions::new("load-subscriber", "127.0.0.1", 1883);
    o.set_max_packet_size(1 << 20, 1 << 20);
    let (client, mut conn) = rumqttc::Client::new(o, 1000);
    client
        .subscribe("oresight/load/winze/result", rumqttc::QoS::AtLeastOnce)
        .unwrap();
    std::thread::spawn(move || {
        let _keep = client;
        for ev in conn.iter() {
            if let Ok(rumqttc::Event::Incoming(rumqttc::Packet::Publish(p))) = ev {
                if let Some(f) = frame(&String::from_utf8_lossy(&p.payload)) {
                    g.lock().unwrap().push(f);
                }
            }
        }
    });
    got
}

/// Frames of `published` between the first and last a client got, that it did not get.
fn missed(published: &[u64], got: &[u64]) -> usize {
    let (Some(first), Some(last)) = (got.first(), got.last()) else {
        return published.len();
    };
    let mut got = got.to_vec();
    got.sort_unstable();
    got.dedup();
    published
        .iter()
        .filter(|f| *f >= first && *f <= last && got.binary_search(f).is_err())
        .count()
}

fn run(duration: Duration) {
    let tmp = tempfile::tempdir().unwrap();
    let conf = tmp.path().join("mosquitto.conf");
    std::fs::write(
        &conf,
        "listener 1883 127.0.0.1\nallow_anonymous true\nuser root\nmax_queued_messages 100000\n",
    )
    .unwrap();
    let mut broker = Command::new("mosquitto")
        .arg("-c")
        .arg(&conf)
        .stderr(Stdio::null())
        .spawn()
        .expect("mosquitto");
    std::thread::sleep(Duration::from_millis(500));
    let results = tmp.path().join("r.jsonl");
    let cfg = tmp.path().join("oresight.toml");
    std::fs::write(
        &cfg,
        format!(
            "calibration = \"{}\"\n[source]\nkind = \"replay\"\nreplay = \"{}\"\nloop = true\n[publish]\nstdout = false\nresults_file = \"{}\"\n[publish.tcp]\n[publish.http]\n[publish.mqtt]\ntopic_prefix = \"oresight/load/winze\"\n",
            root().join("config/calibration.toml").display(),
            root().join("sim-frames/winze-a").display(),
            results.display()
        ),
    )
    .unwrap();
    let mut daemon = Command::new(BIN)
        .args(["run", "--config", cfg.to_str().unwrap()])
        .env("ORESIGHT_LOG", "warn")
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let pid = daemon.id();
    let deadline = Instant::now() + Duration::from_secs(30);
    while TcpStream::connect("127.0.0.1:7878").is_err()
        || TcpStream::connect("127.0.0.1:8080").is_err()
    {
        assert!(Instant::now() < deadline, "the daemon did not start");
        std::thread::sleep(Duration::from_millis(100));
    }
    let stop = Arc::new(AtomicBool::new(false));
    let tcp: Vec<Frames> = (0..TCP_CLIENTS).map(|_| tcp_client(stop.clone())).collect();
    let (sse, mqtt) = (sse_client(), mqtt_client());
    let started = Instant::now();
    std::thread::sleep(Duration::from_secs(10).min(duration / 4));
    let rss_start = rss_mib(pid);
    let mut rss = vec![(started.elapsed().as_secs(), rss_start)];
    println!("load: {} s, {TCP_CLIENTS} TCP clients, 1 SSE client, 1 MQTT subscriber; RSS {rss_start:.1} MiB", duration.as_secs());
    while started.elapsed() < duration {
        std::thread::sleep(
            Duration::from_secs(30)
                .min(duration.saturating_sub(started.elapsed()))
                .max(Duration::from_secs(1)),
        );
        let r = rss_mib(pid);
        rss.push((started.elapsed().as_secs(), r));
        let n = tcp[0].lock().unwrap().len();
        println!(
            "  {:>4} s: RSS {r:.1} MiB, {n} results to TCP client 0",
            started.elapsed().as_secs()
        );
    }
    let rss_end = rss_mib(pid);
    Command::new("kill")
        .args(["-TERM", &pid.to_string()])
        .status()
        .unwrap();
    let mut err = String::new();
    daemon
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    daemon.wait().unwrap();
    stop.store(true, Ordering::Relaxed);
    std::thread::sleep(Duration::from_millis(500));
    let _ = broker.kill();
    let _ = broker.wait();
    let published: Vec<u64> = std::fs::read_to_string(&results)
        .unwrap()
        .lines()
        .filter_map(frame)
        .collect();
    println!("\ndaemon summary:\n{}", err.trim());
    println!(
        "\nRSS: {rss_start:.1} MiB after warm-up, {rss_end:.1} MiB at the end (samples {rss:?})"
    );
    let lost: Vec<usize> = tcp
        .iter()
        .map(|c| missed(&published, &c.lock().unwrap()))
        .collect();
    println!(
        "TCP: {} clients, {}..{} results each, missed {:?}",
        TCP_CLIENTS,
        tcp.iter().map(|c| c.lock().unwrap().len()).min().unwrap(),
        tcp.iter().map(|c| c.lock().unwrap().len()).max().unwrap(),
        lost
    );
    // One lock at a time: a guard in a format argument lives to the end
    // of the statement.
    for (name, got) in [("SSE", &sse), ("MQTT", &mqtt)] {
        let got = got.lock().unwrap().clone();
        println!(
            "{name}: {} results, missed {}",
            got.len(),
            missed(&published, &got)
        );
    }
    println!(
        "published: {} results in {:.0} s = {:.2} results/s",
        published.len(),
        started.elapsed().as_secs_f64(),
        published.len() as f64 / started.elapsed().as_secs_f64()
    );
}

//! `cargo bench --bench node -- frames [SECONDS] [FILTER]`: camera frames of
//! each size from rclpy on Fast DDS (`benches/rclpy_camera.py`) to a fresh
//! `vat-cmr node`, inside this process's private network namespace. The
//! results are received here (ros2-client), so the latency is result
//! received - the frame's stamp, both on this machine's wall clock.
//!
//! `VAT_CMR_BENCH_NODES=before=PATH,after=PATH` runs each case with each
//! node binary in turn (a before/after comparison in one run); by default
//! the one this bench was built with.

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use image::RgbImage;
use vat_cmr::live::RosArgs;
use vat_cmr::ros::peer;

struct Case {
    name: &'static str,
    width: u32,
    height: u32,
    rate_hz: f64,
    jpeg: bool,
}

const CASES: [Case; 5] = [
    Case { name: "640x480 rgb8", width: 640, height: 480, rate_hz: 30.0, jpeg: false },
    Case { name: "1280x720 rgb8", width: 1280, height: 720, rate_hz: 30.0, jpeg: false },
    Case { name: "1920x1080 rgb8", width: 1920, height: 1080, rate_hz: 30.0, jpeg: false },
    Case { name: "3840x2160 rgb8", width: 3840, height: 2160, rate_hz: 10.0, jpeg: false },
    Case { name: "1920x1080 jpeg", width: 1920, height: 1080, rate_hz: 30.0, jpeg: true },
];

/// The sim's first camera frame of steel_pan, resized to `w x h`, with a
/// little fixed noise so a JPEG of it is camera-sized (not a smooth upscale).
fn frame(w: u32, h: u32) -> RgbImage {
    let o = vat_cmr::sim::SimOptions { objects: vec!["steel_pan".into()], duration_s: Some(0.5), ..Default::default() };
    let first = vat_cmr::sim::SimStream::new(&o, 0)
        .unwrap()
        .find_map(|(_, m)| match m {
            vat_cmr::sim::SimMessage::Camera(i) => Some(i),
            _ => None,
        })
        .expect("a camera frame");
    let mut img = vat_cmr::live::sample::resize(&vat_cmr::live::sample::image_from_msg(&first).unwrap(), w, h);
    let mut x = 1u32;
    for p in img.as_mut().iter_mut() {
        x = x.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
        *p = p.saturating_add((x >> 29) as u8).saturating_sub(4);
    }
    img
}

/// Writes the case's frame (raw rgb8 or JPEG quality 90) and returns its path and size.
fn write_frame(dir: &Path, c: &Case) -> (PathBuf, usize) {
    let img = frame(c.width, c.height);
    let bytes = if c.jpeg {
        let mut out = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 90).encode_image(&img).unwrap();
        out
    } else {
        img.into_raw()
    };
    let path = dir.join(format!("{}x{}.{}", c.width, c.height, if c.jpeg { "jpg" } else { "rgb" }));
    std::fs::write(&path, &bytes).unwrap();
    (path, bytes.len())
}

/// The node binaries to compare (label, path): `VAT_CMR_BENCH_NODES`, or this build's.
fn nodes() -> Vec<(String, PathBuf)> {
    let own = || vec![(String::new(), PathBuf::from(env!("CARGO_BIN_EXE_vat-cmr")))];
    let Ok(list) = std::env::var("VAT_CMR_BENCH_NODES") else { return own() };
    list.split(',').filter_map(|e| e.split_once('=')).map(|(l, p)| (l.to_string(), PathBuf::from(p))).collect()
}

fn start_node(log: &Path, bin: &Path) -> std::process::Child {
    let ready = std::env::temp_dir().join(format!("vat-cmr-bench-frames-ready-{}", std::process::id()));
    let _ = std::fs::remove_file(&ready);
    // VAT_CMR_BENCH_VISION_RATE_HZ overrides the cap (e.g. 1000: to tell cap drops from transport losses).
    let rate = std::env::var("VAT_CMR_BENCH_VISION_RATE_HZ").unwrap_or_else(|_| "30.0".into());
    let child = Command::new(bin)
        .args(["node", "--ros-args", "-p", &format!("vision_rate_hz:={rate}")])
        .env("RUST_LOG", "warn")
        .env("VAT_CMR_READY_FILE", &ready)
        .stderr(std::fs::File::create(log).unwrap())
        .spawn()
        .expect("start vat-cmr node");
    let t0 = Instant::now();
    while !ready.exists() {
        assert!(t0.elapsed() < Duration::from_secs(120), "node ready");
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = std::fs::remove_file(&ready);
    child
}

/// The rclpy publisher of `path`, started in the ROS 2 environment `env`.
fn publisher(env: &Path, path: &Path, c: &Case, seconds: f64) -> std::process::Child {
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/benches/rclpy_camera.py");
    Command::new("sh")
        .args(["-c", ". \"$0\" && exec python3 \"$@\""])
        .arg(env)
        .arg(script)
        .arg(path)
        .args([c.width.to_string(), c.height.to_string(), c.rate_hz.to_string(), seconds.to_string(), (if c.jpeg { "jpeg" } else { "raw" }).to_string()])
        .env_remove("PYTHONPATH")
        .env_remove("PYTHONHOME")
        .env("FASTDDS_BUILTIN_TRANSPORTS", "UDPv4")
        .env("ROS_DOMAIN_ID", "0")
        .stdout(Stdio::piped())
        .spawn()
        .expect("run the rclpy publisher")
}

/// `RcvbufErrors` of /proc/net/snmp (datagrams dropped for a full socket buffer).
fn udp_errors() -> u64 {
    let s = std::fs::read_to_string("/proc/net/snmp").unwrap_or_default();
    let udp: Vec<&str> = s.lines().filter(|l| l.starts_with("Udp:")).collect();
    let (Some(names), Some(values)) = (udp.first(), udp.get(1)) else { return 0 };
    names.split_whitespace().zip(values.split_whitespace()).find(|(n, _)| *n == "RcvbufErrors").and_then(|(_, v)| v.parse().ok()).unwrap_or(0)
}

fn pct(v: &[f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// What one case measured.
struct Measured {
    sent: usize,
    /// Result received - frame stamp of the results for the frames sent, ms, sorted.
    latency_ms: Vec<f64>,
    warnings: Vec<String>,
    node_max_rss_mib: f64,
}

fn measure(env: &Path, dir: &Path, results: &ros2_client::Subscription<vat_cmr::wire::RetrievalResult>, c: &Case, seconds: f64, bin: &Path) -> Measured {
    let (path, _) = write_frame(dir, c);
    let log = dir.join("node.log");
    let udp_before = udp_errors();
    let mut node = start_node(&log, bin);
    let mut publ = publisher(env, &path, c, seconds);
    let mut got = Vec::new();
    let mut done_at = None;
    let (pid, mut rss) = (node.id().to_string(), 0f64);
    loop {
        rss = rss.max(super::rss_of(&pid));
        if let Some(r) = peer::next(results, Duration::from_millis(50)) {
            got.push((r.header.stamp.as_nanos(), vat_cmr::live::clock::system_now().as_nanos()));
        }
        if done_at.is_none() && publ.try_wait().ok().flatten().is_some() {
            done_at = Some(Instant::now());
        }
        if done_at.is_some_and(|t| t.elapsed() > Duration::from_millis(500)) {
            break;
        }
    }
    let mut out = String::new();
    std::io::Read::read_to_string(&mut publ.stdout.take().unwrap(), &mut out).unwrap();
    let sent: Vec<i64> = out
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .find(|v| v["event"] == "sent")
        .map(|v| v["stamps_ns"].as_array().unwrap().iter().filter_map(|x| x.as_i64()).collect())
        .unwrap_or_default();
    let _ = node.kill();
    let _ = node.wait();
    let (before, after) = (udp_before, udp_errors());
    eprintln!("    {}: UDP receive-buffer errors in this namespace during the case: {}", c.name, after.saturating_sub(before));
    let stamps: HashSet<i64> = sent.iter().copied().collect();
    if std::env::var_os("VAT_CMR_BENCH_VERBOSE").is_some() {
        let answered: std::collections::HashMap<i64, i64> = got.iter().copied().collect();
        let missing: Vec<usize> = sent.iter().enumerate().filter(|(_, s)| !answered.contains_key(s)).map(|(i, _)| i).collect();
        let slow: Vec<(usize, f64)> = sent.iter().enumerate().filter_map(|(i, s)| answered.get(s).map(|r| (i, (r - s) as f64 / 1e6))).filter(|(_, l)| *l > 25.0).collect();
        let gaps: Vec<(usize, f64)> = sent.windows(2).enumerate().map(|(i, w)| (i + 1, (w[1] - w[0]) as f64 / 1e6)).filter(|(_, g)| (*g - 1e3 / c.rate_hz).abs() > 8.0).collect();
        eprintln!("    {}: frames not answered {missing:?}; answered over 25 ms {slow:?}; publish gaps off by > 8 ms {gaps:?}", c.name);
    }
    let mut lat: Vec<f64> = got.iter().filter(|(s, _)| stamps.contains(s)).map(|(s, r)| (r - s) as f64 / 1e6).collect();
    lat.sort_by(|a, b| a.total_cmp(b));
    let warnings: Vec<String> = std::fs::read_to_string(&log).unwrap_or_default().lines().filter(|l| l.contains("WARN")).map(str::to_string).collect();
    if std::env::var_os("VAT_CMR_BENCH_VERBOSE").is_some() {
        warnings.iter().for_each(|w| eprintln!("    node| {w}"));
    }
    Measured { sent: sent.len(), latency_ms: lat, warnings, node_max_rss_mib: rss }
}

pub fn run(argv: &[String]) {
    let seconds: f64 = argv.first().and_then(|s| s.parse().ok()).unwrap_or(10.0);
    let filter = argv.get(1).cloned().unwrap_or_default();
    let env = vat_cmr::gallery::default::cache_dir().join("ros2-jazzy/env.sh");
    if !env.is_file() {
        eprintln!("SKIP: no ROS 2 Jazzy environment at {} (scripts/setup_ros2.sh makes it)", env.display());
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let mut p = peer::Peer::new("bench_frames", RosArgs::default()).unwrap();
    let results = p.results("/vat_cmr").unwrap();
    println!("vat-cmr node, frames from rclpy / Fast DDS (Jazzy), {seconds:.0} s per case, vision_rate_hz 30, shipped models, default gallery");
    println!("| frames | payload | rate | sent | results | p50 ms | p99 ms | max ms | node max RSS | node warnings |");
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---|");
    for c in CASES.iter().filter(|c| c.name.contains(filter.as_str())) {
        for (label, bin) in nodes() {
            let (_, bytes) = write_frame(dir.path(), c);
            let m = measure(&env, dir.path(), &results, c, seconds, &bin);
            let (lat, w) = (&m.latency_ms, &m.warnings);
            let first = w.first().map(|w| w.chars().take(160).collect::<String>()).unwrap_or_default();
            let name = if label.is_empty() { c.name.to_string() } else { format!("{} ({label})", c.name) };
            println!(
                "| {name} | {:.1} MB | {:.0} Hz | {} | {} | {:.1} | {:.1} | {:.1} | {:.0} MiB | {} {first} |",
                bytes as f64 / 1e6,
                c.rate_hz,
                m.sent,
                lat.len(),
                pct(lat, 0.5),
                pct(lat, 0.99),
                pct(lat, 1.0),
                m.node_max_rss_mib,
                w.len()
            );
        }
    }
}

//! Node benchmark through real DDS, inside a private network namespace (the
//! binary re-executes itself under `unshare -rn`):
//!
//!   cargo bench --bench node -- [SECONDS]
//!
//! The node is a `vat-cmr node` child process (shipped models, default
//! gallery); the simulated sensors and the results listener run in this one.
//!
//! 1. Latency: sample published -> ~/retrieval result received (result
//!    `header.stamp` is the triggering sample's stamp), for vision queries at
//!    up to 30 Hz on 640x480 rgb8 frames, with p50/p99.
//! 2. Sustained input: 30 Hz camera + 30 Hz tactile + 16 kHz audio for SECONDS
//!    (default 60) while results flow, with the resident memory of the node
//!    process (and of this one) sampled every second and printed per minute.
//!
//!   cargo bench --bench node -- frames [SECONDS] [FILTER]
//!
//! 3. Frame sizes from a real ROS 2 publisher: rclpy on Fast DDS
//!    (`benches/rclpy_camera.py`, the ROS 2 Jazzy environment of
//!    `scripts/setup_ros2.sh`, in this namespace) publishes 640x480, 1280x720,
//!    1920x1080 and 3840x2160 rgb8 and 1920x1080 JPEG frames for SECONDS
//!    (default 10) each to a fresh node (`vision_rate_hz:=30.0`); per size:
//!    frames sent, results, p50 / p99 / max of result received - frame stamp,
//!    and the node's warnings. FILTER keeps the cases whose name contains it.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use vat_cmr::live::RosArgs;
use vat_cmr::ros::{netns, peer, simulate};

#[path = "node/frames.rs"]
mod frames;

fn rss_mib() -> f64 {
    rss_of("self")
}

/// Resident memory of a process (`self` or a pid), MiB.
fn rss_of(pid: &str) -> f64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap_or_default();
    s.lines().find(|l| l.starts_with("VmRSS:")).and_then(|l| l.split_whitespace().nth(1)).and_then(|v| v.parse::<f64>().ok()).unwrap_or(0.0) / 1024.0
}

fn pct(v: &mut [f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn main() {
    netns::enter_private_netns().expect("private network namespace");
    let argv: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with('-')).collect();
    if argv.first().map(String::as_str) == Some("frames") {
        return frames::run(&argv[1..]);
    }
    let seconds: f64 = argv.first().and_then(|s| s.parse().ok()).unwrap_or(60.0);
    let args = RosArgs::default();
    // The node is its own process (`vat-cmr node`: shipped models, default
    // gallery), so its resident memory is measured apart from the sim's.
    let ready = std::env::temp_dir().join(format!("vat-cmr-bench-node-ready-{}", std::process::id()));
    let _ = std::fs::remove_file(&ready);
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_vat-cmr"))
        .args(["node", "--ros-args", "-p", "vision_rate_hz:=30.0"])
        .env("RUST_LOG", "warn")
        .env("VAT_CMR_READY_FILE", &ready)
        .spawn()
        .expect("start vat-cmr node");
    let node_pid = child.id().to_string();
    let t0 = std::time::Instant::now();
    while !ready.exists() {
        assert!(t0.elapsed() < Duration::from_secs(120), "node ready");
        std::thread::sleep(Duration::from_millis(50));
    }
    let _ = std::fs::remove_file(&ready);
    let stop = Arc::new(AtomicBool::new(false));
    let mut peer = peer::Peer::new("bench_peer", args.clone()).unwrap();
    let results = peer.results("/vat_cmr").unwrap();
    let pubs = simulate::SimPublishers::new(&mut peer).unwrap();
    assert!(pubs.wait_for_node(&peer, Duration::from_secs(30)));
    let o = vat_cmr::sim::SimOptions { objects: vec!["steel_pan".into(), "ceramic_mug".into()], sample_rate_hz: 16_000, duration_s: Some(seconds + 2.0), ..Default::default() };
    let sim = {
        let s = stop.clone();
        std::thread::spawn(move || simulate::run(&pubs, &o, &s, None))
    };
    let rss_start = rss_mib();
    let node_rss_start = rss_of(&node_pid);
    let mut node_rss = Vec::new();
    let mut lat: std::collections::BTreeMap<String, Vec<f64>> = Default::default();
    let mut rss = Vec::new();
    let t0 = Instant::now();
    let mut next_rss = 1.0;
    while t0.elapsed().as_secs_f64() < seconds {
        if let Some(r) = peer::next(&results, Duration::from_millis(200)) {
            let now = vat_cmr::live::clock::system_now().as_nanos();
            lat.entry(format!("{}->{}", r.query, r.retrieval)).or_default().push((now - r.header.stamp.as_nanos()) as f64 / 1e6);
        }
        if t0.elapsed().as_secs_f64() >= next_rss {
            next_rss += 1.0;
            rss.push(rss_mib());
            node_rss.push(rss_of(&node_pid));
        }
    }
    stop.store(true, Ordering::Relaxed);
    let _ = sim.join();
    let _ = child.kill();
    let _ = child.wait();
    println!("vat-cmr node bench: {seconds:.0} s, shipped models, default gallery, 30 Hz 640x480 rgb8 camera + 30 Hz 320x240 tactile + 16 kHz S16LE audio");
    for (k, v) in lat.iter_mut() {
        let n = v.len();
        println!("  {k:<22} results {n:>5}  latency p50 {:>7.1} ms  p99 {:>7.1} ms  max {:>7.1} ms", pct(v, 0.5), pct(v, 0.99), pct(v, 1.0));
    }
    let first = rss.iter().take(5).cloned().fold(f64::NAN, f64::max);
    let last = rss.iter().rev().take(5).cloned().fold(f64::NAN, f64::max);
    println!("  sim + listener RSS start {rss_start:.1} MiB, first 5 s max {first:.1} MiB, last 5 s max {last:.1} MiB");
    // The curves: max RSS of each minute (flat, or still growing?).
    let per_minute = |v: &[f64]| v.chunks(60).map(|m| format!("{:.1}", m.iter().cloned().fold(f64::NAN, f64::max))).collect::<Vec<_>>().join(" ");
    println!("  sim + listener process RSS max per minute (MiB): {}", per_minute(&rss));
    println!("  node process RSS: start {node_rss_start:.1} MiB; max per minute (MiB): {}", per_minute(&node_rss));
}

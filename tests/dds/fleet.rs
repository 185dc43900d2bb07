//! Nodes on one PostgreSQL gallery, through DDS: the server is started by
//! this binary's outer process before it enters the network namespace
//! (`util::pg`, `PgServer::from_env`), which also stops and starts it when
//! a test asks. rclpy on Fast DDS drives two nodes (an enrolment at one is
//! listed and retrieved at the other, removals both ways, propagation
//! p50/p99) and a read-only node; ros2-client drives the kill -9 and the
//! database restart; bad URLs stop the node at start with one error.

use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use vat_cmr::dataset::{catalogue, RenderOptions, Split};
use vat_cmr::live::sample::image_to_msg;
use vat_cmr::live::RosArgs;
use vat_cmr::ros::peer::{self, Peer};
use vat_cmr::sim::{enroll_request, generator_sample};
use vat_cmr::wire::{DiagnosticArray, GalleryListRequest};

use super::util::pg::PgServer;
use super::util::ros2_env;
use super::{gallery_arg, pcm_s16le, raw_image, run_rclpy_peer, start_node, NodeProc};

/// Whether a test of this module is among those asked for (the outer process then starts a server).
pub fn wanted(filter: &[String]) -> bool {
    const NAMES: [&str; 5] = [
        "fleet_two_nodes_share_a_postgres_gallery",
        "fleet_read_only_role_through_the_node",
        "fleet_kill_node_mid_enrolment_stream",
        "fleet_database_restart_while_nodes_run",
        "fleet_bad_gallery_urls_stop_the_node_with_one_clear_error",
    ];
    filter.is_empty() || filter.iter().any(|f| NAMES.iter().any(|n| n.contains(f.as_str())))
}

fn server() -> PgServer {
    PgServer::from_env().expect("the outer process starts a PostgreSQL server for the fleet tests")
}

fn sample(object: &str, i: u64) -> vat_cmr::live::SensorData {
    let cat = catalogue();
    generator_sample(cat.iter().find(|o| o.id == object).unwrap(), 0, Split::Train, i, &RenderOptions::default())
}

fn node_at(ns: &str, gallery: &str) -> NodeProc {
    start_node(&["--ros-args", "-r", &format!("__ns:=/{ns}"), "-p", &gallery_arg(gallery), "-p", "rmw:=fastrtps", "-p", "vision_rate_hz:=0.0"])
}

fn peer_at(ns: &str) -> Peer {
    Peer::new(&format!("fleet_peer_{ns}"), RosArgs::parse(&["--ros-args", "-r", &format!("__ns:=/{ns}")]).unwrap()).unwrap()
}

/// The enrolment sample rclpy sends, as raw files in `d`.
fn write_fleet_spec(d: &Path, spec: serde_json::Value) {
    let s = sample("glass_bottle", 0);
    std::fs::write(d.join("enroll_audio.s16"), pcm_s16le(&s.audio.as_ref().unwrap().samples)).unwrap();
    let mut spec = spec;
    spec["enroll_vision"] = raw_image(d, "enroll_vision.rgb", &image_to_msg(s.vision.as_ref().unwrap(), Default::default()));
    spec["enroll_touch"] = raw_image(d, "enroll_touch.rgb", &image_to_msg(s.touch.as_ref().unwrap(), Default::default()));
    spec["enroll_audio"] = serde_json::json!({ "file": "enroll_audio.s16", "rate": RenderOptions::default().sample_rate_hz });
    std::fs::write(d.join("spec.json"), spec.to_string()).unwrap();
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// Two nodes on one PostgreSQL gallery, driven by rclpy: each of 20
/// enrolments at robot_a is listed at robot_b (p50/p99 propagation printed;
/// p99 at most 1 s) and retrieved there; a removal at either node
/// disappears at the other. robot_b's /diagnostics reports the propagation.
pub fn fleet_two_nodes_share_a_postgres_gallery() {
    let Some(env) = ros2_env("jazzy") else {
        eprintln!("    SKIP: no ROS 2 jazzy environment (scripts/setup_ros2.sh makes it)");
        return;
    };
    let url = server().database("dds_shared");
    let _a = node_at("robot_a", &url);
    let _b = node_at("robot_b", &url);
    let dir = tempfile::tempdir().unwrap();
    write_fleet_spec(dir.path(), serde_json::json!({ "enroll_at": "/robot_a", "list_at": "/robot_b", "n": 20 }));
    let (stdout, lines) = run_rclpy_peer(&env, &["--fleet".as_ref(), dir.path().as_os_str()], "0");
    assert!(lines.iter().any(|l| l["event"] == "done"), "the peer did not finish: {stdout}");
    let mut ms: Vec<f64> = Vec::new();
    for l in lines.iter().filter(|l| l["event"] == "propagated") {
        assert_eq!(l["success"], true, "{l}");
        ms.push(l["seconds"].as_f64().unwrap_or_else(|| panic!("never listed at robot_b: {l}")) * 1e3);
    }
    assert_eq!(ms.len(), 20);
    let (p50, p99) = (percentile(&mut ms, 0.5), percentile(&mut ms, 0.99));
    println!("    propagation robot_a /enroll acknowledged -> listed by robot_b /gallery/list (rclpy): p50 {p50:.1} ms, p99 {p99:.1} ms, n {}", ms.len());
    assert!(p99 <= 1000.0, "p99 {p99:.1} ms");
    let r = lines.iter().find(|l| l["event"] == "retrieve_at_b").unwrap();
    assert!(r["success"] == true && r["top"].as_str().unwrap().starts_with("rclpy_fleet_"), "{r}");
    for l in lines.iter().filter(|l| l["event"] == "removed") {
        assert!(l["success"] == true && l["seconds"].as_f64().is_some(), "removal did not reach the other node: {l}");
    }
    let mut p = peer_at("robot_b");
    let sub = p.diagnostics().unwrap();
    let t0 = Instant::now();
    let status = loop {
        let a: DiagnosticArray = peer::next(&sub, Duration::from_secs(5)).expect("/diagnostics");
        let found = a.status.into_iter().find(|s| s.name.ends_with(": gallery") && s.value("propagation_samples").is_some_and(|n| n != "0"));
        if let Some(s) = found {
            break s;
        }
        assert!(t0.elapsed() < Duration::from_secs(15), "no gallery status with propagation samples");
    };
    assert!(status.value("store").is_some_and(|s| s.contains("***") && !s.contains("dds_shared-pw")), "{status:?}");
    println!("    /diagnostics of a node: propagation_ms_p50 {:?}, propagation_ms_p99 {:?}", status.value("propagation_ms_p50"), status.value("propagation_ms_p99"));
}

/// A node on a read-only role (rclpy): answers /retrieve and /gallery/list,
/// refuses /enroll and /gallery/remove with the database's message.
pub fn fleet_read_only_role_through_the_node() {
    let Some(env) = ros2_env("jazzy") else {
        eprintln!("    SKIP: no ROS 2 jazzy environment (scripts/setup_ros2.sh makes it)");
        return;
    };
    let s = server();
    let url = s.database("dds_ro");
    super::util::run_ok(super::util::vat_cmr().args(["gallery", "copy", super::shared_gallery().to_str().unwrap(), &url]));
    let ro = s.reader("dds_ro", "dds_ro_reader");
    let node = node_at("robot_ro", &ro);
    let dir = tempfile::tempdir().unwrap();
    write_fleet_spec(dir.path(), serde_json::json!({ "read_only_at": "/robot_ro" }));
    let (stdout, lines) = run_rclpy_peer(&env, &["--fleet".as_ref(), dir.path().as_os_str()], "0");
    let event = |e: &str| lines.iter().find(|l| l["event"] == e).unwrap_or_else(|| panic!("no {e}: {stdout}"));
    assert_eq!((&event("ro_retrieve")["success"], &event("ro_retrieve")["top"]), (&serde_json::json!(true), &serde_json::json!("glass_bottle")));
    assert_eq!(event("ro_list")["entries"], catalogue().len() as u64 * super::PER_OBJECT as u64);
    for e in ["ro_enroll", "ro_remove"] {
        let m = event(e)["message"].as_str().unwrap().to_string();
        assert!(event(e)["success"] == false && m.contains("refused") && m.contains("permission denied") && !m.contains("dds_ro_reader-pw"), "{e}: {m}");
    }
    assert_eq!(s.entry_count("dds_ro"), catalogue().len() as i64 * super::PER_OBJECT as i64);
    let leaked = node.logged("dds_ro_reader-pw");
    assert!(leaked.is_empty(), "the password reached the log: {leaked:?}");
}

/// kill -9 of a node in the middle of a stream of /enroll calls: the
/// database holds every acknowledged entry, plus at most the one in flight.
pub fn fleet_kill_node_mid_enrolment_stream() {
    let s = server();
    let url = s.database("dds_kill");
    let mut node = node_at("robot_k", &url);
    let acked = Arc::new(AtomicUsize::new(0));
    let counter = acked.clone();
    let stream = std::thread::spawn(move || {
        let mut p = peer_at("robot_k");
        let enroll = p.enroll_client(peer::mapping(false)).unwrap();
        assert!(p.wait_for_service(&enroll, Duration::from_secs(20)));
        let req = enroll_request("stream_pan", &[sample("steel_pan", 0)]);
        for i in 0.. {
            let req = vat_cmr::wire::EnrollRequest { object_id: format!("stream_{i}"), ..req.clone() };
            match peer::call(&enroll, req, Duration::from_secs(5)) {
                Ok(r) if r.success => counter.fetch_add(1, Ordering::SeqCst),
                _ => return,
            };
        }
    });
    let t0 = Instant::now();
    while acked.load(Ordering::SeqCst) < 10 {
        assert!(t0.elapsed() < Duration::from_secs(120), "the stream of enrolments did not start");
        std::thread::sleep(Duration::from_millis(5));
    }
    node.0.kill().unwrap(); // SIGKILL
    node.0.wait().unwrap();
    stream.join().unwrap();
    let (acked, stored) = (acked.load(Ordering::SeqCst) as i64, s.entry_count("dds_kill"));
    println!("    kill -9 mid-stream: {acked} acknowledged, {stored} in the database");
    assert!(stored == acked || stored == acked + 1, "{acked} acknowledged, {stored} stored");
}

/// A database restart while two nodes run: the follower goes stale (WARN on
/// /diagnostics), reconnects, and misses none of the enrolments made after.
pub fn fleet_database_restart_while_nodes_run() {
    let s = server();
    let url = s.database("dds_restart");
    let _a = node_at("robot_a", &url);
    let _b = node_at("robot_b", &url);
    let (mut pa, mut pb) = (peer_at("robot_a"), peer_at("robot_b"));
    let t = Duration::from_secs(30);
    let enroll = pa.enroll_client(peer::mapping(false)).unwrap();
    let list = pb.gallery_list_client(peer::mapping(false)).unwrap();
    assert!(pa.wait_for_service(&enroll, t) && pb.wait_for_service(&list, t));
    let sub = pb.diagnostics().unwrap();
    let listed = |o: &str| peer::call(&list, GalleryListRequest { object_id: o.into() }, t).unwrap().success;
    let wait = |f: &dyn Fn() -> bool, what: &str| {
        let t0 = Instant::now();
        while !f() {
            assert!(t0.elapsed() < Duration::from_secs(20), "{what}");
            std::thread::sleep(Duration::from_millis(20));
        }
    };
    let req = enroll_request("x", &[sample("steel_pan", 0)]);
    let enrol = |o: &str| peer::call(&enroll, vat_cmr::wire::EnrollRequest { object_id: o.into(), ..req.clone() }, t).unwrap();
    assert!(enrol("before").success);
    wait(&|| listed("before"), "robot_b lists the first enrolment");
    s.stop();
    let stale = |a: &DiagnosticArray| a.status.iter().any(|s| s.name.ends_with(": gallery") && s.level == vat_cmr::wire::DiagnosticStatus::WARN && s.message.contains("stale"));
    let t0 = Instant::now();
    while !stale(&peer::next(&sub, Duration::from_secs(5)).expect("/diagnostics")) {
        assert!(t0.elapsed() < Duration::from_secs(20), "no stale WARN while the database is down");
    }
    assert!(listed("before"), "robot_b answers from memory meanwhile");
    let down = enrol("during");
    assert!(!down.success && down.message.contains("dds_restart") && !down.message.contains("dds_restart-pw"), "{}", down.message);
    s.start_again();
    for i in 0..5 {
        let t0 = Instant::now();
        while !enrol(&format!("after_{i}")).success {
            assert!(t0.elapsed() < Duration::from_secs(20), "robot_a reconnects");
            std::thread::sleep(Duration::from_millis(100));
        }
    }
    wait(&|| (0..5).all(|i| listed(&format!("after_{i}"))), "robot_b catches up on every enrolment after the restart");
    assert_eq!(s.entry_count("dds_restart"), 6);
}

/// A bad URL, a wrong password, an unreachable server (a missing socket, a
/// closed port): `vat-cmr node` stops at start with one error line that
/// names the host and never the password.
pub fn fleet_bad_gallery_urls_stop_the_node_with_one_clear_error() {
    let s = server();
    let url = s.database("dds_urls");
    let host = s.root().display().to_string();
    let cases = [
        (url.replace("dds_urls-pw", "wrong-pw-1"), "wrong-pw-1", vec![host.as_str(), "password authentication failed"]),
        ("postgresql://dds_urls:secret-pw-2@/dds_urls?host=/nonexistent/pg".to_string(), "secret-pw-2", vec!["/nonexistent/pg (unix socket)"]),
        ("postgresql://dds_urls:secret-pw-3@127.0.0.1:1/dds_urls".to_string(), "secret-pw-3", vec!["127.0.0.1:1", "cannot connect"]),
        ("postgresql://dds_urls:secret-pw-4@host:port/dds_urls".to_string(), "secret-pw-4", vec!["not a PostgreSQL URL"]),
    ];
    for (u, secret, wants) in cases {
        let mut c = super::util::vat_cmr();
        c.args(["node", "--ros-args", "-p", &gallery_arg(&u), "-p", &format!("models:={}", super::util::paper_models().display())]);
        let out = c.env("RUST_LOG", "info").output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        let errors: Vec<&str> = err.lines().filter(|l| l.starts_with("error")).collect();
        assert!(!out.status.success() && errors.len() == 1, "{u}: {err}");
        assert!(wants.iter().all(|w| errors[0].contains(w)) && !err.contains(secret), "{}", errors[0]);
        println!("    {}", errors[0]);
    }
}

//! End-to-end tests through real DDS: the `vat-cmr node` binary (shipped
//! models, a synthetic gallery) is started as a child process and driven by a
//! ros2-client peer, by an Eclipse Cyclone DDS peer (Python) and by rclpy on
//! Fast DDS (`tests/fixtures/rclpy_peer.py`).
//!
//! This test binary has its own `main` (harness = false): it first re-executes
//! itself inside a private network namespace (`unshare -rn`, loopback with
//! multicast), so a plain `cargo test` never sends DDS traffic outside it. The
//! node child inherits the namespace.

#[path = "integration/util/mod.rs"]
#[allow(dead_code)] // the harness of the integration binary: dds uses a few of its helpers
mod util;

#[path = "dds/fleet.rs"]
mod fleet;

use std::io::{BufRead, BufReader};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex, OnceLock};

use vat_cmr::dataset::{catalogue, RenderOptions, Split};
use vat_cmr::enrol::build::{synthetic, SyntheticSpec};
use vat_cmr::ros::peer::{self, Peer};
use vat_cmr::ros::qos::sensor_qos;
use vat_cmr::live::sample::{audio_to_clip, image_to_msg, pcm_s16le};
use vat_cmr::sim::{enroll_request, generator_sample};
use vat_cmr::live::RosArgs;
use vat_cmr::ros::{netns, simulate, topics};
use vat_cmr::wire::{AudioClip, CompressedImage, DiagnosticArray, DiagnosticStatus, EnrollRequest, GalleryListRequest, GalleryRemoveRequest, Image, RetrievalResult, RetrieveRequest};

/// A node child process and the lines it logged (stderr).
struct NodeProc(Child, Arc<Mutex<Vec<String>>>);

impl NodeProc {
    fn logged(&self, needle: &str) -> Vec<String> {
        self.1.lock().unwrap().iter().filter(|l| l.contains(needle)).cloned().collect()
    }
}

impl Drop for NodeProc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Gallery samples per object of the shared synthetic gallery.
const PER_OBJECT: u32 = 2;

/// The shared synthetic gallery (train samples of the 20 catalogue objects,
/// seed 0, encoded with the paper-catalogue models), built once per test run.
fn shared_gallery() -> &'static Path {
    static G: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    &G.get_or_init(|| {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("gallery.db");
        let bundles = vat_cmr::bundle::BundleSet::load(&util::paper_models()).unwrap();
        synthetic(&SyntheticSpec { per_object: PER_OBJECT, ..Default::default() }, &bundles, &path, &|_, _| {}).unwrap();
        (dir, path)
    })
    .1
}

/// A private copy of the shared gallery (enrolments stay in the test).
fn gallery_copy(dir: &Path) -> String {
    let p = dir.join("gallery.db");
    std::fs::copy(shared_gallery(), &p).unwrap();
    p.to_str().unwrap().to_string()
}

fn start_node(extra: &[&str]) -> NodeProc {
    start_node_env(extra, &[])
}

/// `start_node` with extra environment variables for the node.
fn start_node_env(extra: &[&str], env: &[(&str, &str)]) -> NodeProc {
    let ready = tempfile::NamedTempFile::new().unwrap().into_temp_path();
    std::fs::remove_file(&ready).unwrap();
    // util::vat_cmr: an empty cache, so a test never builds or touches the user's default gallery
    let mut c = util::vat_cmr();
    c.arg("node").args(extra);
    // every node runs the paper-catalogue bundles unless its test names other models
    if !extra.iter().any(|a| a.starts_with("models:=")) {
        c.arg("-p").arg(format!("models:={}", util::paper_models().display()));
    }
    c.stderr(Stdio::piped()).stdout(Stdio::null()).env("RUST_LOG", "info");
    c.env("VAT_CMR_READY_FILE", &ready);
    c.envs(env.iter().copied());
    let mut child = c.spawn().expect("start vat-cmr node");
    let stderr = child.stderr.take().unwrap();
    let log = Arc::new(Mutex::new(Vec::new()));
    let lines = log.clone();
    std::thread::spawn(move || {
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if std::env::var_os("VAT_CMR_TEST_VERBOSE").is_some() || line.contains("WARN") || line.contains("error") {
                eprintln!("    node| {line}");
            }
            lines.lock().unwrap().push(line);
        }
    });
    let t0 = Instant::now();
    while !ready.exists() {
        assert!(t0.elapsed() < Duration::from_secs(120), "node did not become ready");
        if let Ok(Some(status)) = child.try_wait() {
            panic!("node exited before it was ready: {status}");
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    NodeProc(child, log)
}

thread_local! {
    static CLIENT: std::cell::RefCell<Option<ros2_client::Client<RetrieveRequest, vat_cmr::wire::RetrieveResponse>>> = const { std::cell::RefCell::new(None) };
}

/// Calls /retrieve; one client per test (created on first use, matched before
/// the sensor streams start, so discovery does not race the image traffic).
fn retrieve(p: &mut Peer, req: RetrieveRequest) -> vat_cmr::wire::RetrieveResponse {
    CLIENT.with(|c| {
        let mut c = c.borrow_mut();
        if c.is_none() {
            let client = p.retrieve_client(peer::mapping(false)).unwrap();
            assert!(p.wait_for_service(&client, Duration::from_secs(20)), "no /retrieve server");
            *c = Some(client);
        }
        peer::call(c.as_ref().unwrap(), req, Duration::from_secs(30)).expect("/retrieve answered")
    })
}

fn reset_client() {
    CLIENT.with(|c| *c.borrow_mut() = None);
}

fn req(q: &str, r: &str, k: u32) -> RetrieveRequest {
    RetrieveRequest { query: q.into(), retrieval: r.into(), k, ..Default::default() }
}

fn gallery_arg(path: &str) -> String {
    format!("gallery:={path}")
}

fn clip_of(q: &vat_cmr::live::SensorData) -> AudioClip {
    audio_to_clip(q.audio.as_ref().unwrap(), Default::default())
}

/// Simulated 640x480 camera, tactile sensor and PCM microphone of steel_pan
/// test samples (never in the gallery) -> node -> ~/retrieval results and
/// /retrieve answers naming steel_pan.
fn sensors_to_results_and_retrieve() {
    let dir = tempfile::tempdir().unwrap();
    let g = gallery_copy(dir.path());
    let _node = start_node(&["--ros-args", "-p", &gallery_arg(&g), "-p", "vision_rate_hz:=1.0"]);
    let mut p = Peer::new("test_peer", RosArgs::default()).unwrap();

    // Before any sample: a clear refusal, not a hang or a crash.
    let r = retrieve(&mut p, req("audio", "vision+touch", 1));
    assert!(!r.success && r.message.contains("no audio sample"), "{}", r.message);

    let results = p.results("/vat_cmr").unwrap();
    let pubs = simulate::SimPublishers::new(&mut p).unwrap();
    assert!(pubs.wait_for_node(&p, Duration::from_secs(20)), "node did not subscribe");
    let o = vat_cmr::sim::SimOptions {
        objects: vec!["steel_pan".into()],
        seed: 2026,
        split: Split::Test,
        period_s: 3.0,
        camera_hz: 10.0,
        duration_s: Some(6.5),
        ..Default::default()
    };
    let sim = std::thread::spawn(move || simulate::run(&pubs, &o, &AtomicBool::new(false), None).unwrap());
    let mut got: Vec<RetrievalResult> = Vec::new();
    let t0 = Instant::now();
    let collect = |got: &mut Vec<RetrievalResult>, until_s: f64| {
        while t0.elapsed().as_secs_f64() < until_s {
            if let Some(r) = peer::next(&results, Duration::from_millis(100)) {
                got.push(r);
            }
        }
    };
    // The second contact lasts from 3.75 s to 4.8 s (the sim touches from 25%
    // to 60% of each 3 s cycle): ask /retrieve from the latest topic samples then.
    collect(&mut got, 4.1);
    let r = retrieve(&mut p, req("vision", "touch+audio", 3));
    assert!(r.success, "{}", r.message);
    assert_eq!(r.result.matches.len(), 3);
    assert_eq!(r.result.matches[0].object_id, "steel_pan");
    let r = retrieve(&mut p, RetrieveRequest { include_samples: true, ..req("tactile", "audio+visual", 0) });
    assert!(r.success, "{}", r.message);
    assert_eq!((r.result.query.as_str(), r.result.retrieval.as_str()), ("touch", "vision+audio"));
    assert_eq!(r.result.matches.len(), 5, "k = 0 uses top_k = 5");
    assert_eq!(r.result.matches[0].object_id, "steel_pan");
    assert!(r.result.matches[0].vision.width > 0 && !r.result.matches[0].audio.data.is_empty(), "samples were asked for");
    assert!(r.result.matches[0].touch.data.is_empty(), "only retrieval modalities are sent back");
    collect(&mut got, 6.0);
    sim.join().unwrap();

    let kinds: Vec<String> = got.iter().map(|r| format!("{}->{}", r.query, r.retrieval)).collect();
    let tops: Vec<&str> = got.iter().map(|r| r.matches.first().map_or("-", |m| m.object_id.as_str())).collect();
    eprintln!("    ~/retrieval: {kinds:?} -> {tops:?}");
    for want in ["touch->vision+audio", "audio->vision+touch", "vision->touch+audio"] {
        assert!(kinds.iter().any(|k| k == want), "no {want} result in {kinds:?}");
    }
    // Two contact onsets and two impacts in 6 s (one per 3 s cycle), not one per frame.
    let touch_n = kinds.iter().filter(|k| k.starts_with("touch->")).count();
    let audio_n = kinds.iter().filter(|k| k.starts_with("audio->")).count();
    assert!((1..=3).contains(&touch_n) && (1..=3).contains(&audio_n), "touch {touch_n}, audio {audio_n}");
    let right = tops.iter().filter(|t| **t == "steel_pan").count();
    assert!(right * 4 >= got.len() * 3, "{right}/{} results name steel_pan", got.len());
}

/// /enroll into a new, empty gallery (request samples and the latest topic
/// samples), retrieval of the enrolled objects from unseen test samples, and
/// a node restart that keeps them.
fn enroll_then_restart_keeps_objects() {
    let dir = tempfile::tempdir().unwrap();
    let g = dir.path().join("robot.db").to_str().unwrap().to_string();
    let cat = catalogue();
    let opts = RenderOptions::default();
    let objects = [("pan_on_shelf", "steel_pan"), ("blue_bowl", "ceramic_bowl"), ("the_bottle", "glass_bottle")];
    let sample = |id: &str, split: Split, i: u64| generator_sample(cat.iter().find(|o| o.id == id).unwrap(), 0, split, i, &opts);
    let queries: Vec<(String, RetrieveRequest)> = objects
        .iter()
        .map(|(name, id)| (name.to_string(), RetrieveRequest { audio: clip_of(&sample(id, Split::Test, 7)), ..req("audio", "vision+touch", 1) }))
        .collect();
    let mut answers = Vec::new();
    {
        let _node = start_node(&["--ros-args", "-p", &gallery_arg(&g)]);
        assert!(Path::new(&g).is_file(), "the node creates the gallery file");
        let mut p = Peer::new("enroll_peer", RosArgs::default()).unwrap();
        let r = retrieve(&mut p, RetrieveRequest { audio: queries[0].1.audio.clone(), ..req("audio", "vision", 1) });
        assert!(!r.success && r.message.contains("larger than the gallery"), "empty gallery: {}", r.message);
        let enroll = p.enroll_client(peer::mapping(false)).unwrap();
        assert!(p.wait_for_service(&enroll, Duration::from_secs(20)));
        // The first object from the topics (empty request samples = the latest on each topic).
        let cam = p.publisher::<Image>(topics::CAMERA, topics::image_type(), sensor_qos()).unwrap();
        let tac = p.publisher::<Image>(topics::TACTILE, topics::image_type(), sensor_qos()).unwrap();
        let clip = p.publisher::<AudioClip>(topics::AUDIO_CLIP, topics::audio_clip_type(), sensor_qos()).unwrap();
        assert!(p.wait_for_reader(&cam, Duration::from_secs(20)) && p.wait_for_reader(&tac, Duration::from_secs(20)) && p.wait_for_reader(&clip, Duration::from_secs(20)));
        let s0 = sample(objects[0].1, Split::Train, 0);
        for _ in 0..3 {
            cam.publish(image_to_msg(s0.vision.as_ref().unwrap(), Default::default())).unwrap();
            tac.publish(image_to_msg(s0.touch.as_ref().unwrap(), Default::default())).unwrap();
            clip.publish(clip_of(&s0)).unwrap();
            std::thread::sleep(Duration::from_millis(100));
        }
        let e = peer::call(&enroll, EnrollRequest { object_id: objects[0].0.into(), ..Default::default() }, Duration::from_secs(30)).unwrap();
        assert!(e.success, "{}", e.message);
        let mut ids = vec![e.gallery_id];
        // The rest from request samples, two train samples each (and one more of the first).
        for (i, (name, id)) in objects.iter().enumerate() {
            for k in if i == 0 { 1..2 } else { 0..2 } {
                let s = sample(id, Split::Train, k);
                let r = EnrollRequest {
                    object_id: name.to_string(),
                    vision: image_to_msg(s.vision.as_ref().unwrap(), Default::default()),
                    touch: image_to_msg(s.touch.as_ref().unwrap(), Default::default()),
                    audio: clip_of(&s),
                    ..Default::default()
                };
                let e = peer::call(&enroll, r, Duration::from_secs(30)).unwrap();
                assert!(e.success, "{}", e.message);
                ids.push(e.gallery_id);
            }
        }
        ids.dedup();
        assert_eq!(ids.len(), 6, "distinct gallery ids {ids:?}");
        let r = retrieve(&mut p, RetrieveRequest { include_samples: true, k: 5, ..queries[1].1.clone() });
        assert!(r.success, "{}", r.message);
        assert!(r.result.matches.iter().all(|m| m.vision.width == 128 && m.touch.width == 128 && m.audio.data.is_empty()));
        for (name, q) in &queries {
            let r = retrieve(&mut p, q.clone());
            assert!(r.success, "{}", r.message);
            assert_eq!(&r.result.matches[0].object_id, name, "{:?}", r.result.matches);
            answers.push((r.result.matches[0].object_id.clone(), r.result.matches[0].gallery_id));
        }
    }
    reset_client();
    // Restarted on the same file: the same six entries, the same answers.
    let _node = start_node(&["--ros-args", "-p", &gallery_arg(&g)]);
    let mut p = Peer::new("enroll_peer2", RosArgs::default()).unwrap();
    let r = retrieve(&mut p, RetrieveRequest { k: 7, ..queries[0].1.clone() });
    assert!(!r.success && r.message.contains("(6 entries)"), "{}", r.message);
    for ((_, q), want) in queries.iter().zip(&answers) {
        let r = retrieve(&mut p, q.clone());
        assert!(r.success, "{}", r.message);
        assert_eq!((r.result.matches[0].object_id.clone(), r.result.matches[0].gallery_id), want.clone());
    }
}

/// Bad input on every topic and service: warnings or success:false, and the node keeps serving.
fn bad_input_keeps_serving() {
    let node = start_node(&["--ros-args", "-p", &gallery_arg(shared_gallery().to_str().unwrap())]);
    let mut p = Peer::new("bad_peer", RosArgs::default()).unwrap();
    let cam = p.publisher::<Image>(topics::CAMERA, topics::image_type(), sensor_qos()).unwrap();
    let tac = p.publisher::<Image>(topics::TACTILE, topics::image_type(), sensor_qos()).unwrap();
    let clip = p.publisher::<AudioClip>(topics::AUDIO_CLIP, topics::audio_clip_type(), sensor_qos()).unwrap();
    let audio = p.publisher::<vat_cmr::wire::AudioData>(topics::AUDIO, topics::audio_type(), sensor_qos()).unwrap();
    assert!(p.wait_for_reader(&cam, Duration::from_secs(20)) && p.wait_for_reader(&clip, Duration::from_secs(20)));
    let bad_images = [
        Image { width: 4, height: 4, encoding: "rgb8".into(), step: 12, data: vec![0; 10], ..Default::default() },
        Image { width: 0, height: 0, encoding: "rgb8".into(), step: 0, data: vec![1, 2, 3], ..Default::default() },
        Image { width: 2, height: 2, encoding: "yuv422_weird".into(), step: 4, data: vec![0; 8], ..Default::default() },
    ];
    for _ in 0..3 {
        for b in &bad_images {
            cam.publish(b.clone()).unwrap();
            tac.publish(b.clone()).unwrap();
        }
        clip.publish(AudioClip { sample_rate: 16000, channels: 1, encoding: "F32LE".into(), data: f32::NAN.to_le_bytes().repeat(64), ..Default::default() }).unwrap();
        clip.publish(AudioClip { sample_rate: 16000, channels: 1, encoding: "S16LE".into(), data: vec![], ..Default::default() }).unwrap();
        clip.publish(AudioClip { sample_rate: 16000, channels: 1, encoding: "MP3".into(), data: vec![0; 10], ..Default::default() }).unwrap();
        audio.publish(vat_cmr::wire::AudioData { data: vec![1, 2, 3] }).unwrap();
        std::thread::sleep(Duration::from_millis(100));
    }
    // Bad frames were not stored: the node still has no vision sample.
    let r = retrieve(&mut p, req("vision", "touch", 1));
    assert!(!r.success && r.message.contains("no vision sample"), "{}", r.message);
    let cases: Vec<(RetrieveRequest, &str)> = vec![
        (req("smell", "vision", 1), "unknown modality"),
        (req("audio", "audio", 1), "on both the query and the retrieval side"),
        (req("vision", "touch", 100_000), "larger than the gallery"),
        (RetrieveRequest { vision: bad_images[0].clone(), ..req("vision", "touch", 1) }, "expected step"),
        (RetrieveRequest { vision: bad_images[1].clone(), ..req("vision", "touch", 1) }, "zero size"),
        (
            RetrieveRequest {
                audio: AudioClip { sample_rate: 16000, channels: 1, encoding: "F32LE".into(), data: f32::NAN.to_le_bytes().repeat(64), ..Default::default() },
                ..req("audio", "vision", 1)
            },
            "NaN",
        ),
    ];
    for (r, why) in cases {
        let resp = retrieve(&mut p, r.clone());
        assert!(!resp.success && resp.message.contains(why), "{} {}: {}", r.query, r.retrieval, resp.message);
    }
    let enroll = p.enroll_client(peer::mapping(false)).unwrap();
    assert!(p.wait_for_service(&enroll, Duration::from_secs(20)));
    let e = peer::call(&enroll, EnrollRequest { object_id: "no samples".into(), ..Default::default() }, Duration::from_secs(20)).unwrap();
    assert!(!e.success && e.message.contains("bad object id"), "{}", e.message);
    let e = peer::call(&enroll, EnrollRequest { object_id: "nothing_yet".into(), ..Default::default() }, Duration::from_secs(20)).unwrap();
    assert!(!e.success && e.message.contains("no vision sample"), "{}", e.message);

    // Still serving: a good request with its own samples names the right object.
    let cat = catalogue();
    let s = generator_sample(&cat[3], 9, Split::Test, 0, &RenderOptions::default());
    let r = retrieve(&mut p, RetrieveRequest { audio: clip_of(&s), ..req("audio", "vision+touch", 2) });
    assert!(r.success && r.result.matches.len() == 2, "{}", r.message);
    assert_eq!(r.result.matches[0].object_id, cat[3].id);
    drop(node);
}

/// A 3840x2160 rgb8 frame (24.9 MB, about 2 x net.core.rmem_max here) gets a
/// result, or, where its UDP fragments cannot all be received, the node says
/// so, naming the limit and the compressed topic: never silence. The same
/// frame as a JPEG on the compressed topic is answered, and a truncated JPEG
/// is refused with a warning.
fn four_k_frame_is_answered_or_warned() {
    let node = start_node(&["--ros-args", "-p", &gallery_arg(shared_gallery().to_str().unwrap()), "-p", "vision_rate_hz:=10.0"]);
    let mut p = Peer::new("four_k_peer", RosArgs::default()).unwrap();
    let results = p.results("/vat_cmr").unwrap();
    let cam = p.publisher::<Image>(topics::CAMERA, topics::image_type(), sensor_qos()).unwrap();
    let jpeg_cam = p.publisher::<CompressedImage>(topics::CAMERA_COMPRESSED, topics::compressed_type(), sensor_qos()).unwrap();
    assert!(p.wait_for_reader(&cam, Duration::from_secs(20)) && p.wait_for_reader(&jpeg_cam, Duration::from_secs(20)));
    let s = generator_sample(&catalogue()[0], 2026, Split::Test, 0, &RenderOptions::default());
    let big = vat_cmr::live::sample::resize(s.vision.as_ref().unwrap(), 3840, 2160);
    let stamp = |k: i64| vat_cmr::wire::Header { stamp: vat_cmr::wire::Time::from_nanos(1_000_000_000 * (1000 + k)), frame_id: "four_k".into() };
    let answered = |want: &[i64], secs: u64| {
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(secs) {
            if let Some(r) = peer::next(&results, Duration::from_millis(100)) {
                if r.query == "vision" && want.contains(&r.header.stamp.as_nanos()) {
                    return true;
                }
            }
        }
        false
    };
    // Raw 4K: five frames, 0.5 s apart.
    let raw: Vec<i64> = (0..5).map(|k| stamp(k).stamp.as_nanos()).collect();
    for k in 0..5 {
        cam.publish(image_to_msg(&big, stamp(k))).unwrap();
        std::thread::sleep(Duration::from_millis(500));
    }
    let got_raw = answered(&raw, 5);
    // Loss is reported within a second of being seen.
    std::thread::sleep(Duration::from_millis(1500));
    let warned = node.logged("lost before reassembly");
    eprintln!("    3840x2160 rgb8: answered {got_raw}, loss warnings {}", warned.len());
    assert!(got_raw || warned.iter().any(|w| w.contains("rmem_max") && w.contains("CompressedImage on /camera/image_raw/compressed")), "a 4K frame was neither answered nor warned about");
    // The same frame as a JPEG: answered.
    let mut jpeg = Vec::new();
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 90).encode_image(&big).unwrap();
    let compressed = |k: i64, data: Vec<u8>| CompressedImage { header: stamp(k), format: "rgb8; jpeg compressed bgr8".into(), data };
    let jpegs: Vec<i64> = (10..13).map(|k| stamp(k).stamp.as_nanos()).collect();
    for k in 10..13 {
        jpeg_cam.publish(compressed(k, jpeg.clone())).unwrap();
        std::thread::sleep(Duration::from_millis(300));
    }
    assert!(answered(&jpegs, 10), "no result for a 3840x2160 JPEG");
    // A truncated JPEG: a warning, no result, and the node still answers.
    jpeg_cam.publish(compressed(20, jpeg[..jpeg.len() / 2].to_vec())).unwrap();
    assert!(!answered(&[stamp(20).stamp.as_nanos()], 2));
    assert!(!node.logged("truncated JPEG").is_empty(), "no warning for a truncated JPEG");
    jpeg_cam.publish(compressed(21, jpeg)).unwrap();
    assert!(answered(&[stamp(21).stamp.as_nanos()], 10), "no result after a truncated JPEG");
}

/// A copy of the shared gallery padded to `total` entries with one-entry
/// objects `obj_00000`, ... (the embedding of one real sample, no stored
/// samples: they are read only when asked for).
fn big_gallery(dir: &Path, total: usize) -> String {
    let path = dir.join("big.db");
    std::fs::copy(shared_gallery(), &path).unwrap();
    let mut g = vat_cmr::gallery::Gallery::open(&path).unwrap();
    let bundles = vat_cmr::bundle::BundleSet::load(&util::paper_models()).unwrap();
    let s = generator_sample(&catalogue()[0], 5, Split::Train, 0, &RenderOptions::default());
    let embs = vat_cmr::pipeline::embed_sides(&bundles, &g.side_keys(), &s, vat_cmr::preprocess::audio::WindowStart::Beginning).unwrap();
    let items: Vec<_> = (0..total - g.len())
        .map(|i| {
            let s = vat_cmr::codec::SampleBytes { object_id: format!("obj_{i:05}"), label: 100 + i as u32, index: None, vision_png: vec![], touch_png: vec![], audio_wav: vec![] };
            (s, embs.clone())
        })
        .collect();
    g.insert(&items).unwrap();
    path.to_str().unwrap().to_string()
}

/// /gallery/list and /gallery/remove through DDS on a 10,000-entry gallery,
/// with the bad input of issue 16 (an empty id, a 100 kB id, control
/// characters, removing what is not there, 10,000 ids), the CLI clients, and
/// `gallery_read_only` set live; after each a clear answer, and the node
/// keeps serving /retrieve.
fn gallery_services_and_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let g = big_gallery(dir.path(), 10_000);
    let _node = start_node(&["--ros-args", "-p", &gallery_arg(&g)]);
    let mut p = Peer::new("gallery_peer", RosArgs::default()).unwrap();
    let t = Duration::from_secs(30);
    let list = p.gallery_list_client(peer::mapping(false)).unwrap();
    let remove = p.gallery_remove_client(peer::mapping(false)).unwrap();
    let enroll = p.enroll_client(peer::mapping(false)).unwrap();
    assert!(p.wait_for_service(&list, t) && p.wait_for_service(&remove, t) && p.wait_for_service(&enroll, t));
    let ls = |id: &str| peer::call(&list, GalleryListRequest { object_id: id.into() }, t).expect("/gallery/list answered");
    let rm = |id: &str, ids: &[u32]| peer::call(&remove, GalleryRemoveRequest { object_id: id.into(), gallery_ids: ids.to_vec() }, t).expect("/gallery/remove answered");
    let cat = catalogue();
    let pan = generator_sample(cat.iter().find(|o| o.id == "steel_pan").unwrap(), 9, Split::Test, 0, &RenderOptions::default());
    let pan_query = RetrieveRequest { audio: clip_of(&pan), ..req("audio", "vision+touch", 3) };
    let r = retrieve(&mut p, pan_query.clone());
    assert!(r.success && r.result.matches[0].object_id == "steel_pan", "{}: {:?}", r.message, r.result.matches.first());

    // A list of 10,000 entries (empty id = all), and one object.
    let all = ls("");
    assert!(all.success && all.message == "9980 objects, 10000 entries", "{}", all.message);
    assert_eq!((all.gallery_ids.len(), all.entry_counts.iter().sum::<u32>()), (10_000, 10_000));
    let one = ls("steel_pan");
    assert!(one.success && one.object_ids == ["steel_pan"] && one.entry_counts == [PER_OBJECT], "{one:?}");

    // Bad ids: short, clear answers without the id's raw bytes.
    let huge = "x".repeat(100_000);
    let control = "pan\u{0}\u{7}\r\n";
    for (id, why) in [(huge.as_str(), "(100000 bytes)"), (control, "\\u{0}\\u{7}\\r\\n")] {
        let e = peer::call(&enroll, EnrollRequest { object_id: id.into(), ..Default::default() }, t).unwrap();
        for m in [ls(id).message, rm(id, &[]).message, e.message] {
            assert!(m.contains("bad object id") && m.contains(why) && m.len() < 300, "{why}: {m:?}");
        }
    }
    let cases = [
        (rm("", &[]), "nothing to remove"),
        (rm("no_such_object", &[]), "no object `no_such_object`"),
        (rm("", &[4_000_000_000]), "no gallery entries 4000000000 (nothing removed)"),
        (rm("steel_pan", &[all.gallery_ids[0], 4_000_000_000]), "no gallery entries 4000000000"),
        (rm("", &(2_000_000..2_010_000).collect::<Vec<u32>>()), "and 9990 more (nothing removed)"),
    ];
    for (r, why) in cases {
        assert!(!r.success && r.removed == 0 && r.message.contains(why), "{why}: {}", r.message);
    }
    assert_eq!(ls("").gallery_ids.len(), 10_000, "failed removals removed nothing");

    // Removal: committed before the reply, gone from /retrieve and the list.
    let r = rm("steel_pan", &[]);
    assert!(r.success && r.removed == PER_OBJECT, "{}", r.message);
    let after = vat_cmr::gallery::Gallery::open(Path::new(&g)).unwrap();
    assert!(after.len() == 10_000 - PER_OBJECT as usize && after.entries().iter().all(|e| e.object_id != "steel_pan"));
    drop(after);
    let l = ls("steel_pan");
    assert!(!l.success && l.message.contains("no object `steel_pan`"), "{}", l.message);
    let r = retrieve(&mut p, pan_query.clone());
    assert!(r.success && r.result.matches.iter().all(|m| m.object_id != "steel_pan"), "{}", r.message);
    // 10,000 gallery ids in one request (the padding objects and more).
    let owners = all.object_ids.iter().zip(&all.entry_counts).flat_map(|(o, &n)| std::iter::repeat_n(o, n as usize));
    let padding: Vec<u32> = owners.zip(&all.gallery_ids).filter(|(o, _)| o.starts_with("obj_")).map(|(_, &id)| id).collect();
    assert_eq!(padding.len(), 10_000 - 20 * PER_OBJECT as usize);
    let r = rm("", &padding);
    assert!(r.success && r.removed as usize == padding.len(), "{}", r.message);

    gallery_cli_calls();
    read_only_set_live(&mut p, &enroll, &pan_query);
}

/// The CLI clients of the gallery services on the node of `gallery_services_and_bad_input`.
fn gallery_cli_calls() {
    // The CLI clients of the same services. Each is a new DDS participant:
    // discovery can take more than the CLI's default 10 s on a loaded machine
    // (seen once in a cold CI rehearsal), and the wait ends as soon as it is done.
    let call = |args: &[&str]| {
        let mut c = util::vat_cmr();
        c.args(["call"]).args(args).args(["--timeout-s", "60"]);
        c
    };
    let o = util::run_ok(&mut call(&["list", "--object-id", "wood_bowl"]));
    assert!(o.contains("wood_bowl") && o.contains(&format!("{PER_OBJECT} entries")), "{o}");
    let o = util::run_ok(&mut call(&["remove", "--object-id", "wood_bowl"]));
    assert!(o.contains(&format!("removed: {PER_OBJECT}")), "{o}");
    let o = call(&["remove", "--object-id", "wood_bowl"]).output().unwrap();
    assert!(!o.status.success() && String::from_utf8_lossy(&o.stdout).contains("no object `wood_bowl`"), "{o:?}");

}

/// `gallery_read_only` set live on the node of `gallery_services_and_bad_input`.
fn read_only_set_live(p: &mut Peer, enroll: &ros2_client::Client<EnrollRequest, vat_cmr::wire::EnrollResponse>, pan_query: &RetrieveRequest) {
    let t = Duration::from_secs(30);
    let list = p.gallery_list_client(peer::mapping(false)).unwrap();
    let remove = p.gallery_remove_client(peer::mapping(false)).unwrap();
    assert!(p.wait_for_service(&list, t) && p.wait_for_service(&remove, t));
    let ls = |id: &str| peer::call(&list, GalleryListRequest { object_id: id.into() }, t).expect("/gallery/list answered");
    let rm = |id: &str, ids: &[u32]| peer::call(&remove, GalleryRemoveRequest { object_id: id.into(), gallery_ids: ids.to_vec() }, t).expect("/gallery/remove answered");
    let cat = catalogue();
    // gallery_read_only, set live: /enroll and /gallery/remove refuse, /retrieve and /gallery/list answer.
    use ros2_client::parameters::raw;
    use ros2_client::rcl_interfaces::{SetParametersRequest, SetParametersResponse};
    let set = p
        .client::<SetParametersRequest, SetParametersResponse>(peer::mapping(false), "/vat_cmr/set_parameters", &ros2_client::ServiceTypeName::new("rcl_interfaces", "SetParameters"))
        .unwrap();
    assert!(p.wait_for_service(&set, t));
    let param = raw::Parameter { name: "gallery_read_only".into(), value: ros2_client::ParameterValue::Boolean(true).into() };
    let r = peer::call(&set, SetParametersRequest { parameter: vec![param] }, t).unwrap();
    assert!(r.results[0].successful, "{:?}", r.results);
    let s = generator_sample(&cat[4], 9, Split::Train, 0, &RenderOptions::default());
    let full = enroll_request("my_mug", std::slice::from_ref(&s));
    let e = peer::call(enroll, full.clone(), t).unwrap();
    assert!(!e.success && e.message.contains("read-only (parameter gallery_read_only): /enroll refused"), "{}", e.message);
    let r = rm("glass_bottle", &[]);
    assert!(!r.success && r.message.contains("read-only (parameter gallery_read_only): /gallery/remove refused"), "{}", r.message);
    assert!(ls("glass_bottle").success);
    assert!(retrieve(p, pan_query.clone()).success);
    // and back: enrolment of three samples at once
    let param = raw::Parameter { name: "gallery_read_only".into(), value: ros2_client::ParameterValue::Boolean(false).into() };
    assert!(peer::call(&set, SetParametersRequest { parameter: vec![param] }, t).unwrap().results[0].successful);
    let three: Vec<_> = (0..3).map(|i| generator_sample(&cat[4], 9, Split::Train, i, &RenderOptions::default())).collect();
    let many = enroll_request("my_mug", &three);
    let e = peer::call(enroll, many, t).unwrap();
    assert!(e.success && e.gallery_ids.len() == 3, "{}", e.message);
    assert_eq!(ls("my_mug").entry_counts, [3]);
}

/// The next /diagnostics array (within 5 s; the node publishes at 1 Hz) and its status named `vat_cmr: <task>`.
fn next_diagnostics(sub: &ros2_client::Subscription<DiagnosticArray>) -> DiagnosticArray {
    peer::next(sub, Duration::from_secs(5)).expect("no /diagnostics within 5 s")
}

fn status<'a>(a: &'a DiagnosticArray, task: &str) -> &'a DiagnosticStatus {
    let name = format!("vat_cmr: {task}");
    a.status.iter().find(|s| s.name == name).unwrap_or_else(|| panic!("no status {name} in {:?}", a.status.iter().map(|s| &s.name).collect::<Vec<_>>()))
}

fn count(s: &DiagnosticStatus, key: &str) -> u64 {
    s.value(key).unwrap_or("0").parse().unwrap_or_else(|e| panic!("{key} = {:?}: {e}", s.value(key)))
}

/// Diagnostics until `f` holds for one of them (or 10 s pass), the last one seen.
fn diagnostics_until(sub: &ros2_client::Subscription<DiagnosticArray>, f: impl Fn(&DiagnosticArray) -> bool) -> (bool, DiagnosticArray) {
    let t0 = Instant::now();
    loop {
        let a = next_diagnostics(sub);
        if f(&a) || t0.elapsed() > Duration::from_secs(10) {
            return (f(&a), a);
        }
    }
}

/// /diagnostics: the node's statuses with latency keys, the gallery's size
/// and fingerprints; an undecodable tactile frame counted as dropped with
/// its reason (and a WARN), a clip counted and timed. ~/retrieval/image: no
/// panel without a subscriber unless `retrieval_image` is set, and one of the
/// panel's size per retrieval for a subscriber.
fn diagnostics_and_retrieval_image() {
    let _node = start_node(&["--ros-args", "-p", &gallery_arg(shared_gallery().to_str().unwrap()), "-p", "vision_rate_hz:=0.0"]);
    let mut p = Peer::new("diag_peer", RosArgs::default()).unwrap();
    let diag = p.diagnostics().unwrap();
    let results = p.results("/vat_cmr").unwrap();
    let a = next_diagnostics(&diag);
    assert!(a.header.stamp.sec > 0, "stamped with the wall clock");
    let r = status(&a, "retrieval");
    for key in ["decode_ms_p50", "preprocess_ms_p90", "encode_ms_p99", "fuse_ms_max", "search_ms_p99", "window_s", "panels_skipped_renderer_busy"] {
        assert!(r.value(key).is_some(), "no {key} in {:?}", r.values);
    }
    let g = status(&a, "gallery");
    assert_eq!((g.level, count(g, "gallery_entries")), (DiagnosticStatus::OK, catalogue().len() as u64 * PER_OBJECT as u64), "{g:?}");
    assert!(g.value("models_sha256").is_some_and(|v| v.len() == 12) && g.value("gallery_entries_sha256").is_some_and(|v| v.len() == 12), "{g:?}");

    let tac = p.publisher::<Image>(topics::TACTILE, topics::image_type(), sensor_qos()).unwrap();
    let clip = p.publisher::<AudioClip>(topics::AUDIO_CLIP, topics::audio_clip_type(), sensor_qos()).unwrap();
    assert!(p.wait_for_reader(&tac, Duration::from_secs(20)) && p.wait_for_reader(&clip, Duration::from_secs(20)));
    // Sensor topics are best effort: each sample is sent again until the node
    // shows it got one (a first sample can beat the node's match of our writer).
    let bad = Image { width: 4, height: 4, encoding: "rgb8".into(), step: 12, data: vec![0; 10], ..Default::default() };
    let dropped = "dropped tactile/image_raw (undecodable)";
    let a = resend_until(|| tac.publish(bad.clone()).unwrap(), || Some(next_diagnostics(&diag)).filter(|a| count(status(a, "sensors"), dropped) > 0))
        .expect("the undecodable frame was never counted");
    // The first report that counts it covers the second it came in.
    let sn = status(&a, "sensors");
    assert!(sn.level == DiagnosticStatus::WARN && sn.message.contains("expected step"), "no WARN naming the bad frame: {sn:?}");
    assert!(sn.value("last_drop").is_some_and(|d| d.contains("tactile/image_raw (undecodable)")), "{:?}", sn.values);
    assert_eq!(count(sn, "frames_dropped_total"), count(sn, dropped), "{:?}", sn.values);

    let s = generator_sample(&catalogue()[3], 9, Split::Test, 0, &RenderOptions::default());
    let result = resend_until(|| clip.publish(clip_of(&s)).unwrap(), || peer::next(&results, Duration::from_secs(3))).expect("a ~/retrieval result for the clip");
    let (ok, a) = diagnostics_until(&diag, |a| count(status(a, "retrieval"), "retrievals") >= 1);
    let (r, sn) = (status(&a, "retrieval"), status(&a, "sensors"));
    assert!(ok && r.value("encode_ms_p99").is_some_and(|v| v.parse::<f64>().is_ok_and(|ms| ms > 0.0)), "{:?}", r.values);
    let clips = count(sn, "received audio_clip");
    assert!(clips >= 1 && count(sn, "frames_dropped_last_period") == 0, "{:?}", sn.values);
    assert_eq!(count(r, "panels_rendered"), 0, "no subscriber, no panel");

    // retrieval_image: true renders with no subscriber.
    use ros2_client::rcl_interfaces::{SetParametersRequest, SetParametersResponse};
    let set = p
        .client::<SetParametersRequest, SetParametersResponse>(peer::mapping(false), "/vat_cmr/set_parameters", &ros2_client::ServiceTypeName::new("rcl_interfaces", "SetParameters"))
        .unwrap();
    assert!(p.wait_for_service(&set, Duration::from_secs(20)));
    let always = |on: bool| {
        let param = ros2_client::parameters::raw::Parameter { name: "retrieval_image".into(), value: ros2_client::ParameterValue::Boolean(on).into() };
        let r = peer::call(&set, SetParametersRequest { parameter: vec![param] }, Duration::from_secs(20)).unwrap();
        assert!(r.results[0].successful, "{:?}", r.results);
    };
    always(true);
    let rendered = |a: &DiagnosticArray| count(status(a, "retrieval"), "panels_rendered") >= 1;
    let a = resend_until(|| clip.publish(clip_of(&s)).unwrap(), || Some(diagnostics_until(&diag, rendered)).filter(|(ok, _)| *ok).map(|(_, a)| a));
    assert!(a.is_some(), "retrieval_image: true rendered no panel");
    always(false);

    // Subscribed: a panel per retrieval, of the size for top_k = 5 matches.
    let images = p.retrieval_images("/vat_cmr").unwrap();
    assert!(p.wait_for_writer(&images, Duration::from_secs(20)));
    std::thread::sleep(Duration::from_millis(600)); // the node polls its subscriber count every 250 ms
    let img = resend_until(|| clip.publish(clip_of(&s)).unwrap(), || peer::next(&images, Duration::from_secs(3))).expect("a ~/retrieval/image panel");
    let config: vat_cmr::live::Configuration = format!("{}->{}", result.query, result.retrieval).parse().unwrap();
    let (w, h) = vat_cmr::live::panel::panel_size(&config, 5);
    assert_eq!((img.width, img.height, img.encoding.as_str(), img.step, img.data.len()), (w, h, "rgb8", w * 3, (w * h * 3) as usize));
    let (ok, a) = diagnostics_until(&diag, |a| count(status(a, "retrieval"), "panels_rendered") >= 2);
    assert!(ok, "{:?}", status(&a, "retrieval").values);
    assert!(count(status(&a, "sensors"), "received audio_clip") > clips);
}

/// Calls `send` until `got` gives something (at most 10 times).
fn resend_until<T>(send: impl Fn(), mut got: impl FnMut() -> Option<T>) -> Option<T> {
    (0..10).find_map(|_| {
        send();
        got()
    })
}

/// `bag play` of a recording into a running node gives the answers `bag eval
/// --trigger onset` gives offline on the same bag (contact and impact onsets).
fn bag_play_gives_the_bag_eval_answers() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("rec");
    let ok = |c: &mut Command| drop(util::run_ok(c));
    ok(util::vat_cmr().args(["bag", "record-sim"]).arg(&bag).args(["--objects", "steel_pan", "glass_bottle", "wood_bowl", "--duration-s", "9", "--camera-hz", "10", "--camera-size", "320x240"]));
    let g = shared_gallery().to_str().unwrap().to_string();
    let jsonl = dir.path().join("eval.jsonl");
    let configs = ["--config", "touch->vision+audio", "--config", "audio->vision+touch"];
    ok(util::vat_cmr().args(["bag", "eval"]).arg(&bag).arg("--models").arg(util::paper_models()).args(["--gallery", &g, "--trigger", "onset", "--out"]).arg(&jsonl).args(configs).env("VAT_CMR_CACHE", dir.path()));
    let offline: Vec<(String, String)> = std::fs::read_to_string(&jsonl)
        .unwrap()
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            (v["configuration"].as_str().unwrap().to_string(), v["object_ids"][0].as_str().unwrap().to_string())
        })
        .collect();
    assert_eq!(offline.len(), 6, "3 contacts and 3 impacts: {offline:?}");

    let _node = start_node(&["--ros-args", "-p", &gallery_arg(&g), "-p", "vision_rate_hz:=0.0"]);
    let mut p = Peer::new("play_peer", RosArgs::default()).unwrap();
    let results = p.results("/vat_cmr").unwrap();
    let b = vat_cmr::bag::Bag::open(&bag).unwrap();
    let n_messages = b.messages().count() as u64;
    let player = std::thread::spawn(move || {
        let mut pp = Peer::new("bag_player", RosArgs::default()).unwrap();
        vat_cmr::ros::bag_play::play(&mut pp, &b, &Default::default(), &AtomicBool::new(false)).unwrap()
    });
    let mut live: Vec<(String, String)> = Vec::new();
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(25) && live.len() < offline.len() {
        if let Some(r) = peer::next(&results, Duration::from_millis(200)) {
            live.push((format!("{}->{}", r.query, r.retrieval), r.matches[0].object_id.clone()));
        }
    }
    let summary = player.join().unwrap();
    assert_eq!((summary.published, summary.skipped.len()), (n_messages, 0), "{summary:?}");
    eprintln!("    offline {offline:?}\n    live    {live:?}");
    let by = |v: &[(String, String)], c: &str| v.iter().filter(|(k, _)| k == c).map(|(_, o)| o.clone()).collect::<Vec<_>>();
    for c in ["touch->vision+audio", "audio->vision+touch"] {
        assert_eq!(by(&live, c), by(&offline, c), "{c}");
    }
}

/// A result as both sides report it: (configuration, query stamp in ns, top-1 object).
type Answer = (String, i64, String);

/// `bag eval --out` lines as answers, in log-time order.
fn offline_answers(jsonl: &Path) -> Vec<Answer> {
    let text = std::fs::read_to_string(jsonl).unwrap();
    text.lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            (v["configuration"].as_str().unwrap().to_string(), v["stamp_ns"].as_i64().unwrap(), v["object_ids"][0].as_str().unwrap().to_string())
        })
        .collect()
}

/// A 9 s simulated recording of three paper objects (a 7 Hz camera at 320x240,
/// one contact and one impact every 3 s) and `bag eval --trigger onset` of it
/// on the paper models and the shared gallery with the params file `yaml`:
/// (the temporary directory, the bag, the params file, the answers).
fn recorded_and_evaluated(yaml: &str) -> (tempfile::TempDir, PathBuf, PathBuf, Vec<Answer>) {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("rec");
    let ok = |c: &mut Command| drop(util::run_ok(c));
    ok(util::vat_cmr().args(["bag", "record-sim"]).arg(&bag).args(["--objects", "steel_pan", "glass_bottle", "wood_bowl", "--duration-s", "9", "--camera-hz", "7", "--camera-size", "320x240"]));
    let params = dir.path().join("params.yaml");
    std::fs::write(&params, yaml).unwrap();
    let g = shared_gallery().to_str().unwrap().to_string();
    let jsonl = dir.path().join("eval.jsonl");
    ok(util::vat_cmr().args(["bag", "eval"]).arg(&bag).arg("--models").arg(util::paper_models()).args(["--gallery", &g, "--trigger", "onset", "--params-file"]).arg(&params).arg("--out").arg(&jsonl).env("VAT_CMR_CACHE", dir.path()));
    let offline = offline_answers(&jsonl);
    (dir, bag, params, offline)
}

/// The answers of the running node to `bag play` of `bag`, until `n` came or 25 s passed.
fn played_into_node(bag: &Path, n: usize) -> Vec<Answer> {
    let mut p = Peer::new("play_peer", RosArgs::default()).unwrap();
    let results = p.results("/vat_cmr").unwrap();
    let b = vat_cmr::bag::Bag::open(bag).unwrap();
    let player = std::thread::spawn(move || {
        let mut pp = Peer::new("bag_player", RosArgs::default()).unwrap();
        vat_cmr::ros::bag_play::play(&mut pp, &b, &Default::default(), &AtomicBool::new(false)).unwrap()
    });
    let mut live: Vec<Answer> = Vec::new();
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(25) && live.len() < n {
        if let Some(r) = peer::next(&results, Duration::from_millis(200)) {
            live.push((format!("{}->{}", r.query, r.retrieval), r.header.stamp.as_nanos(), r.matches[0].object_id.clone()));
        }
    }
    player.join().unwrap();
    live
}

/// Regression (issue 33): with every `*_configuration` parameter set to a
/// non-default configuration, `bag play` into the node and `bag eval
/// --trigger onset` on the same bag and params file give the same answers,
/// one by one. `touch_configuration:=vision+touch->audio` once fired on
/// tactile frames in the node and on camera frames in `bag eval`.
fn node_and_bag_eval_agree_on_every_configuration_parameter() {
    let configs = ["vision+touch->audio", "vision+audio->touch", "vision->audio"];
    let yaml = format!(
        "/**:\n  ros__parameters:\n    touch_configuration: {}\n    audio_configuration: {}\n    vision_configuration: {}\n    vision_rate_hz: 7.0\n",
        configs[0], configs[1], configs[2]
    );
    let (_dir, bag, params, offline) = recorded_and_evaluated(&yaml);
    let g = shared_gallery().to_str().unwrap().to_string();
    let by = |v: &[Answer], c: &str| v.iter().filter(|a| a.0 == c).cloned().collect::<Vec<_>>();
    assert_eq!((by(&offline, configs[0]).len(), by(&offline, configs[1]).len()), (3, 3), "3 contacts and 3 impacts: {offline:?}");
    assert!(by(&offline, configs[2]).len() >= 60, "every 7 Hz camera frame over 9 s: {offline:?}");

    let _node = start_node(&["--params-file", params.to_str().unwrap(), "--ros-args", "-p", &gallery_arg(&g)]);
    let live = played_into_node(&bag, offline.len());
    let short = |v: &[Answer]| v.iter().filter(|a| a.0 != configs[2]).cloned().collect::<Vec<_>>();
    eprintln!("    offline {:?}\n    live    {:?}", short(&offline), short(&live));
    // Contacts: the same queries (by their tactile frames' stamps), one by one.
    assert_eq!(by(&live, configs[0]), by(&offline, configs[0]), "{}", configs[0]);
    // Impacts: the same answers, one by one; the stamps differ by design, as
    // the node stamps header-less /audio chunks on arrival in its own clock and
    // bag eval in log time (with use_sim_time and bag play --clock they agree).
    let objects = |v: Vec<Answer>| v.into_iter().map(|a| a.2).collect::<Vec<_>>();
    assert_eq!(objects(by(&live, configs[1])), objects(by(&offline, configs[1])), "{}", configs[1]);
    // Vision: every camera frame at the 7 Hz cap on each side's clock (7 Hz:
    // no frame shares a log time with a contact or an impact, so the worker,
    // which answers one at a time, never has three due at once); the
    // frames both queried (by stamp) give the same answer, and they are nearly all.
    let (lv, ov) = (by(&live, configs[2]), by(&offline, configs[2]));
    let common: Vec<&Answer> = lv.iter().filter(|a| ov.iter().any(|o| o.1 == a.1)).collect();
    for a in &common {
        assert!(ov.contains(a), "{a:?} vs {ov:?}");
    }
    assert!(common.len() * 10 >= ov.len() * 9, "{} of {} vision queries in common: live {lv:?}", common.len(), ov.len());
}

/// Everything sensed at once (issue 30): with `query_window_s` the simulated
/// contact (at 0.75 s of each 3 s cycle) and impact (1.35 s) are one event,
/// queried once from touch and sound (`touch->vision+audio` widened to
/// `touch+audio->vision`), with no separate impact query; the node (over
/// DDS, from `bag play`) and `bag eval` give the same queries, one by one.
fn one_event_one_query_in_the_node_and_bag_eval() {
    let yaml = "/**:\n  ros__parameters:\n    query_window_s: 1.0\n    touch_configuration: touch->vision+audio\n    audio_configuration: audio->vision+touch\n    vision_configuration: ''\n";
    let (_dir, bag, params, offline) = recorded_and_evaluated(yaml);
    let g = shared_gallery().to_str().unwrap().to_string();
    let configs: Vec<&str> = offline.iter().map(|a| a.0.as_str()).collect();
    assert_eq!(configs, ["touch+audio->vision"; 3], "one query per tap, from touch and sound: {offline:?}");
    let truth = ["steel_pan", "glass_bottle", "wood_bowl"];
    assert_eq!(offline.iter().map(|a| a.2.as_str()).collect::<Vec<_>>(), truth, "the paper models know each object from touch and sound");

    let _node = start_node(&["--params-file", params.to_str().unwrap(), "--ros-args", "-p", &gallery_arg(&g)]);
    let live = played_into_node(&bag, offline.len());
    // the same events (stamped with their contact frames), the same senses, the same answers
    assert_eq!(live, offline);
}

/// Simulated time (issue 31): a node started with a params file whose `/**`
/// block sets `use_sim_time: true` (and a key meant for other nodes) stamps a
/// /retrieve result with the time of `/clock` (1000 s here), and a latched
/// /audio_info sent before the node started still reaches it.
fn sim_time_stamps_results_from_clock() {
    let dir = tempfile::tempdir().unwrap();
    let params = dir.path().join("params.yaml");
    std::fs::write(&params, "/**:\n  ros__parameters:\n    use_sim_time: true\n    some_other_nodes_key: 3\n").unwrap();
    let mut p = Peer::new("clock_peer", RosArgs::default()).unwrap();
    // The microphone's format, latched before the node exists.
    let info: ros2_client::Publisher<vat_cmr::wire::AudioInfo> = p.publisher(topics::AUDIO_INFO, topics::audio_info_type(), vat_cmr::ros::qos::latched_qos()).unwrap();
    let format = vat_cmr::wire::AudioInfo { channels: 1, sample_rate: 16_000, sample_format: "S16LE".into(), bitrate: 0, coding_format: "wave".into() };
    info.publish(format).unwrap();
    let node = start_node(&["--params-file", params.to_str().unwrap(), "--ros-args", "-p", &gallery_arg(shared_gallery().to_str().unwrap())]);
    assert!(!node.logged("some_other_nodes_key").is_empty(), "the skipped key is named in a warning");
    let clock: ros2_client::Publisher<vat_cmr::wire::Clock> = p.publisher(topics::CLOCK, topics::clock_type(), vat_cmr::ros::qos::reliable_qos()).unwrap();
    assert!(p.wait_for_reader(&clock, Duration::from_secs(20)), "the node reads /clock");
    let tick = || clock.publish(vat_cmr::wire::Clock { clock: vat_cmr::wire::Time::from_nanos(1_000_000_000_000) }).unwrap();
    let s = generator_sample(&catalogue()[3], 9, Split::Test, 1, &RenderOptions::default());
    let r = resend_until(tick, || {
        std::thread::sleep(Duration::from_millis(200));
        Some(retrieve(&mut p, RetrieveRequest { audio: clip_of(&s), ..req("audio", "vision", 1) })).filter(|r| r.result.header.stamp.sec != 0)
    })
    .expect("a result stamped after /clock");
    assert!(r.success, "{}", r.message);
    assert_eq!((r.result.header.stamp.sec, r.result.header.stamp.nanosec), (1000, 0), "stamped in /clock time");
    let diag = p.subscription::<DiagnosticArray>("/diagnostics", topics::diagnostics_type(), vat_cmr::ros::qos::diagnostics_qos()).unwrap();
    let (ok, a) = diagnostics_until(&diag, |a| count(status(a, "sensors"), "received audio_info") > 0);
    assert!(ok, "the latched /audio_info did not arrive: {:?}", status(&a, "sensors").values);
    // Every participant here declares /clock as rosgraph_msgs/Clock, ros2-client's spinners
    // too (the vendored patch; 0.12.1's said builtin_interfaces/Time): no type conflict, which
    // the node logged on stderr as an error.
    let conflicts = node.logged("Inconsistent topic");
    assert!(conflicts.is_empty(), "{conflicts:?}");
}

/// `bag play --clock` into a node with `use_sim_time`: every result is stamped
/// in bag time (the recording's log times), the header-less /audio chunks' too.
fn bag_play_clock_gives_bag_time_stamps() {
    let dir = tempfile::tempdir().unwrap();
    let bag = dir.path().join("rec");
    drop(util::run_ok(util::vat_cmr().args(["bag", "record-sim"]).arg(&bag).args(["--objects", "steel_pan", "wood_bowl", "--duration-s", "6", "--camera-hz", "10", "--camera-size", "320x240"])));
    let b = vat_cmr::bag::Bag::open(&bag).unwrap();
    let times: Vec<i64> = b.messages().map(|m| m.unwrap().log_time_ns as i64).collect();
    let (first, last) = (*times.iter().min().unwrap(), *times.iter().max().unwrap());
    let g = gallery_arg(shared_gallery().to_str().unwrap());
    let _node = start_node(&["--ros-args", "-p", &g, "-p", "use_sim_time:=true", "-p", "vision_rate_hz:=0.0"]);
    let mut p = Peer::new("play_peer", RosArgs::default()).unwrap();
    let results = p.results("/vat_cmr").unwrap();
    let player = std::thread::spawn(move || {
        let mut pp = Peer::new("bag_player", RosArgs::default()).unwrap();
        let o = vat_cmr::ros::bag_play::PlayOptions { clock_hz: Some(40.0), ..Default::default() };
        vat_cmr::ros::bag_play::play(&mut pp, &b, &o, &AtomicBool::new(false)).unwrap()
    });
    let mut got = Vec::new();
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(20) && got.len() < 4 {
        if let Some(r) = peer::next(&results, Duration::from_millis(200)) {
            got.push((format!("{}->{}", r.query, r.retrieval), r.header.stamp.as_nanos()));
        }
    }
    player.join().unwrap();
    assert!(got.iter().any(|(c, _)| c.starts_with("audio->")) && got.iter().any(|(c, _)| c.starts_with("touch->")), "{got:?}");
    for (c, stamp) in &got {
        assert!((first..=last).contains(stamp), "{c} stamped {stamp}, outside the bag's {first}..{last}");
    }
}

/// /rosout (issue 31): the node's start-up line and its warnings arrive as
/// rcl_interfaces/msg/Log records named after the node, beside stderr; a late
/// subscriber still gets the start-up line (rcl's transient-local QoS).
fn logs_reach_rosout() {
    use ros2_client::qos::{Durability, History, WhenFull};
    let _node = start_node(&["--ros-args", "-p", &gallery_arg(shared_gallery().to_str().unwrap()), "-p", "vision_rate_hz:=0.0"]);
    let mut p = Peer::new("rosout_peer", RosArgs::default()).unwrap();
    let qos = ros2_client::QosProfile::subscription_default().reliability_reliable(WhenFull::DEFAULT).durability(Durability::TransientLocal).history(History::KeepLast { depth: 1000 });
    let logs = p.subscription::<ros2_client::log::Log>("/rosout", ros2_client::MessageTypeName::new("rcl_interfaces", "Log"), qos).unwrap();
    let tac: ros2_client::Publisher<Image> = p.publisher(topics::TACTILE, topics::image_type(), sensor_qos()).unwrap();
    let bad = Image { width: 4, height: 4, encoding: "rgb8".into(), step: 12, data: vec![0; 10], ..Default::default() };
    let mut got: Vec<ros2_client::log::Log> = Vec::new();
    let t0 = Instant::now();
    let seen = |got: &[ros2_client::log::Log], level: u8, needle: &str| got.iter().any(|l| l.level == level && l.name == "vat_cmr" && l.msg.contains(needle));
    while t0.elapsed() < Duration::from_secs(20) && !(seen(&got, 20, "up:") && seen(&got, 30, "tactile frame dropped")) {
        tac.publish(bad.clone()).unwrap();
        if let Some(l) = peer::next(&logs, Duration::from_millis(200)) {
            got.push(l);
        }
    }
    let summary: Vec<(u8, &str)> = got.iter().map(|l| (l.level, l.msg.as_str())).collect();
    assert!(seen(&got, 20, "up:"), "no start-up line (INFO) on /rosout: {summary:?}");
    assert!(seen(&got, 30, "tactile frame dropped"), "no warning (WARN) on /rosout: {summary:?}");
}

/// Resting gel and contact frames of one catalogue object's tactile sample.
fn gel_frames(object: usize) -> (Image, Image) {
    let contact = generator_sample(&catalogue()[object], 2026, Split::Test, 0, &RenderOptions::default()).touch.unwrap();
    let rest = image::RgbImage::from_pixel(contact.width(), contact.height(), *contact.get_pixel(0, 0));
    (image_to_msg(&rest, Default::default()), image_to_msg(&contact, Default::default()))
}

/// Two tactile topics (issue 31, a two-finger gripper): a contact on either
/// one answers and the result names that topic; a second finger closing while
/// the first is still in contact answers with both.
fn two_tactile_topics() {
    let g = shared_gallery().to_str().unwrap().to_string();
    let _node = start_node(&["--ros-args", "-p", &gallery_arg(&g), "-p", "vision_rate_hz:=0.0", "-p", "tactile_topics:=[finger/left/tactile, finger/right/tactile]"]);
    let mut p = Peer::new("fingers_peer", RosArgs::default()).unwrap();
    let results = p.results("/vat_cmr").unwrap();
    let left: ros2_client::Publisher<Image> = p.publisher("finger/left/tactile", topics::image_type(), sensor_qos()).unwrap();
    let right: ros2_client::Publisher<Image> = p.publisher("finger/right/tactile", topics::image_type(), sensor_qos()).unwrap();
    assert!(p.wait_for_reader(&left, Duration::from_secs(20)) && p.wait_for_reader(&right, Duration::from_secs(20)), "node did not subscribe to both");
    assert!(p.wait_for_writer(&results, Duration::from_secs(20)), "no ~/retrieval");
    let (rest, contact) = gel_frames(3);
    // (from s, left in contact, right in contact): right alone, left alone, then right and, 0.4 s later, left too.
    let phases = [(0.0, false, false), (1.0, false, true), (2.0, false, false), (3.5, true, false), (4.5, false, false), (6.0, false, true), (6.4, true, true), (7.5, false, false)];
    let mut got: Vec<RetrievalResult> = Vec::new();
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs_f64(8.5) {
        let t = t0.elapsed().as_secs_f64();
        let &(_, l, r) = phases.iter().rev().find(|ph| ph.0 <= t).unwrap();
        left.publish(if l { contact.clone() } else { rest.clone() }).unwrap();
        right.publish(if r { contact.clone() } else { rest.clone() }).unwrap();
        while let Some(res) = peer::next(&results, Duration::from_millis(33)) {
            got.push(res);
        }
    }
    let named: Vec<Vec<String>> = got.iter().filter(|r| r.query == "touch").map(|r| r.touch_topics.clone()).collect();
    eprintln!("    touch results name {named:?}");
    let want = |t: &[&str]| t.iter().map(|s| s.to_string()).collect::<Vec<String>>();
    let expected = [want(&["finger/right/tactile"]), want(&["finger/left/tactile"]), want(&["finger/right/tactile"]), want(&["finger/left/tactile", "finger/right/tactile"])];
    assert_eq!(named, expected, "one result per contact onset, naming its finger (and the finger already in contact)");
    assert!(got.iter().all(|r| !r.matches.is_empty()), "every touch result has matches");
}

/// The node's parameters through the rcl_interfaces services `ros2 param
/// list/get/set` call: listed, read, set (taking effect on the next request)
/// and validated (a bad value is refused and changes nothing).
fn parameters_over_ros2_param_services() {
    use ros2_client::parameters::raw;
    use ros2_client::rcl_interfaces::{
        DescribeParametersRequest, DescribeParametersResponse, GetParametersRequest, GetParametersResponse, ListParametersRequest, ListParametersResponse, SetParametersRequest,
        SetParametersResponse,
    };
    use ros2_client::ServiceTypeName;
    // A params file as launch files write them: a `/**` block for every node, with
    // use_sim_time and a parameter this node does not declare (skipped, one warning).
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("all_nodes.yaml");
    std::fs::write(&file, "/**:\n  ros__parameters:\n    use_sim_time: true\n    other_nodes_rate: 5\n").unwrap();
    let node = start_node(&["--params-file", file.to_str().unwrap(), "--ros-args", "-p", &gallery_arg(shared_gallery().to_str().unwrap())]);
    assert_eq!(node.logged("other_nodes_rate").len(), 1, "one warning: {:?}", node.logged("WARN"));
    let mut p = Peer::new("param_peer", RosArgs::default()).unwrap();
    let m = peer::mapping(false);
    let list = p.client::<ListParametersRequest, ListParametersResponse>(m, "/vat_cmr/list_parameters", &ServiceTypeName::new("rcl_interfaces", "ListParameters")).unwrap();
    let get = p.client::<GetParametersRequest, GetParametersResponse>(m, "/vat_cmr/get_parameters", &ServiceTypeName::new("rcl_interfaces", "GetParameters")).unwrap();
    let set = p.client::<SetParametersRequest, SetParametersResponse>(m, "/vat_cmr/set_parameters", &ServiceTypeName::new("rcl_interfaces", "SetParameters")).unwrap();
    let t = Duration::from_secs(20);
    assert!(p.wait_for_service(&list, t) && p.wait_for_service(&get, t) && p.wait_for_service(&set, t));
    let names = peer::call(&list, ListParametersRequest { prefixes: vec![], depth: 0 }, t).unwrap().result.names;
    for n in ["top_k", "gallery", "rmw", "touch_onset_threshold", "vision_rate_hz"] {
        assert!(names.iter().any(|x| x == n), "{n} not in {names:?}");
    }
    let top_k = |get: &ros2_client::Client<GetParametersRequest, GetParametersResponse>| {
        let v = peer::call(get, GetParametersRequest { names: vec!["top_k".into()] }, t).unwrap().values;
        (v[0].ptype, v[0].int_value)
    };
    assert_eq!(top_k(&get), (raw::ParameterType::INTEGER, 5));
    let int = |name: &str, i: i64| raw::Parameter { name: name.into(), value: ros2_client::ParameterValue::Integer(i).into() };
    let r = peer::call(&set, SetParametersRequest { parameter: vec![int("top_k", 3)] }, t).unwrap();
    assert!(r.results[0].successful, "{:?}", r.results);
    assert_eq!(top_k(&get), (raw::ParameterType::INTEGER, 3));
    // k = 0 now means 3
    let cat = catalogue();
    let s = generator_sample(&cat[5], 9, Split::Test, 1, &RenderOptions::default());
    let r = retrieve(&mut p, RetrieveRequest { audio: clip_of(&s), ..req("audio", "vision", 0) });
    assert!(r.success && r.result.matches.len() == 3, "{}: {}", r.message, r.result.matches.len());
    // a bad value is refused with a reason and changes nothing
    let r = peer::call(&set, SetParametersRequest { parameter: vec![int("top_k", 0)] }, t).unwrap();
    assert!(!r.results[0].successful && r.results[0].reason.contains("top_k"), "{:?}", r.results);
    assert_eq!(top_k(&get), (raw::ParameterType::INTEGER, 3));
    // use_sim_time came from the `/**` block
    let v = peer::call(&get, GetParametersRequest { names: vec!["use_sim_time".into()] }, t).unwrap().values;
    assert_eq!((v[0].ptype, v[0].boolean_value), (raw::ParameterType::BOOL, true));
    // start-up-only parameters are refused with the reason, and stay as they were
    let string = |name: &str, s: &str| raw::Parameter { name: name.into(), value: ros2_client::ParameterValue::String(s.into()).into() };
    let boolean = |name: &str, b: bool| raw::Parameter { name: name.into(), value: ros2_client::ParameterValue::Boolean(b).into() };
    for (param, name) in [(string("models", "/no/such/models"), "models"), (boolean("use_sim_time", false), "use_sim_time")] {
        let r = peer::call(&set, SetParametersRequest { parameter: vec![param] }, t).unwrap();
        let want = format!("{name} is read only at start-up; restart the node to change it");
        assert!(!r.results[0].successful && r.results[0].reason == want, "{name}: {:?}", r.results);
    }
    let v = peer::call(&get, GetParametersRequest { names: vec!["models".into(), "use_sim_time".into()] }, t).unwrap().values;
    assert_eq!((v[0].string_value.as_str(), v[1].boolean_value), (util::paper_models().to_str().unwrap(), true));
    // `ros2 param describe`: the table's descriptions and read-only flags
    let describe = p.client::<DescribeParametersRequest, DescribeParametersResponse>(m, "/vat_cmr/describe_parameters", &ServiceTypeName::new("rcl_interfaces", "DescribeParameters")).unwrap();
    assert!(p.wait_for_service(&describe, t));
    let names: Vec<String> = vat_cmr::live::params::PARAMS.iter().map(|d| d.name.to_string()).collect();
    let got = peer::call(&describe, DescribeParametersRequest { names: names.clone() }, t).unwrap().values;
    assert_eq!(got.len(), names.len());
    for (d, want) in got.iter().zip(vat_cmr::live::params::PARAMS) {
        assert_eq!((d.name.as_str(), d.description.as_str(), d.read_only), (want.name, want.description, want.startup_only));
    }
    assert!(got.iter().any(|d| d.name == "models" && d.read_only) && got.iter().any(|d| d.name == "top_k" && !d.read_only));
}

/// A wait for a service ends once the service is matched, even where the
/// waiter's spinner dropped the match's events: its status channel holds 8
/// events, and while the waiter is slow to run (a loaded CPU) the rest are
/// dropped. Before the vendored ros2-client patch the wait re-checked only on
/// an event of the endpoint kind it waits for, so with the channel full of
/// others it lasted until its timeout (`vat-cmr call` on a loaded machine:
/// "no /gallery/remove server within 60s"). Here the channel is filled on
/// purpose: the waiter is polled once, a third participant then makes 20
/// discovery announcements, and only after that does the server appear.
fn service_wait_survives_a_full_event_channel() {
    use ros2_client::{Context, Name, Node, NodeName, NodeOptions};
    let node = |ctx: &Context, name: &str| ctx.new_node(NodeName::new("/", name).unwrap(), NodeOptions::new().enable_rosout(false)).unwrap();
    let (ca, cb, cs) = (Context::new().unwrap(), Context::new().unwrap(), Context::new().unwrap());
    let (mut waiter, mut chatty, mut server): (Node, Node, Node) = (node(&ca, "waiter"), node(&cb, "chatty"), node(&cs, "server"));
    let spinner = waiter.spinner().unwrap();
    std::thread::spawn(move || smol::block_on(spinner.spin()));
    std::thread::sleep(Duration::from_secs(3)); // the three participants discover each other
    let (m, qos) = (peer::mapping(false), vat_cmr::ros::qos::reliable_qos());
    let name = Name::new("/chaos", "list").unwrap();
    let client = waiter
        .create_client::<GalleryListRequest, vat_cmr::wire::GalleryListResponse>(m, &name, &topics::gallery_list_type(), qos.clone(), qos.clone())
        .unwrap();
    let mut wait = Box::pin(client.wait_for_service(&waiter));
    assert!(smol::block_on(smol::future::poll_once(&mut wait)).is_none(), "no server yet");
    // 20 publishers on topics the waiter does not use: 20 announcements, 20 events for its channel of 8
    let mut publishers = Vec::new();
    for i in 0..20 {
        let t = chatty.create_topic(&Name::new("/chaos", &format!("chatter_{i}")).unwrap(), topics::result_type(), &qos).unwrap();
        publishers.push(chatty.create_publisher::<RetrievalResult>(&t, None).unwrap());
        std::thread::sleep(Duration::from_millis(50));
    }
    std::thread::sleep(Duration::from_secs(2));
    let _server = server
        .create_server::<GalleryListRequest, vat_cmr::wire::GalleryListResponse>(m, &name, &topics::gallery_list_type(), qos.clone(), qos)
        .unwrap();
    std::thread::sleep(Duration::from_secs(3)); // matched while nobody polls the wait
    // no further graph event comes now: only the events still queued can end the wait
    assert!(peer::with_timeout(wait, Duration::from_secs(10)).is_some(), "the wait missed a matched server");
}

/// Namespace and remaps: the node under /robot with its camera remapped.
fn namespace_and_remap() {
    let g = gallery_arg(shared_gallery().to_str().unwrap());
    let _node = start_node(&["--ros-args", "-p", &g, "-r", "__ns:=/robot", "-r", "/robot/camera/image_raw:=/my/cam"]);
    let mut p = Peer::new("ns_peer", RosArgs::parse(&["--ros-args", "-r", "__ns:=/robot"]).unwrap()).unwrap();
    let cam = p.publisher::<Image>("/my/cam", topics::image_type(), sensor_qos()).unwrap();
    assert!(p.wait_for_reader(&cam, Duration::from_secs(20)), "node does not read the remapped camera");
    let frame = Image { width: 8, height: 8, encoding: "rgb8".into(), step: 24, data: vec![128; 192], ..Default::default() };
    for _ in 0..5 {
        cam.publish(frame.clone()).unwrap();
        std::thread::sleep(Duration::from_millis(50));
    }
    let r = retrieve(&mut p, req("vision", "touch", 1)); // resolves to /robot/retrieve
    assert!(r.success, "{}", r.message);
}

/// Interoperability with Eclipse Cyclone DDS (Python binding): its peer
/// publishes sensor topics with the ROS 2 DDS type names and calls /retrieve
/// with the Cyclone request header; the node runs with `rmw:=cyclonedds`.
fn cyclone_dds_peer() {
    let Some(python) = util::venv_python() else {
        eprintln!("    SKIP: no Python venv (scripts/setup.sh makes it)");
        return;
    };
    let has_cyclone = Command::new(&python).args(["-c", "import cyclonedds"]).status().is_ok_and(|s| s.success());
    assert!(has_cyclone || std::env::var_os("VAT_CMR_REQUIRE_PYTHON").is_none(), "cyclonedds is missing from the venv (scripts/setup.sh installs it)");
    if !has_cyclone {
        eprintln!("    SKIP: no cyclonedds in the venv (scripts/setup.sh installs it)");
        return;
    }
    let g = gallery_arg(shared_gallery().to_str().unwrap());
    let _node = start_node(&["--ros-args", "-p", &g, "-p", "rmw:=cyclonedds"]);
    let dir = tempfile::tempdir().unwrap();
    let cat = catalogue();
    let obj = cat.iter().find(|o| o.id == "glass_bottle").unwrap();
    let s = generator_sample(obj, 2026, Split::Test, 0, &RenderOptions::default());
    let v = vat_cmr::live::sample::resize(s.vision.as_ref().unwrap(), 320, 240);
    std::fs::write(dir.path().join("img.rgb"), v.as_raw()).unwrap();
    std::fs::write(dir.path().join("audio.s16"), pcm_s16le(&s.audio.as_ref().unwrap().samples)).unwrap();
    let uri = r#"<CycloneDDS><Domain id="any"><General><Interfaces><NetworkInterface name="lo" multicast="true"/></Interfaces><AllowMulticast>true</AllowMulticast></General></Domain></CycloneDDS>"#;
    let out = Command::new(&python)
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/cyclone_peer.py"))
        .arg(dir.path().join("img.rgb"))
        .args(["320", "240"])
        .arg(dir.path().join("audio.s16"))
        .arg("44100")
        .env("CYCLONEDDS_URI", uri)
        .output()
        .expect("run the Cyclone peer");
    let stdout = String::from_utf8_lossy(&out.stdout);
    eprintln!("    cyclone| {}", stdout.trim().replace('\n', "\n    cyclone| "));
    assert!(out.status.success(), "peer failed: {}", String::from_utf8_lossy(&out.stderr));
    let lines: Vec<serde_json::Value> = stdout.lines().filter_map(|l| serde_json::from_str(l).ok()).collect();
    let resp = |seq: i64| lines.iter().find(|l| l["event"] == "response" && l["seq"] == seq).unwrap_or_else(|| panic!("no response {seq}: {stdout}"));
    let r1 = resp(1);
    assert_eq!(r1["success"], true, "{r1}");
    assert_eq!(r1["matches"][0], "glass_bottle", "{r1}");
    let r2 = resp(2);
    assert_eq!(r2["success"], true, "{r2}");
    assert_eq!((r2["query"].as_str(), r2["retrieval"].as_str()), (Some("audio"), Some("vision+touch")));
    assert_eq!(r2["matches"][0], "glass_bottle", "{r2}");
    let r3 = resp(3);
    assert_eq!(r3["success"], false);
    assert!(r3["message"].as_str().unwrap().contains("unknown modality"), "{r3}");
    // The matches' stored samples: a fragmented reliable reply (5 x (128x128 rgb8
    // vision + 1 s of 44.1 kHz S16LE audio), about 0.7 MB), and replies after it.
    let r4 = resp(4);
    assert_eq!(r4["success"], true, "{r4}");
    let sizes = r4["sample_bytes"].as_array().unwrap();
    assert_eq!(sizes.len(), 5, "{r4}");
    for s in sizes {
        assert_eq!(s, &serde_json::json!([128 * 128 * 3, 0, 88_200]), "{r4}");
    }
    let r6 = resp(6);
    assert_eq!((r6["matches"][0].as_str(), &r6["sample_bytes"][0]), (Some("glass_bottle"), &serde_json::json!([0, 128 * 128 * 3, 0])), "{r6}");
}

/// Writes `img` as raw rgb8 into `dir/name` and returns its spec.json entry.
fn raw_image(dir: &Path, name: &str, img: &Image) -> serde_json::Value {
    assert_eq!((img.encoding.as_str(), img.step), ("rgb8", img.width * 3));
    std::fs::write(dir.join(name), &img.data).unwrap();
    serde_json::json!({ "file": name, "width": img.width, "height": img.height })
}

/// rclpy on Fast DDS from the ROS 2 Jazzy wheels (see [`rclpy_peer`]).
fn rclpy_fast_dds_peer() {
    rclpy_peer("jazzy");
}

/// The same user on ROS 2 Kilted's wheels.
fn rclpy_kilted_fast_dds_peer() {
    rclpy_peer("kilted");
}

/// The inputs of tests/fixtures/rclpy_peer.py in `d` (spec.json and the raw samples it names).
fn write_rclpy_spec(d: &Path) {
    // The sim's first cycle of steel_pan (test split): camera, resting and touching gel.
    let o = vat_cmr::sim::SimOptions { objects: vec!["steel_pan".into()], period_s: 4.0, duration_s: Some(1.5), ..Default::default() };
    let (mut camera, mut rest, mut contact) = (None, None, None);
    for (t, m) in vat_cmr::sim::SimStream::new(&o, 0).unwrap() {
        match m {
            vat_cmr::sim::SimMessage::Camera(i) if camera.is_none() => camera = Some(i),
            vat_cmr::sim::SimMessage::Tactile(i) if rest.is_none() => rest = Some(i),
            vat_cmr::sim::SimMessage::Tactile(i) if t >= 1.2 && contact.is_none() => contact = Some(i),
            _ => {}
        }
    }
    let cat = catalogue();
    let opts = RenderOptions::default();
    let sample = |id: &str, i: u64| generator_sample(cat.iter().find(|o| o.id == id).unwrap(), 2026, Split::Test, i, &opts);
    let pan = sample("steel_pan", 0);
    let bottle = sample("glass_bottle", 3);
    std::fs::write(d.join("audio.s16"), pcm_s16le(&pan.audio.as_ref().unwrap().samples)).unwrap();
    std::fs::write(d.join("enroll_audio.s16"), pcm_s16le(&bottle.audio.as_ref().unwrap().samples)).unwrap();
    let full_hd = image_to_msg(&vat_cmr::live::sample::resize(pan.vision.as_ref().unwrap(), 1920, 1080), Default::default());
    let spec = serde_json::json!({
        "camera": raw_image(d, "camera.rgb", &camera.unwrap()),
        "tactile_rest": raw_image(d, "rest.rgb", &rest.unwrap()),
        "tactile_contact": raw_image(d, "contact.rgb", &contact.unwrap()),
        "audio": { "file": "audio.s16", "rate": opts.sample_rate_hz },
        "camera_1080p": raw_image(d, "full_hd.rgb", &full_hd),
        "enroll_vision": raw_image(d, "enroll_vision.rgb", &image_to_msg(bottle.vision.as_ref().unwrap(), Default::default())),
        "enroll_touch": raw_image(d, "enroll_touch.rgb", &image_to_msg(bottle.touch.as_ref().unwrap(), Default::default())),
        "enroll_audio": { "file": "enroll_audio.s16", "rate": opts.sample_rate_hz },
        "gallery_entries": catalogue().len() as u32 * PER_OBJECT,
    });
    std::fs::write(d.join("spec.json"), spec.to_string()).unwrap();
}

/// The rclpy peer's /gallery/list and /gallery/remove calls (`gallery_id`: its enrolled entry, `n`: the entries then).
fn assert_rclpy_gallery<'a>(tagged: &dyn Fn(&str, &str) -> &'a serde_json::Value, gallery_id: &serde_json::Value, n: u32) {
    let s = |v: &serde_json::Value| v.as_str().unwrap_or_default().to_string();
    // /gallery/list and /gallery/remove from rclpy.
    let all = tagged("gallery_list", "all");
    assert_eq!(all["success"], true, "{all}");
    let ids = all["object_ids"].as_array().unwrap();
    assert_eq!(ids.len(), catalogue().len() + 1, "{all}");
    let counts: Vec<u64> = all["entry_counts"].as_array().unwrap().iter().map(|c| c.as_u64().unwrap()).collect();
    assert_eq!(counts.iter().sum::<u64>(), n as u64);
    assert_eq!(all["gallery_ids"].as_array().unwrap().len(), n as usize);
    let mine = tagged("gallery_list", "rclpy_bottle");
    assert_eq!((mine["object_ids"].clone(), mine["gallery_ids"].clone()), (serde_json::json!(["rclpy_bottle"]), serde_json::json!([gallery_id])), "{mine}");
    let r = tagged("gallery_remove", "rclpy_bottle");
    assert!(r["success"] == true && r["removed"] == 1, "{r}");
    let r = tagged("gallery_remove", "again");
    assert!(r["success"] == false && r["removed"] == 0 && !s(&r["message"]).is_empty(), "removing it twice: {r}");
    let gone = tagged("gallery_list", "after_remove");
    assert!(gone["success"] == false || gone["object_ids"].as_array().unwrap().is_empty(), "{gone}");
}

/// /diagnostics as a ROS 2 tool sees it (the rclpy peer's `diagnostics` event).
fn assert_rclpy_diagnostics(d: &serde_json::Value) {
    let s = |v: &serde_json::Value| v.as_str().unwrap_or_default().to_string();
    // /diagnostics as a ROS 2 tool sees it: the node's statuses with the latency keys.
    let names: Vec<String> = d["names"].as_array().unwrap().iter().map(s).collect();
    assert_eq!(names, ["vat_cmr: retrieval", "vat_cmr: sensors", "vat_cmr: gallery"], "{d}");
    assert!(d["levels"].as_array().unwrap().iter().all(|l| l.as_u64().is_some_and(|l| l <= 2)), "{d}");
    for key in ["decode_ms_p50", "preprocess_ms_p90", "encode_ms_p99", "fuse_ms_max", "search_ms_p99"] {
        assert!(d["retrieval"][key].as_str().is_some_and(|v| v.parse::<f64>().is_ok()), "{key}: {d}");
    }
    assert!(s(&d["retrieval"]["retrievals"]).parse::<u64>().is_ok_and(|n| n > 0), "{d}");
    assert_eq!((s(&d["retrieval"]["evidence"]), s(&d["retrieval"]["sensing_profile"])), ("all".into(), "nominal".into()), "{d}");

}

/// A real ROS 2 user: rclpy on Fast DDS (`tests/fixtures/rclpy_peer.py`,
/// in this namespace) sees the node in the graph, lists/gets/sets its
/// parameters (and is refused a bad value), publishes the simulated camera,
/// tactile sensor and an audio clip of steel_pan and gets `~/retrieval`
/// results and `/retrieve` answers naming it, sends 1920x1080 frames, and
/// enrols a new object through `/enroll` that `/retrieve` then finds.
fn rclpy_peer(distro: &str) {
    let Some(env) = util::ros2_env(distro) else {
        eprintln!("    SKIP: no ROS 2 {distro} environment (VAT_CMR_ROS2_DISTRO={distro} scripts/setup_ros2.sh makes it)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let g = gallery_copy(dir.path());
    let _node = start_node(&["--ros-args", "-p", &gallery_arg(&g), "-p", "vision_rate_hz:=2.0", "-p", "rmw:=fastrtps"]);
    let d = dir.path();
    write_rclpy_spec(d);
    let (stdout, lines) = run_rclpy_peer(&env, &[d.as_os_str()], "0");
    let event = |e: &str| lines.iter().find(|l| l["event"] == e).unwrap_or_else(|| panic!("no {e} event: {stdout}"));
    let tagged = |e: &str, tag: &str| lines.iter().find(|l| l["event"] == e && l["tag"] == tag).unwrap_or_else(|| panic!("no {e} {tag}: {stdout}"));
    let s = |v: &serde_json::Value| v.as_str().unwrap_or_default().to_string();
    assert!(lines.iter().any(|l| l["event"] == "done"), "the peer did not finish: {stdout}");

    let nodes = &event("graph")["nodes"];
    assert!(nodes.as_array().unwrap().contains(&serde_json::json!(["vat_cmr", "/"])), "get_node_names_and_namespaces: {nodes}");
    assert_eq!(event("services")["ready"], true);

    let p = event("parameters");
    for n in ["top_k", "gallery", "rmw", "vision_rate_hz", "touch_onset_threshold"] {
        assert!(p["names"].as_array().unwrap().iter().any(|x| x == n), "{n} not listed: {p}");
    }
    assert_eq!((p["top_k_before"].as_i64(), &p["set_3"][0], p["top_k_after"].as_i64()), (Some(5), &serde_json::json!(true), Some(3)), "{p}");
    assert!(p["set_0"][0] == false && s(&p["set_0"][1]).contains("top_k") && p["top_k_after_refused"] == 3, "refused value: {p}");
    let st = event("startup_only");
    assert_eq!(st["set_models"], serde_json::json!([false, "models is read only at start-up; restart the node to change it"]), "{st}");
    assert_eq!(st["models_after"], util::paper_models().to_str().unwrap(), "{st}");
    let desc = |n: &str| vat_cmr::live::params::PARAMS.iter().find(|d| d.name == n).unwrap().description;
    for (n, ro) in [("models", true), ("top_k", false), ("use_sim_time", true)] {
        assert_eq!(st["describe"][n], serde_json::json!([desc(n), ro]), "ros2 param describe {n}: {st}");
    }
    let sp = event("sensing_profile");
    assert!(sp["set"][0] == false && s(&sp["set"][1]).contains("no bundle calibrates sensing profile \"no_such_profile\"") && sp["after"] == "nominal", "{sp}");
    let r = tagged("retrieve", "k0_after_set");
    assert!(r["success"] == true && r["matches"].as_array().unwrap().len() == 3, "k = 0 after top_k := 3: {r}");

    let m = event("matched");
    assert!(m["camera"].as_i64() > Some(0) && m["tactile"].as_i64() > Some(0) && m["audio_clip"].as_i64() > Some(0), "the node did not subscribe: {m}");
    let r = tagged("retrieve", "from_topics");
    assert!(r["success"] == true && r["matches"].as_array().unwrap().len() == 3, "{r}");
    assert_eq!(r["matches"][0][0], "steel_pan", "{r}");
    // The verdict reaches rclpy: the calibrated threshold, and known = best distance <= it.
    let (t, d) = (r["unknown_threshold"].as_f64().unwrap(), r["best_distance"].as_f64().unwrap());
    assert!(t > 0.0 && r["known"] == (d <= t), "{r}");
    let r = tagged("retrieve", "with_samples");
    assert_eq!((r["success"].as_bool(), s(&r["query"]), s(&r["retrieval"])), (Some(true), "touch".into(), "vision+audio".into()), "{r}");
    assert_eq!(r["matches"][0][0], "steel_pan", "{r}");
    assert_eq!(r["sample_bytes"].as_array().unwrap().len(), 5, "k = 0 uses top_k = 5: {r}");
    assert_eq!(r["sample_bytes"][0], serde_json::json!([128 * 128 * 3, 0, 88_200]), "{r}");
    let r = tagged("retrieve", "bad_modality");
    assert!(r["success"] == false && s(&r["message"]).contains("unknown modality"), "{r}");
    let results = event("results")["results"].as_array().unwrap().clone();
    assert!(results.iter().all(|r| r["known"].is_boolean() && r["unknown_threshold"].as_f64() > Some(0.0)), "~/retrieval verdicts: {results:?}");
    let kinds: Vec<String> = results.iter().map(|r| format!("{}->{}", s(&r["query"]), s(&r["retrieval"]))).collect();
    for want in ["touch->vision+audio", "audio->vision+touch", "vision->touch+audio"] {
        assert!(kinds.iter().any(|k| k == want), "no {want} result on ~/retrieval: {kinds:?}");
    }
    let right = results.iter().filter(|r| r["top"] == "steel_pan").count();
    assert!(right * 4 >= results.len() * 3, "{right}/{} ~/retrieval results name steel_pan", results.len());

    assert_rclpy_diagnostics(event("diagnostics"));

    let f = event("full_hd");
    assert!(f["answered"].as_i64() > Some(0), "no result for a 1920x1080 frame: {f}");
    assert_eq!(f["tops"][0], "steel_pan", "{f}");

    let e = tagged("enroll", "bad_id");
    assert!(e["success"] == false && s(&e["message"]).contains("bad object id"), "{e}");
    let e = tagged("enroll", "rclpy_bottle");
    assert_eq!(e["success"], true, "{e}");
    let r = tagged("retrieve", "after_enroll_all");
    assert!(r["success"] == true && r["matches"].as_array().unwrap().contains(&serde_json::json!(["rclpy_bottle", e["gallery_id"]])), "the enrolled entry is not searched: {r}");
    let r = tagged("retrieve", "after_enroll_too_many");
    let n = catalogue().len() as u32 * PER_OBJECT + 1;
    assert!(r["success"] == false && s(&r["message"]).contains(&format!("({n} entries)")), "{r}");

    assert_rclpy_gallery(&tagged, &e["gallery_id"], n);
}

/// Runs tests/fixtures/rclpy_peer.py with `args` in the ROS 2 environment
/// `env` and ROS_DOMAIN_ID `domain`: its stdout and the JSON lines in it.
fn run_rclpy_peer(env: &Path, args: &[&std::ffi::OsStr], domain: &str) -> (String, Vec<serde_json::Value>) {
    // Fast DDS on UDPv4 only: shared memory is not confined by the network namespace.
    let out = Command::new("timeout")
        .args(["300", "sh", "-c", ". \"$0\" && exec python3 \"$@\""])
        .arg(env)
        .arg(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/fixtures/rclpy_peer.py"))
        .args(args)
        .env_remove("PYTHONPATH")
        .env_remove("PYTHONHOME")
        .env("FASTDDS_BUILTIN_TRANSPORTS", "UDPv4")
        .env("ROS_DOMAIN_ID", domain)
        .output()
        .expect("run the rclpy peer");
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    eprintln!("    rclpy| {}", stdout.trim().replace('\n', "\n    rclpy| "));
    assert!(out.status.success(), "rclpy peer failed ({}): {}", out.status, String::from_utf8_lossy(&out.stderr));
    let lines = stdout.lines().filter_map(|l| serde_json::from_str(l).ok()).collect();
    (stdout, lines)
}

/// ROS_DOMAIN_ID: a node in domain 7 is seen and answers /retrieve for an
/// rclpy (Fast DDS) peer in domain 7, and is not seen by one in domain 0.
fn ros_domain_id_separates_nodes() {
    let Some(env) = util::ros2_env("jazzy") else {
        eprintln!("    SKIP: no ROS 2 jazzy environment (scripts/setup_ros2.sh makes it)");
        return;
    };
    let node = start_node_env(&["--ros-args", "-p", &gallery_arg(shared_gallery().to_str().unwrap()), "-p", "rmw:=fastrtps"], &[("ROS_DOMAIN_ID", "7")]);
    assert_eq!(node.logged(", domain 7").len(), 1, "the start-up line names the domain: {:?}", node.logged(" up: "));
    let probe = |domain: &str, secs: &str| {
        let (stdout, lines) = run_rclpy_peer(&env, &["--probe".as_ref(), secs.as_ref()], domain);
        lines.into_iter().find(|l| l["event"] == "probe").unwrap_or_else(|| panic!("no probe event: {stdout}"))
    };
    let me = serde_json::json!(["vat_cmr", "/"]);
    let same = probe("7", "30");
    assert!(same["nodes"].as_array().unwrap().contains(&me), "domain 7 does not see the node: {same}");
    assert!(same["answer"].as_str().is_some_and(|m| m.contains("unknown modality")), "/retrieve in domain 7: {same}");
    // The same wait as the peer above needed, and more: the other domain sees nothing.
    let other = probe("0", "10");
    assert!(!other["nodes"].as_array().unwrap().contains(&me) && other["answer"].is_null(), "domain 0 sees the node: {other}");
    assert_eq!(other["service_ready"], false, "{other}");
}

/// ROS_DOMAIN_ID outside 0..=232 stops the node at start with a clear error.
fn bad_ros_domain_id_is_refused() {
    for bad in ["500", "seven"] {
        let mut c = util::vat_cmr();
        c.args(["node", "--ros-args", "-p", &format!("models:={}", util::paper_models().display())]);
        let mut child = c.env("ROS_DOMAIN_ID", bad).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
        let t0 = Instant::now();
        let status = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break s;
            }
            if t0.elapsed() > Duration::from_secs(60) {
                let _ = child.kill();
                panic!("ROS_DOMAIN_ID={bad}: the node still runs after 60 s");
            }
            std::thread::sleep(Duration::from_millis(100));
        };
        let mut stderr = String::new();
        std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut stderr).unwrap();
        assert!(!status.success(), "ROS_DOMAIN_ID={bad}: {status} {stderr}");
        assert!(stderr.contains(&format!("ROS_DOMAIN_ID=`{bad}`")) && stderr.contains("0..=232"), "{stderr}");
        assert!(!stderr.contains("models "), "fails before loading the models: {stderr}");
    }
}

/// Writes sample `s` into `dir` as `name.*` (raw rgb8 images, S16LE audio)
/// and returns its entry in the rclpy peer's spec.json.
fn sample_files(dir: &Path, name: &str, s: &vat_cmr::live::SensorData) -> serde_json::Value {
    let audio = s.audio.as_ref().unwrap();
    std::fs::write(dir.join(format!("{name}.s16")), pcm_s16le(&audio.samples)).unwrap();
    let img = |sense: &str, f: &Option<image::RgbImage>| raw_image(dir, &format!("{name}.{sense}.rgb"), &image_to_msg(f.as_ref().unwrap(), Default::default()));
    serde_json::json!({
        "vision": img("vision", &s.vision),
        "touch": img("touch", &s.touch),
        "audio": { "file": format!("{name}.s16"), "rate": audio.sample_rate_hz },
    })
}

/// The novel objects of [`unknown_rejection_through_the_node`]: `n` objects
/// of procedural object seed 3 by the rules of the default models' world
/// (`graded`), and the sensing they were trained on.
fn novel_objects(n: usize) -> (Vec<vat_cmr::dataset::Object>, RenderOptions) {
    let rules = vat_cmr::dataset::procedural::Rules { coupling_pct: 100, sibling_pct: 0, graded: true, graded_size: true };
    let objects = vat_cmr::dataset::Catalogue::Procedural { object_seed: 3, rules }.objects(n).unwrap();
    let mut opts = RenderOptions::default();
    for knob in ["touch.contact_elevation_deg=20", "camera.elevation_deg=20:40"] {
        opts.conditions.set(knob).unwrap();
    }
    (objects, opts)
}

/// The rclpy peer's `--novel` inputs in `dir`: the first `enrolled` objects
/// with 5 train samples each, `queries` test samples of every object, and
/// `configs`. Returns each query's (enrolled, object id), in spec order.
fn write_novel_spec(dir: &Path, objects: &[vat_cmr::dataset::Object], enrolled: usize, queries: u64, opts: &RenderOptions, configs: &[vat_cmr::modality::Configuration]) -> Vec<(bool, String)> {
    let enroll: Vec<_> = objects[..enrolled]
        .iter()
        .map(|o| {
            let samples: Vec<_> = (0..5).map(|i| sample_files(dir, &format!("{}.train{i}", o.id), &generator_sample(o, 0, Split::Train, i, opts))).collect();
            serde_json::json!({ "object_id": o.id, "samples": samples })
        })
        .collect();
    let (mut truth, mut spec_queries) = (Vec::new(), Vec::new());
    for (i, o) in objects.iter().enumerate() {
        for q in 0..queries {
            spec_queries.push(sample_files(dir, &format!("{}.test{q}", o.id), &generator_sample(o, 0, Split::Test, q, opts)));
            truth.push((i < enrolled, o.id.clone()));
        }
    }
    let configurations: Vec<_> = configs.iter().map(|c| [c.query.to_string(), c.retrieval.to_string()]).collect();
    let spec = serde_json::json!({ "enroll": enroll, "queries": spec_queries, "configurations": configurations, "k": 5 });
    std::fs::write(dir.join("spec.json"), spec.to_string()).unwrap();
    truth
}

/// One configuration's answers to the rclpy peer (`answers`, in query
/// order, `truth` their objects), at calibrated threshold `t`: checks each
/// verdict is the rule (best distance <= t) and returns the shares of
/// enrolled objects' queries called known, of the others' called unknown,
/// and Recall@1 of the enrolled objects.
fn judge_configuration(c: &vat_cmr::modality::Configuration, t: f32, answers: &[&serde_json::Value], truth: &[(bool, String)]) -> (f64, f64, f64) {
    assert_eq!(answers.len(), truth.len(), "{}: answers", c.name());
    let (mut kk, mut uu, mut found) = (0usize, 0usize, 0usize);
    for (j, (a, (enrolled, id))) in answers.iter().zip(truth).enumerate() {
        assert_eq!(a["query_index"], j, "{a}");
        assert_eq!((a["success"].as_bool(), a["query"].as_str()), (Some(true), Some(c.query.to_string().as_str())), "{a}");
        // a float32 field: compared as one (serde_json's default float parsing can be 1 ulp off in f64)
        assert_eq!((a["unknown_threshold"].as_f64().map(|x| x as f32), a["evidence"].as_str()), (Some(t), Some("all")), "{}: {a}", c.name());
        let (best, known) = (a["best_distance"].as_f64().unwrap(), a["known"].as_bool().unwrap());
        assert_eq!(known, best <= t as f64, "{}: distance {best}, threshold {t}", c.name());
        match (enrolled, known) {
            (true, true) => kk += 1,
            (false, false) => uu += 1,
            _ => {}
        }
        found += usize::from(*enrolled && a["top"] == id.as_str());
    }
    let n_known = truth.iter().filter(|(e, _)| *e).count() as f64;
    (kk as f64 / n_known, uu as f64 / (truth.len() as f64 - n_known), found as f64 / n_known)
}

/// The open-world default models (`onnx/models`) on novel objects, as a ROS 2
/// user sees them: rclpy on Fast DDS (`tests/fixtures/rclpy_peer.py --novel`)
/// enrols 20 of them through /enroll, 5 samples each, then sends 4 queries of
/// each of them and of 10 objects never enrolled to /retrieve on every
/// served configuration, at the default (calibrated) threshold. Objects:
/// procedural object seed 3, in no training, validation or test catalogue,
/// drawn by the rules of the models' training world (`graded`: looks, feel and
/// sound follow the material and one grade) and sensed as the models were
/// trained (a grasp on the side, the camera in a height band). Checks the
/// verdict is the rule (best distance <= the configuration's calibrated
/// threshold), that enrolled objects are found far above chance, issue 30's
/// targets for single-sense queries, and prints the shares: the node-level
/// report of docs/ros2.md.
fn unknown_rejection_through_the_node() {
    const ENROLLED: usize = 20;
    const UNKNOWN: usize = 10;
    const QUERIES: u64 = 4;
    let Some(env) = util::ros2_env("jazzy") else {
        eprintln!("    SKIP: no ROS 2 jazzy environment (scripts/setup_ros2.sh makes it)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let (objects, opts) = novel_objects(ENROLLED + UNKNOWN);
    let default_models = Path::new(env!("CARGO_MANIFEST_DIR")).join("onnx/models");
    let bundles = vat_cmr::bundle::BundleSet::load(&default_models).unwrap();
    let configs = bundles.configurations();
    let truth = write_novel_spec(d, &objects, ENROLLED, QUERIES, &opts, &configs);
    let g = gallery_arg(d.join("novel.db").to_str().unwrap());
    let models_arg = format!("models:={}", default_models.display());
    let _node = start_node(&["--ros-args", "-p", &g, "-p", &models_arg, "-p", "rmw:=fastrtps"]);
    let (stdout, lines) = run_rclpy_peer(&env, &["--novel".as_ref(), d.as_os_str()], "0");
    assert!(lines.iter().any(|l| l["event"] == "done"), "the peer did not finish: {stdout}");
    let enrolments: Vec<_> = lines.iter().filter(|l| l["event"] == "novel_enroll").collect();
    assert_eq!(enrolments.len(), ENROLLED);
    for e in enrolments {
        assert!(e["success"] == true && e["gallery_ids"].as_array().map(Vec::len) == Some(5), "{e}");
    }
    let answers: Vec<serde_json::Value> = std::fs::read_to_string(d.join("answers.jsonl")).unwrap().lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(answers.len(), configs.len() * truth.len(), "answers.jsonl");
    let (mut tpr_sum, mut tnr_sum, mut found_sum) = (0.0, 0.0, 0.0);
    let mut single = Vec::new();
    println!("unknown rejection through the node, from rclpy (Fast DDS): {ENROLLED} novel objects enrolled (5 samples each), {UNKNOWN} never enrolled, {QUERIES} queries per object");
    println!("{:<24} {:>9} {:>22} {:>24} {:>10}", "configuration", "threshold", "enrolled: known=true", "not enrolled: known=false", "Recall@1");
    for (i, c) in configs.iter().enumerate() {
        // the node's default evidence: all, ranked and judged on the fused score
        let t = bundles.fusion_rule(*c).and_then(|(_, t)| t).expect("calibrated (eval --calibrate --evidence all)");
        let mine: Vec<_> = answers.iter().filter(|a| a["configuration"] == i).collect();
        let (tpr, tnr, r1) = judge_configuration(c, t, &mine, &truth);
        println!("{:<24} {t:>9.4} {tpr:>22.3} {tnr:>24.3} {r1:>10.3}", c.name());
        if let vat_cmr::modality::Side::Single(_) = c.query {
            single.push((c.name(), r1, tpr, tnr));
        }
        tpr_sum += tpr;
        tnr_sum += tnr;
        found_sum += r1;
    }
    let n = configs.len() as f64;
    println!("{:<24} {:>9} {:>22.3} {:>24.3} {:>10.3}", "mean", "", tpr_sum / n, tnr_sum / n, found_sum / n);
    // chance is 1 / ENROLLED = 0.05: the default models find objects they never saw
    assert!(found_sum / n >= 0.25, "Recall@1 of enrolled novel objects {:.3}, chance {:.3}", found_sum / n, 1.0 / ENROLLED as f64);
    // Issue 30's targets for single-sense queries: found top-1 >= 0.85 and
    // called known >= 0.9 (both met, asserted); never-enrolled objects called
    // unknown >= 0.8 is missed (0.636 measured at the 95%-TPR threshold
    // calibrated on validation objects): guarded here only against falling
    // back to the cross-modal ranking's 0.233.
    let m = single.len() as f64;
    let mean = |f: fn(&(String, f64, f64, f64)) -> f64| single.iter().map(f).sum::<f64>() / m;
    println!("single-sense queries: Recall@1 {:.3}, enrolled known {:.3}, not enrolled unknown {:.3} (target 0.8)", mean(|x| x.1), mean(|x| x.2), mean(|x| x.3));
    assert!(mean(|x| x.1) >= 0.85 && mean(|x| x.2) >= 0.9, "single-sense queries: {single:?}");
    assert!(mean(|x| x.3) >= 0.5, "single-sense queries: {single:?}");
}

/// Outside the namespace, when a fleet test is asked for: starts the
/// PostgreSQL server (`util::pg`; `runuser` to the postgres user works only
/// out here), runs this binary in the namespace as a child, stops and
/// starts the server when a test asks, and exits with the child's status.
fn run_with_postgres(filter: &[String]) {
    if netns::inside() || !fleet::wanted(filter) {
        return;
    }
    let server = util::pg::PgServer::start();
    let exe = std::env::current_exe().expect("current executable");
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut child = netns::command(&exe, &args).env(util::pg::ENV, server.root()).spawn().expect("re-execute under unshare -rn");
    let mut status = None;
    server.serve_control(|| {
        status = child.try_wait().expect("wait for the namespaced tests");
        status.is_some()
    });
    drop(server);
    std::process::exit(status.and_then(|s| s.code()).unwrap_or(1));
}

fn main() {
    let filter: Vec<String> = std::env::args().skip(1).filter(|a| !a.starts_with('-')).collect();
    run_with_postgres(&filter);
    if let Err(e) = netns::enter_private_netns() {
        eprintln!("cannot enter a private network namespace: {e}");
        std::process::exit(1);
    }
    // Every participant here and in the node children joins ROS_DOMAIN_ID's
    // domain: the tests set it where they mean to, never from the caller's shell.
    std::env::remove_var("ROS_DOMAIN_ID");
    let tests: [(&str, fn()); 27] = [
        ("sensors_to_results_and_retrieve", sensors_to_results_and_retrieve),
        ("two_tactile_topics", two_tactile_topics),
        ("unknown_rejection_through_the_node", unknown_rejection_through_the_node),
        ("enroll_then_restart_keeps_objects", enroll_then_restart_keeps_objects),
        ("bag_play_gives_the_bag_eval_answers", bag_play_gives_the_bag_eval_answers),
        ("node_and_bag_eval_agree_on_every_configuration_parameter", node_and_bag_eval_agree_on_every_configuration_parameter),
        ("one_event_one_query_in_the_node_and_bag_eval", one_event_one_query_in_the_node_and_bag_eval),
        ("sim_time_stamps_results_from_clock", sim_time_stamps_results_from_clock),
        ("bag_play_clock_gives_bag_time_stamps", bag_play_clock_gives_bag_time_stamps),
        ("logs_reach_rosout", logs_reach_rosout),
        ("parameters_over_ros2_param_services", parameters_over_ros2_param_services),
        ("bad_input_keeps_serving", bad_input_keeps_serving),
        ("diagnostics_and_retrieval_image", diagnostics_and_retrieval_image),
        ("four_k_frame_is_answered_or_warned", four_k_frame_is_answered_or_warned),
        ("gallery_services_and_bad_input", gallery_services_and_bad_input),
        ("service_wait_survives_a_full_event_channel", service_wait_survives_a_full_event_channel),
        ("namespace_and_remap", namespace_and_remap),
        ("ros_domain_id_separates_nodes", ros_domain_id_separates_nodes),
        ("bad_ros_domain_id_is_refused", bad_ros_domain_id_is_refused),
        ("cyclone_dds_peer", cyclone_dds_peer),
        ("rclpy_fast_dds_peer", rclpy_fast_dds_peer),
        ("rclpy_kilted_fast_dds_peer", rclpy_kilted_fast_dds_peer),
        ("fleet_two_nodes_share_a_postgres_gallery", fleet::fleet_two_nodes_share_a_postgres_gallery),
        ("fleet_read_only_role_through_the_node", fleet::fleet_read_only_role_through_the_node),
        ("fleet_kill_node_mid_enrolment_stream", fleet::fleet_kill_node_mid_enrolment_stream),
        ("fleet_database_restart_while_nodes_run", fleet::fleet_database_restart_while_nodes_run),
        ("fleet_bad_gallery_urls_stop_the_node_with_one_clear_error", fleet::fleet_bad_gallery_urls_stop_the_node_with_one_clear_error),
    ];
    let mut failed = 0;
    for (name, f) in tests {
        if !filter.is_empty() && !filter.iter().any(|x| name.contains(x.as_str())) {
            continue;
        }
        eprintln!("test dds::{name} ...");
        reset_client();
        let t0 = Instant::now();
        match std::panic::catch_unwind(f) {
            Ok(()) => eprintln!("test dds::{name} ... ok ({:.1} s)", t0.elapsed().as_secs_f64()),
            Err(_) => {
                eprintln!("test dds::{name} ... FAILED");
                failed += 1;
            }
        }
    }
    if failed > 0 {
        std::process::exit(101);
    }
}

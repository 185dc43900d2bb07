//! Shared test harness: the Python reference fixtures (rosbags, mcap), the
//! sample messages both sides build, the committed tiny bundles, copies of
//! them to break, a small synthetic dataset in the generator's layout, and
//! the one builder of the `vat-cmr` command (`vat_cmr`).

pub mod certs;
#[allow(dead_code)] // from_env, serve_control and ENV serve tests/dds.rs
pub mod pg;
pub mod samples;

use std::path::{Path, PathBuf};
use std::process::Command;

/// The project's Python venv (`VAT_CMR_VENV`, default `$VAT_CMR_CACHE/venv`),
/// where the reference implementations live (rosbags, onnxruntime, faiss,
/// Cyclone DDS). `None` when it is missing, which the caller reports as a
/// skip; under `scripts/test.sh` (VAT_CMR_REQUIRE_PYTHON=1, as in CI) a
/// missing venv is a failure instead, so no reference check is silently lost.
pub fn venv_python() -> Option<PathBuf> {
    let venv = std::env::var_os("VAT_CMR_VENV").map(PathBuf::from).unwrap_or_else(|| vat_cmr::gallery::default::cache_dir().join("venv"));
    let python = venv.join("bin/python");
    if python.exists() {
        return Some(python);
    }
    assert!(
        std::env::var_os("VAT_CMR_REQUIRE_PYTHON").is_none(),
        "the Python venv {} is missing; create it with onnx/install.sh {}",
        venv.display(),
        venv.display()
    );
    None
}

/// The ROS 2 environment `scripts/setup_ros2.sh` writes for `distro` (rclpy
/// on Fast DDS from the ros-<distro>-* wheels, vat_cmr_msgs built from msg/):
/// `VAT_CMR_ROS2_<DISTRO>_ENV`, or `$VAT_CMR_CACHE/ros2-<distro>/env.sh`.
pub fn ros2_env(distro: &str) -> Option<PathBuf> {
    let var = format!("VAT_CMR_ROS2_{}_ENV", distro.to_uppercase());
    let env = std::env::var_os(&var).map(PathBuf::from).unwrap_or_else(|| vat_cmr::gallery::default::cache_dir().join(format!("ros2-{distro}/env.sh")));
    if env.is_file() {
        return Some(env);
    }
    assert!(
        std::env::var_os("VAT_CMR_REQUIRE_PYTHON").is_none(),
        "the ROS 2 {distro} environment {} is missing; create it with VAT_CMR_ROS2_DISTRO={distro} scripts/setup_ros2.sh (or set {var})",
        env.display()
    );
    None
}

/// The `vat-cmr` binary under test, with a cache directory of the tests'
/// own: a test never builds, reads or touches the user's default gallery.
pub fn vat_cmr() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_vat-cmr"));
    c.env("VAT_CMR_CACHE", std::env::temp_dir().join("vat-cmr-test-cache"));
    c
}

/// Runs `c` and fails the test, with its output, unless it exits 0; returns its stdout.
pub fn run_ok(c: &mut Command) -> String {
    let out = c.output().expect("spawn the command");
    assert!(
        out.status.success(),
        "{c:?} failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

pub fn fixture_script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/rosbags_fixtures.py")
}

/// Runs the fixture script; `None` (with a message) when the venv is missing,
/// a test failure when the script itself fails.
pub fn run_fixture(args: &[&str]) -> Option<()> {
    let Some(python) = venv_python() else {
        eprintln!("SKIP: Python venv with rosbags not found (set VAT_CMR_VENV)");
        return None;
    };
    let out = Command::new(python).arg(fixture_script()).args(args).output().expect("run python");
    assert!(
        out.status.success(),
        "fixture {args:?} failed:\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(())
}

/// One message of a fixture manifest.
#[derive(Debug, Clone, PartialEq, Eq, serde::Deserialize)]
pub struct ManifestRow {
    pub topic: String,
    #[serde(rename = "type")]
    pub type_name: String,
    pub log_time_ns: u64,
    pub sha256: String,
}

pub fn read_manifest(path: &Path) -> Vec<ManifestRow> {
    serde_json::from_slice(&std::fs::read(path).expect("manifest")).expect("manifest json")
}

pub fn sha256_hex(bytes: &[u8]) -> String {
    vat_cmr::hash::sha256_hex(bytes)
}

// ---- model bundles and synthetic datasets (retrieval core tests)



use image::RgbImage;
use vat_cmr::codec::encode_wav as encode_wav_s16;

pub fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures")
}

/// The paper-catalogue bundles (`onnx/models/paper`), trained on the 20
/// catalogue objects: the tests that retrieve those objects and check the
/// answer run them, so that a wrong answer is the code's fault and not the
/// models'. The open-world default is `onnx/models`.
pub fn paper_models() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("onnx/models/paper")
}

/// The committed bundles: tiny_ta, tiny_va, tiny_vt.
pub fn bundles_dir() -> PathBuf {
    fixtures().join("bundles")
}


pub fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        let p = e.path();
        if p.is_dir() {
            copy_dir(&p, &to.join(e.file_name()));
        } else {
            std::fs::copy(&p, to.join(e.file_name())).unwrap();
        }
    }
}

/// Rewrites one key of a bundle.json.
pub fn edit_manifest(dir: &Path, f: impl FnOnce(&mut serde_json::Value)) {
    let p = dir.join("bundle.json");
    let mut v: serde_json::Value = serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap();
    f(&mut v);
    std::fs::write(&p, serde_json::to_vec_pretty(&v).unwrap()).unwrap();
}

/// Sets a file's sha256 in its bundle.json to what it now is.
pub fn rehash(dir: &Path, file: &str) {
    let h = vat_cmr::hash::sha256_hex(&std::fs::read(dir.join(file)).unwrap());
    edit_manifest(dir, |v| v["files_sha256"][file] = serde_json::Value::String(h));
}

pub struct Rng(u64);
impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed.wrapping_mul(2862933555777941757).wrapping_add(3037000493))
    }
    pub fn next_f32(&mut self) -> f32 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 40) as f32 / (1u64 << 24) as f32
    }
}

/// An object-dependent image with per-sample noise (so retrieval has
/// something to find).
pub fn image(object: usize, seed: u64, size: u32) -> RgbImage {
    let mut r = Rng::new(seed);
    let base = [(object * 53 % 256) as f32, (object * 97 % 256) as f32, (object * 151 % 256) as f32];
    RgbImage::from_fn(size, size, |x, y| {
        let stripe = if ((x + y * object as u32) / 4) % 2 == 0 { 40.0 } else { -40.0 };
        let mut px = [0u8; 3];
        for c in 0..3 {
            px[c] = (base[c] + stripe + (r.next_f32() - 0.5) * 30.0).clamp(0.0, 255.0) as u8;
        }
        image::Rgb(px)
    })
}

pub fn audio(object: usize, seed: u64, rate: u32, secs: f32) -> Vec<f32> {
    let mut r = Rng::new(seed);
    let f = 300.0 + 150.0 * object as f32;
    (0..(rate as f32 * secs) as usize)
        .map(|i| {
            let t = i as f32 / rate as f32;
            0.6 * (-t * 8.0).exp() * (2.0 * std::f32::consts::PI * f * t).sin() + (r.next_f32() - 0.5) * 0.01
        })
        .collect()
}

pub fn png(img: &RgbImage) -> Vec<u8> {
    let mut c = std::io::Cursor::new(Vec::new());
    img.write_to(&mut c, image::ImageFormat::Png).unwrap();
    c.into_inner()
}

/// A dataset in the generator's layout: `objects` objects, `per_split`
/// samples per object in train and test, 40 px images, 0.3 s at 22050 Hz.
pub fn write_dataset(dir: &Path, objects: usize, per_split: usize) {
    let mut objs = Vec::new();
    for o in 0..objects {
        objs.push(serde_json::json!({"id": format!("obj_{o:02}"), "label": o, "shape": "cube", "material": "wood", "size_m": 0.1}));
    }
    let manifest = serde_json::json!({"generator_version": "test", "seed": 1, "image_size": 40, "sample_rate_hz": 22050,
        "duration_s": 0.3, "splits": {"train": objects * per_split, "test": objects * per_split}, "objects": objs});
    std::fs::create_dir_all(dir).unwrap();
    std::fs::write(dir.join("manifest.json"), serde_json::to_vec_pretty(&manifest).unwrap()).unwrap();
    for (si, split) in ["train", "test"].iter().enumerate() {
        for o in 0..objects {
            let id = format!("obj_{o:02}");
            for m in ["vision", "touch", "audio"] {
                std::fs::create_dir_all(dir.join(m).join(split).join(&id)).unwrap();
            }
            for i in 0..per_split {
                let seed = (si * 1000 + o * 100 + i) as u64;
                std::fs::write(dir.join("vision").join(split).join(&id).join(format!("{i}.png")), png(&image(o, seed, 40))).unwrap();
                std::fs::write(dir.join("touch").join(split).join(&id).join(format!("{i}.png")), png(&image(o + 7, seed + 1, 40))).unwrap();
                std::fs::write(
                    dir.join("audio").join(split).join(&id).join(format!("{i}.wav")),
                    encode_wav_s16(&audio(o, seed + 2, 22050, 0.3), 22050),
                )
                .unwrap();
            }
        }
    }
}

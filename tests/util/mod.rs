//! Shared test harness: the Python reference fixtures (rosbags, mcap) and the
//! sample messages both sides build.
#![allow(dead_code)]

pub mod samples;

use std::path::{Path, PathBuf};
use std::process::Command;

/// The project's Python venv (`VAT_CMR_VENV`, default /root/.cache/vat-cmr/venv).
pub fn venv_python() -> Option<PathBuf> {
    let venv = std::env::var_os("VAT_CMR_VENV")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/root/.cache/vat-cmr/venv"));
    let python = venv.join("bin/python");
    python.exists().then_some(python)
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
    use sha2::Digest;
    let digest = sha2::Sha256::digest(bytes);
    digest.iter().map(|b| format!("{b:02x}")).collect()
}

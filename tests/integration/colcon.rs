//! The colcon package (issue 31). In a workspace laid out as docs/ros2.md
//! says (this source tree as `src/vat_cmr`, its `msg/` linked as
//! `src/vat_cmr_msgs`), colcon from the ROS 2 Jazzy environment
//! (scripts/setup_ros2.sh) finds both packages with their build types, and
//! `colcon build` installs a node that runs, with its config, launch file and
//! models in `share/vat_cmr`, and that finds its models there. The cargo part
//! reuses this suite's build: colcon-ros-cargo passes `--target-dir
//! build/vat_cmr` (so CARGO_TARGET_DIR cannot move it), and the workspace's
//! `build/vat_cmr/<profile>` is a link to the suite's `<target>/<profile>`,
//! so the crate is not compiled again.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::util;

/// The ROS 2 Jazzy environment with colcon, or `None` (a skip, or a failure
/// under VAT_CMR_REQUIRE_PYTHON=1) when it is missing.
fn colcon_env() -> Option<PathBuf> {
    let Some(env) = util::ros2_env("jazzy") else {
        eprintln!("SKIP: no ROS 2 jazzy environment (scripts/setup_ros2.sh makes it)");
        return None;
    };
    // an environment made before colcon joined its requirements
    let colcon = env.parent().unwrap().join("venv/bin/colcon");
    if !colcon.exists() {
        assert!(std::env::var_os("VAT_CMR_REQUIRE_PYTHON").is_none(), "{} is missing: rerun scripts/setup_ros2.sh", colcon.display());
        eprintln!("SKIP: {} is missing (rerun scripts/setup_ros2.sh)", colcon.display());
        return None;
    }
    Some(env)
}

/// A colcon workspace: `src/vat_cmr` -> this source tree, `src/vat_cmr_msgs` -> its msg/.
fn workspace() -> tempfile::TempDir {
    let ws = tempfile::tempdir().unwrap();
    let repo = Path::new(env!("CARGO_MANIFEST_DIR"));
    std::fs::create_dir(ws.path().join("src")).unwrap();
    std::os::unix::fs::symlink(repo, ws.path().join("src/vat_cmr")).unwrap();
    std::os::unix::fs::symlink(repo.join("msg"), ws.path().join("src/vat_cmr_msgs")).unwrap();
    ws
}

/// `colcon ARGS` run in `ws` with the ROS 2 environment `env` sourced; its stdout.
fn colcon(env: &Path, ws: &Path, args: &[&str]) -> String {
    let script = r#"env="$1"; shift; . "$env" && export CMAKE_PREFIX_PATH="$VIRTUAL_ENV" && exec colcon "$@""#;
    let mut c = Command::new("bash");
    c.current_dir(ws).arg("-c").arg(script).arg("colcon").arg(env).args(args);
    util::run_ok(&mut c)
}

/// The suite's target directory and the profile `vat-cmr` was built with
/// (`<target>/<profile>/vat-cmr`).
fn suite_build() -> (PathBuf, String) {
    let exe = Path::new(env!("CARGO_BIN_EXE_vat-cmr"));
    let profile_dir = exe.parent().unwrap();
    let profile = profile_dir.file_name().unwrap().to_string_lossy().into_owned();
    (profile_dir.parent().unwrap().to_path_buf(), profile)
}

#[test]
fn colcon_list_shows_vat_cmr_as_ament_cargo_and_vat_cmr_msgs_as_ament_cmake() {
    let Some(env) = colcon_env() else { return };
    let ws = workspace();
    let out = colcon(&env, ws.path(), &["--log-base", "/dev/null", "list"]);
    let rows: Vec<Vec<&str>> = out.lines().map(|l| l.split('\t').collect()).collect();
    assert_eq!(
        rows,
        vec![vec!["vat_cmr", "src/vat_cmr", "(ament_cargo)"], vec!["vat_cmr_msgs", "src/vat_cmr_msgs", "(ros.ament_cmake)"]],
        "colcon list (vendor/ and fuzz/ carry COLCON_IGNORE; nothing else is a package):\n{out}"
    );
}

#[test]
fn colcon_build_installs_a_runnable_node_with_config_launch_and_models_in_its_share_directory() {
    let Some(env) = colcon_env() else { return };
    let ws = workspace();
    let (target, profile) = suite_build();
    // only the profile's directory: colcon writes files of its own into build/vat_cmr
    std::fs::create_dir_all(ws.path().join("build/vat_cmr")).unwrap();
    std::os::unix::fs::symlink(target.join(&profile), ws.path().join("build/vat_cmr").join(&profile)).unwrap();
    let cargo_args: Vec<String> = match profile.as_str() {
        "debug" => vec![],
        "release" => vec!["--cargo-args".into(), " --release".into()],
        p => vec!["--cargo-args".into(), " --profile".into(), p.into()],
    };
    let mut args = vec!["build", "--cmake-args", " -DBUILD_TESTING=OFF"];
    args.extend(cargo_args.iter().map(String::as_str));
    let t0 = Instant::now();
    colcon(&env, ws.path(), &args);
    eprintln!("colcon build of vat_cmr_msgs and vat_cmr: {:.1} s", t0.elapsed().as_secs_f64());

    let install = ws.path().join("install");
    let exe = install.join("vat_cmr/lib/vat_cmr/vat-cmr");
    let help = util::run_ok(Command::new(&exe).arg("--help"));
    assert!(help.contains("node"), "{help}");
    let share = install.join("vat_cmr/share/vat_cmr");
    for f in ["package.xml", "config/vat_cmr.yaml", "launch/vat_cmr.launch.py", "models/robot_vt/bundle.json", "models/paper/robot_vt/bundle.json"] {
        assert!(share.join(f).is_file(), "{} not installed", share.join(f).display());
    }
    // launch_ros is not installable here: the launch file is only compiled
    util::run_ok(Command::new("python3").args(["-m", "py_compile"]).arg(share.join("launch/vat_cmr.launch.py")));
    assert!(install.join("vat_cmr/share/ament_index/resource_index/packages/vat_cmr").is_file(), "no ament index marker: ros2 run would not find vat_cmr");
    assert!(install.join("vat_cmr_msgs/share/vat_cmr_msgs/srv/Retrieve.srv").is_file(), "vat_cmr_msgs not installed");
    assert_eq!(models_dir_of_started_node(&exe, ws.path()), share.join("models"));
}

/// Starts the installed node (in a private network namespace: it speaks
/// DDS) with `-p models:=models`, a name that exists only in its share
/// directory, and returns the models directory its start-up line names.
fn models_dir_of_started_node(exe: &Path, dir: &Path) -> PathBuf {
    let ready = dir.join("ready");
    let netns = "ip link set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && exec \"$@\"";
    let mut child = Command::new("unshare")
        .args(["-rn", "bash", "-c", netns, "netns"])
        .arg(exe)
        .args(["node", "--ros-args", "-p", "models:=models"])
        .current_dir(dir)
        .env("VAT_CMR_CACHE", dir.join("cache"))
        .env("VAT_CMR_READY_FILE", &ready)
        .stderr(Stdio::piped())
        .spawn()
        .expect("unshare (util-linux)");
    let t0 = Instant::now();
    while !ready.exists() && t0.elapsed() < Duration::from_secs(120) && child.try_wait().unwrap().is_none() {
        std::thread::sleep(Duration::from_millis(100));
    }
    let _ = child.kill();
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(ready.exists(), "the installed node did not get ready:\n{stderr}");
    // the start-up line `models <dir>, gallery <file> (<n> entries)`
    let line = stderr.lines().find(|l| l.contains("models ") && l.contains(", gallery ")).unwrap_or_else(|| panic!("no models line:\n{stderr}"));
    let dir = line.split_once("models ").unwrap().1.split(", gallery ").next().unwrap();
    PathBuf::from(dir)
}

//! Where a models directory named by the user (`models:=onnx/models`) is:
//! as given, else in the installed package's share directory (colcon,
//! `cargo install`), else in the source tree this binary was built from.

use std::path::{Path, PathBuf};

/// The ROS package name, as `package.xml` and `Cargo.toml` spell it.
const PACKAGE: &str = "vat_cmr";

/// A models directory as a user names it: as given when it is absolute or
/// exists from here; for a relative one that does not, the same name in the
/// installed package's share directory next to the running executable (see
/// [`installed_candidates`]), then inside the source tree this binary was
/// built from, so the shipped `onnx/models` is found from anywhere. The name
/// as given when none exists (the loader then reports it missing).
pub fn resolve_models_dir(name: &str) -> PathBuf {
    let exe = std::env::current_exe().ok();
    resolve_from(name, Path::new(""), exe.as_deref(), Path::new(env!("CARGO_MANIFEST_DIR")))
}

/// [`resolve_models_dir`] with the working directory, the executable and the
/// source tree passed in.
fn resolve_from(name: &str, here: &Path, exe: Option<&Path>, source_tree: &Path) -> PathBuf {
    let p = PathBuf::from(name);
    if !p.is_relative() || here.join(&p).exists() {
        return p;
    }
    let installed = exe.map(|e| installed_candidates(e, &p)).unwrap_or_default();
    installed.into_iter().chain([source_tree.join(&p)]).find(|c| c.exists()).unwrap_or(p)
}

/// Where an installed package keeps `name`: `<prefix>/share/vat_cmr/<name>`
/// for an executable in `<prefix>/lib/vat_cmr/` (colcon-ros-cargo, where
/// `ros2 run` looks) or in `<prefix>/bin/` (`cargo install --root <prefix>`).
/// cargo-ament-build installs each `install_to_share` entry by its last
/// component, so the source tree's `onnx/models` is `share/vat_cmr/models`:
/// a name under `onnx/` is also looked up without that prefix.
fn installed_candidates(exe: &Path, name: &Path) -> Vec<PathBuf> {
    let Some(exe_dir) = exe.parent() else { return Vec::new() };
    let names: Vec<&Path> = [Some(name), name.strip_prefix("onnx").ok()].into_iter().flatten().collect();
    let prefixes = [exe_dir.parent(), exe_dir.parent().and_then(Path::parent)];
    prefixes
        .into_iter()
        .flatten()
        .flat_map(|prefix| names.iter().map(move |n| prefix.join("share").join(PACKAGE).join(n)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A prefix holding `share/vat_cmr/models/paper` and `share/vat_cmr/mine`.
    fn installed_prefix() -> tempfile::TempDir {
        let t = tempfile::tempdir().unwrap();
        for d in ["share/vat_cmr/models/paper", "share/vat_cmr/mine"] {
            std::fs::create_dir_all(t.path().join(d)).unwrap();
        }
        t
    }

    #[test]
    fn colcon_install_finds_the_shipped_models_in_its_share_directory() {
        let prefix = installed_prefix();
        let empty = tempfile::tempdir().unwrap();
        let exe = prefix.path().join("lib/vat_cmr/vat-cmr");
        let share = prefix.path().join("share/vat_cmr");
        let got = |name| resolve_from(name, empty.path(), Some(&exe), empty.path());
        assert_eq!(got("onnx/models/paper"), share.join("models/paper"));
        assert_eq!(got("onnx/models"), share.join("models"));
        assert_eq!(got("mine"), share.join("mine"));
    }

    #[test]
    fn cargo_install_bin_layout_finds_the_share_directory() {
        let prefix = installed_prefix();
        let empty = tempfile::tempdir().unwrap();
        let exe = prefix.path().join("bin/vat-cmr");
        assert_eq!(resolve_from("mine", empty.path(), Some(&exe), empty.path()), prefix.path().join("share/vat_cmr/mine"));
    }

    #[test]
    fn installed_share_comes_before_the_source_tree_and_the_working_directory_before_both() {
        let prefix = installed_prefix();
        let exe = prefix.path().join("lib/vat_cmr/vat-cmr");
        let tree = tempfile::tempdir().unwrap();
        std::fs::create_dir_all(tree.path().join("mine")).unwrap();
        std::fs::create_dir_all(tree.path().join("tree_only")).unwrap();
        let elsewhere = tempfile::tempdir().unwrap();
        let got = |here: &Path, name| resolve_from(name, here, Some(&exe), tree.path());
        assert_eq!(got(elsewhere.path(), "mine"), prefix.path().join("share/vat_cmr/mine"));
        assert_eq!(got(elsewhere.path(), "tree_only"), tree.path().join("tree_only"));
        assert_eq!(got(tree.path(), "mine"), PathBuf::from("mine"), "exists from the working directory: as given");
    }

    #[test]
    fn a_name_found_nowhere_or_absolute_is_returned_as_given() {
        let empty = tempfile::tempdir().unwrap();
        let exe = empty.path().join("lib/vat_cmr/vat-cmr");
        assert_eq!(resolve_from("no/such/models", empty.path(), Some(&exe), empty.path()), PathBuf::from("no/such/models"));
        assert_eq!(resolve_from("/abs/models", empty.path(), None, empty.path()), PathBuf::from("/abs/models"));
    }
}

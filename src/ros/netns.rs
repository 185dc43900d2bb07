//! Private network namespaces for anything that starts a DDS participant:
//! the process re-executes itself under `unshare -rn` with loopback up and
//! multicast routed to it, so no DDS traffic leaves the namespace.

use std::os::unix::process::CommandExt;
use std::process::Command;

/// Set (to "1") inside a namespace made by [`enter_private_netns`].
pub const ENV: &str = "VAT_CMR_NETNS";

/// The shell prologue that prepares loopback inside the new namespace.
pub const SETUP: &str = "ip link set lo up multicast on && ip route add 224.0.0.0/4 dev lo";

#[derive(Debug, thiserror::Error)]
pub enum NetnsError {
    #[error("cannot re-execute under unshare -rn (is util-linux installed and are user namespaces allowed?): {0}")]
    Exec(std::io::Error),
    #[error("cannot find the current executable: {0}")]
    CurrentExe(std::io::Error),
}

pub fn inside() -> bool {
    std::env::var(ENV).is_ok_and(|v| v == "1")
}

/// A command that runs `program args` inside a fresh private network namespace.
pub fn command(program: &std::path::Path, args: &[String]) -> Command {
    let mut c = Command::new("unshare");
    c.arg("-rn").arg("sh").arg("-c").arg(format!("{SETUP} && exec \"$0\" \"$@\"")).arg(program).args(args).env(ENV, "1");
    c
}

/// Unless already inside one, replaces this process by itself run inside a
/// private network namespace (same arguments). Returns only when inside.
pub fn enter_private_netns() -> Result<(), NetnsError> {
    if inside() {
        return Ok(());
    }
    let exe = std::env::current_exe().map_err(NetnsError::CurrentExe)?;
    let args: Vec<String> = std::env::args().skip(1).collect();
    Err(NetnsError::Exec(command(&exe, &args).exec()))
}

/// Tools that only talk to a node (`call`, `sim`) join whatever network they
/// are started in; `VAT_CMR_NETNS_SELF=1` makes them make their own namespace.
pub fn enter_private_netns_if_asked() -> Result<(), NetnsError> {
    if std::env::var("VAT_CMR_NETNS_SELF").is_ok_and(|v| v == "1") {
        enter_private_netns()
    } else {
        Ok(())
    }
}

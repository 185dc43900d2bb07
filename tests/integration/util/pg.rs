//! A throwaway PostgreSQL server for the tests: `initdb` + `pg_ctl` on a
//! unix socket in a temp dir (no TCP), password (SCRAM) authentication.
//! `initdb` and `postgres` refuse to run as root, so under root they run as
//! the `postgres` user (`runuser`), the directory chowned to it; otherwise
//! as the current user. The binaries: `$VAT_CMR_PG_BIN`, else the newest
//! `/usr/lib/postgresql/*/bin`, else `PATH`.
//!
//! A test inside the DDS binary's network namespace (`unshare -rn`, where
//! only root is mapped and `runuser` cannot work) uses a server its outer
//! process started (`PgServer::from_env`, `VAT_CMR_TEST_PG`) and asks that
//! process to stop or start it through two files (`serve_control`).
//!
//! `PgServer::start_tls` also listens on 127.0.0.1 (a free port) with
//! `ssl=on` and the test's certificates (`util::certs`, `ServerTls`), and accepts TCP
//! connections only over TLS (`hostssl`; `hostnossl … reject`), so a TCP
//! connection that gets in was encrypted.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::{Duration, Instant};

/// The superuser initdb creates, and its password.
pub const ADMIN: &str = "vat_admin";
pub const ADMIN_PASSWORD: &str = "admin-pw-0f3c";
/// Where the outer process tells a namespaced test about its server.
pub const ENV: &str = "VAT_CMR_TEST_PG";
const PORT: u16 = 5432;

/// A TLS server's files: its certificate and key, the CA client
/// certificates must be signed by, and the role that logs in by certificate.
pub struct ServerTls<'a> {
    pub cert: &'a Path,
    pub key: &'a Path,
    pub client_ca: &'a Path,
    pub cert_user: &'a str,
}

pub struct PgServer {
    root: PathBuf,
    port: u16,
    /// `-c` options beyond the unix socket (TCP and TLS).
    extra_opts: String,
    /// Ours to stop when dropped (false: the outer process's).
    owned: bool,
    _dir: Option<tempfile::TempDir>,
}

fn bin(name: &str) -> PathBuf {
    if let Some(d) = std::env::var_os("VAT_CMR_PG_BIN") {
        return PathBuf::from(d).join(name);
    }
    let mut dirs: Vec<PathBuf> = std::fs::read_dir("/usr/lib/postgresql").into_iter().flatten().flatten().map(|e| e.path().join("bin")).collect();
    dirs.sort();
    dirs.into_iter().rev().map(|d| d.join(name)).find(|p| p.exists()).unwrap_or_else(|| PathBuf::from(name))
}

fn is_root() -> bool {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| s.lines().find(|l| l.starts_with("Uid:")).map(|l| l.split_whitespace().nth(2) == Some("0")))
        .unwrap_or(false)
}

/// `program args`, as the postgres user when we are root.
fn as_server_user(program: &Path) -> Command {
    if is_root() {
        let mut c = Command::new("runuser");
        c.args(["-u", "postgres", "--"]).arg(program);
        c
    } else {
        Command::new(program)
    }
}

fn run(c: &mut Command) {
    let out = c.output().unwrap_or_else(|e| panic!("{c:?}: {e}"));
    assert!(out.status.success(), "{c:?} failed:\n{}\n{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
}

impl PgServer {
    /// initdb and start a new server.
    pub fn start() -> PgServer {
        PgServer::init(None)
    }

    /// A server that also listens on 127.0.0.1 with TLS on (`certs`: the
    /// server's certificate and key, and the CA that client certificates
    /// must be signed by); TCP without TLS is refused.
    pub fn start_tls(tls: &ServerTls) -> PgServer {
        PgServer::init(Some(tls))
    }

    fn init(tls: Option<&ServerTls>) -> PgServer {
        let dir = tempfile::Builder::new().prefix("vat-cmr-pg").tempdir().unwrap();
        let root = dir.path().to_path_buf();
        std::fs::write(root.join("pwfile"), ADMIN_PASSWORD).unwrap();
        std::fs::create_dir(root.join("ctl")).unwrap();
        use std::os::unix::fs::PermissionsExt;
        // the socket must be reachable by other users (and by a namespace's mapped root)
        std::fs::set_permissions(&root, std::fs::Permissions::from_mode(0o755)).unwrap();
        if is_root() {
            run(Command::new("chown").args(["postgres:", "-R"]).arg(&root));
            run(Command::new("chown").arg("root:").arg(root.join("ctl")));
        }
        let data = root.join("data");
        let mut c = as_server_user(&bin("initdb"));
        c.arg("-D").arg(&data).args(["-U", ADMIN, "--auth=scram-sha-256", "-E", "UTF8", "--no-sync"]).arg(format!("--pwfile={}", root.join("pwfile").display()));
        run(&mut c);
        let (port, extra_opts) = match tls {
            None => (PORT, String::new()),
            Some(certs) => (free_port(), tls_setup(&root, certs)),
        };
        let s = PgServer { root, port, extra_opts, owned: true, _dir: Some(dir) };
        s.pg_ctl_start();
        s
    }

    /// The TCP port (a TLS server's), also the unix socket's number.
    pub fn port(&self) -> u16 {
        self.port
    }

    /// A libpq URL for `user` on database `db` over TCP to 127.0.0.1, with `query` (TLS parameters) appended.
    pub fn tcp_url(&self, user: &str, password: &str, db: &str, query: &str) -> String {
        format!("postgresql://{user}:{password}@127.0.0.1:{}/{db}?{query}", self.port)
    }

    /// Stops the server and removes its directory once this process has
    /// exited (for a server in a `static`, which is never dropped).
    pub fn stop_when_this_process_exits(&self) {
        let stop = format!("{} -D {} -w -m immediate stop", bin("pg_ctl").display(), self.root.join("data").display());
        let stop = if is_root() { format!("runuser -u postgres -- {stop}") } else { stop };
        let script = format!("while kill -0 {} 2>/dev/null; do sleep 1; done; {stop} >/dev/null 2>&1; rm -rf {}", std::process::id(), self.root.display());
        Command::new("sh").arg("-c").arg(script).stdin(std::process::Stdio::null()).stdout(std::process::Stdio::null()).stderr(std::process::Stdio::null()).spawn().expect("spawn the server's watchdog");
    }

    /// The server an outer process started (see `ENV`), if any.
    pub fn from_env() -> Option<PgServer> {
        let root = PathBuf::from(std::env::var_os(ENV)?);
        Some(PgServer { root, port: PORT, extra_opts: String::new(), owned: false, _dir: None })
    }

    pub fn root(&self) -> &Path {
        &self.root
    }

    fn pg_ctl_start(&self) {
        let listen = if self.extra_opts.is_empty() { "" } else { "127.0.0.1" };
        let opts = format!("-c listen_addresses='{listen}' -c unix_socket_directories='{}' -c port={} -c max_connections=200{}", self.root.display(), self.port, self.extra_opts);
        let mut c = as_server_user(&bin("pg_ctl"));
        c.arg("-D").arg(self.root.join("data")).arg("-l").arg(self.root.join("server.log")).args(["-w", "-t", "60", "-o", &opts, "start"]);
        run(&mut c);
    }

    fn pg_ctl_stop(&self) {
        let mut c = as_server_user(&bin("pg_ctl"));
        c.arg("-D").arg(self.root.join("data")).args(["-w", "-m", "fast", "stop"]);
        run(&mut c);
    }

    /// Stops the server (fast shutdown: sessions are cut off).
    pub fn stop(&self) {
        match self.owned {
            true => self.pg_ctl_stop(),
            false => self.ask("stop"),
        }
    }

    /// Starts it again on the same data.
    pub fn start_again(&self) {
        match self.owned {
            true => self.pg_ctl_start(),
            false => self.ask("start"),
        }
    }

    /// Asks the outer process to `stop` or `start` the server, and waits.
    fn ask(&self, what: &str) {
        let (req, done) = (self.root.join("ctl/request"), self.root.join("ctl/done"));
        let _ = std::fs::remove_file(&done);
        std::fs::write(&req, what).unwrap();
        let t0 = Instant::now();
        while std::fs::read_to_string(&done).ok().as_deref() != Some(what) {
            assert!(t0.elapsed() < Duration::from_secs(60), "the outer process did not {what} the server");
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// In the outer process: carries out the requests of `ask` until `until` says stop.
    pub fn serve_control(&self, mut until: impl FnMut() -> bool) {
        let (req, done) = (self.root.join("ctl/request"), self.root.join("ctl/done"));
        while !until() {
            if let Ok(what) = std::fs::read_to_string(&req) {
                let _ = std::fs::remove_file(&req);
                match what.as_str() {
                    "stop" => self.pg_ctl_stop(),
                    _ => self.pg_ctl_start(),
                }
                std::fs::write(&done, &what).unwrap();
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// A libpq URL for `user` on database `db` through the unix socket.
    pub fn url(&self, user: &str, password: &str, db: &str) -> String {
        format!("postgresql://{user}:{password}@/{db}?host={}&port={}", self.root.display(), self.port)
    }

    /// A superuser connection.
    pub fn admin(&self) -> postgres::Client {
        postgres::Client::connect(&self.url(ADMIN, ADMIN_PASSWORD, "postgres"), postgres::NoTls).expect("connect as the test superuser")
    }

    /// A new database owned by a new role `name` (password `name-pw`); its URL.
    pub fn database(&self, name: &str) -> String {
        let mut c = self.admin();
        c.batch_execute(&format!("CREATE ROLE {name} LOGIN PASSWORD '{name}-pw'")).unwrap();
        c.batch_execute(&format!("CREATE DATABASE {name} OWNER {name}")).unwrap();
        self.url(name, &format!("{name}-pw"), name)
    }

    /// A role `user` that may only read database `db`'s tables; its URL.
    pub fn reader(&self, db: &str, user: &str) -> String {
        self.admin().batch_execute(&format!("CREATE ROLE {user} LOGIN PASSWORD '{user}-pw'")).unwrap();
        let owner = postgres::Client::connect(&self.url(db, &format!("{db}-pw"), db), postgres::NoTls).unwrap();
        let mut owner = owner;
        owner.batch_execute(&format!("GRANT SELECT ON ALL TABLES IN SCHEMA public TO {user}; GRANT SELECT ON ALL SEQUENCES IN SCHEMA public TO {user};")).unwrap();
        self.url(user, &format!("{user}-pw"), db)
    }

    /// `SELECT count(*) FROM entries` in database `db`.
    pub fn entry_count(&self, db: &str) -> i64 {
        let mut c = postgres::Client::connect(&self.url(ADMIN, ADMIN_PASSWORD, db), postgres::NoTls).unwrap();
        c.query_one("SELECT count(*) FROM entries", &[]).unwrap().get(0)
    }
}

/// A TCP port nothing listens on now (the kernel's pick).
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).expect("bind 127.0.0.1:0").port()
}

/// Puts the server's certificate, key and client CA beside the data (the
/// key the server user's alone: the server refuses a readable key), allows
/// TCP only over TLS, and returns the `-c` options that turn TLS on.
fn tls_setup(root: &Path, tls: &ServerTls) -> String {
    use std::os::unix::fs::PermissionsExt;
    let dir = root.join("tls");
    std::fs::create_dir(&dir).unwrap();
    for (from, to) in [(tls.cert, "server.crt"), (tls.key, "server.key"), (tls.client_ca, "ca.crt")] {
        std::fs::copy(from, dir.join(to)).unwrap();
    }
    std::fs::set_permissions(dir.join("server.key"), std::fs::Permissions::from_mode(0o600)).unwrap();
    let hba = format!(
        "local all all scram-sha-256\nhostssl all {cert_user} 127.0.0.1/32 cert\nhostssl all all 127.0.0.1/32 scram-sha-256\nhostnossl all all 127.0.0.1/32 reject\n",
        cert_user = tls.cert_user
    );
    std::fs::write(root.join("data/pg_hba.conf"), hba).unwrap();
    if is_root() {
        run(Command::new("chown").args(["postgres:", "-R"]).arg(&dir).arg(root.join("data/pg_hba.conf")));
    }
    let f = |name: &str| dir.join(name).display().to_string();
    format!(" -c ssl=on -c ssl_cert_file='{}' -c ssl_key_file='{}' -c ssl_ca_file='{}'", f("server.crt"), f("server.key"), f("ca.crt"))
}

impl Drop for PgServer {
    fn drop(&mut self) {
        if self.owned {
            let mut c = as_server_user(&bin("pg_ctl"));
            c.arg("-D").arg(self.root.join("data")).args(["-w", "-m", "immediate", "stop"]);
            let _ = c.output();
        }
    }
}

//! The shared gallery over TLS, against a real server with `ssl=on` and
//! certificates made for the test (`util::certs`), over TCP on 127.0.0.1
//! (a unix socket never uses TLS; the server refuses TCP without it):
//! verify-full with the right CA works end to end (two engines share a
//! gallery, the connection is encrypted), a wrong CA or a wrong host name
//! is refused with a clear error, verify-ca ignores the host name, require
//! encrypts without checking (unless a root certificate is given, as in
//! libpq), a client certificate logs in, and the password appears in no
//! error and no output of the CLI.

use std::sync::OnceLock;

use vat_cmr::dataset::{catalogue, RenderOptions, Split};
use vat_cmr::gallery::location::PgUrl;
use vat_cmr::live::engine::{Engine, SensorData};

use crate::util::certs::{Certs, CERT_USER};
use crate::util::pg::PgServer;
use crate::util::{self, paper_models};

struct Tls {
    certs: Certs,
    server: PgServer,
}

fn tls() -> &'static Tls {
    static S: OnceLock<Tls> = OnceLock::new();
    S.get_or_init(|| {
        let certs = Certs::make();
        let server = PgServer::start_tls(&certs.server_tls());
        server.stop_when_this_process_exits();
        Tls { certs, server }
    })
}

const DB: &str = "fleet_tls";
const PASSWORD: &str = "fleet_tls-pw";

/// The test database (created once) and a TCP URL to it with `query`.
fn url(query: &str) -> String {
    static CREATED: OnceLock<()> = OnceLock::new();
    let t = tls();
    CREATED.get_or_init(|| {
        t.server.database(DB);
    });
    t.server.tcp_url(DB, PASSWORD, DB, query)
}

fn ca(path: &std::path::Path) -> String {
    path.display().to_string()
}

/// Connects with the library's own connection code; whether the session is encrypted, or the error.
fn connect(u: &str) -> Result<bool, String> {
    let url = PgUrl::parse(u).map_err(|e| e.to_string())?;
    let mut c = vat_cmr::gallery::postgres::connect(&url).map_err(|e| e.to_string())?;
    let row = c.query_one("SELECT ssl FROM pg_stat_ssl WHERE pid = pg_backend_pid()", &[]).map_err(|e| e.to_string())?;
    Ok(row.get(0))
}

fn refused(u: &str) -> String {
    let e = connect(u).err().unwrap_or_else(|| panic!("{u} connected"));
    println!("refused: {e}");
    assert!(!e.contains(PASSWORD), "the password in an error: {e}");
    assert!(e.contains("***"), "the URL is shown redacted: {e}");
    e
}

fn sample(object: &str, i: u64) -> SensorData {
    let cat = catalogue();
    vat_cmr::sim::generator_sample(cat.iter().find(|o| o.id == object).unwrap(), 0, Split::Train, i, &RenderOptions::default())
}

#[test]
fn verify_full_with_the_right_ca_shares_a_gallery_encrypted() {
    let t = tls();
    let full = url(&format!("sslmode=verify-full&sslrootcert={}", ca(&t.certs.ca_cert)));
    assert_eq!(connect(&full), Ok(true), "verify-full over 127.0.0.1 (the certificate's IP name)");
    let by_name = full.replace("127.0.0.1", "localhost");
    assert_eq!(connect(&by_name), Ok(true), "verify-full by the certificate's DNS name");
    // two engines over TLS: the follower's LISTEN connection is TLS too
    let a = Engine::open(&paper_models(), &full).unwrap();
    let b = Engine::open(&paper_models(), &url("sslmode=require")).unwrap();
    let id = a.enroll("tls_pan", &[sample("steel_pan", 0)], 0).unwrap()[0];
    let t0 = std::time::Instant::now();
    while !b.list("").unwrap().iter().any(|o| o.object_id == "tls_pan") {
        assert!(t0.elapsed().as_secs() < 10, "an enrolment over TLS never reached the other engine");
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
    assert!(b.list("tls_pan").unwrap()[0].gallery_ids.contains(&id));
    let st = b.sync_status().unwrap();
    assert!(st.connected && !st.store.contains(PASSWORD), "{st:?}");
    // the CLI over TLS, its output without the password
    let info = util::run_ok(util::vat_cmr().args(["gallery", "info", &full]));
    assert!(info.contains("postgresql") && info.contains("verify-full") && !info.contains(PASSWORD), "{info}");
}

#[test]
fn a_wrong_ca_or_host_name_is_refused_clearly() {
    let t = tls();
    let e = refused(&url(&format!("sslmode=verify-full&sslrootcert={}", ca(&t.certs.wrong_ca_cert))));
    assert!(e.contains(&format!("127.0.0.1:{}", t.server.port())), "names the host: {e}");
    assert!(e.contains("UnknownIssuer") && e.contains(&ca(&t.certs.wrong_ca_cert)) && e.contains("sslmode=verify-full"), "{e}");
    // the right CA but another name: hostaddr reaches the server, the certificate is checked for `host`
    let wrong_name = format!("postgresql://{DB}:{PASSWORD}@wrong.example:{}/{DB}?hostaddr=127.0.0.1&sslmode=verify-full&sslrootcert={}", t.server.port(), ca(&t.certs.ca_cert));
    let e = refused(&wrong_name);
    assert!(e.contains("not valid for name") && e.contains("wrong.example"), "{e}");
    // verify-ca checks the chain only
    assert_eq!(connect(&wrong_name.replace("verify-full", "verify-ca")), Ok(true));
    let e = refused(&url(&format!("sslmode=verify-ca&sslrootcert={}", ca(&t.certs.wrong_ca_cert))));
    assert!(e.contains("UnknownIssuer") && e.contains("sslmode=verify-ca"), "{e}");
    // verify-full without a root certificate is refused before connecting
    let e = refused(&url("sslmode=verify-full&sslrootcert=/nonexistent/ca.crt"));
    assert!(e.contains("/nonexistent/ca.crt") && e.contains("No such file"), "{e}");
    // the CLI's one error line names the host, never the password
    let out = util::vat_cmr().args(["gallery", "info", &url(&format!("sslmode=verify-full&sslrootcert={}", ca(&t.certs.wrong_ca_cert)))]).output().unwrap();
    let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(!out.status.success() && stderr.lines().filter(|l| l.starts_with("error")).count() == 1, "{stderr}");
    assert!(stderr.contains("UnknownIssuer") && stderr.contains("127.0.0.1") && !stderr.contains(PASSWORD) && !stdout.contains(PASSWORD), "{stderr}");
    // and an engine's start-up error is the same
    let e = Engine::open(&paper_models(), &wrong_name).err().expect("a wrong host name is refused").to_string();
    assert!(e.contains("not valid for name") && !e.contains(PASSWORD), "{e}");
}

#[test]
fn require_encrypts_and_disable_is_refused_by_a_tls_only_server() {
    let t = tls();
    assert_eq!(connect(&url("sslmode=require")), Ok(true), "require: encrypted, the certificate not checked");
    assert_eq!(connect(&url("sslmode=prefer")), Ok(true), "prefer: TLS when the server offers it");
    assert_eq!(connect(&url("")), Ok(true), "the default is prefer");
    // libpq: require with a root certificate checks the chain (as verify-ca)
    let e = refused(&url(&format!("sslmode=require&sslrootcert={}", ca(&t.certs.wrong_ca_cert))));
    assert!(e.contains("UnknownIssuer"), "{e}");
    assert_eq!(connect(&url(&format!("sslmode=require&sslrootcert={}", ca(&t.certs.ca_cert)))), Ok(true));
    // without TLS this server lets no TCP connection in
    let e = refused(&url("sslmode=disable"));
    assert!(e.contains("no encryption") && e.contains("pg_hba.conf"), "{e}");
    // the unix socket ignores sslmode, as libpq does
    let unix = format!("{}&sslmode=verify-full", t.server.url(DB, PASSWORD, DB));
    assert_eq!(connect(&unix), Ok(false));
}

#[test]
fn a_client_certificate_logs_in() {
    let t = tls();
    let mut admin = t.server.admin();
    admin.batch_execute(&format!("CREATE ROLE {CERT_USER} LOGIN")).unwrap();
    admin.batch_execute(&format!("CREATE DATABASE {CERT_USER} OWNER {CERT_USER}")).unwrap();
    let base = format!("postgresql://{CERT_USER}@localhost:{}/{CERT_USER}?sslmode=verify-full&sslrootcert={}", t.server.port(), ca(&t.certs.ca_cert));
    let with_cert = format!("{base}&sslcert={}&sslkey={}", t.certs.client_cert.display(), t.certs.client_key.display());
    assert_eq!(connect(&with_cert), Ok(true));
    let e = connect(&base).unwrap_err();
    assert!(e.contains("certificate"), "no client certificate: {e}");
    let e = connect(&format!("{base}&sslcert={}&sslkey=/nonexistent/client.key", t.certs.client_cert.display())).unwrap_err();
    assert!(e.contains("sslkey /nonexistent/client.key"), "{e}");
}

//! Throwaway certificates for the TLS tests, made with the `openssl` command
//! (Debian's postgresql package brings it; `scripts/setup_postgres.sh`
//! installs it where it is missing): a CA, a server certificate it signed for
//! `localhost` and 127.0.0.1, a client certificate for `CERT_USER`, and a
//! second CA that signed nothing of the server's (the wrong one). P-256 keys,
//! valid for two days.

use std::path::{Path, PathBuf};
use std::process::Command;

/// The role that logs in by client certificate (its CN).
pub const CERT_USER: &str = "tls_cert_user";

pub struct Certs {
    pub ca_cert: PathBuf,
    pub wrong_ca_cert: PathBuf,
    pub server_cert: PathBuf,
    pub server_key: PathBuf,
    pub client_cert: PathBuf,
    pub client_key: PathBuf,
    _dir: tempfile::TempDir,
}

const CONFIG: &str = "\
[req]
distinguished_name = dn
prompt = no
[dn]
CN = unused
[ca_ext]
basicConstraints = critical, CA:TRUE
keyUsage = critical, keyCertSign, cRLSign
subjectKeyIdentifier = hash
[server_ext]
basicConstraints = critical, CA:FALSE
keyUsage = critical, digitalSignature
extendedKeyUsage = serverAuth
subjectAltName = DNS:localhost, IP:127.0.0.1
authorityKeyIdentifier = keyid
[client_ext]
basicConstraints = critical, CA:FALSE
keyUsage = critical, digitalSignature
extendedKeyUsage = clientAuth
authorityKeyIdentifier = keyid
";

fn openssl(dir: &Path, args: &[&str]) {
    let out = Command::new("openssl").current_dir(dir).args(args).output().unwrap_or_else(|e| panic!("the openssl command (scripts/setup_postgres.sh installs it): {e}"));
    assert!(out.status.success(), "openssl {args:?}:\n{}", String::from_utf8_lossy(&out.stderr));
}

const EC: [&str; 4] = ["-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:prime256v1"];

fn ca(dir: &Path, name: &str) {
    let (key, crt, subj) = (format!("{name}.key"), format!("{name}.crt"), format!("/CN=vat-cmr test {name}"));
    let mut args = vec!["req", "-x509", "-new", "-nodes", "-days", "2", "-config", "openssl.cnf", "-extensions", "ca_ext"];
    args.extend(EC);
    args.extend(["-keyout", &key, "-out", &crt, "-subj", &subj]);
    openssl(dir, &args);
}

/// A key and a certificate for `cn`, signed by `ca`, with extensions `ext`.
fn leaf(dir: &Path, name: &str, cn: &str, ext: &str) {
    let (key, csr, crt, subj) = (format!("{name}.key"), format!("{name}.csr"), format!("{name}.crt"), format!("/CN={cn}"));
    let mut args = vec!["req", "-new", "-nodes", "-config", "openssl.cnf"];
    args.extend(EC);
    args.extend(["-keyout", &key, "-out", &csr, "-subj", &subj]);
    openssl(dir, &args);
    openssl(dir, &["x509", "-req", "-in", &csr, "-CA", "ca.crt", "-CAkey", "ca.key", "-CAcreateserial", "-days", "2", "-out", &crt, "-extfile", "openssl.cnf", "-extensions", ext]);
}

impl Certs {
    /// What `PgServer::start_tls` needs.
    pub fn server_tls(&self) -> crate::util::pg::ServerTls<'_> {
        crate::util::pg::ServerTls { cert: &self.server_cert, key: &self.server_key, client_ca: &self.ca_cert, cert_user: CERT_USER }
    }

    pub fn make() -> Certs {
        let dir = tempfile::Builder::new().prefix("vat-cmr-certs").tempdir().unwrap();
        let d = dir.path();
        std::fs::write(d.join("openssl.cnf"), CONFIG).unwrap();
        ca(d, "ca");
        ca(d, "wrong-ca");
        leaf(d, "server", "localhost", "server_ext");
        leaf(d, "client", CERT_USER, "client_ext");
        Certs {
            ca_cert: d.join("ca.crt"),
            wrong_ca_cert: d.join("wrong-ca.crt"),
            server_cert: d.join("server.crt"),
            server_key: d.join("server.key"),
            client_cert: d.join("client.crt"),
            client_key: d.join("client.key"),
            _dir: dir,
        }
    }
}

//! TLS of a PostgreSQL gallery connection, as libpq sets it up: `sslmode`
//! (disable, allow, prefer, require, verify-ca, verify-full), `sslrootcert`
//! (a PEM file, or `system` for the system's trusted roots), `sslcert` and
//! `sslkey` (a client certificate), from the URL or `PGSSLMODE`,
//! `PGSSLROOTCERT`, `PGSSLCERT`, `PGSSLKEY`. The `postgres` crate knows only
//! disable, prefer and require, so these parameters are taken out of the URL
//! before it parses the rest, and the checks are ours: rustls (on ring, no
//! system OpenSSL) through `tokio-postgres-rustls`, which also gives SCRAM
//! its channel binding. As in libpq, a root certificate (given, or the
//! default `~/.postgresql/root.crt` when it exists) makes prefer and require
//! check the chain too; verify-ca checks the chain and verify-full the host
//! name as well. A unix socket never uses TLS (sslmode is ignored there).
//! Certificate files are read once, when the URL is parsed (at start-up).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use rustls::client::danger::{HandshakeSignatureValid, ServerCertVerified, ServerCertVerifier};
use rustls::client::WebPkiServerVerifier;
use rustls::crypto::CryptoProvider;
use rustls::pki_types::pem::PemObject;
use rustls::pki_types::{CertificateDer, PrivateKeyDer, ServerName, UnixTime};
use rustls::{CertificateError, ClientConfig, DigitallySignedStruct, RootCertStore, SignatureScheme};
use tokio_postgres_rustls::MakeRustlsConnect;

/// libpq's `sslmode` values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SslMode {
    Disable,
    /// libpq tries without TLS first; here as prefer (TLS when the server offers it).
    Allow,
    Prefer,
    Require,
    VerifyCa,
    VerifyFull,
}

impl SslMode {
    fn parse(s: &str) -> Result<SslMode, String> {
        Ok(match s {
            "disable" => SslMode::Disable,
            "allow" => SslMode::Allow,
            "prefer" => SslMode::Prefer,
            "require" => SslMode::Require,
            "verify-ca" => SslMode::VerifyCa,
            "verify-full" => SslMode::VerifyFull,
            other => return Err(format!("unknown sslmode `{other}` (disable, allow, prefer, require, verify-ca or verify-full)")),
        })
    }

    pub fn as_str(self) -> &'static str {
        match self {
            SslMode::Disable => "disable",
            SslMode::Allow => "allow",
            SslMode::Prefer => "prefer",
            SslMode::Require => "require",
            SslMode::VerifyCa => "verify-ca",
            SslMode::VerifyFull => "verify-full",
        }
    }

    /// The `postgres` crate's mode: whether TLS is tried, and whether it is a must.
    fn wire(self) -> postgres::config::SslMode {
        match self {
            SslMode::Disable => postgres::config::SslMode::Disable,
            SslMode::Allow | SslMode::Prefer => postgres::config::SslMode::Prefer,
            SslMode::Require | SslMode::VerifyCa | SslMode::VerifyFull => postgres::config::SslMode::Require,
        }
    }
}

/// Where the trusted roots come from.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RootCert {
    File(PathBuf),
    /// `sslrootcert=system`: the system's trusted roots.
    System,
}

/// libpq's TLS parameters, as given (before any file is read).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TlsParams {
    pub mode: SslMode,
    /// `None`: the default `~/.postgresql/root.crt`, used only if it exists.
    pub root_cert: Option<RootCert>,
    pub client_cert: Option<PathBuf>,
    pub client_key: Option<PathBuf>,
}

/// The keys taken out of the URL's query.
const KEYS: [&str; 4] = ["sslmode", "sslrootcert", "sslcert", "sslkey"];

/// Splits libpq's TLS parameters out of `url`'s query: the URL without
/// them (for the `postgres` crate) and the parameters (missing ones from
/// `env`, libpq's `PGSSL…` variables).
pub fn split_url(url: &str, env: impl Fn(&str) -> Option<String>) -> Result<(String, TlsParams), String> {
    let mut found: [Option<String>; 4] = Default::default();
    let rest = match url.split_once('?') {
        Some((base, query)) => {
            let mut kept = Vec::new();
            for kv in query.split('&') {
                let (k, v) = kv.split_once('=').unwrap_or((kv, ""));
                match KEYS.iter().position(|key| *key == k) {
                    Some(i) => found[i] = Some(percent_decode(v)?),
                    None => kept.push(kv),
                }
            }
            match kept.is_empty() {
                true => base.to_string(),
                false => format!("{base}?{}", kept.join("&")),
            }
        }
        None => url.to_string(),
    };
    let [mode, root, cert, key] = found;
    let pick = |v: Option<String>, var: &str| v.or_else(|| env(var)).filter(|s| !s.is_empty());
    let mode = pick(mode, "PGSSLMODE").map(|m| SslMode::parse(&m)).transpose()?.unwrap_or(SslMode::Prefer);
    let root_cert = pick(root, "PGSSLROOTCERT").map(|r| match r.as_str() {
        "system" => RootCert::System,
        _ => RootCert::File(PathBuf::from(r)),
    });
    let params = TlsParams { mode, root_cert, client_cert: pick(cert, "PGSSLCERT").map(PathBuf::from), client_key: pick(key, "PGSSLKEY").map(PathBuf::from) };
    Ok((rest, params))
}

/// `%XX` escapes of a query value.
fn percent_decode(v: &str) -> Result<String, String> {
    let b = v.as_bytes();
    let mut out = Vec::with_capacity(b.len());
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'%' {
            let hex = v.get(i + 1..i + 3).and_then(|h| u8::from_str_radix(h, 16).ok());
            out.push(hex.ok_or_else(|| format!("bad %-escape in `{v}`"))?);
            i += 3;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    String::from_utf8(out).map_err(|_| format!("`{v}` is not UTF-8 once unescaped"))
}

/// The TLS set-up of one URL: the crate's mode and the connector.
#[derive(Clone)]
pub struct Tls {
    pub params: TlsParams,
    /// The root file in use (given or the default), for messages.
    pub root_in_use: Option<RootCert>,
    connector: MakeRustlsConnect,
}

impl Tls {
    /// Reads the certificate files and builds the connector; `tcp`: whether
    /// any host is reached over TCP (a unix socket never uses TLS, and then
    /// no file is needed).
    pub fn new(params: TlsParams, tcp: bool) -> Result<Tls, String> {
        // ring is deprecated in rustls 0.23.48 for lacking post-quantum key
        // exchange; aws-lc-rs has it but is a long C build. PostgreSQL on
        // OpenSSL 3.0-3.4 offers no post-quantum group either.
        #[allow(deprecated)]
        let provider = Arc::new(rustls::crypto::ring::default_provider());
        let wanted = tcp && params.mode != SslMode::Disable;
        let root_in_use = match (&params.root_cert, wanted) {
            (_, false) => None,
            (Some(r), true) => Some(r.clone()),
            (None, true) => default_file("root.crt").filter(|p| p.exists()).map(RootCert::File),
        };
        let verify = wanted && matches!(params.mode, SslMode::VerifyCa | SslMode::VerifyFull);
        if verify && root_in_use.is_none() {
            let default = default_file("root.crt").map(|p| p.display().to_string()).unwrap_or_else(|| "~/.postgresql/root.crt".into());
            return Err(format!(
                "sslmode={} needs the CA certificate that signed the server's: give sslrootcert=FILE (or sslrootcert=system for the system's trusted roots); {default} does not exist",
                params.mode.as_str()
            ));
        }
        let verifier: Arc<dyn ServerCertVerifier> = match &root_in_use {
            None => Arc::new(AnyCertificate(provider.clone())),
            Some(root) => {
                let roots = Arc::new(load_roots(root)?);
                let webpki = WebPkiServerVerifier::builder_with_provider(roots, provider.clone()).build().map_err(|e| format!("sslrootcert: {e}"))?;
                match params.mode {
                    SslMode::VerifyFull => webpki,
                    _ => Arc::new(ChainOnly(webpki)),
                }
            }
        };
        let builder = ClientConfig::builder_with_provider(provider)
            .with_safe_default_protocol_versions()
            .map_err(|e| format!("TLS set-up: {e}"))?
            .dangerous()
            .with_custom_certificate_verifier(verifier);
        let config = match client_identity(&params, wanted)? {
            Some((certs, key)) => builder.with_client_auth_cert(certs, key).map_err(|e| format!("sslcert/sslkey: {e}"))?,
            None => builder.with_no_client_auth(),
        };
        Ok(Tls { params, root_in_use, connector: MakeRustlsConnect::new(config) })
    }

    /// The `postgres` crate's mode for this URL (`Disable` over unix sockets only).
    pub fn wire_mode(&self, tcp: bool) -> postgres::config::SslMode {
        match tcp {
            true => self.params.mode.wire(),
            false => postgres::config::SslMode::Disable,
        }
    }

    pub fn connector(&self) -> MakeRustlsConnect {
        self.connector.clone()
    }

    /// What was checked, for an error about the server's certificate.
    pub fn explain(&self, reason: &str) -> String {
        if !reason.contains("certificate") {
            return reason.to_string();
        }
        let against = match &self.root_in_use {
            Some(RootCert::File(p)) => format!("the CA certificate in {}", p.display()),
            Some(RootCert::System) => "the system's trusted roots".to_string(),
            None => "nothing (no sslrootcert)".to_string(),
        };
        let what = match self.params.mode {
            SslMode::VerifyFull => "chain and host name",
            _ => "chain",
        };
        format!("{reason} (sslmode={}: the server certificate's {what} checked against {against})", self.params.mode.as_str())
    }
}

/// `~/.postgresql/NAME`, libpq's default place for certificate files.
fn default_file(name: &str) -> Option<PathBuf> {
    std::env::var_os("HOME").map(|h| Path::new(&h).join(".postgresql").join(name))
}

fn load_roots(root: &RootCert) -> Result<RootCertStore, String> {
    let mut store = RootCertStore::empty();
    match root {
        RootCert::File(path) => {
            let certs = read_certs(path, "sslrootcert")?;
            let (added, _) = store.add_parsable_certificates(certs);
            if added == 0 {
                return Err(format!("sslrootcert {}: no usable CA certificate in it", path.display()));
            }
        }
        RootCert::System => {
            let found = rustls_native_certs::load_native_certs();
            let (added, _) = store.add_parsable_certificates(found.certs);
            if added == 0 {
                return Err("sslrootcert=system: no trusted root certificate found on this system".into());
            }
        }
    }
    Ok(store)
}

fn read_certs(path: &Path, what: &str) -> Result<Vec<CertificateDer<'static>>, String> {
    let bad = |e: &dyn std::fmt::Display| format!("{what} {}: {e}", path.display());
    let bytes = std::fs::read(path).map_err(|e| bad(&e))?;
    let certs: Vec<_> = CertificateDer::pem_slice_iter(&bytes).collect::<Result<_, _>>().map_err(|e| bad(&e))?;
    match certs.is_empty() {
        true => Err(bad(&"no PEM certificate in it")),
        false => Ok(certs),
    }
}

/// The client certificate and key: given, or libpq's defaults
/// (`~/.postgresql/postgresql.crt` and `.key`) when both exist.
#[allow(clippy::type_complexity)]
fn client_identity(params: &TlsParams, wanted: bool) -> Result<Option<(Vec<CertificateDer<'static>>, PrivateKeyDer<'static>)>, String> {
    if !wanted {
        return Ok(None);
    }
    let (cert, key) = match (&params.client_cert, &params.client_key) {
        (Some(c), Some(k)) => (c.clone(), k.clone()),
        (Some(c), None) => (c.clone(), c.with_extension("key")),
        (None, Some(_)) => return Err("sslkey without sslcert: give both".into()),
        (None, None) => match (default_file("postgresql.crt"), default_file("postgresql.key")) {
            (Some(c), Some(k)) if c.exists() && k.exists() => (c, k),
            _ => return Ok(None),
        },
    };
    let certs = read_certs(&cert, "sslcert")?;
    let key = PrivateKeyDer::from_pem_file(&key).map_err(|e| format!("sslkey {}: {e}", key.display()))?;
    Ok(Some((certs, key)))
}

/// libpq's require without a root certificate: encrypted, the server not
/// authenticated (the handshake's own signatures are still checked).
#[derive(Debug)]
struct AnyCertificate(Arc<CryptoProvider>);

impl ServerCertVerifier for AnyCertificate {
    fn verify_server_cert(&self, _: &CertificateDer<'_>, _: &[CertificateDer<'_>], _: &ServerName<'_>, _: &[u8], _: UnixTime) -> Result<ServerCertVerified, rustls::Error> {
        Ok(ServerCertVerified::assertion())
    }

    fn verify_tls12_signature(&self, message: &[u8], cert: &CertificateDer<'_>, dss: &DigitallySignedStruct) -> Result<HandshakeSignatureValid, rustls::Error> {
        rustls::crypto::verify_tls12_signature(message, cert, dss, &self.0.signature_verification_algorithms)
    }

    fn verify_tls13_signature(&self, message: &[u8], cert: &CertificateDer<'_>, dss: &DigitallySignedStruct) -> Result<HandshakeSignatureValid, rustls::Error> {
        rustls::crypto::verify_tls13_signature(message, cert, dss, &self.0.signature_verification_algorithms)
    }

    fn supported_verify_schemes(&self) -> Vec<SignatureScheme> {
        self.0.signature_verification_algorithms.supported_schemes()
    }
}

/// verify-ca: the chain up to a trusted root, any host name.
#[derive(Debug)]
struct ChainOnly(Arc<WebPkiServerVerifier>);

impl ServerCertVerifier for ChainOnly {
    fn verify_server_cert(
        &self,
        end_entity: &CertificateDer<'_>,
        intermediates: &[CertificateDer<'_>],
        server_name: &ServerName<'_>,
        ocsp: &[u8],
        now: UnixTime,
    ) -> Result<ServerCertVerified, rustls::Error> {
        // webpki checks the chain first and the name last, so a name error means the chain was good
        match self.0.verify_server_cert(end_entity, intermediates, server_name, ocsp, now) {
            Err(rustls::Error::InvalidCertificate(CertificateError::NotValidForName | CertificateError::NotValidForNameContext { .. })) => Ok(ServerCertVerified::assertion()),
            r => r,
        }
    }

    fn verify_tls12_signature(&self, message: &[u8], cert: &CertificateDer<'_>, dss: &DigitallySignedStruct) -> Result<HandshakeSignatureValid, rustls::Error> {
        self.0.verify_tls12_signature(message, cert, dss)
    }

    fn verify_tls13_signature(&self, message: &[u8], cert: &CertificateDer<'_>, dss: &DigitallySignedStruct) -> Result<HandshakeSignatureValid, rustls::Error> {
        self.0.verify_tls13_signature(message, cert, dss)
    }

    fn supported_verify_schemes(&self) -> Vec<SignatureScheme> {
        self.0.supported_verify_schemes()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn no_env(_: &str) -> Option<String> {
        None
    }

    #[test]
    fn tls_parameters_are_taken_out_of_the_url() {
        let (rest, p) = split_url("postgresql://u:pw@db.lan/vat?sslmode=verify-full&application_name=x&sslrootcert=%2Fetc%2Fca.pem&sslcert=/c.crt", no_env).unwrap();
        assert_eq!(rest, "postgresql://u:pw@db.lan/vat?application_name=x");
        assert_eq!(p.mode, SslMode::VerifyFull);
        assert_eq!(p.root_cert, Some(RootCert::File("/etc/ca.pem".into())));
        assert_eq!(p.client_cert, Some(PathBuf::from("/c.crt")));
        assert_eq!(p.client_key, None);
        let (rest, p) = split_url("postgresql://db.lan/vat?sslmode=require", no_env).unwrap();
        assert_eq!((rest.as_str(), p.mode, p.root_cert), ("postgresql://db.lan/vat", SslMode::Require, None));
        assert_eq!(split_url("postgresql://db.lan/vat?sslrootcert=system", no_env).unwrap().1.root_cert, Some(RootCert::System));
    }

    #[test]
    fn the_url_wins_over_the_environment_and_the_default_is_prefer() {
        let env = |k: &str| (k == "PGSSLMODE").then(|| "verify-ca".to_string());
        assert_eq!(split_url("postgresql://h/d", env).unwrap().1.mode, SslMode::VerifyCa);
        assert_eq!(split_url("postgresql://h/d?sslmode=disable", env).unwrap().1.mode, SslMode::Disable);
        assert_eq!(split_url("postgresql://h/d", no_env).unwrap().1.mode, SslMode::Prefer);
    }

    #[test]
    fn bad_tls_parameters_are_refused_clearly() {
        let e = split_url("postgresql://h/d?sslmode=verify_full", no_env).unwrap_err();
        assert!(e.contains("unknown sslmode `verify_full`") && e.contains("verify-full"), "{e}");
        assert!(split_url("postgresql://h/d?sslrootcert=%zz", no_env).unwrap_err().contains("bad %-escape"));
        let p = split_url("postgresql://h/d?sslmode=verify-full&sslrootcert=/nonexistent/ca.pem", no_env).unwrap().1;
        let e = Tls::new(p, true).err().unwrap();
        assert!(e.contains("sslrootcert /nonexistent/ca.pem") && e.contains("No such file"), "{e}");
        let dir = tempfile::tempdir().unwrap();
        let junk = dir.path().join("junk.pem");
        std::fs::write(&junk, "not a certificate").unwrap();
        let p = TlsParams { mode: SslMode::VerifyCa, root_cert: Some(RootCert::File(junk)), client_cert: None, client_key: None };
        let e = Tls::new(p, true).err().unwrap();
        assert!(e.contains("no PEM certificate"), "{e}");
        let p = TlsParams { mode: SslMode::Require, root_cert: None, client_cert: None, client_key: Some("/k.key".into()) };
        assert!(Tls::new(p, true).err().unwrap().contains("sslkey without sslcert"));
    }

    #[test]
    fn verify_modes_need_a_root_certificate_but_not_over_a_unix_socket() {
        let p = TlsParams { mode: SslMode::VerifyFull, root_cert: None, client_cert: None, client_key: None };
        let home = std::env::var_os("HOME").map(PathBuf::from);
        if home.is_none_or(|h| !h.join(".postgresql/root.crt").exists()) {
            let e = Tls::new(p.clone(), true).err().unwrap();
            assert!(e.contains("sslmode=verify-full needs the CA certificate") && e.contains("sslrootcert=FILE"), "{e}");
        }
        let t = Tls::new(p, false).unwrap();
        assert_eq!(t.wire_mode(false), postgres::config::SslMode::Disable);
        let t = Tls::new(TlsParams { mode: SslMode::Allow, root_cert: None, client_cert: None, client_key: None }, true).unwrap();
        assert_eq!(t.wire_mode(true), postgres::config::SslMode::Prefer);
    }
}

//! Where a gallery lives, from the `gallery` parameter: a path is an SQLite
//! file, a `postgresql://` (or `postgres://`) URL is a PostgreSQL database.
//! The URL is libpq's (user, password, host or a unix-socket `host=` query
//! parameter, port, database, options) parsed by the `postgres` crate, the
//! password from `PGPASSWORD` when the URL has none, libpq's TLS parameters
//! by `tls`; the password is never shown: `Display`, `Debug` and every message built from
//! a URL go through `PgUrl::redacted` or `PgUrl::scrub`.

use std::path::PathBuf;
use std::time::Duration;

use super::GalleryError;

/// How long a start-up connection may take before it is reported as
/// unreachable (a URL's own `connect_timeout` wins).
pub const CONNECT_TIMEOUT: Duration = Duration::from_secs(5);

/// The store a `gallery` value names.
#[derive(Debug, Clone)]
pub enum Location {
    Sqlite(PathBuf),
    Postgres(PgUrl),
}

impl Location {
    /// `postgresql://…` and `postgres://…` are PostgreSQL; anything else is a path.
    pub fn parse(s: &str) -> Result<Location, GalleryError> {
        if is_postgres_url(s) {
            return Ok(Location::Postgres(PgUrl::parse(s)?));
        }
        Ok(Location::Sqlite(PathBuf::from(s)))
    }
}

/// Whether `s` names a PostgreSQL database rather than a file.
pub fn is_postgres_url(s: &str) -> bool {
    s.starts_with("postgresql://") || s.starts_with("postgres://")
}

/// A PostgreSQL URL: the client configuration, and its text with the password
/// replaced by `***` (the only form shown).
#[derive(Clone)]
pub struct PgUrl {
    config: postgres::Config,
    redacted: String,
    password: Option<String>,
    tls: super::tls::Tls,
}

impl std::fmt::Display for PgUrl {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.redacted)
    }
}

impl std::fmt::Debug for PgUrl {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "PgUrl({})", self.redacted)
    }
}

impl PgUrl {
    pub fn parse(s: &str) -> Result<PgUrl, GalleryError> {
        let redacted = redact(s);
        let mut password = password_of(s);
        let scrub = |m: String| match &password {
            Some(p) if !p.is_empty() => m.replace(p.as_str(), "***"),
            _ => m,
        };
        let bad = |reason: String| GalleryError::BadUrl { url: redacted.clone(), reason };
        let (rest, tls_params) = super::tls::split_url(s, |k| std::env::var(k).ok()).map_err(|r| bad(scrub(r)))?;
        let mut config: postgres::Config = rest.parse().map_err(|e: postgres::Error| bad(scrub(error_chain(&e))))?;
        // libpq's PGPASSWORD, for a URL without a password (a ROS parameter is readable by peers)
        if config.get_password().is_none() {
            if let Some(p) = std::env::var("PGPASSWORD").ok().filter(|p| !p.is_empty()) {
                config.password(p.as_str());
                password = Some(p);
            }
        }
        if config.get_connect_timeout().is_none() {
            config.connect_timeout(CONNECT_TIMEOUT);
        }
        if config.get_application_name().is_none() {
            config.application_name("vat-cmr");
        }
        // a unix socket never uses TLS (libpq ignores sslmode there)
        let tcp = !config.get_hostaddrs().is_empty() || config.get_hosts().iter().any(|h| matches!(h, postgres::config::Host::Tcp(_)));
        let tls = super::tls::Tls::new(tls_params, tcp).map_err(|reason| GalleryError::Tls { url: redacted.clone(), reason })?;
        config.ssl_mode(tls.wire_mode(tcp));
        Ok(PgUrl { config, redacted, password, tls })
    }

    pub fn config(&self) -> &postgres::Config {
        &self.config
    }

    /// Its TLS set-up (sslmode and the certificates, read at parse).
    pub fn tls(&self) -> &super::tls::Tls {
        &self.tls
    }

    /// The URL with its password replaced by `***`.
    pub fn redacted(&self) -> &str {
        &self.redacted
    }

    /// Where it connects: `/run/pg (unix socket), port 5432` or `db.lan:5432`.
    pub fn host(&self) -> String {
        let ports = self.config.get_ports();
        let hosts: Vec<String> = self
            .config
            .get_hosts()
            .iter()
            .enumerate()
            .map(|(i, h)| {
                let port = ports.get(i).or(ports.first()).copied().unwrap_or(5432);
                match h {
                    postgres::config::Host::Tcp(name) => format!("{name}:{port}"),
                    postgres::config::Host::Unix(dir) => format!("{} (unix socket), port {port}", dir.display()),
                }
            })
            .collect();
        match hosts.is_empty() {
            true => "localhost:5432 (no host given)".to_string(),
            false => hosts.join(", "),
        }
    }

    /// `message` with the password (if it appears) replaced by `***`.
    pub fn scrub(&self, message: &str) -> String {
        match &self.password {
            Some(p) if !p.is_empty() => message.replace(p.as_str(), "***"),
            _ => message.to_string(),
        }
    }
}

/// An error and its sources, `: `-separated.
fn error_chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut src = e.source();
    while let Some(c) = src {
        s = format!("{s}: {c}");
        src = c.source();
    }
    s
}

/// The password of a URL: after `user:` in the authority, or a `password=` query parameter.
fn password_of(url: &str) -> Option<String> {
    let (_, rest) = url.split_once("://")?;
    let authority = &rest[..rest.find(['/', '?']).unwrap_or(rest.len())];
    if let Some((userinfo, _)) = authority.rsplit_once('@') {
        if let Some((_, p)) = userinfo.split_once(':') {
            return Some(p.to_string());
        }
    }
    let query = rest.split_once('?')?.1;
    query.split('&').find_map(|kv| kv.strip_prefix("password=")).map(str::to_string)
}

/// `url` with the password in the authority and in a `password=` query
/// parameter replaced by `***`.
pub fn redact(url: &str) -> String {
    let Some((scheme, rest)) = url.split_once("://") else { return url.to_string() };
    let end = rest.find(['/', '?']).unwrap_or(rest.len());
    let (authority, tail) = rest.split_at(end);
    let authority = match authority.rsplit_once('@') {
        Some((userinfo, hosts)) => match userinfo.split_once(':') {
            Some((user, _)) => format!("{user}:***@{hosts}"),
            None => authority.to_string(),
        },
        None => authority.to_string(),
    };
    let tail = match tail.split_once('?') {
        Some((path, query)) => {
            let q: Vec<String> = query.split('&').map(|kv| if kv.starts_with("password=") { "password=***".to_string() } else { kv.to_string() }).collect();
            format!("{path}?{}", q.join("&"))
        }
        None => tail.to_string(),
    };
    format!("{scheme}://{authority}{tail}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passwords_are_redacted_everywhere() {
        let u = PgUrl::parse("postgresql://robot:s3cret@/vat?host=/tmp/pgsock&port=5433").unwrap();
        assert_eq!(u.to_string(), "postgresql://robot:***@/vat?host=/tmp/pgsock&port=5433");
        assert!(!format!("{u:?}").contains("s3cret"));
        assert_eq!(u.host(), "/tmp/pgsock (unix socket), port 5433");
        assert_eq!(u.scrub("bad s3cret here"), "bad *** here");
        let q = PgUrl::parse("postgres://robot@db.lan:6000/vat?password=hunter2&application_name=x").unwrap();
        assert_eq!(q.redacted(), "postgres://robot@db.lan:6000/vat?password=***&application_name=x");
        assert_eq!(q.host(), "db.lan:6000");
        assert_eq!(q.scrub("hunter2"), "***");
        assert!(matches!(Location::parse("robot.db").unwrap(), Location::Sqlite(_)));
        assert!(matches!(Location::parse("postgresql://a@h/db").unwrap(), Location::Postgres(_)));
        let t = PgUrl::parse("postgresql://a@h/db?sslmode=require&application_name=y").unwrap();
        assert_eq!(t.config().get_ssl_mode(), postgres::config::SslMode::Require);
        assert_eq!(t.config().get_application_name(), Some("y"));
        assert_eq!(t.redacted(), "postgresql://a@h/db?sslmode=require&application_name=y");
        let unix = PgUrl::parse("postgresql://a@/db?host=/tmp/s&sslmode=require").unwrap();
        assert_eq!(unix.config().get_ssl_mode(), postgres::config::SslMode::Disable, "a unix socket never uses TLS");
    }

    #[test]
    fn a_bad_url_is_refused_without_its_password() {
        let e = PgUrl::parse("postgresql://robot:pw123@host:notaport/vat").unwrap_err().to_string();
        assert!(e.contains("postgresql://robot:***@host:notaport/vat") && !e.contains("pw123"), "{e}");
        let e = PgUrl::parse("postgresql://robot:pw123@host/vat?sslmode=bogus").unwrap_err().to_string();
        assert!(e.contains("unknown sslmode `bogus`") && !e.contains("pw123"), "{e}");
        let e = PgUrl::parse("postgresql://robot:pw123@host/vat?sslmode=verify-full&sslrootcert=/nonexistent/pw123.pem").unwrap_err().to_string();
        assert!(e.contains("sslrootcert") && e.contains("postgresql://robot:***@host") && !e.contains("pw123@"), "{e}");
    }
}

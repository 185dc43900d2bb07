#!/usr/bin/env bash
# The PostgreSQL server binaries the fleet tests start a throwaway server
# with (tests/integration/util/pg.rs: initdb + pg_ctl on a unix socket in a
# temp dir). Debian's packages put them in /usr/lib/postgresql/<major>/bin;
# VAT_CMR_PG_BIN overrides. When none is found and we are root with apt-get
# (a clean CI machine), this installs Debian's `postgresql` package (the
# package registry is the only network CI has). The tests run the server as
# the `postgres` user when they run as root (initdb refuses root), and
# `runuser` (util-linux) switches to it. The TLS tests need the `openssl`
# command (installed here when missing).
set -euo pipefail

found() {
  if [ -n "${VAT_CMR_PG_BIN:-}" ]; then
    [ -x "$VAT_CMR_PG_BIN/initdb" ] && [ -x "$VAT_CMR_PG_BIN/pg_ctl" ]
    return
  fi
  ls /usr/lib/postgresql/*/bin/initdb >/dev/null 2>&1
}

# apt_install PACKAGE WHAT: install Debian's PACKAGE as root, else say what is missing and stop
apt_install() {
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null; then
    echo "installing $2 (apt-get install $1)"
    DEBIAN_FRONTEND=noninteractive apt-get update -q
    DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends "$1"
  else
    echo "no $2: install Debian's $1 package${3:+ ($3)}" >&2
    exit 1
  fi
}

found || apt_install postgresql "PostgreSQL server binaries" "or set VAT_CMR_PG_BIN to a directory with initdb and pg_ctl"
# the TLS tests make their certificates with the openssl command (the
# postgresql package depends on it through ssl-cert; a server installed
# otherwise may lack it)
command -v openssl >/dev/null || apt_install openssl "openssl command" "the TLS tests make certificates with it"
if [ "$(id -u)" = 0 ] && ! id postgres >/dev/null 2>&1; then
  useradd --system --no-create-home --shell /usr/sbin/nologin postgres
fi
ls -d /usr/lib/postgresql/*/bin 2>/dev/null | tail -1 || true

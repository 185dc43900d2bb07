//! The gallery's schema and its version, in SQLite (`CREATE`) and in
//! PostgreSQL (`PG_CREATE`: the same tables, plus the change log and the
//! entry id sequence a fleet's nodes share). Bump `SCHEMA_VERSION` on any
//! change; a gallery with a newer version is refused, not guessed at.

pub const SCHEMA_VERSION: i64 = 1;

pub const CREATE: &str = "
CREATE TABLE schema_version (version INTEGER NOT NULL);
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
-- the bundles the embeddings come from, with the sha256 of every file
CREATE TABLE bundles (
    name TEXT PRIMARY KEY,
    embedding_dim INTEGER NOT NULL,
    files_sha256 TEXT NOT NULL -- JSON object: file name -> hex sha256
);
-- one embedding space side: a modality or fused pair in one bundle
CREATE TABLE sides (
    id INTEGER PRIMARY KEY,
    bundle TEXT NOT NULL REFERENCES bundles(name),
    side TEXT NOT NULL,
    dim INTEGER NOT NULL,
    UNIQUE (bundle, side)
);
-- the retrieval side of each configuration the gallery serves
CREATE TABLE configurations (
    name TEXT PRIMARY KEY,
    side_id INTEGER NOT NULL REFERENCES sides(id)
);
CREATE TABLE entries (
    id INTEGER PRIMARY KEY,
    object_id TEXT NOT NULL,
    label INTEGER NOT NULL,
    sample_index INTEGER,
    vision_png BLOB NOT NULL,
    touch_png BLOB NOT NULL,
    audio_wav BLOB NOT NULL
);
CREATE TABLE embeddings (
    entry_id INTEGER NOT NULL REFERENCES entries(id),
    side_id INTEGER NOT NULL REFERENCES sides(id),
    vector BLOB NOT NULL, -- dim little-endian f32
    PRIMARY KEY (entry_id, side_id)
) WITHOUT ROWID;
";

/// The PostgreSQL schema: `CREATE`'s tables in PostgreSQL types, plus
/// `changes` (every enrolment and removal in commit order, which each node
/// follows from the sequence number it has loaded) and `entry_ids` (ids are
/// never reused, whichever node gives them).
pub const PG_CREATE: &str = "
CREATE TABLE schema_version (version BIGINT NOT NULL);
CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE bundles (
    name TEXT PRIMARY KEY,
    embedding_dim BIGINT NOT NULL,
    files_sha256 TEXT NOT NULL -- JSON object: file name -> hex sha256
);
CREATE TABLE sides (
    id BIGINT PRIMARY KEY,
    bundle TEXT NOT NULL REFERENCES bundles(name),
    side TEXT NOT NULL,
    dim BIGINT NOT NULL,
    UNIQUE (bundle, side)
);
CREATE TABLE configurations (
    name TEXT PRIMARY KEY,
    side_id BIGINT NOT NULL REFERENCES sides(id)
);
CREATE SEQUENCE entry_ids;
CREATE TABLE entries (
    id BIGINT PRIMARY KEY,
    object_id TEXT NOT NULL,
    label BIGINT NOT NULL,
    sample_index BIGINT,
    vision_png BYTEA NOT NULL,
    touch_png BYTEA NOT NULL,
    audio_wav BYTEA NOT NULL
);
-- an enrolment counts its object's entries for the per-object cap
CREATE INDEX entries_object_id ON entries (object_id);
CREATE TABLE embeddings (
    entry_id BIGINT NOT NULL REFERENCES entries(id),
    side_id BIGINT NOT NULL REFERENCES sides(id),
    vector BYTEA NOT NULL, -- dim little-endian f32
    PRIMARY KEY (entry_id, side_id)
);
CREATE TABLE changes (
    seq BIGSERIAL PRIMARY KEY,
    kind TEXT NOT NULL CHECK (kind IN ('enrol', 'remove')),
    entry_id BIGINT NOT NULL,
    at TIMESTAMPTZ NOT NULL DEFAULT clock_timestamp()
);
";

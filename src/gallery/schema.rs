//! The gallery's SQLite schema and its version. Bump `SCHEMA_VERSION` on any
//! change; a file with a newer version is refused, not guessed at.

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

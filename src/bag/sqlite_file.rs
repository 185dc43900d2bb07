//! Messages of one rosbag2 sqlite3 (`.db3`) file in log-time order. The
//! (timestamp, id, topic) index is read first (a few bytes per message), then
//! each message's data by its primary key, so memory stays small and no
//! statement outlives its connection.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use rusqlite::{Connection, OpenFlags};

use super::{BagError, RawMessage};

/// (topic, type name, serialization format) of a topic row, shared by its messages.
type TopicNames = (Arc<str>, Arc<str>, Arc<str>);

pub struct Db3Messages {
    path: PathBuf,
    connection: Connection,
    topics: HashMap<i64, TopicNames>,
    index: std::vec::IntoIter<(i64, i64, i64)>,
    failed: bool,
}

impl Db3Messages {
    pub fn open(path: &Path) -> Result<Self, BagError> {
        let sqlite = |source| BagError::Sqlite { path: path.to_path_buf(), source };
        if !path.is_file() {
            return Err(BagError::MissingStorageFile { path: path.to_path_buf() });
        }
        let connection = Connection::open_with_flags(
            path,
            OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX,
        )
        .map_err(sqlite)?;
        let mut topics = HashMap::new();
        {
            let mut statement = connection
                .prepare("SELECT id, name, type, serialization_format FROM topics")
                .map_err(sqlite)?;
            let rows = statement
                .query_map([], |row| {
                    Ok((row.get::<_, i64>(0)?, row.get::<_, String>(1)?, row.get::<_, String>(2)?, row.get::<_, String>(3)?))
                })
                .map_err(sqlite)?;
            for row in rows {
                let (id, name, type_name, format) = row.map_err(sqlite)?;
                topics.insert(id, (name.into(), type_name.into(), format.into()));
            }
        }
        let index = {
            let mut statement = connection
                .prepare("SELECT timestamp, id, topic_id FROM messages ORDER BY timestamp, id")
                .map_err(sqlite)?;
            let rows = statement
                .query_map([], |row| Ok((row.get::<_, i64>(0)?, row.get::<_, i64>(1)?, row.get::<_, i64>(2)?)))
                .map_err(sqlite)?;
            rows.collect::<Result<Vec<_>, _>>().map_err(sqlite)?
        };
        Ok(Db3Messages { path: path.to_path_buf(), connection, topics, index: index.into_iter(), failed: false })
    }

    fn load(&self, id: i64) -> Result<Vec<u8>, rusqlite::Error> {
        let mut statement = self.connection.prepare_cached("SELECT data FROM messages WHERE id = ?1")?;
        statement.query_row([id], |row| row.get::<_, Vec<u8>>(0))
    }
}

impl Iterator for Db3Messages {
    type Item = Result<RawMessage, BagError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed {
            return None;
        }
        let (timestamp, id, topic_id) = self.index.next()?;
        let data = match self.load(id) {
            Ok(data) => data,
            Err(source) => {
                self.failed = true;
                return Some(Err(BagError::Sqlite { path: self.path.clone(), source }));
            }
        };
        let (topic, type_name, encoding) = self
            .topics
            .get(&topic_id)
            .cloned()
            .unwrap_or_else(|| (format!("<unknown topic id {topic_id}>").into(), "".into(), "".into()));
        Some(Ok(RawMessage { topic, type_name, encoding, log_time_ns: timestamp.max(0) as u64, data }))
    }
}

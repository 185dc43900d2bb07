//! Opening a bag (directory or single file) and iterating its messages across
//! all its storage files in log-time order.

use std::io::Read;
use std::path::{Path, PathBuf};

use super::mcap_file::McapMessages;
use super::metadata::{self, BagInfo, Compression};
use super::order::LogTimeOrder;
use super::sqlite_file::Db3Messages;
use super::{BagError, RawMessage, SensorMessages};

/// Reading options; `Default` suits real bags.
#[derive(Debug, Clone)]
pub struct ReadOptions {
    /// Bytes of messages held to put them into log-time order (see [`LogTimeOrder`]).
    pub reorder_window_bytes: usize,
    /// Largest record, chunk or decompressed message accepted; bounds what a
    /// corrupt length field can make the reader allocate.
    pub record_length_limit: usize,
}

impl Default for ReadOptions {
    fn default() -> Self {
        ReadOptions { reorder_window_bytes: 64 << 20, record_length_limit: 256 << 20 }
    }
}

impl ReadOptions {
    pub fn with_reorder_window_bytes(mut self, bytes: usize) -> Self {
        self.reorder_window_bytes = bytes;
        self
    }
    pub fn with_record_length_limit(mut self, bytes: usize) -> Self {
        self.record_length_limit = bytes;
        self
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Storage {
    Mcap,
    Sqlite3,
}

/// An opened bag: its storage files and, for a directory, its metadata.
#[derive(Debug, Clone)]
pub struct Bag {
    pub path: PathBuf,
    /// `None` for a single `.mcap`/`.db3` file.
    pub info: Option<BagInfo>,
    pub storage: Storage,
    pub files: Vec<PathBuf>,
    compression: Compression,
    options: ReadOptions,
}

const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";
const SQLITE_MAGIC: &[u8] = b"SQLite format 3\0";

impl Bag {
    pub fn open(path: &Path) -> Result<Self, BagError> {
        Self::open_with(path, ReadOptions::default())
    }

    pub fn open_with(path: &Path, options: ReadOptions) -> Result<Self, BagError> {
        let io = |source| BagError::Io { path: path.to_path_buf(), source };
        let meta = std::fs::metadata(path).map_err(io)?;
        if meta.is_dir() {
            return Self::open_dir(path, options);
        }
        let storage = sniff(path)?;
        Ok(Bag {
            path: path.to_path_buf(),
            info: None,
            storage,
            files: vec![path.to_path_buf()],
            compression: Compression::None,
            options,
        })
    }

    fn open_dir(dir: &Path, options: ReadOptions) -> Result<Self, BagError> {
        let info = metadata::read(dir)?;
        let storage = match info.storage_identifier.as_str() {
            "mcap" => Storage::Mcap,
            "sqlite3" => Storage::Sqlite3,
            other => return Err(BagError::UnsupportedStorage { storage: other.to_string() }),
        };
        let compression = info.compression()?;
        if info.relative_file_paths.is_empty() {
            return Err(BagError::NoStorageFiles { dir: dir.to_path_buf() });
        }
        let mut files = Vec::new();
        for relative in &info.relative_file_paths {
            let file = dir.join(relative);
            if !file.is_file() {
                return Err(BagError::MissingStorageFile { path: file });
            }
            files.push(file);
        }
        Ok(Bag { path: dir.to_path_buf(), info: Some(info), storage, files, compression, options })
    }

    /// All messages in log-time order (within the reorder window). An error in one
    /// storage file is yielded, then reading goes on with the next file.
    pub fn messages(&self) -> Messages {
        self.messages_with(1)
    }

    /// [`Bag::messages`], reading indexed MCAP files with `threads` chunk readers.
    fn messages_with(&self, threads: usize) -> Messages {
        let sources = FileSources {
            files: self.files.clone().into_iter(),
            storage: self.storage,
            record_length_limit: self.options.record_length_limit,
            threads,
            current: None,
        };
        Messages {
            inner: LogTimeOrder::new(sources, self.options.reorder_window_bytes),
            compression: self.compression,
            record_length_limit: self.options.record_length_limit,
            path: self.path.clone(),
        }
    }

    /// [`Bag::messages`] read (and decompressed) on a background thread, up to
    /// `ahead_bytes` of payload ahead of the consumer: reading overlaps with
    /// whatever the caller does with each message (decoding, retrieval).
    /// Indexed MCAP files are read by two chunk readers side by side
    /// (`mcap_parallel`: chunk CRCs checked, not the data-section CRC).
    pub fn messages_read_ahead(&self, ahead_bytes: usize) -> ReadAhead {
        ReadAhead::spawn(self.messages_with(2), ahead_bytes)
    }

    /// The messages of the types the node consumes, decoded; others are counted.
    pub fn sensor_messages(&self) -> SensorMessages<Messages> {
        SensorMessages::new(self.messages())
    }
}

/// Tells an MCAP from a sqlite3 file by its first bytes.
fn sniff(path: &Path) -> Result<Storage, BagError> {
    let mut head = [0u8; 16];
    let mut file = std::fs::File::open(path).map_err(|source| BagError::Io { path: path.to_path_buf(), source })?;
    let n = read_up_to(&mut file, &mut head).map_err(|source| BagError::Io { path: path.to_path_buf(), source })?;
    if head[..n].starts_with(MCAP_MAGIC) {
        Ok(Storage::Mcap)
    } else if head[..n].starts_with(SQLITE_MAGIC) {
        Ok(Storage::Sqlite3)
    } else {
        Err(BagError::UnknownFormat { path: path.to_path_buf() })
    }
}

fn read_up_to(file: &mut std::fs::File, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut filled = 0;
    while filled < buf.len() {
        match file.read(&mut buf[filled..])? {
            0 => break,
            n => filled += n,
        }
    }
    Ok(filled)
}

type FileMessages = Box<dyn Iterator<Item = Result<RawMessage, BagError>> + Send>;

/// The storage files one after another (rosbag2 splits files by time, so their
/// concatenation is in order up to the reorder window).
struct FileSources {
    files: std::vec::IntoIter<PathBuf>,
    storage: Storage,
    record_length_limit: usize,
    /// Chunk reader threads for indexed MCAP files (1: the linear reader).
    threads: usize,
    current: Option<FileMessages>,
}

impl Iterator for FileSources {
    type Item = Result<RawMessage, BagError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(current) = &mut self.current {
                match current.next() {
                    Some(item) => return Some(item),
                    None => self.current = None,
                }
            }
            let file = self.files.next()?;
            let opened = match self.storage {
                Storage::Mcap if self.threads > 1 => match super::mcap_parallel::ParallelMcap::open(&file, self.threads) {
                    Ok(Some(p)) => Ok(Box::new(p) as FileMessages),
                    Ok(None) => McapMessages::open(&file, self.record_length_limit).map(|m| Box::new(m) as FileMessages),
                    Err(e) => Err(e),
                },
                Storage::Mcap => McapMessages::open(&file, self.record_length_limit).map(|m| Box::new(m) as FileMessages),
                Storage::Sqlite3 => Db3Messages::open(&file).map(|m| Box::new(m) as FileMessages),
            };
            match opened {
                Ok(source) => self.current = Some(source),
                Err(e) => return Some(Err(e)),
            }
        }
    }
}

/// The messages of a bag in log-time order (see [`Bag::messages`]).
pub struct Messages {
    inner: LogTimeOrder<FileSources>,
    compression: Compression,
    record_length_limit: usize,
    path: PathBuf,
}

impl Messages {
    /// Messages yielded out of log-time order because the reorder window was too small.
    pub fn late_messages(&self) -> u64 {
        self.inner.late_messages()
    }

    fn decompress(&self, message: &mut RawMessage) -> Result<(), BagError> {
        let bad = |reason: String| BagError::BadMessageCompression {
            path: self.path.clone(),
            topic: message.topic.to_string(),
            log_time_ns: message.log_time_ns,
            reason,
        };
        let mut out = Vec::new();
        let limit = self.record_length_limit as u64;
        zstd::stream::read::Decoder::new(&message.data[..])
            .and_then(|decoder| decoder.take(limit + 1).read_to_end(&mut out))
            .map_err(|e| bad(e.to_string()))?;
        if out.len() as u64 > limit {
            return Err(bad(format!("more than {limit} bytes decompressed")));
        }
        message.data = out;
        Ok(())
    }
}

impl Iterator for Messages {
    type Item = Result<RawMessage, BagError>;

    fn next(&mut self) -> Option<Self::Item> {
        let mut message = match self.inner.next()? {
            Ok(message) => message,
            Err(e) => return Some(Err(e)),
        };
        if self.compression == Compression::MessageZstd {
            if let Err(e) = self.decompress(&mut message) {
                return Some(Err(e));
            }
        }
        Some(Ok(message))
    }
}

/// Messages from a reader thread, in order; bounded by the payload bytes in flight.
pub struct ReadAhead {
    rx: std::sync::mpsc::Receiver<Result<RawMessage, BagError>>,
    budget: std::sync::Arc<(std::sync::Mutex<usize>, std::sync::Condvar)>,
    _reader: std::thread::JoinHandle<()>,
}

impl ReadAhead {
    fn spawn(mut messages: Messages, ahead_bytes: usize) -> ReadAhead {
        let (tx, rx) = std::sync::mpsc::channel();
        let budget = std::sync::Arc::new((std::sync::Mutex::new(0usize), std::sync::Condvar::new()));
        let b = budget.clone();
        let reader = std::thread::Builder::new()
            .name("vat-cmr-bag-reader".into())
            .spawn(move || {
                for m in messages.by_ref() {
                    let size = m.as_ref().map_or(0, |m| m.data.len());
                    {
                        let (lock, cv) = &*b;
                        let Ok(mut in_flight) = lock.lock() else { return };
                        while *in_flight > 0 && *in_flight + size > ahead_bytes {
                            in_flight = match cv.wait(in_flight) {
                                Ok(g) => g,
                                Err(_) => return,
                            };
                        }
                        *in_flight += size;
                    }
                    if tx.send(m).is_err() {
                        return; // the consumer is gone
                    }
                }
            })
            .expect("spawning the bag reader thread");
        ReadAhead { rx, budget, _reader: reader }
    }
}

impl Iterator for ReadAhead {
    type Item = Result<RawMessage, BagError>;

    fn next(&mut self) -> Option<Self::Item> {
        let m = self.rx.recv().ok()?;
        let size = m.as_ref().map_or(0, |m| m.data.len());
        let (lock, cv) = &*self.budget;
        if let Ok(mut in_flight) = lock.lock() {
            *in_flight = in_flight.saturating_sub(size);
        }
        cv.notify_one();
        Some(m)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn read_ahead_yields_the_same_messages_in_order() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("b");
        let mut w = crate::bag::BagWriter::create(&path, crate::bag::WriteOptions::default().with_chunk_size_bytes(16 * 1024)).unwrap();
        for i in 0..200u64 {
            w.write("/audio", 1_000 + i, &crate::wire::AudioData { data: vec![i as u8; 1000 + i as usize] }).unwrap();
        }
        w.finish().unwrap();
        let bag = Bag::open(&path).unwrap();
        // the read-ahead path takes the indexed, multi-threaded chunk reader here
        let chunked = super::super::mcap_parallel::ParallelMcap::open(&bag.files[0], 2).unwrap().expect("an indexed MCAP");
        assert_eq!(chunked.count(), 200);
        let direct: Vec<RawMessage> = bag.messages().collect::<Result<_, _>>().unwrap();
        // a budget smaller than one message still makes progress
        for ahead in [10, 64 * 1024, 1 << 30] {
            let ahead: Vec<RawMessage> = bag.messages_read_ahead(ahead).collect::<Result<_, _>>().unwrap();
            assert_eq!(ahead, direct);
        }
        assert_eq!(direct.len(), 200);
    }

    #[test]
    fn readers_can_move_to_another_thread() {
        fn is_send<T: Send>() {}
        is_send::<Messages>();
        is_send::<SensorMessages<Messages>>();
        is_send::<Bag>();
    }
}

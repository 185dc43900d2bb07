//! Reading an indexed MCAP file with several threads: the summary's chunk
//! index says where every chunk is, so workers decompress (and CRC-check)
//! chunks side by side while the consumer takes them back in file order.
//! Used for fast offline passes (`bag eval`); files without a usable summary
//! fall back to the linear reader. Unlike the linear reader this does not
//! check the data section's CRC (the chunks' own CRCs are checked), and it
//! errors at the end if the chunks hold fewer messages than the summary's
//! statistics count (e.g. messages outside chunks).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, Receiver};
use std::sync::Arc;

use super::{BagError, RawMessage};

/// Chunks each worker may run ahead of the consumer.
const AHEAD_CHUNKS: usize = 4;

type ChunkResult = Result<Vec<RawMessage>, BagError>;

pub struct ParallelMcap {
    path: PathBuf,
    workers: Vec<Receiver<ChunkResult>>,
    chunks: usize,
    next_chunk: usize,
    current: std::vec::IntoIter<RawMessage>,
    expected: Option<u64>,
    delivered: u64,
    done: bool,
}

impl ParallelMcap {
    /// `Ok(None)` when the file has no summary with a chunk index (read it linearly then).
    pub fn open(path: &Path, threads: usize) -> Result<Option<ParallelMcap>, BagError> {
        let file = std::fs::File::open(path).map_err(|source| BagError::Io { path: path.to_path_buf(), source })?;
        // SAFETY: the map is read-only and private to this reader; a bag being
        // rewritten underneath it is outside what any bag reader can defend against.
        let map = unsafe { memmap2::Mmap::map(&file) }.map_err(|source| BagError::Io { path: path.to_path_buf(), source })?;
        let map = Arc::new(map);
        let summary = match mcap::Summary::read(&map) {
            Ok(Some(s)) if !s.chunk_indexes.is_empty() => Arc::new(s),
            _ => return Ok(None),
        };
        let mut order: Vec<usize> = (0..summary.chunk_indexes.len()).collect();
        order.sort_by_key(|&i| summary.chunk_indexes[i].chunk_start_offset);
        let order = Arc::new(order);
        let threads = threads.clamp(1, order.len());
        let mut workers = Vec::with_capacity(threads);
        for k in 0..threads {
            let (tx, rx) = sync_channel::<ChunkResult>(AHEAD_CHUNKS);
            let (map, summary, order, file) = (map.clone(), summary.clone(), order.clone(), path.to_path_buf());
            std::thread::Builder::new()
                .name(format!("vat-cmr-mcap-{k}"))
                .spawn(move || {
                    let mut names: HashMap<u16, (Arc<str>, Arc<str>, Arc<str>)> = HashMap::new();
                    for j in (k..order.len()).step_by(threads) {
                        let index = &summary.chunk_indexes[order[j]];
                        let chunk = read_chunk(&map, &summary, index, &file, &mut names);
                        // Done with these pages: let them go, so resident memory stays
                        // at the chunks in flight rather than growing to the file size.
                        // SAFETY: a read-only private file mapping that is never written;
                        // dropped pages fault back in from the unchanged file if touched.
                        let _ = unsafe {
                            map.unchecked_advise_range(memmap2::UncheckedAdvice::DontNeed, index.chunk_start_offset as usize, index.chunk_length as usize)
                        };
                        let failed = chunk.is_err();
                        if tx.send(chunk).is_err() || failed {
                            return;
                        }
                    }
                })
                .map_err(|source| BagError::Io { path: path.to_path_buf(), source })?;
            workers.push(rx);
        }
        Ok(Some(ParallelMcap {
            path: path.to_path_buf(),
            workers,
            chunks: order.len(),
            next_chunk: 0,
            current: Vec::new().into_iter(),
            expected: summary.stats.as_ref().map(|s| s.message_count),
            delivered: 0,
            done: false,
        }))
    }
}

fn read_chunk(
    map: &[u8],
    summary: &mcap::Summary,
    index: &mcap::records::ChunkIndex,
    path: &Path,
    names: &mut HashMap<u16, (Arc<str>, Arc<str>, Arc<str>)>,
) -> ChunkResult {
    let mcap_err = |source| BagError::Mcap { path: path.to_path_buf(), source };
    let run = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| -> ChunkResult {
        let mut out = Vec::new();
        for m in summary.stream_chunk(map, index).map_err(mcap_err)? {
            let m = m.map_err(mcap_err)?;
            let (topic, type_name, encoding) = names
                .entry(m.channel.id)
                .or_insert_with(|| {
                    let type_name = m.channel.schema.as_ref().map(|s| s.name.as_str()).unwrap_or("");
                    (m.channel.topic.as_str().into(), type_name.into(), m.channel.message_encoding.as_str().into())
                })
                .clone();
            out.push(RawMessage { topic, type_name, encoding, log_time_ns: m.log_time, data: m.data.into_owned() });
        }
        Ok(out)
    }));
    run.unwrap_or_else(|panic| {
        let reason = panic.downcast_ref::<&str>().map(|s| s.to_string()).or_else(|| panic.downcast_ref::<String>().cloned()).unwrap_or_else(|| "unknown".into());
        Err(BagError::McapReaderPanic { path: path.to_path_buf(), reason })
    })
}

impl Iterator for ParallelMcap {
    type Item = Result<RawMessage, BagError>;

    fn next(&mut self) -> Option<Self::Item> {
        loop {
            if let Some(m) = self.current.next() {
                self.delivered += 1;
                return Some(Ok(m));
            }
            if self.done {
                return None;
            }
            if self.next_chunk == self.chunks {
                self.done = true;
                return match self.expected {
                    Some(expected) if expected != self.delivered => Some(Err(BagError::IndexMismatch { path: self.path.clone(), expected, got: self.delivered })),
                    _ => None,
                };
            }
            let worker = &self.workers[self.next_chunk % self.workers.len()];
            self.next_chunk += 1;
            match worker.recv() {
                Ok(Ok(msgs)) => self.current = msgs.into_iter(),
                Ok(Err(e)) => {
                    self.done = true;
                    return Some(Err(e));
                }
                Err(_) => {
                    self.done = true;
                    return Some(Err(BagError::McapReaderPanic { path: self.path.clone(), reason: "a chunk reader thread stopped".into() }));
                }
            }
        }
    }
}

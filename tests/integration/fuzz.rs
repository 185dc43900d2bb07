//! A bounded, seeded fuzzer for the CDR decoders and the MCAP reader, run by
//! `cargo test` (and so by CI) in a few seconds: mutated valid inputs must
//! give messages or typed errors, never a panic or an endless iteration.
//! `VAT_CMR_FUZZ_ITERS` scales the iteration counts, `VAT_CMR_FUZZ_SEED`
//! changes the seed; a failure prints the seed and the input to replay.
//! (The cargo-fuzz targets in fuzz/ cover the same code with coverage guidance.)

use std::io::Cursor;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;

use vat_cmr::bag::mcap_file::McapMessages;
use vat_cmr::bag::{BagWriter, SensorMessages, WriteOptions};
use vat_cmr::wire::*;

/// SplitMix64: small, seedable, good enough to pick mutations.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        if n == 0 { 0 } else { (self.next() % n as u64) as usize }
    }
}

fn env_u64(name: &str, default: u64) -> u64 {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn seed() -> u64 {
    env_u64("VAT_CMR_FUZZ_SEED", 0x5eed_c0de)
}

fn iterations(default: u64) -> u64 {
    default * env_u64("VAT_CMR_FUZZ_ITERS", 1).max(1)
}

/// One to four random edits of `input`: bit flips, interesting bytes, random u32
/// (hits length prefixes), truncation, insertion, deletion, splicing another input.
fn mutate(rng: &mut Rng, input: &[u8], other: &[u8]) -> Vec<u8> {
    let mut out = input.to_vec();
    for _ in 0..1 + rng.below(4) {
        let len = out.len();
        match rng.below(8) {
            0 if len > 0 => {
                let i = rng.below(len);
                out[i] ^= 1 << rng.below(8);
            }
            1 if len > 0 => {
                let i = rng.below(len);
                out[i] = [0x00, 0xff, 0x7f, 0x80, 0x01][rng.below(5)];
            }
            2 if len >= 4 => {
                let i = rng.below(len - 3);
                let value = [0u32, 1, 3, 4, 0x7fff_ffff, 0xffff_ffff, rng.next() as u32, (len as u32).wrapping_mul(2)]
                    [rng.below(8)];
                out[i..i + 4].copy_from_slice(&value.to_le_bytes());
            }
            3 => out.truncate(rng.below(len + 1)),
            4 => {
                let i = rng.below(len + 1);
                let n = 1 + rng.below(16);
                let bytes: Vec<u8> = (0..n).map(|_| rng.next() as u8).collect();
                out.splice(i..i, bytes);
            }
            5 if len > 0 => {
                let i = rng.below(len);
                let n = 1 + rng.below((len - i).min(64));
                out.drain(i..i + n);
            }
            6 if !other.is_empty() => {
                let cut = rng.below(len + 1);
                let from = rng.below(other.len());
                out.truncate(cut);
                out.extend_from_slice(&other[from..]);
            }
            _ => {
                let n = rng.below(64);
                out = (0..n).map(|_| rng.next() as u8).collect();
                if n >= 2 && rng.below(2) == 0 {
                    out[0] = 0;
                    out[1] = 1;
                }
            }
        }
    }
    out
}

/// Decodes `bytes` as every wire type; returns how many decoded.
fn decode_as_every_type(bytes: &[u8]) -> usize {
    fn one<T: WireMessage>(bytes: &[u8]) -> usize {
        let ok = cdr::decode::<T>(bytes);
        if let Ok(msg) = &ok {
            // Whatever decodes must encode again (and decode to itself).
            let again = cdr::encode(msg).expect("re-encode");
            let twice = cdr::decode::<T>(&again).expect("decode re-encoded");
            assert_eq!(cdr::encode(&twice).unwrap(), again);
        }
        ok.is_ok() as usize
    }
    one::<Time>(bytes)
        + one::<Header>(bytes)
        + one::<Image>(bytes)
        + one::<CompressedImage>(bytes)
        + one::<AudioData>(bytes)
        + one::<AudioDataStamped>(bytes)
        + one::<AudioInfo>(bytes)
        + one::<AudioClip>(bytes)
        + one::<Match>(bytes)
        + one::<RetrievalResult>(bytes)
        + one::<RetrieveRequest>(bytes)
        + one::<RetrieveResponse>(bytes)
        + one::<EnrollRequest>(bytes)
        + one::<EnrollResponse>(bytes)
        + one::<GalleryListRequest>(bytes)
        + one::<GalleryListResponse>(bytes)
        + one::<GalleryRemoveRequest>(bytes)
        + one::<GalleryRemoveResponse>(bytes)
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().take(512).map(|b| format!("{b:02x}")).collect()
}

#[test]
fn cdr_decoders_survive_mutated_messages() {
    let mut corpus = Vec::new();
    crate::util::samples::for_each_sample(|_, sample| corpus.push(sample.encode()));
    let mut rng = Rng(seed());
    let mut decoded = 0;
    for i in 0..iterations(20_000) {
        let input = &corpus[rng.below(corpus.len())];
        let other = &corpus[rng.below(corpus.len())];
        let bytes = mutate(&mut rng, input, other);
        match catch_unwind(AssertUnwindSafe(|| decode_as_every_type(&bytes))) {
            Ok(n) => decoded += n,
            Err(_) => panic!("CDR decode panicked (seed {:#x}, iteration {i}) on {}", seed(), hex(&bytes)),
        }
    }
    // The mutations must leave some inputs valid, or they would only test the header check.
    assert!(decoded > 1000, "only {decoded} mutated inputs decoded");
}

/// Small MCAP bags from this crate's writer in each chunk compression.
fn mcap_corpus() -> Vec<Vec<u8>> {
    let tmp = tempfile::tempdir().unwrap();
    let mut corpus = Vec::new();
    for (i, compression) in [Some(mcap::Compression::Zstd), Some(mcap::Compression::Lz4), None].into_iter().enumerate() {
        let dir = tmp.path().join(format!("b{i}"));
        let mut writer =
            BagWriter::create(&dir, WriteOptions::default().with_compression(compression).with_chunk_size_bytes(512)).unwrap();
        for t in 0..6u64 {
            writer.write("/audio", t * 10, &AudioData { data: vec![t as u8; 40] }).unwrap();
            writer.write("/camera/image_raw", t * 10 + 1, &crate::util::samples::image()).unwrap();
            writer.write("/clip", t * 10 + 2, &crate::util::samples::clip()).unwrap();
        }
        writer.finish().unwrap();
        corpus.push(std::fs::read(dir.join(format!("b{i}_0.mcap"))).unwrap());
    }
    corpus
}

/// Reads MCAP bytes through the reader and the sensor decoder; returns (messages, errors).
fn read_mcap(bytes: &[u8]) -> (usize, usize) {
    let reader = McapMessages::from_reader(Path::new("fuzz.mcap"), Cursor::new(bytes), 1 << 20);
    let mut decoded = SensorMessages::new(reader);
    let (mut messages, mut errors) = (0, 0);
    for (n, item) in (&mut decoded).enumerate() {
        // 18 messages were written; a reader that yields far more is looping.
        assert!(n < 1000, "MCAP reader does not end");
        match item {
            Ok(_) => messages += 1,
            Err(_) => errors += 1,
        }
    }
    (messages, errors)
}

#[test]
fn mcap_reader_survives_mutated_files() {
    let corpus = mcap_corpus();
    for file in &corpus {
        assert_eq!(read_mcap(file), (18, 0), "the unmutated corpus must read cleanly");
    }
    let mut rng = Rng(seed() ^ 0x6d63_6170);
    let (mut partial, mut failed) = (0, 0);
    for i in 0..iterations(3_000) {
        let input = &corpus[rng.below(corpus.len())];
        let other = &corpus[rng.below(corpus.len())];
        let bytes = mutate(&mut rng, input, other);
        match catch_unwind(AssertUnwindSafe(|| read_mcap(&bytes))) {
            Ok((messages, errors)) => {
                partial += (messages > 0 && messages < 18) as u32;
                failed += (errors > 0) as u32;
            }
            Err(_) => panic!("MCAP read panicked (seed {:#x}, iteration {i}) on {}", seed(), hex(&bytes)),
        }
    }
    assert!(failed > 100 && partial > 10, "mutations too weak: {failed} failed, {partial} partial");
}

/// Found by `cargo fuzz run mcap_read`: a Header record whose string length says
/// 4 GiB inside a 25-byte record. The mcap crate (0.26, via binrw) reserves the
/// claimed length before it finds the bytes missing, so under a strict memory
/// limit this is an allocation failure; with Linux's default overcommit it is a
/// typed error. Guards that it stays an error, not a panic or a hang.
#[test]
fn mcap_header_with_a_huge_string_length_is_an_error() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/fuzz_regressions/mcap_header_string_len_4g.mcap");
    let bytes = std::fs::read(path).unwrap();
    let (messages, errors) = read_mcap(&bytes);
    assert_eq!((messages, errors), (0, 1));
}

/// Found by `cargo fuzz run mcap_read`: an uncompressed chunk holding a record longer
/// than the chunk. mcap 0.26 underflows `compressed_remaining` (a panic with overflow
/// checks on); the reader turns it into a typed error.
#[test]
fn mcap_chunk_record_overrunning_its_chunk_is_an_error() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/fuzz_regressions/mcap_chunk_record_overruns_chunk.mcap");
    let bytes = std::fs::read(path).unwrap();
    let reader = McapMessages::from_reader(Path::new("crash.mcap"), Cursor::new(&bytes[..]), 1 << 20);
    let items: Vec<_> = reader.take(1000).collect();
    assert!(items.len() < 1000);
    assert!(matches!(items.last(), Some(Err(_))), "{items:?}");
}

//! Reading rosbag2 bags written by independent implementations (Python
//! rosbags: MCAP, zstd MCAP, sqlite3; Foxglove's Python mcap writer: lz4/zstd
//! chunks with CRCs), and malformed versions of them made here.

use std::path::{Path, PathBuf};

use crate::util::{read_manifest, run_fixture, sha256_hex, ManifestRow};
use vat_cmr::bag::{Bag, BagError, ReadOptions, RawMessage};
use vat_cmr::wire::SensorMessage;

/// Writes a fixture into a fresh temp dir: `kind` is `bag STORAGE` or `mcap COMPRESSION`.
fn fixture(kind: &str, arg: &str) -> Option<(tempfile::TempDir, PathBuf, Vec<ManifestRow>)> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join(if kind == "bag" { "fixture_bag".to_string() } else { format!("{arg}.mcap") });
    run_fixture(&[kind, path.to_str().unwrap(), arg])?;
    let manifest = read_manifest(Path::new(&format!("{}.manifest.json", path.display())));
    Some((dir, path, manifest))
}

fn rows(messages: &[RawMessage]) -> Vec<ManifestRow> {
    messages
        .iter()
        .map(|m| ManifestRow {
            topic: m.topic.to_string(),
            type_name: m.type_name.to_string(),
            log_time_ns: m.log_time_ns,
            sha256: sha256_hex(&m.data),
        })
        .collect()
}

fn read_all(path: &Path) -> Vec<RawMessage> {
    let bag = Bag::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut messages = bag.messages();
    let all: Vec<RawMessage> = (&mut messages).map(|m| m.unwrap()).collect();
    assert_eq!(messages.late_messages(), 0);
    all
}

/// The fixture stream: 20+20 images, 10 compressed, 10 std_msgs/String, 40+40 audio, 1 info, 4 clips.
fn check_sensor_decoding(path: &Path) {
    let bag = Bag::open(path).unwrap();
    let mut decoded = bag.sensor_messages();
    let mut images = 0;
    let mut last_ns = 0;
    for item in &mut decoded {
        let item = item.unwrap();
        assert!(item.log_time_ns >= last_ns);
        last_ns = item.log_time_ns;
        match (&*item.topic, &item.message) {
            ("/camera/image_raw" | "/tactile/image_raw", SensorMessage::Image(image)) => {
                assert_eq!((image.width, image.height, image.step, image.encoding.as_str()), (160, 120, 480, "rgb8"));
                assert_eq!(image.data.len(), 160 * 120 * 3);
                images += 1;
            }
            ("/audio", SensorMessage::AudioData(audio)) => assert_eq!(audio.data.len(), 1600),
            ("/audio_stamped", SensorMessage::AudioDataStamped(audio)) => {
                assert_eq!(audio.audio.data.len(), 1600);
                assert_eq!(audio.header.frame_id, "mic");
                assert_eq!(audio.header.stamp.as_nanos() as u64 + 6, item.log_time_ns);
            }
            ("/audio_info", SensorMessage::AudioInfo(info)) => {
                assert_eq!((info.sample_rate, info.sample_format.as_str()), (16000, "S16LE"))
            }
            ("/audio_clip", SensorMessage::AudioClip(clip)) => {
                assert_eq!((clip.encoding.as_str(), clip.data.len()), ("F32LE", 12))
            }
            ("/camera/image_raw/compressed", SensorMessage::CompressedImage(c)) => assert_eq!(c.format, "jpeg"),
            (topic, message) => panic!("unexpected {topic}: {}", message.type_name()),
        }
    }
    let stats = decoded.stats();
    assert_eq!(images, 40);
    assert_eq!(stats.decoded, 40 + 10 + 80 + 1 + 4);
    assert_eq!(stats.unknown_types.get("std_msgs/msg/String (cdr)"), Some(&10));
    assert!(stats.malformed.is_empty(), "{:?}", stats.first_errors);
}

#[test]
fn rosbags_mcap_bag_reads_in_log_time_order() {
    let Some((_dir, bag, manifest)) = fixture("bag", "mcap") else { return };
    assert_eq!(rows(&read_all(&bag)), manifest);
    check_sensor_decoding(&bag);
    // The storage file alone is a valid input too.
    let file = std::fs::read_dir(&bag).unwrap().map(|e| e.unwrap().path()).find(|p| p.extension().is_some_and(|e| e == "mcap")).unwrap();
    assert_eq!(rows(&read_all(&file)), manifest);
}

#[test]
fn rosbags_zstd_mcap_bag_reads() {
    let Some((_dir, bag, manifest)) = fixture("bag", "mcap-zstd") else { return };
    assert_eq!(rows(&read_all(&bag)), manifest);
    check_sensor_decoding(&bag);
}

#[test]
fn rosbags_sqlite3_bag_reads() {
    let Some((_dir, bag, manifest)) = fixture("bag", "sqlite3") else { return };
    assert_eq!(rows(&read_all(&bag)), manifest);
    check_sensor_decoding(&bag);
    let file = std::fs::read_dir(&bag).unwrap().map(|e| e.unwrap().path()).find(|p| p.extension().is_some_and(|e| e == "db3")).unwrap();
    assert_eq!(rows(&read_all(&file)), manifest);
}

#[test]
fn rosbags_per_message_zstd_bags_read() {
    for storage in ["mcap-message-zstd", "sqlite3-message-zstd"] {
        let Some((_dir, bag, manifest)) = fixture("bag", storage) else { return };
        assert_eq!(Bag::open(&bag).unwrap().info.unwrap().compression_mode, "message");
        assert_eq!(rows(&read_all(&bag)), manifest, "{storage}");
        check_sensor_decoding(&bag);
    }
}

#[test]
fn a_split_bag_reads_its_files_in_order() {
    use vat_cmr::bag::metadata;
    use vat_cmr::bag::{BagWriter, WriteOptions};
    use vat_cmr::wire::AudioData;
    let tmp = tempfile::tempdir().unwrap();
    let mut expected = Vec::new();
    for part in 0..2u64 {
        let mut writer = BagWriter::create(&tmp.path().join(format!("part{part}")), WriteOptions::default()).unwrap();
        for i in 0..5u64 {
            let t = part * 1_000 + i * 10;
            writer.write("/audio", t, &AudioData { data: vec![t as u8; 8] }).unwrap();
            expected.push(t);
        }
        writer.finish().unwrap();
    }
    // Assemble one bag whose metadata lists both files, as rosbag2 does when it splits.
    let bag = tmp.path().join("split");
    std::fs::create_dir(&bag).unwrap();
    let mut info = metadata::read(&tmp.path().join("part0")).unwrap();
    info.relative_file_paths.clear();
    for part in 0..2 {
        let name = format!("part{part}_0.mcap");
        std::fs::rename(tmp.path().join(format!("part{part}")).join(&name), bag.join(&name)).unwrap();
        info.relative_file_paths.push(name);
    }
    metadata::write(&bag, &info).unwrap();
    let times: Vec<u64> = read_all(&bag).iter().map(|m| m.log_time_ns).collect();
    assert_eq!(times, expected);
    // A missing second file is named in the error.
    std::fs::remove_file(bag.join("part1_0.mcap")).unwrap();
    assert!(matches!(Bag::open(&bag), Err(BagError::MissingStorageFile { path }) if path.ends_with("part1_0.mcap")));
}

#[test]
fn foxglove_mcap_files_with_lz4_zstd_and_no_compression_read() {
    for compression in ["lz4", "zstd", "none"] {
        let Some((_dir, file, manifest)) = fixture("mcap", compression) else { return };
        assert_eq!(rows(&read_all(&file)), manifest, "{compression}");
        check_sensor_decoding(&file);
    }
}

#[test]
fn a_small_reorder_window_still_yields_everything_and_counts_late_messages() {
    let Some((_dir, bag, manifest)) = fixture("bag", "sqlite3") else { return };
    // sqlite3 is sorted by the query, so nothing is late even with no window.
    let bag = Bag::open_with(&bag, ReadOptions::default().with_reorder_window_bytes(0)).unwrap();
    let mut messages = bag.messages();
    assert_eq!(rows(&(&mut messages).map(|m| m.unwrap()).collect::<Vec<_>>()), manifest);
    assert_eq!(messages.late_messages(), 0);
    // The MCAP fixture was written in a scrambled order: with no window the file order shows.
    let Some((_dir, bag, manifest)) = fixture("bag", "mcap") else { return };
    let bag = Bag::open_with(&bag, ReadOptions::default().with_reorder_window_bytes(0)).unwrap();
    let mut messages = bag.messages();
    let got: Vec<RawMessage> = (&mut messages).map(|m| m.unwrap()).collect();
    assert_eq!(got.len(), manifest.len());
    assert!(messages.late_messages() > 0);
}

// ---- malformed input ----

/// Every message read must be one of the manifest's (no corrupt data passes as a message),
/// and the iteration must end (bounded by the manifest length plus the errors).
fn read_checked(path: &Path, manifest: &[ManifestRow]) -> (usize, Vec<BagError>) {
    let bag = match Bag::open(path) {
        Ok(bag) => bag,
        Err(e) => return (0, vec![e]),
    };
    let (mut ok, mut errors) = (0, Vec::new());
    for (i, item) in bag.messages().enumerate() {
        assert!(i <= manifest.len() + 8, "reader does not end");
        match item {
            Ok(m) => {
                assert!(manifest.iter().any(|r| r.sha256 == sha256_hex(&m.data) && r.log_time_ns == m.log_time_ns));
                ok += 1;
            }
            Err(e) => errors.push(e),
        }
    }
    (ok, errors)
}

#[test]
fn truncated_mcap_yields_intact_messages_then_a_typed_error() {
    let Some((dir, file, manifest)) = fixture("mcap", "lz4") else { return };
    let bytes = std::fs::read(&file).unwrap();
    let cut_path = dir.path().join("cut.mcap");
    let mut some_partial = false;
    for step in 1..40 {
        let cut = bytes.len() * step / 40;
        std::fs::write(&cut_path, &bytes[..cut]).unwrap();
        let (ok, errors) = read_checked(&cut_path, &manifest);
        assert!(ok < manifest.len(), "cut at {cut}: all messages read from a truncated file");
        assert!(!errors.is_empty(), "cut at {cut}: no error for a truncated file");
        assert!(errors.iter().all(|e| matches!(e, BagError::Mcap { .. } | BagError::UnknownFormat { .. })), "{errors:?}");
        some_partial |= ok > 0;
    }
    assert!(some_partial, "a file cut late should still give its first chunks");
}

/// Offset of the first chunk record's body.
fn first_chunk_body(bytes: &[u8]) -> usize {
    let mut at = 8;
    loop {
        let opcode = bytes[at];
        let len = u64::from_le_bytes(bytes[at + 1..at + 9].try_into().unwrap()) as usize;
        if opcode == 0x06 {
            return at + 9;
        }
        at += 9 + len;
    }
}

#[test]
fn wrong_chunk_crc_is_reported_and_its_messages_are_not_yielded() {
    let Some((dir, file, manifest)) = fixture("mcap", "lz4") else { return };
    let mut bytes = std::fs::read(&file).unwrap();
    let crc_at = first_chunk_body(&bytes) + 24; // start, end, uncompressed size, then the CRC
    bytes[crc_at] ^= 0x5a;
    let bad = dir.path().join("bad_crc.mcap");
    std::fs::write(&bad, &bytes).unwrap();
    let (ok, errors) = read_checked(&bad, &manifest);
    assert_eq!(ok, 0, "messages of the chunk with the wrong CRC were yielded");
    assert!(
        matches!(errors.as_slice(), [BagError::Mcap { source: mcap::McapError::BadChunkCrc { .. }, .. }]),
        "{errors:?}"
    );
}

#[test]
fn corrupt_chunk_data_is_an_error_not_bad_messages() {
    for compression in ["lz4", "zstd", "none"] {
        let Some((dir, file, manifest)) = fixture("mcap", compression) else { return };
        let mut bytes = std::fs::read(&file).unwrap();
        let body = first_chunk_body(&bytes);
        for i in 0..64 {
            bytes[body + 200 + i * 97] ^= 0xff;
        }
        let bad = dir.path().join("corrupt.mcap");
        std::fs::write(&bad, &bytes).unwrap();
        let (_ok, errors) = read_checked(&bad, &manifest);
        assert!(!errors.is_empty(), "{compression}: corrupt chunk not reported");
    }
}

#[test]
fn cdr_that_does_not_match_its_type_is_a_counted_skip() {
    let Some((_dir, bag, _manifest)) = fixture("bag", "sqlite3") else { return };
    let db3 = std::fs::read_dir(&bag).unwrap().map(|e| e.unwrap().path()).find(|p| p.extension().is_some_and(|e| e == "db3")).unwrap();
    {
        let db = rusqlite::Connection::open(&db3).unwrap();
        let changed = db
            .execute(
                "UPDATE messages SET data = x'0001000005000000414243' WHERE id IN (SELECT m.id FROM messages m JOIN topics t ON m.topic_id = t.id WHERE t.name = '/camera/image_raw' LIMIT 3)",
                [],
            )
            .unwrap();
        assert_eq!(changed, 3);
    }
    let bag = Bag::open(&bag).unwrap();
    let mut decoded = bag.sensor_messages();
    let count = decoded.try_fold(0, |n, m| m.map(|_| n + 1)).unwrap();
    let stats = decoded.stats();
    assert_eq!(count as u64, 135 - 3);
    assert_eq!(stats.malformed.get("/camera/image_raw"), Some(&3));
    assert!(stats.first_errors["/camera/image_raw"].contains("sensor_msgs/msg/Image"), "{:?}", stats.first_errors);
}

#[test]
fn missing_metadata_or_storage_files_are_typed_errors() {
    let Some((_dir, bag, _)) = fixture("bag", "mcap") else { return };
    let metadata = std::fs::read_to_string(bag.join("metadata.yaml")).unwrap();
    std::fs::write(bag.join("metadata.yaml"), "rosbag2_bagfile_information: [not, a, map").unwrap();
    assert!(matches!(Bag::open(&bag), Err(BagError::BadMetadata { .. })));
    std::fs::remove_file(bag.join("metadata.yaml")).unwrap();
    assert!(matches!(Bag::open(&bag), Err(BagError::MissingMetadata { .. })));
    std::fs::write(bag.join("metadata.yaml"), &metadata).unwrap();
    let file = std::fs::read_dir(&bag).unwrap().map(|e| e.unwrap().path()).find(|p| p.extension().is_some_and(|e| e == "mcap")).unwrap();
    std::fs::remove_file(&file).unwrap();
    assert!(matches!(Bag::open(&bag), Err(BagError::MissingStorageFile { path }) if path == file));
    std::fs::write(&file, b"not an mcap file at all").unwrap();
    assert!(matches!(Bag::open(&file), Err(BagError::UnknownFormat { .. })));
    let (ok, errors) = read_checked(&bag, &[]);
    assert_eq!(ok, 0);
    assert!(matches!(errors.as_slice(), [BagError::Mcap { .. }]), "{errors:?}");
    assert!(matches!(Bag::open(&bag.join("nope")), Err(BagError::Io { .. })));
}

#[test]
fn truncated_or_corrupt_sqlite3_is_a_typed_error() {
    let Some((dir, bag, manifest)) = fixture("bag", "sqlite3") else { return };
    let db3 = std::fs::read_dir(&bag).unwrap().map(|e| e.unwrap().path()).find(|p| p.extension().is_some_and(|e| e == "db3")).unwrap();
    let bytes = std::fs::read(&db3).unwrap();
    let cut = dir.path().join("cut.db3");
    for step in [1, 3, 10, 20, 30, 39] {
        std::fs::write(&cut, &bytes[..bytes.len() * step / 40]).unwrap();
        let (ok, errors) = read_checked(&cut, &manifest);
        assert!(ok < manifest.len() || errors.is_empty(), "step {step}");
        assert!(errors.iter().all(|e| matches!(e, BagError::Sqlite { .. } | BagError::UnknownFormat { .. })), "{errors:?}");
    }
    let mut garbled = bytes.clone();
    for i in (4096..garbled.len()).step_by(1031) {
        garbled[i] ^= 0xa5;
    }
    std::fs::write(&cut, &garbled).unwrap();
    // sqlite3 has no checksums: garbled blobs may read as other bytes; it must still end
    // with messages or typed errors.
    if let Ok(bag) = Bag::open(&cut) {
        for (i, item) in bag.messages().enumerate() {
            assert!(i <= manifest.len() + 8, "reader does not end");
            if let Err(e) = item {
                assert!(matches!(e, BagError::Sqlite { .. }), "{e:?}");
            }
        }
    }
}

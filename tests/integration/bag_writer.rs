//! The MCAP bag writer, read back by Python rosbags (an independent reader)
//! and by this crate's reader.

use std::collections::BTreeMap;

use vat_cmr::bag::{Bag, BagWriter, WriteOptions};
use vat_cmr::wire::*;

#[derive(serde::Deserialize)]
struct RosbagsView {
    message_count: u64,
    topics: BTreeMap<String, String>,
    messages: Vec<RosbagsRow>,
}

#[derive(serde::Deserialize)]
struct RosbagsRow {
    topic: String,
    #[serde(rename = "type")]
    type_name: String,
    log_time_ns: u64,
    sha256: String,
    #[serde(default)]
    query: Option<String>,
    #[serde(default)]
    retrieval: Option<String>,
    #[serde(default)]
    matches: Option<Vec<(String, u32, f32)>>,
}

/// Writes results, images and audio; returns (topic, time, cdr) in write order.
fn write_bag(dir: &std::path::Path, options: WriteOptions) -> Vec<(String, u64, Vec<u8>)> {
    let mut writer = BagWriter::create(dir, options).unwrap();
    let mut written = Vec::new();
    let t0 = 1_700_000_000_000_000_000u64;
    for i in 0..30u64 {
        let t = t0 + i * 33_000_000;
        let mut result = crate::util::samples::result();
        result.header.stamp = Time::from_nanos(t as i64);
        result.matches[0].gallery_id = i as u32;
        result.matches[1].distance = i as f32 * 0.5;
        writer.write("/vat_cmr/retrieval", t, &result).unwrap();
        written.push(("/vat_cmr/retrieval".to_string(), t, cdr::encode(&result).unwrap()));
        let image = Image { data: vec![i as u8; 64 * 48 * 3], width: 64, height: 48, step: 192, encoding: "rgb8".into(), ..Default::default() };
        writer.write("/camera/image_raw", t + 1, &image).unwrap();
        written.push(("/camera/image_raw".to_string(), t + 1, cdr::encode(&image).unwrap()));
        let audio = AudioData { data: vec![(i * 3) as u8; 1600] };
        writer.write("/audio", t + 2, &audio).unwrap();
        written.push(("/audio".to_string(), t + 2, cdr::encode(&audio).unwrap()));
    }
    let info = writer.finish().unwrap();
    assert_eq!(info.message_count, 90);
    written
}

#[test]
fn rosbags_reads_what_the_writer_wrote() {
    for (name, options) in [
        ("zstd", WriteOptions::default()),
        ("lz4_small_chunks", WriteOptions::default().with_compression(Some(mcap::Compression::Lz4)).with_chunk_size_bytes(16 << 10)),
        ("plain", WriteOptions::default().with_compression(None)),
    ] {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join(name);
        let written = write_bag(&dir, options);
        let out = tmp.path().join("read.json");
        if crate::util::run_fixture(&["read", dir.to_str().unwrap(), out.to_str().unwrap()]).is_none() {
            return;
        }
        let view: RosbagsView = serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
        assert_eq!(view.message_count, 90, "{name}");
        assert_eq!(view.topics["/vat_cmr/retrieval"], "vat_cmr_msgs/msg/RetrievalResult");
        assert_eq!(view.topics["/camera/image_raw"], "sensor_msgs/msg/Image");
        assert_eq!(view.topics["/audio"], "audio_common_msgs/msg/AudioData");
        assert_eq!(view.messages.len(), written.len());
        for (row, (topic, t, cdr)) in view.messages.iter().zip(&written) {
            assert_eq!((&row.topic, row.log_time_ns), (topic, *t), "{name}");
            assert_eq!(row.sha256, crate::util::sha256_hex(cdr), "{name} {topic} {t}");
            if row.type_name == "vat_cmr_msgs/msg/RetrievalResult" {
                let i = (t - 1_700_000_000_000_000_000) / 33_000_000;
                assert_eq!(row.query.as_deref(), Some("audio"));
                assert_eq!(row.retrieval.as_deref(), Some("vision+touch"));
                let matches = row.matches.as_ref().unwrap();
                assert_eq!(matches[0], ("steel_pan".to_string(), i as u32, 0.25));
                assert_eq!(matches[1], ("wood_block".to_string(), 7, i as f32 * 0.5));
            }
        }
    }
}

#[test]
fn own_reader_reads_what_the_writer_wrote() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("bag");
    let written = write_bag(&dir, WriteOptions::default().with_chunk_size_bytes(8 << 10));
    let bag = Bag::open(&dir).unwrap();
    let read: Vec<(String, u64, Vec<u8>)> =
        bag.messages().map(|m| m.unwrap()).map(|m| (m.topic.to_string(), m.log_time_ns, m.data)).collect();
    assert_eq!(read, written);
    let info = bag.info.unwrap();
    assert_eq!(info.storage_identifier, "mcap");
    assert_eq!(info.duration.nanoseconds, 29 * 33_000_000 + 2);
    assert_eq!(info.topics_with_message_count.iter().map(|t| t.message_count).sum::<u64>(), 90);
    // A second writer on the same directory must refuse, not clobber it.
    assert!(BagWriter::create(&dir, WriteOptions::default()).is_err());
}

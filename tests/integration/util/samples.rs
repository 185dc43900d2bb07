//! The sample messages of `rosbags_fixtures.py samples()`, built in Rust.

use vat_cmr::wire::*;

fn u8s(range: std::ops::Range<u8>) -> Vec<u8> {
    range.collect()
}

pub fn stamp() -> Time {
    Time { sec: 1_700_000_000, nanosec: 123_456_789 }
}
pub fn header() -> Header {
    Header { stamp: stamp(), frame_id: "camera_optical".into() }
}
pub fn image() -> Image {
    Image { header: header(), height: 2, width: 3, encoding: "rgb8".into(), is_bigendian: 0, step: 9, data: u8s(0..18) }
}
pub fn touch() -> Image {
    Image {
        header: Header { stamp: Time { sec: 5, nanosec: 6 }, frame_id: "gel".into() },
        height: 1,
        width: 1,
        encoding: "mono8".into(),
        is_bigendian: 1,
        step: 1,
        data: vec![200],
    }
}
pub fn clip() -> AudioClip {
    AudioClip { header: header(), sample_rate: 44100, channels: 1, encoding: "S16LE".into(), data: vec![1, 0, 255, 127, 0, 128] }
}
pub fn match_a() -> Match {
    Match { object_id: "steel_pan".into(), gallery_id: 42, distance: 0.25, vision: image(), touch: touch(), audio: clip() }
}
pub fn match_b() -> Match {
    Match { object_id: "wood_block".into(), gallery_id: 7, distance: 1.5, ..Default::default() }
}
pub fn result() -> RetrievalResult {
    RetrievalResult {
        header: header(),
        query: "audio".into(),
        retrieval: "vision+touch".into(),
        matches: vec![match_a(), match_b()],
        inference_ms: 12.5,
        known: false,
        unknown_threshold: 1.25,
        evidence: "all".into(),
        touch_topics: vec!["tactile/left".into(), "tactile/right".into()],
    }
}

/// Checks one sample against a function of its name: `check(name, rust value)`.
pub fn for_each_sample(mut check: impl FnMut(&str, &dyn Sample)) {
    check("time", &stamp());
    check("header", &header());
    check("image", &image());
    check("empty_image", &Image::default());
    check(
        "compressed_image",
        &CompressedImage { header: header(), format: "jpeg".into(), data: vec![0xff, 0xd8, 0xff, 0xe0, 0, 1, 2] },
    );
    check("audio_data", &AudioData { data: u8s(0..7) });
    check("audio_data_stamped", &AudioDataStamped { header: header(), audio: AudioData { data: vec![9, 8, 7, 6, 5] } });
    check(
        "audio_info",
        &AudioInfo { channels: 1, sample_rate: 16000, sample_format: "S16LE".into(), bitrate: 256000, coding_format: "wave".into() },
    );
    check("audio_clip", &clip());
    check("match", &match_a());
    check("retrieval_result", &result());
    check(
        "retrieve_request",
        &RetrieveRequest {
            query: "audio".into(),
            retrieval: "vision+touch".into(),
            k: 5,
            include_samples: true,
            vision: Image::default(),
            touch: touch(),
            audio: clip(),
        },
    );
    check("retrieve_response", &RetrieveResponse { success: true, message: "ok".into(), result: result() });
    check(
        "enroll_request",
        &EnrollRequest {
            object_id: "new_mug".into(),
            vision: image(),
            touch: touch(),
            audio: AudioClip::default(),
            more_vision: vec![image(), Image::default()],
            more_touch: vec![touch(), touch()],
            more_audio: vec![clip(), AudioClip::default()],
        },
    );
    check("enroll_response", &EnrollResponse { success: false, message: "no audio yet".into(), gallery_id: 0, gallery_ids: vec![] });
    check("enroll_response_many", &EnrollResponse { success: true, message: "3 entries".into(), gallery_id: 41, gallery_ids: vec![41, 42, 43] });
    check("gallery_list_request", &GalleryListRequest { object_id: String::new() });
    check(
        "gallery_list_response",
        &GalleryListResponse {
            success: true,
            message: "2 objects, 3 entries".into(),
            object_ids: vec!["my_mug".into(), "steel_pan".into()],
            entry_counts: vec![1, 2],
            gallery_ids: vec![7, 1, 2],
        },
    );
    check("gallery_remove_request", &GalleryRemoveRequest { object_id: "steel_pan".into(), gallery_ids: vec![1, 70000] });
    check(
        "gallery_remove_response",
        &GalleryRemoveResponse { success: false, message: "no gallery entries 70000 (nothing removed)".into(), removed: 0 },
    );
    check("diagnostic_array", &diagnostics());
}

pub fn diagnostics() -> DiagnosticArray {
    let kv = |k: &str, v: &str| KeyValue { key: k.into(), value: v.into() };
    let warn = DiagnosticStatus {
        level: DiagnosticStatus::WARN,
        name: "vat_cmr: sensors".into(),
        message: "1 messages dropped in the last period".into(),
        hardware_id: "robot".into(),
        values: vec![kv("dropped tactile/image_raw (undecodable)", "1"), kv("touch_contacts", "0")],
    };
    let ok = DiagnosticStatus { level: DiagnosticStatus::OK, name: "vat_cmr: gallery".into(), ..Default::default() };
    DiagnosticArray { header: header(), status: vec![warn, ok] }
}

/// Object-safe view of a sample: encode it, and decode bytes as its type and compare.
pub trait Sample {
    fn type_name(&self) -> &'static str;
    fn encode(&self) -> Vec<u8>;
    /// Decodes `bytes` as this sample's type; Ok(true) if equal to it.
    fn decodes_equal(&self, bytes: &[u8]) -> Result<bool, CdrError>;
}

impl<T: WireMessage + PartialEq> Sample for T {
    fn type_name(&self) -> &'static str {
        T::TYPE_NAME
    }
    fn encode(&self) -> Vec<u8> {
        vat_cmr::wire::cdr::encode(self).expect("encode")
    }
    fn decodes_equal(&self, bytes: &[u8]) -> Result<bool, CdrError> {
        Ok(vat_cmr::wire::cdr::decode::<T>(bytes)? == *self)
    }
}

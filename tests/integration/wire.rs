//! The wire types against their sources of truth: the `.msg`/`.srv` files in
//! `msg/`, their serde field order, and bytes from an independent CDR
//! implementation (Python rosbags).

use std::collections::BTreeMap;

use serde::de::{Deserializer, IgnoredAny, MapAccess, Visitor};
use vat_cmr::wire::definitions as defs;
use vat_cmr::wire::msg_def::{parse_msg, parse_srv};
use vat_cmr::wire::*;

/// (type name, field table, serde field order) of every wire type.
fn all_types() -> Vec<(&'static str, Vec<Field>, Vec<String>)> {
    fn entry<T: WireMessage + Default>() -> (&'static str, Vec<Field>, Vec<String>) {
        (T::TYPE_NAME, T::fields(), serde_order(&T::default()))
    }
    vec![
        entry::<Time>(),
        entry::<Header>(),
        entry::<Image>(),
        entry::<CompressedImage>(),
        entry::<AudioData>(),
        entry::<AudioDataStamped>(),
        entry::<AudioInfo>(),
        entry::<AudioClip>(),
        entry::<Match>(),
        entry::<RetrievalResult>(),
        entry::<RetrieveRequest>(),
        entry::<RetrieveResponse>(),
        entry::<EnrollRequest>(),
        entry::<EnrollResponse>(),
        entry::<GalleryListRequest>(),
        entry::<GalleryListResponse>(),
        entry::<GalleryRemoveRequest>(),
        entry::<GalleryRemoveResponse>(),
        entry::<KeyValue>(),
        entry::<DiagnosticStatus>(),
        entry::<DiagnosticArray>(),
    ]
}

/// The top-level keys of `value` in the order serde writes them.
fn serde_order<T: serde::Serialize>(value: &T) -> Vec<String> {
    struct Keys(Vec<String>);
    impl<'de> serde::Deserialize<'de> for Keys {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
            struct V;
            impl<'de> Visitor<'de> for V {
                type Value = Keys;
                fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                    f.write_str("a struct")
                }
                fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Keys, A::Error> {
                    let mut keys = Vec::new();
                    while let Some(key) = map.next_key::<String>()? {
                        map.next_value::<IgnoredAny>()?;
                        keys.push(key);
                    }
                    Ok(Keys(keys))
                }
            }
            d.deserialize_map(V)
        }
    }
    let json = serde_json::to_string(value).unwrap();
    serde_json::from_str::<Keys>(&json).unwrap().0
}

fn pairs(fields: &[Field]) -> Vec<(String, String)> {
    fields.iter().map(|f| (f.name.to_string(), f.ros_type.clone())).collect()
}

#[test]
fn project_types_match_the_msg_and_srv_files() {
    let msg_dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("msg");
    let read = |p: &str| std::fs::read_to_string(msg_dir.join(p)).unwrap();
    let pkg = "vat_cmr_msgs";
    assert_eq!(pairs(&AudioClip::fields()), pairs(&parse_msg(pkg, &read("msg/AudioClip.msg")).unwrap()));
    assert_eq!(pairs(&Match::fields()), pairs(&parse_msg(pkg, &read("msg/Match.msg")).unwrap()));
    assert_eq!(
        pairs(&RetrievalResult::fields()),
        pairs(&parse_msg(pkg, &read("msg/RetrievalResult.msg")).unwrap())
    );
    let (req, res) = parse_srv(pkg, &read("srv/Retrieve.srv")).unwrap();
    assert_eq!(pairs(&RetrieveRequest::fields()), pairs(&req));
    assert_eq!(pairs(&RetrieveResponse::fields()), pairs(&res));
    let (req, res) = parse_srv(pkg, &read("srv/Enroll.srv")).unwrap();
    assert_eq!(pairs(&EnrollRequest::fields()), pairs(&req));
    assert_eq!(pairs(&EnrollResponse::fields()), pairs(&res));
    let (req, res) = parse_srv(pkg, &read("srv/GalleryList.srv")).unwrap();
    assert_eq!(pairs(&GalleryListRequest::fields()), pairs(&req));
    assert_eq!(pairs(&GalleryListResponse::fields()), pairs(&res));
    let (req, res) = parse_srv(pkg, &read("srv/GalleryRemove.srv")).unwrap();
    assert_eq!(pairs(&GalleryRemoveRequest::fields()), pairs(&req));
    assert_eq!(pairs(&GalleryRemoveResponse::fields()), pairs(&res));
}

#[test]
fn the_wire_contract_is_what_the_msg_files_say() {
    // Guards the user-facing field order of issue 5 against an edit of msg/ that the
    // Rust types would silently follow.
    let names = |f: Vec<Field>| f.iter().map(|f| f.name).collect::<Vec<_>>().join(",");
    assert_eq!(names(AudioClip::fields()), "header,sample_rate,channels,encoding,data");
    assert_eq!(names(Match::fields()), "object_id,gallery_id,distance,vision,touch,audio");
    // RetrievalResult grew at the end only (issue 30: `evidence`; issue 31: `touch_topics`).
    assert_eq!(names(RetrievalResult::fields()), "header,query,retrieval,matches,inference_ms,known,unknown_threshold,evidence,touch_topics");
    assert_eq!(names(RetrieveRequest::fields()), "query,retrieval,k,include_samples,vision,touch,audio");
    assert_eq!(names(RetrieveResponse::fields()), "success,message,result");
    // Enroll grew at the end only (issue 16): the first four request fields are unchanged.
    assert_eq!(names(EnrollRequest::fields()), "object_id,vision,touch,audio,more_vision,more_touch,more_audio");
    assert_eq!(names(EnrollResponse::fields()), "success,message,gallery_id,gallery_ids");
    // The interface text of issue 16, field for field with its types.
    let typed = |f: Vec<Field>| f.iter().map(|f| format!("{} {}", f.ros_type, f.name)).collect::<Vec<_>>().join(", ");
    assert_eq!(typed(GalleryListRequest::fields()), "string object_id");
    assert_eq!(
        typed(GalleryListResponse::fields()),
        "bool success, string message, string[] object_ids, uint32[] entry_counts, uint32[] gallery_ids"
    );
    assert_eq!(typed(GalleryRemoveRequest::fields()), "string object_id, uint32[] gallery_ids");
    assert_eq!(typed(GalleryRemoveResponse::fields()), "bool success, string message, uint32 removed");
}

#[test]
fn every_message_type_matches_its_interface_text() {
    for (name, fields, _) in all_types() {
        if name.contains("/srv/") {
            continue;
        }
        let text = defs::msg_text(name).unwrap_or_else(|| panic!("no text for {name}"));
        let package = name.split('/').next().unwrap();
        assert_eq!(pairs(&fields), pairs(&parse_msg(package, text).unwrap()), "{name}");
        assert!(defs::full_definition(name).is_some(), "{name}");
    }
}

#[test]
fn tables_follow_the_serde_serialization_order() {
    for (name, fields, order) in all_types() {
        let table: Vec<&str> = fields.iter().map(|f| f.name).collect();
        assert_eq!(table, order, "{name}");
    }
}

#[test]
fn samples_round_trip() {
    crate::util::samples::for_each_sample(|name, sample| {
        let bytes = sample.encode();
        assert!(sample.decodes_equal(&bytes).unwrap(), "{name}");
    });
}

#[test]
fn tables_match_rosbags_type_store() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("types.json");
    if crate::util::run_fixture(&["types", out.to_str().unwrap()]).is_none() {
        return;
    }
    let tables: BTreeMap<String, Vec<(String, String)>> =
        serde_json::from_slice(&std::fs::read(&out).unwrap()).unwrap();
    for (name, fields, _) in all_types() {
        assert_eq!(Some(&pairs(&fields)), tables.get(name), "{name}");
    }
}

#[test]
fn cdr_matches_rosbags_byte_for_byte() {
    let dir = tempfile::tempdir().unwrap();
    if crate::util::run_fixture(&["cdr", dir.path().to_str().unwrap()]).is_none() {
        return;
    }
    let mut checked = 0;
    crate::util::samples::for_each_sample(|name, sample| {
        let reference = std::fs::read(dir.path().join(format!("{name}.cdr"))).unwrap();
        assert!(
            sample.decodes_equal(&reference).unwrap_or_else(|e| panic!("{name}: {e}")),
            "{name}: rosbags bytes decode to a different value"
        );
        assert_eq!(sample.encode(), reference, "{name} ({}): encoding differs from rosbags", sample.type_name());
        checked += 1;
    });
    assert_eq!(checked, 21);
}

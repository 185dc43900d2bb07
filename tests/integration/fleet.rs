//! The shared gallery on a real PostgreSQL server (`util::pg`): two engines
//! on one database see each other's enrolments and removals, a read-only
//! role answers and refuses writes with the database's message, start-up
//! errors name the host and never the password, a database of other models
//! is refused, a database restart is caught up on, and `gallery copy` moves
//! a gallery between SQLite and PostgreSQL (with `info`, `list` and
//! `remove` on the URL).

use std::sync::OnceLock;
use std::time::{Duration, Instant};

use vat_cmr::dataset::{catalogue, RenderOptions, Split};
use vat_cmr::live::engine::{Engine, SensorData};

use crate::util::pg::PgServer;
use crate::util::{self, paper_models};

/// One server for the tests that do not restart it (a database each).
fn server() -> &'static PgServer {
    static S: OnceLock<PgServer> = OnceLock::new();
    S.get_or_init(|| {
        let s = PgServer::start();
        s.stop_when_this_process_exits();
        s
    })
}

fn sample(object: &str, split: Split, i: u64) -> SensorData {
    let cat = catalogue();
    vat_cmr::sim::generator_sample(cat.iter().find(|o| o.id == object).unwrap(), 0, split, i, &RenderOptions::default())
}

/// Waits until `f` holds (at most 10 s); how long it took.
fn until(mut f: impl FnMut() -> bool) -> Option<Duration> {
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(10) {
        if f() {
            return Some(t0.elapsed());
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    None
}

fn listed(e: &Engine, object: &str) -> bool {
    e.list("").unwrap().iter().any(|o| o.object_id == object)
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

#[test]
fn postgres_gallery_is_shared_between_engines() {
    let url = server().database("fleet_shared");
    let a = Engine::open(&paper_models(), &url).unwrap();
    let b = Engine::open(&paper_models(), &url).unwrap();
    assert_eq!((a.gallery_len(), b.gallery_len()), (0, 0));
    let objects = ["steel_pan", "ceramic_bowl", "glass_bottle", "wood_box"];
    let mut ms = Vec::new();
    for (i, o) in objects.iter().cycle().take(16).enumerate() {
        let id = format!("{o}_{}", i % 2);
        a.enroll(&id, &[sample(o, Split::Train, i as u64)], 0).unwrap();
        let t = until(|| b.gallery_len() == i + 1 && listed(&b, &id)).unwrap_or_else(|| panic!("{id} enrolled at a never reached b"));
        ms.push(t.as_secs_f64() * 1e3);
    }
    let (p50, p99) = (percentile(&mut ms, 0.5), percentile(&mut ms, 0.99));
    println!("propagation a -> b (acknowledged to listed): p50 {p50:.2} ms, p99 {p99:.2} ms over {} enrolments", ms.len());
    assert!(p99 <= 1000.0, "p99 propagation {p99:.1} ms");
    assert_eq!(b.gallery_len(), 16);
    let q = sample("glass_bottle", Split::Test, 3);
    let opts = vat_cmr::live::engine::QueryOptions::from_params(&vat_cmr::live::params::NodeParams::default(), 1, false);
    let r = b.retrieve(&q, &vat_cmr::live::engine::parse_config("audio", "vision").unwrap(), &opts).unwrap();
    assert!(r.matches[0].object_id.starts_with("glass_bottle"), "{:?}", r.matches[0]);
    let s = b.sync_status().expect("a shared gallery");
    assert!(s.connected && s.propagation_ms.is_some() && !s.store.contains("-pw"), "{s:?}");
    // a removal at either disappears at the other
    assert_eq!(b.remove("steel_pan_0", &[]).unwrap(), 4);
    until(|| !listed(&a, "steel_pan_0")).expect("removal at b reached a");
    a.remove("ceramic_bowl_1", &[]).unwrap();
    until(|| !listed(&b, "ceramic_bowl_1")).expect("removal at a reached b");
    assert_eq!((a.gallery_len(), b.gallery_len(), server().entry_count("fleet_shared")), (8, 8, 8));
    // both removing the same object: one wins, the other is refused, nothing breaks
    let ids: Vec<u32> = a.list("wood_box_1").unwrap()[0].gallery_ids.clone();
    a.remove("", &ids).unwrap();
    let late = b.remove("", &ids);
    assert!(late.is_err() || b.gallery_len() == 4, "{late:?}");
    // a restarted engine loads what the fleet holds
    let c = Engine::open(&paper_models(), &url).unwrap();
    until(|| a.gallery_len() == 4 && b.gallery_len() == 4).expect("both at 4");
    assert_eq!(c.fingerprints().gallery_entries, a.fingerprints().gallery_entries);
    assert_eq!(b.fingerprints().gallery_entries, a.fingerprints().gallery_entries);
}

#[test]
fn read_only_role_answers_and_refuses_writes() {
    let s = server();
    let url = s.database("fleet_ro");
    let a = Engine::open(&paper_models(), &url).unwrap();
    a.enroll("pan", &[sample("steel_pan", Split::Train, 0)], 0).unwrap();
    let ro = s.reader("fleet_ro", "fleet_ro_reader");
    let r = Engine::open(&paper_models(), &ro).unwrap();
    assert_eq!(r.list("").unwrap().len(), 1);
    let err = r.enroll("bowl", &[sample("ceramic_bowl", Split::Train, 0)], 0).unwrap_err().to_string();
    assert!(err.contains("refused") && err.contains("permission denied"), "{err}");
    assert!(!err.contains("fleet_ro_reader-pw"), "{err}");
    let err = r.remove("pan", &[]).unwrap_err().to_string();
    assert!(err.contains("refused") && err.contains("permission denied"), "{err}");
    assert_eq!((r.gallery_len(), s.entry_count("fleet_ro")), (1, 1));
    // what the writer enrols, the reader sees
    a.enroll("bowl", &[sample("ceramic_bowl", Split::Train, 1)], 0).unwrap();
    until(|| listed(&r, "bowl")).expect("reader follows");
}

#[test]
fn start_up_errors_name_the_host_never_the_password() {
    let s = server();
    let url = s.database("fleet_errors");
    Engine::open(&paper_models(), &url).unwrap();
    let host = s.root().display().to_string();
    let cases = [
        (url.replace("fleet_errors-pw", "wrong-secret-1"), "wrong-secret-1", "password authentication failed"),
        (format!("postgresql://fleet_errors:hidden-pw-2@/fleet_errors?host=/nonexistent/sock"), "hidden-pw-2", "/nonexistent/sock"),
        ("postgresql://robot:hidden-pw-3@db.invalid:notaport/x".to_string(), "hidden-pw-3", "not a PostgreSQL URL"),
    ];
    for (u, secret, want) in cases {
        let e = match Engine::open(&paper_models(), &u) {
            Ok(_) => panic!("{u} opened"),
            Err(e) => e.to_string(),
        };
        assert!(e.contains(want) && !e.contains(secret), "{e}");
        assert!(e.contains("***"), "the URL is shown redacted: {e}");
        if want.contains("password") {
            assert!(e.contains(&host), "names the host: {e}");
        }
    }
    // the CLI's one error line
    let out = util::vat_cmr().args(["gallery", "info", &url.replace("fleet_errors-pw", "wrong-secret-4")]).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.lines().filter(|l| l.starts_with("error")).count() == 1, "{err}");
    assert!(err.contains(&host) && !err.contains("wrong-secret-4"), "{err}");
    // a database of other models is refused
    let e = Engine::open(&util::bundles_dir(), &url).err().expect("other models refused").to_string();
    assert!(e.contains("other models") && !e.contains("fleet_errors-pw"), "{e}");
}

#[test]
fn gallery_copy_between_sqlite_and_postgres() {
    let dir = tempfile::tempdir().unwrap();
    let db = dir.path().join("g.db");
    let bundles = vat_cmr::bundle::BundleSet::load(&paper_models()).unwrap();
    let spec = vat_cmr::enrol::build::SyntheticSpec { per_object: 1, ..Default::default() };
    vat_cmr::enrol::build::synthetic(&spec, &bundles, &db, &|_, _| {}).unwrap();
    let url = server().database("fleet_copy");
    let out = util::run_ok(util::vat_cmr().args(["gallery", "copy", db.to_str().unwrap(), &url, "--batch", "7"]));
    assert!(out.contains("copied 20 entries (20 objects)") && !out.contains("fleet_copy-pw"), "{out}");
    let info = util::run_ok(util::vat_cmr().args(["gallery", "info", &url]));
    assert!(info.contains("postgresql") && info.contains("entries: 20") && !info.contains("fleet_copy-pw"), "{info}");
    let list = util::run_ok(util::vat_cmr().args(["gallery", "list", &url]));
    assert!(list.contains("20 objects, 20 entries"), "{list}");
    let rm = util::run_ok(util::vat_cmr().args(["gallery", "remove", &url, "--object-id", "steel_pan"]));
    assert!(rm.contains("removed 1 entries; 19 left"), "{rm}");
    // a copy into a database that holds a gallery is refused
    let again = util::vat_cmr().args(["gallery", "copy", db.to_str().unwrap(), &url]).output().unwrap();
    assert!(!again.status.success() && String::from_utf8_lossy(&again.stderr).contains("already exists"));
    let back = dir.path().join("back.db");
    let out = util::run_ok(util::vat_cmr().args(["gallery", "copy", &url, back.to_str().unwrap()]));
    assert!(out.contains("copied 19 entries"), "{out}");
    let (src, copy) = (vat_cmr::gallery::Gallery::open(&db).unwrap(), vat_cmr::gallery::Gallery::open(&back).unwrap());
    let pan = src.entries().iter().find(|e| e.object_id == "steel_pan").unwrap().id;
    assert!(copy.entries().iter().all(|e| e.id != pan) && copy.len() == 19);
    let kept = copy.entries()[0].id;
    let (a, b) = (src.sample(kept).unwrap(), copy.sample(kept).unwrap());
    assert!(a.vision_png == b.vision_png && a.touch_png == b.touch_png && a.audio_wav == b.audio_wav && a.object_id == b.object_id, "samples copied byte for byte");
    // ids are never reused after the round trip: the next enrolment gets a new one
    let e = Engine::open(&paper_models(), back.to_str().unwrap()).unwrap();
    let id = e.enroll("new_pan", &[sample("steel_pan", Split::Train, 9)], 0).unwrap()[0];
    assert!(id as i64 > src.entries().iter().map(|e| e.id).max().unwrap(), "{id}");
}

#[test]
fn database_restart_is_caught_up_on() {
    let s = PgServer::start();
    let url = s.database("fleet_restart");
    let a = Engine::open(&paper_models(), &url).unwrap();
    let b = Engine::open(&paper_models(), &url).unwrap();
    a.enroll("before", &[sample("steel_pan", Split::Train, 0)], 0).unwrap();
    until(|| listed(&b, "before")).unwrap();
    s.stop();
    until(|| b.sync_status().is_some_and(|st| !st.connected)).expect("b notices the lost server");
    assert!(a.enroll("down", &[sample("steel_pan", Split::Train, 1)], 0).is_err(), "no enrolment without the database");
    assert!(listed(&b, "before"), "b answers from memory meanwhile");
    s.start_again();
    let mut acked = 0;
    for i in 0..5 {
        let t0 = Instant::now();
        while a.enroll(&format!("after_{i}"), &[sample("ceramic_bowl", Split::Train, i)], 0).is_err() {
            assert!(t0.elapsed() < Duration::from_secs(20), "a reconnects");
            std::thread::sleep(Duration::from_millis(100));
        }
        acked += 1;
    }
    until(|| (0..acked).all(|i| listed(&b, &format!("after_{i}")))).expect("b caught up on every enrolment made after the restart");
    let st = b.sync_status().unwrap();
    assert!(st.connected && st.reconnects >= 1, "{st:?}");
    assert_eq!((a.gallery_len(), b.gallery_len(), s.entry_count("fleet_restart")), (6, 6, 6));
}

/// `n` stand-in entries of `object` for a gallery of `layout` (the store
/// checks neither bytes nor values, only the embeddings' count and sizes).
fn raw_entries(layout: &vat_cmr::gallery::Layout, object: &str, n: usize) -> Vec<(vat_cmr::codec::SampleBytes, Vec<Vec<f32>>)> {
    let s = vat_cmr::codec::SampleBytes { object_id: object.into(), label: 7, index: None, vision_png: vec![1], touch_png: vec![2], audio_wav: vec![3] };
    (0..n).map(|_| (s.clone(), layout.sides.iter().map(|(_, _, dim)| vec![0.5; *dim]).collect())).collect()
}

/// Eight stores (as eight nodes, none following the others, so no memory
/// holds the others' entries) enrol one new object at the same instant:
/// the database's per-object lock lets exactly as many in as the cap allows.
#[test]
fn per_object_cap_holds_across_stores_racing_on_one_object() {
    let url = server().database("fleet_cap_stores");
    Engine::open(&paper_models(), &url).unwrap();
    for (object, adding, cap, winners) in [("raced_one", 1, 5, 5), ("raced_two", 2, 5, 2)] {
        let barrier = std::sync::Barrier::new(8);
        let results: Vec<Result<Vec<i64>, String>> = std::thread::scope(|s| {
            let handles: Vec<_> = (0..8)
                .map(|_| {
                    let mut g = vat_cmr::gallery::Gallery::open_at(&url, false).unwrap();
                    let items = raw_entries(&g.layout(), object, adding);
                    let barrier = &barrier;
                    s.spawn(move || {
                        barrier.wait();
                        g.insert_capped(&items, cap).map_err(|e| e.to_string())
                    })
                })
                .collect();
            handles.into_iter().map(|h| h.join().unwrap()).collect()
        });
        let ok = results.iter().filter(|r| r.is_ok()).count();
        assert_eq!(ok, winners, "{object}: {results:?}");
        for e in results.iter().filter_map(|r| r.as_ref().err()) {
            assert!(e.contains(&format!("object `{object}` has")) && e.contains(&format!("{adding} more would pass the cap of {cap} per object")), "{e}");
        }
        let mut c = postgres::Client::connect(&url, postgres::NoTls).unwrap();
        let row = c.query_one("SELECT count(*), count(DISTINCT label) FROM entries WHERE object_id = $1", &[&object]).unwrap();
        assert_eq!((row.get::<_, i64>(0), row.get::<_, i64>(1)), ((winners * adding) as i64, 1), "{object}: the cap holds exactly, one label");
    }
}

/// Two engines enrol one new object as fast as they can, each counting
/// from its own memory first: the fleet's total stops at the cap exactly,
/// and the one refused gets the cap's message.
#[test]
fn per_object_cap_holds_across_engines_racing_on_one_object() {
    let url = server().database("fleet_cap_engines");
    let (a, b) = (Engine::open(&paper_models(), &url).unwrap(), Engine::open(&paper_models(), &url).unwrap());
    let cap = 6;
    let samples: Vec<SensorData> = (0..2 * cap as u64).map(|i| sample("steel_pan", Split::Train, i)).collect();
    let barrier = std::sync::Barrier::new(2);
    let run = |e: &Engine, mine: &[SensorData]| {
        barrier.wait();
        let mut acked = 0;
        for s in mine {
            match e.enroll("shared_mug", std::slice::from_ref(s), cap) {
                Ok(_) => acked += 1,
                Err(err) => return (acked, Some(err.to_string())),
            }
        }
        (acked, None)
    };
    let ((acked_a, err_a), (acked_b, err_b)) = std::thread::scope(|s| {
        let ha = s.spawn(|| run(&a, &samples[..cap as usize]));
        let hb = s.spawn(|| run(&b, &samples[cap as usize..]));
        (ha.join().unwrap(), hb.join().unwrap())
    });
    println!("engine a acknowledged {acked_a}, engine b {acked_b} (cap {cap})");
    assert_eq!(acked_a + acked_b, cap as usize, "{err_a:?} {err_b:?}");
    assert_eq!(server().entry_count("fleet_cap_engines"), cap as i64);
    for e in [err_a, err_b].into_iter().flatten() {
        assert!(e.contains("object `shared_mug` has") && e.contains(&format!("would pass the cap of {cap} per object (parameter max_entries_per_object)")), "{e}");
    }
    until(|| a.gallery_len() == cap as usize && b.gallery_len() == cap as usize).expect("both hold the capped object");
    let err = a.enroll("shared_mug", &samples[..1], cap).unwrap_err().to_string();
    assert!(err.contains(&format!("has {cap} entries; 1 more would pass the cap of {cap}")), "{err}");
}

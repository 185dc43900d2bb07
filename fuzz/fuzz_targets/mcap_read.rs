//! Any bytes read as an MCAP file and its messages decoded as sensor
//! messages: messages or typed errors, a bounded number of them, no panic.
#![no_main]

use std::io::Cursor;
use std::path::Path;

use libfuzzer_sys::fuzz_target;
use vat_cmr::bag::mcap_file::McapMessages;
use vat_cmr::bag::SensorMessages;

fuzz_target!(|bytes: &[u8]| {
    let reader = McapMessages::from_reader(Path::new("fuzz.mcap"), Cursor::new(bytes), 1 << 20);
    // A message record takes at least 31 bytes, and a chunk (at least 50 bytes of file)
    // decompresses to at most the 1 MiB limit: more items than that means a loop.
    let bound = (bytes.len() / 50 + 1) * ((1 << 20) / 31 + 1) + bytes.len() / 31 + 2;
    for (n, _item) in SensorMessages::new(reader).enumerate() {
        assert!(n <= bound, "MCAP reader yields more items than the input can hold");
    }
});

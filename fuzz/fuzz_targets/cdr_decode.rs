//! Any bytes decoded as every wire type: an error or a message that
//! re-encodes to bytes that decode and re-encode to the same bytes (bytes,
//! not `==`, since float fields may be NaN); never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;
use vat_cmr::wire::*;

fn one<T: WireMessage>(bytes: &[u8]) {
    if let Ok(msg) = cdr::decode::<T>(bytes) {
        let again = cdr::encode(&msg).expect("re-encode");
        let twice = cdr::decode::<T>(&again).expect("decode re-encoded");
        assert_eq!(cdr::encode(&twice).expect("re-encode twice"), again);
    }
}

fuzz_target!(|bytes: &[u8]| {
    one::<Time>(bytes);
    one::<Header>(bytes);
    one::<Image>(bytes);
    one::<CompressedImage>(bytes);
    one::<AudioData>(bytes);
    one::<AudioDataStamped>(bytes);
    one::<AudioInfo>(bytes);
    one::<AudioClip>(bytes);
    one::<RetrievalResult>(bytes);
    one::<RetrieveRequest>(bytes);
    one::<RetrieveResponse>(bytes);
    one::<EnrollRequest>(bytes);
    one::<EnrollResponse>(bytes);
    let _ = SensorMessage::decode("sensor_msgs/msg/Image", bytes);
});

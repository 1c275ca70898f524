//! Any bytes off the network: `decode` returns a message or a typed error, never panics,
//! and a message it accepts re-encodes to a frame that decodes and re-encodes to the same
//! bytes (compared as bytes: a NaN in a message is not equal to itself).
#![no_main]

use bus_schema::codec::{decode, encode};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|frame: &[u8]| {
    if let Ok(message) = decode(frame) {
        let again = encode(&message);
        let decoded = decode(&again).expect("a re-encoded frame decodes");
        assert_eq!(encode(&decoded), again, "re-encoding is not stable");
    }
});

//! The `.skyb` reader on arbitrary bytes: it must return an error or a file, never panic,
//! and a file it accepts must survive a write and a second read unchanged.
#![no_main]

use libfuzzer_sys::fuzz_target;
use skycore::io::skyb::BasisFile;

fuzz_target!(|data: &[u8]| {
    if let Ok(file) = BasisFile::from_bytes(data) {
        let bytes = file.to_bytes();
        let again = BasisFile::from_bytes(&bytes).expect("a written file reads back");
        assert_eq!(again.to_bytes(), bytes, "write -> read -> write is stable");
    }
});

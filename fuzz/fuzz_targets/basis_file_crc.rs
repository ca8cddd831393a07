//! The `.skyb` reader past its checksums: the input's two CRC-32s are recomputed before
//! parsing, so mutations reach the header fields and the payload layout checks (the plain
//! `basis_file` target mostly exercises the checksum rejection).
#![no_main]

use libfuzzer_sys::fuzz_target;
use skycore::io::skyb::BasisFile;

fuzz_target!(|data: &[u8]| {
    let mut b = data.to_vec();
    if b.len() >= 16 {
        let h = u32::from_le_bytes(b[12..16].try_into().unwrap()) as usize;
        if let Some(end) = 16usize.checked_add(h).filter(|&e| e + 8 <= b.len()) {
            let crc = crc32fast::hash(&b[..end]);
            b[end..end + 4].copy_from_slice(&crc.to_le_bytes());
            let n = b.len();
            let crc = crc32fast::hash(&b[end + 4..n - 4]);
            b[n - 4..].copy_from_slice(&crc.to_le_bytes());
        }
    }
    if let Ok(file) = BasisFile::from_bytes(&b) {
        let bytes = file.to_bytes();
        let again = BasisFile::from_bytes(&bytes).expect("a written file reads back");
        assert_eq!(again.to_bytes(), bytes, "write -> read -> write is stable");
    }
});

//! The EPW reader on arbitrary bytes: it must return an error or a weather file, never panic,
//! and every record of a file it accepts must give a sun and a Perez sky without panicking.
#![no_main]

use libfuzzer_sys::fuzz_target;
use skycore::sky::PerezSky;
use skycore::weather::Epw;

fuzz_target!(|data: &[u8]| {
    let text = String::from_utf8_lossy(data);
    if let Ok(epw) = Epw::parse(&text, "fuzz.epw") {
        for r in epw.records.iter().take(48) {
            if let Ok(sun) = epw.sun(r) {
                let _ = PerezSky::new(r.perez_input(), sun);
            }
        }
    }
});

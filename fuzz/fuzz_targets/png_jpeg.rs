//! PNG/JPEG frame decoding in memory (header probe, 4 Mpx budget, decode,
//! grayscale): never a panic.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = std::path::Path::new("fuzz.img");
    if let Ok(img) = terranav::io::limits::decode_png_jpeg(path, data, 1 << 22, "fuzz") {
        assert!(u64::from(img.width()) * u64::from(img.height()) <= 1 << 22);
        let _ = terranav::imagery::grayscale(&img);
    }
});

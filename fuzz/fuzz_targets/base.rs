//! A reference base file: open, every fine image, verify; never a panic.
#![no_main]

#[path = "common.rs"]
mod common;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = common::scratch("base.tnav", data);
    if let Ok(base) = terranav::io::base::ReferenceBase::open(&path, None) {
        for i in 0..base.checkpoints.len() {
            let _ = base.fine(i);
        }
        let _ = base.verify();
    }
});

//! Preliminary-flight CSV: never a panic.
#![no_main]

#[path = "common.rs"]
mod common;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let path = common::scratch("flight.csv", data);
    let _ = terranav::io::route::read_preliminary_flight(&path);
});

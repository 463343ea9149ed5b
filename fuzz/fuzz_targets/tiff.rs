//! A TIFF file as a frame, through every tag accessor and overview, and as
//! a map: never a panic.
#![no_main]

#[path = "common.rs"]
mod common;

use libfuzzer_sys::fuzz_target;
use terranav::io::tiff::{TiffFile, Window};

fuzz_target!(|data: &[u8]| {
    common::limits();
    let path = common::scratch("f.tif", data);
    let _ = terranav::io::frame::read_gray(&path);
    if let Ok(mut tif) = TiffFile::open(&path) {
        let _ = (tif.geo_tags(), tif.transform(), tif.metadata(), tif.color_interps());
        let _ = (tif.nodata(1), tif.band_description(1));
        for level in 0..=tif.overview_count() {
            let _ = tif.read_f64(level, &[1], Window::new(0, 0, 8, 8));
        }
    }
    let _ = terranav::io::map::Map::open(&path, None);
});

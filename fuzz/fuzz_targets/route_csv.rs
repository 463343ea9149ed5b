//! Route CSV text (local metres): never a panic; a route has ≥ 2 finite
//! waypoints.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let path = std::path::Path::new("fuzz.csv");
    if let Ok(route) = terranav::io::route::Route::parse_csv(text, path, None) {
        assert!(route.waypoints().len() >= 2);
        assert!(route.waypoints().iter().all(|w| w.x_m.is_finite() && w.y_m.is_finite()));
    }
});

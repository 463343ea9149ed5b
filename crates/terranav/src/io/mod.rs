//! Files: image frames, maps (GeoTIFF, PNG/JPEG), routes, plots.

pub mod footprint;
pub mod frame;
pub mod geotiff;
pub mod map;
pub mod plot;
pub mod route;

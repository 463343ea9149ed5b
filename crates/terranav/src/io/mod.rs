//! Files: image frames, maps (GeoTIFF, PNG/JPEG), routes, plots.

use std::io::Write;
use std::path::Path;

use crate::error::{Error, Result};

pub mod base;
pub mod footprint;
pub mod frame;
pub mod geotiff;
pub mod limits;
pub mod map;
pub mod plot;
pub mod tiff;

/// Writes `bytes` to `path` atomically: into a temporary file in the same
/// folder, then renamed over `path`. A failure leaves no half-written file.
///
/// # Errors
/// [`Error::Io`] naming the file.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let io_err = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let result = (|| {
        let mut file = std::fs::File::create(&tmp)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.map_err(io_err)
}
pub mod route;

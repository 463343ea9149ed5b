//! The base file: atomic write, open (header, tables, schema, parameters,
//! structural images), fine images read on first use, and the full check.

use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use rusqlite::{Connection, OpenFlags, params};

use super::{
    BaseParams, BlobSource, Calibration, FineImage, Profile, ReferenceBase, ReferenceCheckpoint,
    SCHEMA_VERSION, TABLES, orient,
};
use crate::error::{Error, Result};
use crate::imagery::{GrayImage, Representation};
use crate::io::route::Checkpoint;
use crate::method::{Member, Method, PerMember};

/// FNV-1a, 64 bit, of `bytes`.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h
}

/// The checksum of a blob (schema version 4): FNV-1a 64 over the blob's
/// 8-byte little-endian words, then over its last `len mod 8` bytes —
/// a multiply per 8 bytes, so checking the structural and orientation
/// images of thousands of checkpoints at open takes milliseconds. Each
/// step (xor a word, multiply by the odd FNV prime) is a bijection of the
/// state, so any change within one word, a flipped byte among them,
/// always changes the checksum.
pub(crate) fn blob_checksum(bytes: &[u8]) -> u64 {
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let words = bytes.chunks_exact(8);
    let tail = words.remainder();
    for w in words {
        let mut a = [0u8; 8];
        a.copy_from_slice(w);
        h ^= u64::from_le_bytes(a);
        h = h.wrapping_mul(PRIME);
    }
    for &b in tail {
        h ^= u64::from(b);
        h = h.wrapping_mul(PRIME);
    }
    h
}

fn f32_blob(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

impl ReferenceBase {
    /// Writes the base to `path` atomically (temporary file in the same
    /// folder, one transaction, rename). `hook(i)` is called after each
    /// checkpoint is inserted; an error from it aborts the write and leaves
    /// `path` as it was (tests use it to interrupt a build).
    ///
    /// # Errors
    /// [`Error::Database`] / [`Error::Io`] naming the file;
    /// [`Error::BaseCorrupt`] when a fine image of an opened base cannot be
    /// read; [`Error::InvalidParameter`] for an orientation image that is
    /// not M × 3M.
    pub fn write_with_hook(
        &self,
        path: &Path,
        mut hook: impl FnMut(usize) -> Result<()>,
    ) -> Result<()> {
        let dir = match path.parent() {
            Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
            _ => PathBuf::from("."),
        };
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "base".into());
        let tmp = dir.join(format!(".{name}.{}.tmp", std::process::id()));
        let _ = std::fs::remove_file(&tmp);
        remove_stale_temporaries(&dir, &name);
        let result = self.write_tmp(&tmp, &mut hook).and_then(|()| {
            std::fs::rename(&tmp, path).map_err(|source| Error::Io {
                path: path.to_path_buf(),
                source,
            })
        });
        if result.is_err() {
            let _ = std::fs::remove_file(&tmp);
            let _ = std::fs::remove_file(tmp.with_extension("tmp-journal"));
        }
        result
    }

    /// [`ReferenceBase::write_with_hook`] without a hook.
    ///
    /// # Errors
    /// As [`ReferenceBase::write_with_hook`].
    pub fn write(&self, path: &Path) -> Result<()> {
        self.write_with_hook(path, |_| Ok(()))
    }

    fn write_tmp(&self, tmp: &Path, hook: &mut dyn FnMut(usize) -> Result<()>) -> Result<()> {
        let db = |e: rusqlite::Error| Error::Database {
            path: tmp.to_path_buf(),
            message: e.to_string(),
        };
        let mut conn = Connection::open(tmp).map_err(db)?;
        // Pages of 64 KiB hold a checkpoint's blobs without overflow chains,
        // so opening reads them in a few large pages; secure_delete zeroes
        // the space of cells that page splits move, so no stale copy of a
        // blob (which no checksum covers) stays in the file.
        conn.execute_batch(
            "PRAGMA page_size = 65536;
             PRAGMA secure_delete = ON;
             PRAGMA journal_mode = DELETE;
             CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
             CREATE TABLE checkpoints (seq INTEGER PRIMARY KEY, x_m REAL NOT NULL,
               y_m REAL NOT NULL, z_m REAL NOT NULL, heading_deg REAL NOT NULL,
               distance_m REAL NOT NULL, profile TEXT NOT NULL);
             CREATE TABLE images (seq INTEGER NOT NULL, kind TEXT NOT NULL,
               width INTEGER NOT NULL, height INTEGER NOT NULL, data BLOB NOT NULL,
               checksum INTEGER NOT NULL, PRIMARY KEY (seq, kind));
             CREATE TABLE scales (method TEXT PRIMARY KEY, scale REAL NOT NULL);",
        )
        .map_err(db)?;
        let tx = conn.transaction().map_err(db)?;
        let params_json = serde_json::to_string(&self.params).map_err(|e| Error::Database {
            path: tmp.to_path_buf(),
            message: e.to_string(),
        })?;
        let calibration = match &self.calibration {
            Some(c) => Some(serde_json::to_string(c).map_err(|e| Error::Database {
                path: tmp.to_path_buf(),
                message: e.to_string(),
            })?),
            None => None,
        };
        let rows = [
            ("schema_version", SCHEMA_VERSION.to_string()),
            ("params", params_json),
            ("global_profile", self.global_profile.clone()),
        ];
        for (k, v) in rows
            .into_iter()
            .chain(calibration.map(|c| ("calibration", c)))
        {
            tx.execute("INSERT INTO meta VALUES (?1, ?2)", params![k, v])
                .map_err(db)?;
        }
        for m in Member::product(&Method::ALL, &Representation::ALL) {
            tx.execute(
                "INSERT INTO scales VALUES (?1, ?2)",
                params![m.code(), self.scales.get(m)],
            )
            .map_err(db)?;
        }
        for (i, rc) in self.checkpoints.iter().enumerate() {
            let c = &rc.checkpoint;
            tx.execute(
                "INSERT INTO checkpoints VALUES (?1, ?2, ?3, ?4, ?5, ?6, ?7)",
                params![
                    c.seq as i64,
                    c.x_m,
                    c.y_m,
                    c.z_m,
                    c.heading_deg,
                    c.distance_m,
                    rc.profile
                ],
            )
            .map_err(db)?;
            let fine = self.fine(i)?;
            let s = &rc.structural;
            let mut blobs = vec![
                ("structural", s.width(), s.height(), f32_blob(s.pixels())),
                ("fine", fine.side(), fine.side(), fine.to_blob()),
            ];
            if let Some(o) = &rc.orientation {
                let blob = orient::to_blob(o).map_err(|message| {
                    Error::invalid(
                        "orientation image",
                        format!("checkpoint {}", c.seq),
                        message,
                    )
                })?;
                blobs.push(("orientation", o.width(), o.height(), blob));
            }
            for (kind, w, h, blob) in blobs {
                tx.execute(
                    "INSERT INTO images VALUES (?1, ?2, ?3, ?4, ?5, ?6)",
                    params![
                        c.seq as i64,
                        kind,
                        w as i64,
                        h as i64,
                        blob,
                        blob_checksum(&blob) as i64
                    ],
                )
                .map_err(db)?;
            }
            hook(i)?;
        }
        tx.commit().map_err(db)?;
        conn.close().map_err(|(_, e)| db(e))?;
        Ok(())
    }

    /// Opens a base, checking (in order) that the file exists and is a
    /// complete SQLite database (header, length), every table, the schema
    /// version, the parameters (equal to `expected` when given), the
    /// profiles and scales, and every structural and orientation image's
    /// checksum and size (the orientation images decoded to f32).
    /// The fine images are read and checked on first use
    /// ([`ReferenceBase::fine`]); [`ReferenceBase::verify`] checks
    /// everything at once.
    ///
    /// # Errors
    /// [`Error::Io`] for a missing file; [`Error::BaseCorrupt`] for a file
    /// that is not SQLite, is truncated, or has a bad blob;
    /// [`Error::BaseMissingTable`] naming the table;
    /// [`Error::BaseSchemaVersion`] (with a rebuild hint);
    /// [`Error::BaseConfigMismatch`] naming the first differing field.
    pub fn open(path: &Path, expected: Option<&BaseParams>) -> Result<ReferenceBase> {
        let corrupt = |message: String| Error::BaseCorrupt {
            path: path.to_path_buf(),
            message,
        };
        check_header(path)?;
        let sql = |e: rusqlite::Error| corrupt(e.to_string());
        let conn =
            Connection::open_with_flags(path, OpenFlags::SQLITE_OPEN_READ_ONLY).map_err(sql)?;
        // Read the pages through a memory map (up to 1 GiB of the file):
        // opening reads every page (the blob sizes, then the structural and
        // orientation images, which share pages with the fine images), and
        // copying them through read(2) cost as much as checking them. The
        // map is dropped at the end of `open` (the fine images read later
        // go through read(2)), so a file truncated in place by another
        // program while a flight runs is an error, not a SIGBUS; `write`
        // replaces a base by a rename, never in place.
        conn.pragma_update(None, "mmap_size", 1i64 << 30)
            .map_err(sql)?;
        for table in TABLES {
            let n: i64 = conn
                .query_row(
                    "SELECT count(*) FROM sqlite_master WHERE type = 'table' AND name = ?1",
                    [table],
                    |r| r.get(0),
                )
                .map_err(sql)?;
            if n == 0 {
                return Err(Error::BaseMissingTable {
                    path: path.to_path_buf(),
                    table: table.into(),
                });
            }
        }
        crate::io::limits::check_base_text(&conn, path)?;
        let meta = |key: &str| -> Result<String> {
            conn.query_row("SELECT value FROM meta WHERE key = ?1", [key], |r| r.get(0))
                .map_err(|e| corrupt(format!("meta key {key:?}: {e}")))
        };
        let version = meta("schema_version")?;
        if version.trim() != SCHEMA_VERSION.to_string() {
            return Err(Error::BaseSchemaVersion {
                path: path.to_path_buf(),
                found: version,
                expected: SCHEMA_VERSION,
            });
        }
        let params_text = meta("params")?;
        let params: BaseParams = serde_json::from_str(&params_text)
            .map_err(|e| corrupt(format!("meta.params is not valid: {e}")))?;
        if let Some(expected) = expected
            && expected != &params
        {
            let a = serde_json::to_value(&params).unwrap_or_default();
            let b = serde_json::to_value(expected).unwrap_or_default();
            let (field, base, current) =
                first_difference("", &a, &b).unwrap_or(("params".into(), params_text, "?".into()));
            return Err(Error::BaseConfigMismatch {
                path: path.to_path_buf(),
                field,
                base,
                current,
            });
        }
        params
            .validate()
            .map_err(|e| corrupt(format!("meta.params: {e}")))?;
        let global_profile = meta("global_profile")?;
        Profile::from_json(&global_profile).map_err(|e| corrupt(e.to_string()))?;
        let calibration = match conn.query_row(
            "SELECT value FROM meta WHERE key = 'calibration'",
            [],
            |r| r.get::<_, String>(0),
        ) {
            Ok(text) => {
                let c: Calibration = serde_json::from_str(&text)
                    .map_err(|e| corrupt(format!("meta.calibration is not valid: {e}")))?;
                c.validate()
                    .map_err(|e| corrupt(format!("meta.calibration: {e}")))?;
                Some(c)
            }
            Err(rusqlite::Error::QueryReturnedNoRows) => None,
            Err(e) => return Err(corrupt(format!("meta key \"calibration\": {e}"))),
        };
        let scales = read_scales(&conn, path)?;
        crate::io::limits::check_base_blobs(&conn, path, params.structural_px(), params.fine_px())?;

        let mut checkpoints = Vec::new();
        {
            let mut st = conn
                .prepare(
                    "SELECT c.seq, c.x_m, c.y_m, c.z_m, c.heading_deg, c.distance_m, c.profile,
                       i.width, i.height, i.data, i.checksum,
                       o.width, o.height, o.data, o.checksum
                     FROM checkpoints c
                       LEFT JOIN images i ON i.seq = c.seq AND i.kind = 'structural'
                       LEFT JOIN images o ON o.seq = c.seq AND o.kind = 'orientation'
                     ORDER BY c.seq",
                )
                .map_err(sql)?;
            let mut rows = st.query([]).map_err(sql)?;
            let m = params.structural_px();
            while let Some(r) = rows.next().map_err(sql)? {
                let checkpoint = Checkpoint {
                    seq: r.get::<_, i64>(0).map_err(sql)? as usize,
                    x_m: r.get(1).map_err(sql)?,
                    y_m: r.get(2).map_err(sql)?,
                    z_m: r.get(3).map_err(sql)?,
                    heading_deg: r.get(4).map_err(sql)?,
                    distance_m: r.get(5).map_err(sql)?,
                };
                let seq = checkpoint.seq;
                let profile: String = r.get(6).map_err(sql)?;
                Profile::from_json(&profile)
                    .map_err(|e| corrupt(format!("checkpoint {seq}: {e}")))?;
                // The blobs borrowed from the row (no copy).
                let blob = |at: usize| blob_at(r, at).map_err(sql);
                let missing =
                    |kind: &str| corrupt(format!("checkpoint {seq} {kind} image: missing"));
                let (w, h, data, sum) = blob(7)?.ok_or_else(|| missing("structural"))?;
                let structural = f32_image(path, seq, "structural", (w, h, data, sum), (m, m))?;
                let orientation = if params.uses_orientation() {
                    let (w, h, data, sum) = blob(11)?.ok_or_else(|| missing("orientation"))?;
                    Some(orientation_image(path, seq, (w, h, data, sum), m)?)
                } else {
                    None
                };
                checkpoints.push(ReferenceCheckpoint::unloaded(
                    checkpoint,
                    structural,
                    orientation,
                    profile,
                ));
            }
        }
        if checkpoints.is_empty() {
            return Err(corrupt("no checkpoints".into()));
        }
        conn.pragma_update(None, "mmap_size", 0i64).map_err(sql)?;
        Ok(ReferenceBase {
            params,
            checkpoints,
            scales,
            global_profile,
            calibration,
            source: Some(BlobSource {
                path: path.to_path_buf(),
                conn: Arc::new(Mutex::new(conn)),
            }),
        })
    }

    /// The full check of an opened base (`terranav base verify`): SQLite's
    /// `quick_check` of the whole file, then every fine image read and its
    /// checksum and size checked ([`ReferenceBase::open`] has checked the
    /// rest).
    ///
    /// # Errors
    /// [`Error::BaseCorrupt`] naming the first problem.
    pub fn verify(&self) -> Result<()> {
        if let Some(source) = &self.source {
            let conn = source.conn.lock().map_err(|_| Error::BaseCorrupt {
                path: source.path.clone(),
                message: "the base file's connection was poisoned by a panic".into(),
            })?;
            let check: String = conn
                .query_row("PRAGMA quick_check", [], |r| r.get(0))
                .map_err(|e| Error::BaseCorrupt {
                    path: source.path.clone(),
                    message: e.to_string(),
                })?;
            if check != "ok" {
                return Err(Error::BaseCorrupt {
                    path: source.path.clone(),
                    message: format!("SQLite quick_check: {check}"),
                });
            }
        }
        self.load_all()
    }
}

/// Checks that `path` is an SQLite file as long as its header says.
fn check_header(path: &Path) -> Result<()> {
    let io = |source| Error::Io {
        path: path.to_path_buf(),
        source,
    };
    let corrupt = |message: String| Error::BaseCorrupt {
        path: path.to_path_buf(),
        message,
    };
    let head = {
        use std::io::Read;
        let mut f = std::fs::File::open(path).map_err(io)?;
        let mut head = [0u8; 100];
        let n = f.read(&mut head).map_err(io)?;
        head[..n].to_vec()
    };
    if !head.starts_with(b"SQLite format 3\0") || head.len() < 100 {
        return Err(corrupt("not an SQLite database (bad header)".into()));
    }
    // Page size × page count from the header must match the file length:
    // catches a truncated file before SQLite reads past its end.
    let page_size = match u16::from_be_bytes([head[16], head[17]]) {
        1 => 65536u64,
        p => u64::from(p),
    };
    let pages = u64::from(u32::from_be_bytes([head[28], head[29], head[30], head[31]]));
    let len = std::fs::metadata(path).map_err(io)?.len();
    if pages > 0 && page_size * pages > len {
        return Err(corrupt(format!(
            "truncated: the header announces {} bytes, the file has {len}",
            page_size * pages
        )));
    }
    Ok(())
}

fn read_scales(conn: &Connection, path: &Path) -> Result<PerMember<f64>> {
    let corrupt = |message: String| Error::BaseCorrupt {
        path: path.to_path_buf(),
        message,
    };
    let sql = |e: rusqlite::Error| corrupt(e.to_string());
    let mut scales = PerMember::from_fn(|_| 1.0);
    let mut st = conn
        .prepare("SELECT method, scale FROM scales")
        .map_err(sql)?;
    let rows = st
        .query_map([], |r| Ok((r.get::<_, String>(0)?, r.get::<_, f64>(1)?)))
        .map_err(sql)?;
    for row in rows {
        let (m, s) = row.map_err(sql)?;
        let m: Member = m.parse().map_err(|e: Error| corrupt(e.to_string()))?;
        if !(s.is_finite() && s > 0.0) {
            return Err(corrupt(format!("scale of {m} is {s}")));
        }
        *scales.get_mut(m) = s;
    }
    Ok(scales)
}

/// An image row of the `images` table: width, height, data, checksum.
type Blob<'r> = (i64, i64, &'r [u8], i64);

/// The image row in columns `at..at + 4` of `r` (`None` where the join
/// found none), its data borrowed from the row.
fn blob_at<'r>(r: &'r rusqlite::Row<'_>, at: usize) -> rusqlite::Result<Option<Blob<'r>>> {
    let w = r.get::<_, Option<i64>>(at)?;
    let h = r.get::<_, Option<i64>>(at + 1)?;
    let data = r.get_ref(at + 2)?.as_blob_or_null().map_err(|e| {
        rusqlite::Error::FromSqlConversionFailure(at + 2, rusqlite::types::Type::Blob, Box::new(e))
    })?;
    let sum = r.get::<_, Option<i64>>(at + 3)?;
    Ok(match (w, h, data, sum) {
        (Some(w), Some(h), Some(d), Some(s)) => Some((w, h, d, s)),
        _ => None,
    })
}

/// Checks a blob (checksum, size) and decodes an f32 image of `ew` × `eh`.
fn f32_image(
    path: &Path,
    seq: usize,
    kind: &str,
    (w, h, data, sum): (i64, i64, &[u8], i64),
    (ew, eh): (usize, usize),
) -> Result<GrayImage> {
    let corrupt = |message: String| Error::BaseCorrupt {
        path: path.to_path_buf(),
        message: format!("checkpoint {seq} {kind} image: {message}"),
    };
    if blob_checksum(data) as i64 != sum {
        return Err(corrupt("checksum mismatch".into()));
    }
    if w as usize != ew || h as usize != eh || data.len() != 4 * ew * eh {
        return Err(corrupt(format!(
            "{w}×{h} ({} bytes), expected {ew}×{eh}",
            data.len()
        )));
    }
    let px = data
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    GrayImage::new(ew, eh, px).map_err(|e| corrupt(e.to_string()))
}

/// Checks an orientation blob (checksum, size) and decodes it (M × 3M).
fn orientation_image(
    path: &Path,
    seq: usize,
    (w, h, data, sum): (i64, i64, &[u8], i64),
    m: usize,
) -> Result<GrayImage> {
    let corrupt = |message: String| Error::BaseCorrupt {
        path: path.to_path_buf(),
        message: format!("checkpoint {seq} orientation image: {message}"),
    };
    if blob_checksum(data) as i64 != sum {
        return Err(corrupt("checksum mismatch".into()));
    }
    if w as usize != m || h as usize != 3 * m {
        return Err(corrupt(format!("{w}×{h}, expected {m}×{}", 3 * m)));
    }
    orient::from_blob(data, m).map_err(corrupt)
}

/// Reads and checks checkpoint `seq`'s fine image (`side`²).
pub(super) fn read_fine(
    conn: &Connection,
    path: &Path,
    seq: usize,
    side: usize,
) -> Result<FineImage> {
    let corrupt = |message: String| Error::BaseCorrupt {
        path: path.to_path_buf(),
        message: format!("checkpoint {seq} fine image: {message}"),
    };
    let (w, h, data, sum): (i64, i64, Vec<u8>, i64) = conn
        .query_row(
            "SELECT width, height, data, checksum FROM images WHERE seq = ?1 AND kind = 'fine'",
            params![seq as i64],
            |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)),
        )
        .map_err(|e| corrupt(e.to_string()))?;
    if blob_checksum(&data) as i64 != sum {
        return Err(corrupt("checksum mismatch".into()));
    }
    if w as usize != side || h as usize != side {
        return Err(corrupt(format!("{w}×{h}, expected {side}×{side}")));
    }
    FineImage::from_blob(&data, side).map_err(corrupt)
}

/// Removes the temporary files (`.NAME.PID.tmp` and its `-journal`) that a
/// write of `name` killed by a signal left in `dir`: those whose process
/// no longer runs (Linux: no `/proc/PID`; elsewhere they are kept, and they
/// never clash with a new write, which uses its own PID).
fn remove_stale_temporaries(dir: &Path, name: &str) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let prefix = format!(".{name}.");
    for entry in entries.flatten() {
        let file = entry.file_name().to_string_lossy().into_owned();
        let Some(rest) = file.strip_prefix(&prefix) else {
            continue;
        };
        let Some(pid) = rest
            .strip_suffix(".tmp")
            .or_else(|| rest.strip_suffix(".tmp-journal"))
            .and_then(|p| p.parse::<u32>().ok())
        else {
            continue;
        };
        if pid != std::process::id() && !process_alive(pid) {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

/// Whether process `pid` runs (Linux: `/proc/PID` exists; elsewhere assumed).
fn process_alive(pid: u32) -> bool {
    if cfg!(target_os = "linux") {
        Path::new(&format!("/proc/{pid}")).exists()
    } else {
        true
    }
}

/// The first leaf where two JSON values differ: (dotted path, a, b).
fn first_difference(
    prefix: &str,
    a: &serde_json::Value,
    b: &serde_json::Value,
) -> Option<(String, String, String)> {
    use serde_json::Value;
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let mut keys: Vec<&String> = x.keys().chain(y.keys()).collect();
            keys.sort();
            keys.dedup();
            keys.into_iter().find_map(|k| {
                let p = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                first_difference(
                    &p,
                    x.get(k).unwrap_or(&Value::Null),
                    y.get(k).unwrap_or(&Value::Null),
                )
            })
        }
        _ if a == b => None,
        _ => Some((prefix.to_string(), a.to_string(), b.to_string())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_flipped_byte_changes_the_blob_checksum() {
        // 8-byte words and a 5-byte tail; against the byte-wise FNV-1a as a
        // check that both are hashes of the content, not of the length.
        let blob: Vec<u8> = (0..45u32).map(|i| (i * 73 % 251) as u8).collect();
        let sum = blob_checksum(&blob);
        assert_ne!(sum, blob_checksum(&blob[..44]));
        assert_ne!(sum, fnv1a64(&blob));
        for i in 0..blob.len() {
            for bit in 0..8 {
                let mut b = blob.clone();
                b[i] ^= 1 << bit;
                assert_ne!(blob_checksum(&b), sum, "byte {i} bit {bit}");
            }
        }
        assert_eq!(blob_checksum(&[]), 0xcbf2_9ce4_8422_2325);
    }
}

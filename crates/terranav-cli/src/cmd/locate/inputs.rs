//! The frames of a batch and their views: FRAME arguments, `--frames` (a
//! folder or a glob) and the `--poses` CSV, resolved into one list in input
//! order before any frame is read.

use std::collections::HashMap;
use std::ffi::OsString;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

use super::Args;

/// Extensions of the files a `--frames` folder contributes (any case).
pub const FRAME_EXTENSIONS: [&str; 5] = ["png", "jpg", "jpeg", "tif", "tiff"];

/// A frame's view: heading and altitude, and its true position if known.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    /// Heading of the camera's up axis, degrees clockwise from north.
    pub heading_deg: f64,
    /// Altitude above ground, metres.
    pub altitude_m: f64,
    /// The true position (local metres), for error_m.
    pub truth_m: Option<(f64, f64)>,
}

/// One row to be made: the image, its pose, or why it cannot be read.
#[derive(Clone, Debug, PartialEq)]
pub struct Item {
    /// The image file (as listed or resolved).
    pub image: PathBuf,
    /// Its view.
    pub pose: Pose,
    /// Set when the frame is known to be missing (the row's status).
    pub missing: Option<String>,
}

/// The batch's frames in input order, each with its pose.
///
/// Without `--poses` every frame gets `--heading-deg`/`--altitude-m`. With
/// `--poses` alone, its rows are the frames (in its order; a file that does
/// not exist is a row with a `missing` status). With `--poses` and frames,
/// each frame takes the pose row of its file name; a frame without one is an
/// error naming it, and a pose row matching no frame becomes a `missing` row
/// after the frames.
pub fn resolve(args: &Args) -> anyhow::Result<Vec<Item>> {
    let mut listed: Vec<PathBuf> = args.frame.clone();
    if let Some(spec) = &args.frames {
        listed.extend(expand_frames(spec)?);
    }
    let Some(poses_path) = &args.poses else {
        let (Some(heading_deg), Some(altitude_m)) = (args.heading_deg, args.altitude_m) else {
            bail!("give --heading-deg and --altitude-m (every frame) or --poses CSV");
        };
        check_view(heading_deg, altitude_m)?;
        if listed.is_empty() {
            bail!("no frames: give FRAME arguments, --frames DIR|GLOB or --poses CSV");
        }
        let pose = Pose {
            heading_deg,
            altitude_m,
            truth_m: None,
        };
        return Ok(listed
            .into_iter()
            .map(|image| Item {
                image,
                pose,
                missing: None,
            })
            .collect());
    };
    let poses = read_poses(poses_path)?;
    if poses.is_empty() {
        bail!("{}: no frames listed", poses_path.display());
    }
    if listed.is_empty() {
        return Ok(poses
            .into_iter()
            .map(|r| {
                let missing = (!r.image.is_file()).then(|| {
                    format!(
                        "missing: no such file (listed in {} line {})",
                        poses_path.display(),
                        r.line
                    )
                });
                Item {
                    image: r.image,
                    pose: r.pose,
                    missing,
                }
            })
            .collect());
    }
    match_poses(listed, poses, poses_path)
}

/// Frames given with a poses file: each frame takes the row of its file name.
fn match_poses(
    listed: Vec<PathBuf>,
    poses: Vec<PoseRow>,
    poses_path: &Path,
) -> anyhow::Result<Vec<Item>> {
    let by_name: HashMap<OsString, usize> = poses
        .iter()
        .enumerate()
        .map(|(i, r)| (file_name(&r.image), i))
        .collect();
    let mut seen: HashMap<OsString, &Path> = HashMap::new();
    let mut used = vec![false; poses.len()];
    let mut unposed = Vec::new();
    let mut items = Vec::with_capacity(listed.len());
    for image in &listed {
        let name = file_name(image);
        if let Some(other) = seen.insert(name.clone(), image) {
            bail!(
                "frames {} and {} share a file name, so --poses {} cannot tell them apart",
                other.display(),
                image.display(),
                poses_path.display()
            );
        }
        match by_name.get(&name) {
            Some(&i) => {
                used[i] = true;
                items.push(Item {
                    image: image.clone(),
                    pose: poses[i].pose,
                    missing: None,
                });
            }
            None => unposed.push(image.display().to_string()),
        }
    }
    if !unposed.is_empty() {
        let shown: Vec<&str> = unposed.iter().take(5).map(String::as_str).collect();
        bail!(
            "{} frame(s) have no row in --poses {}: {}{} (every frame needs its pose there)",
            unposed.len(),
            poses_path.display(),
            shown.join(", "),
            if unposed.len() > shown.len() {
                ", …"
            } else {
                ""
            }
        );
    }
    for (r, used) in poses.into_iter().zip(used) {
        if !used {
            items.push(Item {
                missing: Some(format!(
                    "missing: listed in {} line {}, not among the frames",
                    poses_path.display(),
                    r.line
                )),
                image: r.image,
                pose: r.pose,
            });
        }
    }
    Ok(items)
}

fn file_name(path: &Path) -> OsString {
    path.file_name()
        .map(|n| n.to_os_string())
        .unwrap_or_else(|| path.as_os_str().to_os_string())
}

fn check_view(heading_deg: f64, altitude_m: f64) -> anyhow::Result<()> {
    if !heading_deg.is_finite() {
        bail!("--heading-deg {heading_deg} must be finite");
    }
    if !(altitude_m.is_finite() && altitude_m > 0.0) {
        bail!("--altitude-m {altitude_m} must be a positive height in metres");
    }
    Ok(())
}

/// `--frames`: a folder (its image files, sorted by name) or a pattern with
/// `*` (any run of characters) and `?` (one character) in its last
/// component (matching files, sorted). Names starting with `.` are skipped
/// unless the pattern starts with one.
pub fn expand_frames(spec: &str) -> anyhow::Result<Vec<PathBuf>> {
    let path = Path::new(spec);
    if path.is_dir() {
        let mut found: Vec<PathBuf> = files_of(path)?
            .into_iter()
            .filter(|p| {
                let hidden = p
                    .file_name()
                    .is_some_and(|n| n.to_string_lossy().starts_with('.'));
                let image = p.extension().is_some_and(|e| {
                    let e = e.to_string_lossy().to_ascii_lowercase();
                    FRAME_EXTENSIONS.contains(&e.as_str())
                });
                image && !hidden
            })
            .collect();
        found.sort_by(|a, b| a.file_name().cmp(&b.file_name()));
        if found.is_empty() {
            bail!(
                "--frames {spec}: no frames in the folder (files ending .{})",
                FRAME_EXTENSIONS.join(", .")
            );
        }
        return Ok(found);
    }
    let pattern = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    if !has_wildcard(&pattern) {
        bail!("--frames {spec}: not a folder, and no * or ? in its last component");
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    if has_wildcard(&dir.to_string_lossy()) {
        bail!("--frames {spec}: only the last path component may hold * or ?");
    }
    let pattern: Vec<char> = pattern.chars().collect();
    let mut found: Vec<PathBuf> = files_of(dir)?
        .into_iter()
        .filter(|p| {
            let name: Vec<char> = p
                .file_name()
                .map(|n| n.to_string_lossy().chars().collect())
                .unwrap_or_default();
            let hidden = name.first() == Some(&'.') && pattern.first() != Some(&'.');
            !hidden && glob_match(&pattern, &name)
        })
        .collect();
    found.sort();
    if found.is_empty() {
        bail!("--frames {spec}: no file matches");
    }
    Ok(found)
}

fn has_wildcard(text: &str) -> bool {
    text.contains(['*', '?'])
}

/// The regular files of `dir` (as `dir/name`).
fn files_of(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let entries =
        std::fs::read_dir(dir).with_context(|| format!("--frames: reading {}", dir.display()))?;
    let mut out = Vec::new();
    for e in entries {
        let e = e.with_context(|| format!("--frames: reading {}", dir.display()))?;
        let p = e.path();
        if p.is_file() {
            out.push(if dir == Path::new(".") {
                PathBuf::from(e.file_name())
            } else {
                p
            });
        }
    }
    Ok(out)
}

/// Whether `name` matches `pattern` (`*` any run, `?` one character),
/// iteratively with one backtrack point (linear in practice).
pub fn glob_match(pattern: &[char], name: &[char]) -> bool {
    let (mut p, mut n) = (0, 0);
    let mut star: Option<(usize, usize)> = None;
    while n < name.len() {
        match pattern.get(p) {
            Some('*') => {
                star = Some((p, n));
                p += 1;
            }
            Some(&c) if c == '?' || c == name[n] => {
                p += 1;
                n += 1;
            }
            _ => match star {
                Some((sp, sn)) => {
                    p = sp + 1;
                    n = sn + 1;
                    star = Some((sp, sn + 1));
                }
                None => return false,
            },
        }
    }
    pattern[p..].iter().all(|&c| c == '*')
}

/// One row of the poses file.
#[derive(Clone, Debug, PartialEq)]
struct PoseRow {
    image: PathBuf,
    pose: Pose,
    line: usize,
}

/// Reads `image,heading_deg,altitude_m[,x_m,y_m]`: a header naming the
/// columns (any order), `#` comments and blank lines skipped, image paths
/// relative to the CSV's folder. Errors name the file, line and field.
fn read_poses(path: &Path) -> anyhow::Result<Vec<PoseRow>> {
    let text = terranav::io::limits::read_csv_text(path)
        .with_context(|| format!("--poses {}", path.display()))?;
    let at = |line: usize| format!("{} line {line}", path.display());
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.split('#').next().unwrap_or("").trim()))
        .filter(|(_, l)| !l.is_empty());
    let Some((header_line, header)) = lines.next() else {
        bail!(
            "{}: empty; expected a header image,heading_deg,altitude_m[,x_m,y_m]",
            path.display()
        );
    };
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let column = |name: &str| names.iter().position(|&n| n == name);
    let need = |name: &str| {
        column(name).with_context(|| {
            format!(
                "{}: no column {name:?} in the header {header:?} (expected image,heading_deg,altitude_m[,x_m,y_m])",
                at(header_line)
            )
        })
    };
    let (image_c, heading_c, altitude_c) =
        (need("image")?, need("heading_deg")?, need("altitude_m")?);
    let truth_c = match (column("x_m"), column("y_m")) {
        (Some(x), Some(y)) => Some((x, y)),
        (None, None) => None,
        _ => bail!(
            "{}: give both x_m and y_m (the true position) or neither",
            at(header_line)
        ),
    };
    let folder = path.parent().unwrap_or(Path::new(""));
    let mut rows: Vec<PoseRow> = Vec::new();
    let mut first_line: HashMap<OsString, usize> = HashMap::new();
    for (line, l) in lines {
        let fields: Vec<&str> = l.split(',').map(str::trim).collect();
        if fields.len() != names.len() {
            bail!(
                "{}: {} fields, the header has {}",
                at(line),
                fields.len(),
                names.len()
            );
        }
        let number = |c: usize| -> anyhow::Result<f64> {
            let v: f64 = fields[c].parse().map_err(|_| {
                anyhow::anyhow!(
                    "{}, field {}: {:?} is not a number",
                    at(line),
                    names[c],
                    fields[c]
                )
            })?;
            if !v.is_finite() {
                bail!("{}, field {}: {v} is not finite", at(line), names[c]);
            }
            Ok(v)
        };
        if fields[image_c].is_empty() {
            bail!("{}, field image: empty", at(line));
        }
        let image = folder.join(fields[image_c]);
        let pose = Pose {
            heading_deg: number(heading_c)?,
            altitude_m: number(altitude_c)?,
            truth_m: match truth_c {
                Some((x, y)) => Some((number(x)?, number(y)?)),
                None => None,
            },
        };
        if pose.altitude_m <= 0.0 {
            bail!(
                "{}, field altitude_m: {} must be a positive height in metres",
                at(line),
                pose.altitude_m
            );
        }
        if let Some(first) = first_line.insert(file_name(&image), line) {
            bail!(
                "{}, field image: {:?} is listed again (first at line {first})",
                at(line),
                fields[image_c]
            );
        }
        rows.push(PoseRow { image, pose, line });
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::glob_match;

    fn m(p: &str, n: &str) -> bool {
        glob_match(
            &p.chars().collect::<Vec<_>>(),
            &n.chars().collect::<Vec<_>>(),
        )
    }

    #[test]
    fn glob_matches_star_and_question_mark_like_a_shell() {
        assert!(m("*.png", "a.png"));
        assert!(m("*.png", ".png"));
        assert!(!m("*.png", "a.png.txt"));
        assert!(m("f??.png", "f01.png"));
        assert!(!m("f??.png", "f1.png"));
        assert!(m("*a*b*", "xxaYYbZZ"));
        assert!(!m("*a*b*", "xxbYYa"));
        assert!(m("*", ""));
        assert!(!m("?", ""));
        assert!(m("a*", "a"));
        assert!(m("**x", "abx"));
        assert!(m("frame_*_?.tif", "frame_0001_a.tif"));
    }
}

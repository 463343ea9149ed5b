//! The reference base file: round trip, corruption, config mismatch,
//! atomic build.

mod common;

use common::{checkpoints, small_base, small_params, synthetic_map, temp_dir};
use terranav::Error;
use terranav::io::base::{BaseParams, ReferenceBase, SCHEMA_VERSION};

#[test]
fn a_written_base_opens_to_an_equal_base() {
    let (_, base) = small_base(1);
    assert!(base.checkpoints.len() >= 10);
    let dir = temp_dir("roundtrip");
    let path = dir.join("route.tnav");
    base.write(&path).unwrap();
    let back = ReferenceBase::open(&path, Some(&small_params())).unwrap();
    // Fine images are read on first use: none yet, all after load_all.
    assert!(back.checkpoints.iter().all(|c| c.fine_loaded().is_none()));
    back.load_all().unwrap();
    assert_eq!(back, base);
    for (a, b) in back.checkpoints.iter().zip(&base.checkpoints) {
        assert_eq!(a.fine_loaded(), b.fine_loaded());
    }
    // Nothing but the base is left in the folder.
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "{names:?}");
}

#[test]
fn a_base_built_with_another_config_is_refused_naming_the_field() {
    let (_, base) = small_base(2);
    let path = temp_dir("config").join("b.tnav");
    base.write(&path).unwrap();
    let mut other = small_params();
    other.signal.size = 24;
    let err = ReferenceBase::open(&path, Some(&other)).unwrap_err();
    match &err {
        Error::BaseConfigMismatch {
            field,
            base,
            current,
            ..
        } => {
            assert_eq!(field, "signal.size");
            assert_eq!(base, "16");
            assert_eq!(current, "24");
        }
        e => panic!("unexpected {e}"),
    }
    assert!(err.to_string().contains("rebuild"), "{err}");
}

fn sql(path: &std::path::Path, statement: &str) {
    let conn = rusqlite::Connection::open(path).unwrap();
    conn.execute_batch(statement).unwrap();
}

#[test]
fn a_flipped_byte_inside_a_blob_is_caught_by_its_checksum() {
    let (_, base) = small_base(3);
    let path = temp_dir("flip").join("b.tnav");
    base.write(&path).unwrap();
    // Find one byte of a reference image in the file and flip it.
    let mut bytes = std::fs::read(&path).unwrap();
    let needle: Vec<u8> = base.checkpoints[3].structural.pixels()[100..108]
        .iter()
        .flat_map(|v| v.to_le_bytes())
        .collect();
    let at = bytes
        .windows(needle.len())
        .position(|w| w == needle)
        .unwrap();
    bytes[at + 2] ^= 0x10;
    std::fs::write(&path, &bytes).unwrap();
    let err = ReferenceBase::open(&path, None).unwrap_err();
    assert!(
        matches!(&err, Error::BaseCorrupt { message, .. } if message.contains("checksum")),
        "{err}"
    );
}

#[test]
fn a_flipped_byte_in_a_fine_image_is_caught_on_first_use_and_by_verify() {
    let (_, base) = small_base(3);
    let path = temp_dir("flipfine").join("b.tnav");
    base.write(&path).unwrap();
    // The fine blob: offset and step (f32), then one byte per pixel; find
    // its 8-byte header in the file and flip a pixel byte after it.
    let blob = base.fine(5).unwrap().to_blob();
    let mut bytes = std::fs::read(&path).unwrap();
    let at = bytes.windows(64).position(|w| w == &blob[..64]).unwrap();
    bytes[at + 40] ^= 0x01;
    std::fs::write(&path, &bytes).unwrap();
    // Opening reads no fine image: it succeeds.
    let opened = ReferenceBase::open(&path, None).unwrap();
    assert!(opened.fine(4).is_ok());
    for err in [opened.fine(5).unwrap_err(), opened.verify().unwrap_err()] {
        assert!(
            matches!(&err, Error::BaseCorrupt { message, .. }
                if message.contains("checkpoint 5 fine image") && message.contains("checksum")),
            "{err}"
        );
    }
}

#[test]
fn a_truncated_file_is_reported_as_damaged() {
    let (_, base) = small_base(4);
    let path = temp_dir("trunc").join("b.tnav");
    base.write(&path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
    let err = ReferenceBase::open(&path, None).unwrap_err();
    assert!(
        matches!(&err, Error::BaseCorrupt { message, .. } if message.contains("truncated")),
        "{err}"
    );
}

#[test]
fn a_file_that_is_not_sqlite_is_reported_as_damaged() {
    let path = temp_dir("notsql").join("b.tnav");
    std::fs::write(&path, b"hello, this is not a database at all").unwrap();
    let err = ReferenceBase::open(&path, None).unwrap_err();
    assert!(matches!(err, Error::BaseCorrupt { .. }), "{err}");
}

#[test]
fn a_missing_table_is_named() {
    let (_, base) = small_base(5);
    let path = temp_dir("table").join("b.tnav");
    base.write(&path).unwrap();
    sql(&path, "DROP TABLE scales;");
    let err = ReferenceBase::open(&path, None).unwrap_err();
    assert!(
        matches!(&err, Error::BaseMissingTable { table, .. } if table == "scales"),
        "{err}"
    );
}

#[test]
fn another_schema_version_is_refused() {
    let (_, base) = small_base(6);
    let path = temp_dir("schema").join("b.tnav");
    base.write(&path).unwrap();
    sql(
        &path,
        "UPDATE meta SET value = '99' WHERE key = 'schema_version';",
    );
    let err = ReferenceBase::open(&path, None).unwrap_err();
    assert!(
        matches!(&err, Error::BaseSchemaVersion { found, expected, .. } if found == "99" && *expected == SCHEMA_VERSION),
        "{err}"
    );
}

#[test]
fn a_missing_base_is_an_io_error_naming_the_file() {
    let err = ReferenceBase::open(std::path::Path::new("/nonexistent/x.tnav"), None).unwrap_err();
    assert!(matches!(err, Error::Io { .. }));
    assert!(err.to_string().contains("/nonexistent/x.tnav"));
}

#[test]
fn an_interrupted_build_leaves_the_previous_base_and_no_temporary_file() {
    let (_, base) = small_base(7);
    let dir = temp_dir("atomic");
    let path = dir.join("b.tnav");
    base.write(&path).unwrap();
    let before = std::fs::read(&path).unwrap();
    let mut other = base.clone();
    other.checkpoints.truncate(5);
    let err = other
        .write_with_hook(&path, |i| {
            if i == 2 {
                Err(Error::invalid("build", "interrupted", "test"))
            } else {
                Ok(())
            }
        })
        .unwrap_err();
    assert!(err.to_string().contains("interrupted"));
    assert_eq!(std::fs::read(&path).unwrap(), before);
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
    // And with no previous base there is none afterwards.
    let fresh = dir.join("new.tnav");
    let _ = other.write_with_hook(&fresh, |_| Err(Error::invalid("build", "x", "test")));
    assert!(!fresh.exists());
    assert_eq!(std::fs::read_dir(&dir).unwrap().count(), 1);
}

#[test]
fn an_empty_route_and_a_reference_outside_the_map_are_errors() {
    let map = common::synthetic_map(120, 1);
    let err = ReferenceBase::build(&map, &[], &small_params(), |_, _| {}).unwrap_err();
    assert!(err.to_string().contains("no checkpoints"), "{err}");
    let [x0, y0, ..] = map.bounds_m();
    let cp = terranav::io::route::Checkpoint {
        seq: 0,
        x_m: x0 + 1.0,
        y_m: y0 + 1.0,
        z_m: 30.0,
        heading_deg: 0.0,
        distance_m: 0.0,
    };
    let err = ReferenceBase::build(&map, &[cp], &small_params(), |_, _| {}).unwrap_err();
    assert!(matches!(err, Error::OutsideMap { .. }), "{err}");
}

#[test]
fn bases_of_older_schemas_are_refused_with_a_rebuild_hint() {
    // 1: placeholder profiles; 2: references at the map's own resolution
    // and stored window features; 3: f32 orientation images (the layouts
    // of versions 2 and 3 are made here by hand: version 2's `features`
    // table and `reference` images, version 3's 12·M² bytes orientation
    // blobs); 4: the layout of 6, orientation of the uncompressed
    // gradient magnitude; 5: the layout of 6, the pair not normalised and
    // the magnitude channel kept.
    let (_, base) = small_base(9);
    assert!(base.params.uses_orientation());
    for version in ["1", "2", "3", "4", "5"] {
        let path = temp_dir(&format!("schema{version}")).join("b.tnav");
        base.write(&path).unwrap();
        let layout = if version == "4" || version == "5" {
            ""
        } else if version == "3" {
            "UPDATE images SET data = zeroblob(12 * width * width) WHERE kind = 'orientation';"
        } else {
            "CREATE TABLE features (seq INTEGER, method TEXT, data BLOB, checksum INTEGER);
             UPDATE images SET kind = 'reference' WHERE kind = 'fine';"
        };
        sql(
            &path,
            &format!("UPDATE meta SET value = '{version}' WHERE key = 'schema_version'; {layout}"),
        );
        let err = ReferenceBase::open(&path, None).unwrap_err();
        let text = err.to_string();
        assert!(
            text.contains(&format!("schema version {version}"))
                && text.contains("rebuild it with `terranav base build`"),
            "{text}"
        );
    }
    assert_eq!(SCHEMA_VERSION, 6);
}

#[test]
fn a_built_base_carries_each_checkpoints_own_profile_and_the_global_one() {
    use terranav::SignalConfig;
    use terranav::io::base::{Profile, adequacy_config};
    let (map, base) = small_base(12);
    let p = &base.params;
    let methods = terranav::Methods::new(&p.method_config).unwrap();
    let profiles = base.profiles().unwrap();
    assert!(profiles.iter().all(|q| q.assessed));
    // Each is the adequacy assessment of the checkpoint's own reference
    // image (cut from the map at the base GSD), straight from the adequacy
    // module.
    let signal = SignalConfig {
        gsd_m: None,
        ..p.signal.clone()
    };
    for (c, q) in base.checkpoints.iter().zip(&profiles).take(3) {
        let side = p.reference_px();
        let side_m = side as f64 * p.gsd_m();
        let reference = map
            .cut_north_up(
                (c.checkpoint.x_m, c.checkpoint.y_m),
                (side_m, side_m),
                (side, side),
            )
            .unwrap();
        let a =
            terranav::adequacy::assess(&reference, &signal, &methods, &adequacy_config(p)).unwrap();
        for m in p.members() {
            // JSON text round trip: to the last bit or so.
            let (x, y) = (*q.weights.get(m), a.row(m).unwrap().weight);
            assert!(
                (x - y).abs() <= 1e-12 * y.abs().max(1e-300),
                "{m}: {x} vs {y}"
            );
        }
        assert_eq!(q.selected, Some(a.selected));
    }
    // The landscapes differ, so the profiles do.
    assert!(
        profiles.windows(2).any(|w| w[0].weights != w[1].weights),
        "all per-checkpoint profiles are equal"
    );
    // The global one: eq. (6) of the mean Φ over the checkpoints.
    let members = p.members();
    let mean: Vec<f64> = members
        .iter()
        .map(|&m| {
            profiles
                .iter()
                .map(|q| q.phi.as_ref().unwrap().get(m).unwrap())
                .sum::<f64>()
                / profiles.len() as f64
        })
        .collect();
    let w = terranav::adequacy::weights(&mean, terranav::adequacy::DEFAULT_EPSILON).unwrap();
    let g = base.global().unwrap();
    for (k, &m) in members.iter().enumerate() {
        assert!((g.weights.get(m) - w[k]).abs() < 1e-12, "{m}");
    }
    // Per-checkpoint weighting uses them.
    let rec = terranav::localization::Recognizer::new(
        base.clone(),
        terranav::localization::SearchOptions {
            weighting: terranav::localization::Weighting::PerCheckpoint,
            ..Default::default()
        },
    )
    .unwrap();
    let (i, j) = (0..profiles.len() - 1)
        .find(|&i| profiles[i].weights != profiles[i + 1].weights)
        .map(|i| (i, i + 1))
        .unwrap();
    let d = terranav::method::PerMember::from_fn(|m| {
        1.0 + m.method.index() as f64 + 10.0 * m.representation as usize as f64
    });
    let expect = |q: &Profile| -> f64 {
        members
            .iter()
            .map(|&m| q.weights.get(m) * d.get(m) / base.scales.get(m))
            .sum::<f64>()
            / members.iter().map(|&m| q.weights.get(m)).sum::<f64>()
    };
    for k in [i, j] {
        let got = rec.integral_metric(k, &d);
        assert!((got - expect(&profiles[k])).abs() < 1e-9, "{got}");
    }
}

#[test]
fn the_family_step_is_one_structural_pixel_whatever_the_frame_size() {
    use terranav::adequacy::AdequacyConfig;
    use terranav::io::base::adequacy_config;
    // The same ground (small_params' footprint) seen by cameras of 32 to
    // 256 px: the family's step h is one pixel of the structural signal
    // the family is measured on (its window, the reference less n·2h on
    // each side, at the working-area fraction, resampled to N), to
    // rounding; so it grows with the frame.
    let small = small_params();
    let params = |side: usize| {
        let mut p = BaseParams::new(60.0, (side, side), small.altitude_m).unwrap();
        p.signal.size = 16;
        p
    };
    let mut last = 0.0;
    for side in [32, 64, 128, 256] {
        let p = params(side);
        let config = adequacy_config(&p);
        let h = config.steps[0];
        assert_eq!(config.steps, vec![h, 2.0 * h], "{side} px");
        let (f, n, big_n) = (p.signal.working_area.fraction, config.n as f64, 16.0);
        let window = p.reference_px() as f64 - 2.0 * n * 2.0 * h;
        let structural = f * window / big_n;
        let tolerance = 0.5 * (1.0 + 4.0 * n * f / big_n);
        assert!(
            (h - structural).abs() <= tolerance,
            "{side} px: h {h} against a structural pixel of {structural:.2} px"
        );
        assert!(h >= last && h >= 1.0, "{side} px: h {h} after {last}");
        last = h;
    }
    assert!(last >= 4.0, "h {last} at 256 px");
    // A 32 px frame: a reference under the 48 px the paper's 2 and 4 px
    // family (n = 5) needs; still assessed, every checkpoint.
    let p = params(32);
    let side = p.reference_px();
    assert!((28..48).contains(&side), "reference {side} px");
    let config = adequacy_config(&p);
    assert_eq!(config.steps, vec![1.0, 2.0]);
    let map = synthetic_map(300, 12);
    let base = ReferenceBase::build(&map, &checkpoints(&map, 12.0, 30.0), &p, |_, _| {}).unwrap();
    let profiles = base.profiles().unwrap();
    assert!(profiles.iter().all(|q| q.assessed));
    assert!(
        profiles.windows(2).any(|w| w[0].weights != w[1].weights),
        "all per-checkpoint profiles are equal"
    );
    // With steps of 2 and 4 px the family leaves that reference: the
    // assessment fails (what gave such a base equal weights before).
    let c = &base.checkpoints[0].checkpoint;
    let side_m = side as f64 * p.gsd_m();
    let reference = map
        .cut_north_up((c.x_m, c.y_m), (side_m, side_m), (side, side))
        .unwrap();
    let methods = terranav::Methods::new(&p.method_config).unwrap();
    let signal = terranav::SignalConfig {
        gsd_m: None,
        ..p.signal.clone()
    };
    let paper_steps = AdequacyConfig {
        steps: vec![2.0, 4.0],
        ..config.clone()
    };
    assert!(terranav::adequacy::assess(&reference, &signal, &methods, &paper_steps).is_err());
    assert!(terranav::adequacy::assess(&reference, &signal, &methods, &config).is_ok());
}

#[test]
fn appearance_maps_enter_the_profiles_and_one_that_misses_a_checkpoint_is_named() {
    let (map, plain) = small_base(3);
    let cps: Vec<_> = plain.checkpoints.iter().map(|c| c.checkpoint).collect();
    // The same ground with its texture classes folded (a change of band).
    let other = common::synthetic_map(300, 3);
    let folded = terranav::family::Perturbation::Fold { quantile: 0.5 }
        .apply(
            &other
                .cut_north_up((0.0, 0.0), (150.0, 150.0), (300, 300))
                .unwrap(),
        )
        .unwrap();
    let folded = terranav::io::map::Map::from_image("folded.png", folded, None, 0.5).unwrap();
    let swapped =
        ReferenceBase::build_with_appearance(&map, &[folded], &cps, &small_params(), |_, _| {})
            .unwrap();
    assert_eq!(swapped.checkpoints.len(), plain.checkpoints.len());
    let moved = swapped
        .checkpoints
        .iter()
        .zip(&plain.checkpoints)
        .filter(|(a, b)| a.profile != b.profile)
        .count();
    assert!(moved > 0, "no checkpoint's profile changed");
    // The structural images come from the map alone.
    for (a, b) in swapped.checkpoints.iter().zip(&plain.checkpoints) {
        assert_eq!(a.structural, b.structural);
    }
    // An appearance map that does not cover the route.
    let tiny =
        terranav::GrayImage::new(40, 40, (0..1600).map(|i| (i % 7) as f32).collect()).unwrap();
    let tiny = terranav::io::map::Map::from_image("tiny.png", tiny, None, 0.5).unwrap();
    let err = ReferenceBase::build_with_appearance(&map, &[tiny], &cps, &small_params(), |_, _| {})
        .unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("appearance map") && text.contains("tiny.png"),
        "{text}"
    );
}

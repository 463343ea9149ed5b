//! Unit tests of the parent module.

use super::*;

fn ramp(w: usize, h: usize) -> GrayImage {
    let data = (0..h)
        .flat_map(|y| (0..w).map(move |x| ((x * 7 + y * 13) % 31) as f32 / 31.0))
        .collect();
    GrayImage::new(w, h, data).unwrap()
}

#[test]
fn shift_members_are_windows_of_the_base_at_j_times_h() {
    let base = ramp(40, 40);
    let win = Windows::for_base(&base, 3, 4).unwrap();
    assert_eq!((win.margin_px, win.width, win.height), (12, 16, 16));
    let fam = build(&base, &win, FamilyKind::default(), 2.0, 3).unwrap();
    for j in 1..=3usize {
        let expect_r = crop(&base, 12 + 2 * j, 12, 16, 16).unwrap();
        let expect_l = crop(&base, 12 - 2 * j, 12, 16, 16).unwrap();
        assert_eq!(fam.right[j - 1], expect_r);
        assert_eq!(fam.left[j - 1], expect_l);
    }
    assert_eq!(fam.base, crop(&base, 12, 12, 16, 16).unwrap());
}

#[test]
fn a_circular_shift_family_is_refused_with_the_fourier_reason() {
    let base = ramp(40, 40);
    let win = Windows::for_base(&base, 3, 4).unwrap();
    let kind = FamilyKind::Shift {
        axis: ShiftAxis::X,
        mode: ShiftMode::Circular,
    };
    let err = build(&base, &win, kind, 2.0, 3).unwrap_err();
    assert!(matches!(err, Error::CircularShiftFamily));
    assert!(err.to_string().contains("Fourier"), "{err}");
}

#[test]
fn families_refuse_zero_members_and_bad_steps_and_too_small_bases() {
    let base = ramp(40, 40);
    assert!(Windows::for_base(&base, 0, 2).is_err());
    assert!(Windows::for_base(&base, 5, 4).is_err());
    let win = Windows::for_base(&base, 3, 4).unwrap();
    assert!(build(&base, &win, FamilyKind::default(), 0.0, 3).is_err());
    assert!(build(&base, &win, FamilyKind::default(), 1.5, 3).is_err());
    assert!(build(&base, &win, FamilyKind::default(), 2.0, 0).is_err());
    assert!(build(&base, &win, FamilyKind::default(), 5.0, 3).is_err());
}

#[test]
fn seeded_families_are_reproducible_and_seeds_matter() {
    let base = ramp(40, 40);
    let win = Windows::for_base(&base, 2, 4).unwrap();
    let a = build(&base, &win, FamilyKind::Elastic { seed: 7 }, 1.0, 2).unwrap();
    let b = build(&base, &win, FamilyKind::Elastic { seed: 7 }, 1.0, 2).unwrap();
    let c = build(&base, &win, FamilyKind::Elastic { seed: 8 }, 1.0, 2).unwrap();
    assert_eq!(a, b);
    assert_ne!(a.right, c.right);
    let n1 = build(&base, &win, FamilyKind::Noise { seed: 1 }, 0.01, 2).unwrap();
    assert_ne!(n1.right[0], n1.left[0], "the two sides use different seeds");
}

#[test]
fn zero_strength_perturbations_are_the_identity() {
    let img = ramp(20, 20);
    for p in [
        Perturbation::Rotation { angle_deg: 0.0 },
        Perturbation::Scale { factor: 1.0 },
        Perturbation::Blur { sigma_px: 0.0 },
        Perturbation::Noise {
            sigma: 0.0,
            seed: 3,
        },
        Perturbation::Elastic {
            amplitude_px: 0.0,
            smoothness_px: 3.0,
            seed: 1,
        },
    ] {
        let out = p.apply(&img).unwrap();
        for (a, b) in out.pixels().iter().zip(img.pixels()) {
            assert!((a - b).abs() < 1e-5, "{p:?}");
        }
    }
}

#[test]
fn a_quarter_turn_moves_pixels_where_expected_and_blur_keeps_the_mean() {
    let img = ramp(21, 21);
    let rot = Perturbation::Rotation { angle_deg: 90.0 }
        .apply(&img)
        .unwrap();
    // Output (x, y) samples input (cx − (y − cy), cy + (x − cx)).
    assert!((rot.get(0, 0) - img.get(20, 0)).abs() < 1e-5);
    assert!((rot.get(5, 3) - img.get(17, 5)).abs() < 1e-5);
    let flat = GrayImage::new(9, 9, vec![0.4; 81]).unwrap();
    let b = Perturbation::Blur { sigma_px: 2.0 }.apply(&flat).unwrap();
    assert!(b.pixels().iter().all(|v| (v - 0.4).abs() < 1e-6));
    assert!(Perturbation::Scale { factor: 0.0 }.apply(&img).is_err());
    assert!(Perturbation::Blur { sigma_px: -1.0 }.apply(&img).is_err());
}

#[test]
fn area_resize_averages_blocks() {
    let img = GrayImage::new(4, 2, vec![0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]).unwrap();
    let r = resize_area(&img, 2, 1).unwrap();
    assert_eq!(r.pixels(), &[2.5, 4.5]);
    let r = resize_area(&img, 3, 2).unwrap();
    assert!((r.get(0, 0) - (0.0 + 1.0 / 3.0) / (4.0 / 3.0)).abs() < 1e-6);
}

#[test]
fn a_fold_inverts_the_dark_class_about_its_quantile_and_keeps_the_rest() {
    let img = ramp(16, 12);
    let mut sorted = img.pixels().to_vec();
    sorted.sort_by(f32::total_cmp);
    let q = sorted[((sorted.len() - 1) as f64 * 0.5).round() as usize];
    let out = Perturbation::Fold { quantile: 0.5 }.apply(&img).unwrap();
    let mut folded = 0;
    for (&v, &o) in img.pixels().iter().zip(out.pixels()) {
        if v < q {
            assert_eq!(o, 2.0 * q - v);
            folded += 1;
        } else {
            assert_eq!(o, v);
        }
    }
    // About half the values fold; each folded one is now above q.
    assert!((70..=110).contains(&folded), "{folded}");
    assert!(out.pixels().iter().all(|&o| o >= q));
    for bad in [0.0, 1.0, f64::NAN] {
        assert!(Perturbation::Fold { quantile: bad }.apply(&img).is_err());
    }
}

#[test]
fn haze_fades_the_contrast_towards_its_azimuth_and_leaves_the_clear_edge() {
    // Haze thickening towards the east: the west column is untouched, the
    // east column is t·v + (1 − t)·A with t the stated transmission and A
    // the brightest value, and the contrast between neighbours in between
    // falls by t.
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let (w, h) = (21, 15);
    let img = GrayImage::new(w, h, (0..w * h).map(|_| rng.random::<f32>()).collect()).unwrap();
    let a = img.pixels().iter().copied().fold(f32::MIN, f32::max);
    let out = Perturbation::Haze {
        transmission: 0.4,
        azimuth_deg: 90.0,
    }
    .apply(&img)
    .unwrap();
    for y in 0..h {
        assert!((out.get(0, y) - img.get(0, y)).abs() < 1e-6);
        let east = 0.4 * img.get(w - 1, y) + 0.6 * a;
        assert!((out.get(w - 1, y) - east).abs() < 1e-6);
        if y > 0 {
            // Column x = 15: t = 1 − 0.6 · 15/20 = 0.55.
            let (d_in, d_out) = (
                img.get(15, y) - img.get(15, y - 1),
                out.get(15, y) - out.get(15, y - 1),
            );
            assert!((d_out - 0.55 * d_in).abs() < 1e-5, "{d_out} vs {d_in}");
        }
    }
    for bad in [0.0, 1.5, f64::NAN] {
        let e = Perturbation::Haze {
            transmission: bad,
            azimuth_deg: 0.0,
        }
        .apply(&img)
        .unwrap_err();
        assert!(e.to_string().contains("transmission"), "{e}");
    }
}

#[test]
fn a_low_sun_darkens_the_ground_behind_a_high_block_and_nothing_else() {
    // Ground at 0.4, a block at 0.9 (x 20..25, y 5..15), the sun in the
    // east: the highest point's shadow is 6 px long, so the ground 1–5 px
    // west of the block loses half its light; the block, the ground east
    // of it, beyond the shadow and beside it keep theirs.
    let (w, h) = (40, 20);
    let mut v = vec![0.4_f32; w * h];
    for y in 5..15 {
        for x in 20..25 {
            v[y * w + x] = 0.9;
        }
    }
    let img = GrayImage::new(w, h, v).unwrap();
    let out = Perturbation::LowSun {
        azimuth_deg: 90.0,
        shadow_px: 6.0,
        darkening: 0.5,
    }
    .apply(&img)
    .unwrap();
    for y in 0..h {
        for x in 0..w {
            let inside = (5..15).contains(&y);
            let want = if inside && (15..20).contains(&x) {
                0.2
            } else {
                img.get(x, y)
            };
            assert!((out.get(x, y) - want).abs() < 1e-6, "({x}, {y})");
        }
    }
    // The sun in the west casts the shadow east instead.
    let west = Perturbation::LowSun {
        azimuth_deg: 270.0,
        shadow_px: 6.0,
        darkening: 0.5,
    }
    .apply(&img)
    .unwrap();
    assert!((west.get(27, 10) - 0.2).abs() < 1e-6);
    assert!((west.get(17, 10) - 0.4).abs() < 1e-6);
    for (field, p) in [
        (
            "shadow_px",
            Perturbation::LowSun {
                azimuth_deg: 0.0,
                shadow_px: 0.0,
                darkening: 0.5,
            },
        ),
        (
            "darkening",
            Perturbation::LowSun {
                azimuth_deg: 0.0,
                shadow_px: 3.0,
                darkening: 1.5,
            },
        ),
    ] {
        let e = p.apply(&img).unwrap_err();
        assert!(e.to_string().contains(field), "{e}");
    }
}

//! The structural signals of a real aerial frame and of the same frame shifted
//! by 2, 4 and 8 pixels (issue 2): every method gives 0 for the frame against
//! itself and more than 0 for each shifted copy, and AM grows with the shift.
//! Run with `--nocapture` to see the table of all six.

use terranav::imagery::structural_image;
use terranav::{GrayImage, Method, MethodConfig, Methods, SignalConfig};

fn atlanta() -> GrayImage {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../data/aerial/spacenet_atlanta_pan_0.5m.tif"
    );
    terranav::io::frame::read_gray(std::path::Path::new(path)).unwrap()
}

/// A `side`×`side` window of `image` whose top-left corner is (x0, y0): a
/// non-circular shift (new terrain enters at the edge).
fn window(image: &GrayImage, x0: usize, y0: usize, side: usize) -> GrayImage {
    let data = (y0..y0 + side)
        .flat_map(|y| (x0..x0 + side).map(move |x| image.get(x, y)))
        .collect();
    GrayImage::new(side, side, data).unwrap()
}

#[test]
fn every_method_separates_a_real_frame_from_its_shifted_copies() {
    let map = atlanta();
    let config = SignalConfig::default();
    let methods = Methods::new(&MethodConfig::default()).unwrap();
    let (x0, y0, side) = (300, 300, 256);
    let shifts = [0usize, 2, 4, 8];
    let prepared: Vec<Vec<_>> = shifts
        .iter()
        .map(|&s| {
            let cs = structural_image(&window(&map, x0 + s, y0, side), &config, None).unwrap();
            Method::ALL
                .iter()
                .map(|&m| {
                    methods.get(m).prepare(&terranav::Signal::linearize(
                        &cs,
                        *config.linearization.get(m),
                    ))
                })
                .collect()
        })
        .collect();

    println!(
        "D_k(frame, frame shifted east by s px), 256×256 window of spacenet_atlanta_pan_0.5m.tif, N = 32"
    );
    println!(
        "{:<6} {}",
        "method",
        shifts
            .map(|s| format!("{:>10}", format!("s={s}")))
            .join(" ")
    );
    for (k, m) in Method::ALL.iter().enumerate() {
        let d: Vec<f64> = prepared
            .iter()
            .map(|p| methods.get(*m).distance(&prepared[0][k], &p[k]))
            .collect();
        println!(
            "{:<6} {}",
            m.label(),
            d.iter()
                .map(|v| format!("{v:>10.5}"))
                .collect::<Vec<_>>()
                .join(" ")
        );
        assert_eq!(d[0], 0.0, "{m} of the frame against itself");
        for (s, v) in shifts.iter().zip(&d).skip(1) {
            assert!(*v > 0.0, "{m} at shift {s} px is {v}");
        }
        if *m == Method::Amplitude {
            assert!(
                d.windows(2).all(|w| w[1] > w[0]),
                "AM must grow with the shift: {d:?}"
            );
        }
    }
}

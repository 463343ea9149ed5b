//! A closed standard output (`terranav … | head -1`) ends every command
//! that prints quietly with status 0 — no panic, no error message — and
//! an error prints each of its causes once.
//!
//! The reading end of the pipe is closed before the command starts, so
//! its very first write fails with `BrokenPipe` (what `head
//! -1` does to the rest of the output); the same command with the pipe
//! open must print, so the test cannot pass on a command that prints
//! nothing.

use std::path::Path;
use std::process::{Command, Stdio};

mod common;
use common::{AERO1, AERO3, ATLANTA, DATA, stderr, temp_dir, terranav};

/// Runs `args` with stdout a pipe whose reader is closed before the
/// command starts; returns (status code, stderr).
fn with_closed_stdout(args: &[&str]) -> (Option<i32>, String) {
    let (reader, writer) = std::io::pipe().expect("a pipe");
    drop(reader);
    let out = Command::new(env!("CARGO_BIN_EXE_terranav"))
        .args(args)
        .stdout(writer)
        .stderr(Stdio::piped())
        .output()
        .expect("run terranav");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

/// `args` prints with an open stdout, and ends quietly with status 0 on a
/// closed one.
fn quiet_on_closed_pipe(args: &[&str]) {
    let open = terranav(args);
    assert!(open.status.success(), "{args:?}: {}", stderr(&open));
    assert!(!open.stdout.is_empty(), "{args:?} printed nothing");
    let (code, err) = with_closed_stdout(args);
    assert_eq!(code, Some(0), "{args:?} on a closed pipe: {err}");
    assert!(!err.contains("panicked"), "{args:?} panicked: {err}");
    assert!(!err.contains("error"), "{args:?} reported an error: {err}");
}

#[test]
fn every_command_that_prints_ends_quietly_on_a_closed_pipe() {
    let dir = temp_dir("pipe");
    let p = |name: &str| dir.join(name).to_str().unwrap().to_string();
    let route = p("route.csv");
    std::fs::write(&route, "x_m,y_m,z_m\n-165,-170,50\n0,-170,50\n0,-125,50\n").unwrap();
    let (base, signal_csv) = (p("atl.tnav"), p("s.csv"));
    let build = [
        "base",
        "build",
        "--decoys",
        "0",
        "--map",
        ATLANTA,
        "--route",
        &route,
        "--spacing-m",
        "40",
        "--altitude-m",
        "50",
        "--methods",
        "am,ft",
        "--out",
        &base,
    ];
    quiet_on_closed_pipe(&build);
    quiet_on_closed_pipe(&["base", "info", &base]);
    quiet_on_closed_pipe(&["config"]);
    quiet_on_closed_pipe(&["paper"]);
    quiet_on_closed_pipe(&["--help"]);
    quiet_on_closed_pipe(&["compare", AERO1, AERO1, AERO3]);
    quiet_on_closed_pipe(&["compare", AERO1, AERO3, "--json"]);
    quiet_on_closed_pipe(&["signal", AERO1, "--out", &signal_csv]);
    quiet_on_closed_pipe(&["adequacy", AERO1, "--methods", "am,ft", "--n", "3"]);
    quiet_on_closed_pipe(&["identify", AERO1, AERO3, "--methods", "am,ft", "--n", "3"]);
    quiet_on_closed_pipe(&["eval", "--base", &base, "--map", ATLANTA, "--trials", "4"]);

    // locate: one frame, and a batch as JSON lines.
    let b = terranav::io::base::ReferenceBase::open(Path::new(&base), None).unwrap();
    let c = b.checkpoints[1].checkpoint;
    let map = terranav::io::map::Map::open(Path::new(ATLANTA), None).unwrap();
    let camera = terranav::io::footprint::Camera::new(
        b.params.hfov_deg,
        b.params.frame_width_px,
        b.params.frame_height_px,
    )
    .unwrap();
    let frame = map.camera_view(&camera, c.x_m, c.y_m, 50.0, 0.0).unwrap();
    let png = p("frame.png");
    terranav::io::frame::write_gray_png(Path::new(&png), &frame).unwrap();
    let one = [
        "locate",
        &base,
        &png,
        "--heading-deg",
        "0",
        "--altitude-m",
        "50",
    ];
    quiet_on_closed_pipe(&one);
    std::fs::copy(&png, p("frame2.png")).unwrap();
    let frames = p("frames.csv");
    std::fs::write(
        &frames,
        "image,heading_deg,altitude_m\nframe.png,0,50\nframe2.png,0,50\n",
    )
    .unwrap();
    quiet_on_closed_pipe(&["locate", &base, "--poses", &frames]);

    // simulate and demo on a short scenario.
    let scenario = p("scenario.toml");
    std::fs::write(
        &scenario,
        format!(
            "[map]\npath = \"{DATA}/aerial/spacenet_atlanta_pan_0.5m.tif\"\n\
             [route]\npath = \"route.csv\"\nspacing_m = 40\n[gnss]\nloss_time_s = 8\n"
        ),
    )
    .unwrap();
    quiet_on_closed_pipe(&["simulate", &scenario, "--out", &p("sim"), "--runs", "1"]);
    quiet_on_closed_pipe(&["demo", "--scenario", &scenario, "--out", &p("demo")]);
}

#[test]
fn head_dash_one_takes_the_first_line_and_the_status_is_zero() {
    let bin = env!("CARGO_BIN_EXE_terranav");
    let out = Command::new("bash")
        .arg("-c")
        .arg(format!(
            "'{bin}' config | head -1; echo \"status ${{PIPESTATUS[0]}}\""
        ))
        .output()
        .expect("run bash");
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.starts_with("# terranav pipeline configuration"),
        "{text}"
    );
    assert!(text.trim_end().ends_with("status 0"), "{text}");
    assert!(!stderr(&out).contains("panicked"), "{}", stderr(&out));
}

#[test]
fn an_error_prints_each_cause_once() {
    let dir = temp_dir("pipe-errors");
    // A PNG cut short inside its image data: the decoder's message is
    // inside the library's error and is also its source.
    let png = dir.join("cut.png");
    let img =
        image::GrayImage::from_fn(64, 64, |x, y| image::Luma([((x * 7 + y * 3) % 251) as u8]));
    let mut full = Vec::new();
    img.write_to(
        &mut std::io::Cursor::new(&mut full),
        image::ImageFormat::Png,
    )
    .unwrap();
    std::fs::write(&png, &full[..full.len() * 2 / 3]).unwrap();
    for file in [&png] {
        let out = terranav(&[
            "signal",
            file.to_str().unwrap(),
            "--out",
            &format!("{}.csv", file.display()),
        ]);
        let err = stderr(&out);
        assert!(!out.status.success());
        let line = err
            .lines()
            .find(|l| l.starts_with("terranav: error:"))
            .unwrap_or(&err);
        let causes: Vec<&str> = line
            .trim_start_matches("terranav: error: ")
            .split(": ")
            .collect();
        for (i, c) in causes.iter().enumerate() {
            assert!(
                !causes[i + 1..].contains(c),
                "cause {c:?} printed twice: {line}"
            );
        }
        assert!(
            line.contains(file.file_name().unwrap().to_str().unwrap()),
            "{line}"
        );
    }
}

//! `terranav run` against pymavlink playing the autopilot over UDP on
//! 127.0.0.1 (issue 6), and the command's behaviour on SIGINT and bad input.
//!
//! The interop test needs a Python with pymavlink: `scripts/test.sh` makes
//! `.venv` from `scripts/interop/requirements.txt` and passes its
//! interpreter in `TERRANAV_INTEROP_PYTHON`. When that variable is set, a
//! missing interpreter or module fails the test; when it is absent (plain
//! `cargo test`) the interop test is skipped with a note. Signing and the
//! pinned autopilot against pymavlink are in `run_signing.rs` and
//! `run_spoofing.rs`.

use std::process::{Command, Stdio};
use std::time::Duration;

use terranav::io::base::ReferenceBase;

mod common;
mod pymavlink;
use pymavlink::{
    N_FRAMES, Scenario, build_base, free_udp_port, json, key_file, n, python, serial, terranav,
    text, wait_with_timeout, write_frames,
};

#[test]
fn pymavlink_autopilot_receives_the_expected_fixes_at_the_expected_rates() {
    let _serial = serial();
    let Some(python) = python() else { return };
    let sc = Scenario::new("interop", 0);
    let port = free_udp_port();
    let summary_path = sc.dir.join("summary.json");
    let run = sc.run(port, &summary_path, &[]);
    let report_path = sc.dir.join("report.json");
    let autopilot = sc.autopilot(&python, port, &report_path, &[]);
    let run_out = run.finish(Duration::from_secs(120));
    let ap_out = wait_with_timeout(autopilot, Duration::from_secs(120));
    assert!(run_out.status.success(), "terranav run\n{}", run_out.text());
    assert!(
        ap_out.status.success(),
        "autopilot.py\n{}\nterranav run\n{}",
        text(&ap_out),
        run_out.text()
    );

    let summary = json(&summary_path);
    let report = json(&report_path);
    let fixes = &sc.fixes;
    let f = &summary["frames"];
    assert_eq!(n(&f["total"]), N_FRAMES as u64);
    assert_eq!(n(&f["accepted"]), fixes.len() as u64, "{summary}");
    assert_eq!(n(&f["failed"]), 1, "{summary}");
    assert_eq!(n(&f["processed"]), N_FRAMES as u64);
    // The bad input the autopilot injected was counted, not fatal.
    let rx = &summary["link"]["rx"];
    assert!(n(&rx["crc_errors"]) >= 1, "{rx}");
    assert!(n(&rx["unknown_messages"]) >= 1, "{rx}");
    assert!(n(&rx["truncated"]) >= 1, "{rx}");
    assert!(n(&rx["garbage_bytes"]) >= 96, "{rx}");
    assert_eq!(n(&rx["sequence_lost"]), 0, "{rx}");
    assert_eq!(summary["autopilot"], "MAV_AUTOPILOT_ARDUPILOTMEGA");
    assert_eq!(n(&summary["vehicle"]["gnss_lost_events"]), 1);
    // Nothing lost on loopback: every frame terranav wrote arrived intact.
    let written = n(&summary["link"]["frames_sent"]);
    assert_eq!(written, n(&report["received"]), "{summary}\n{report}");
    assert_eq!(n(&report["bad_data"]), 0);
    // The pose search measured the heading of the fixes; each went to the
    // autopilot once, in ODOMETRY's quaternion with its variance (the
    // values are checked by autopilot.py against the fixes).
    let headings = fixes
        .iter()
        .filter(|f| !f["heading_sigma_rad"].is_null())
        .count() as u64;
    assert!(headings >= 1, "no fix measured the heading");
    let measured = n(&report["measured_headings"]);
    assert!(
        (1..=headings).contains(&measured),
        "{measured} of {headings}"
    );
    // No signing: nothing signed, nothing refused; the first autopilot
    // heard was followed, with the warning.
    assert_eq!(n(&rx["signed"]), 0, "{rx}");
    assert_eq!(summary["trust"]["signing"], "off");
    assert_eq!(summary["trust"]["followed"], "system 1 component 1");
    assert!(
        run_out
            .stderr
            .contains("warning: following the first autopilot heard, system 1 component 1"),
        "{}",
        run_out.stderr
    );
    eprintln!("autopilot report: {report}");
}

#[test]
fn sigint_stops_cleanly_with_a_summary() {
    let _serial = serial();
    let dir = common::temp_dir("sigint");
    let base_path = build_base(&dir);
    let base = ReferenceBase::open(&base_path, None).unwrap();
    let (frames_dir, _) = write_frames(&dir, &base);
    let port = free_udp_port();
    // No autopilot: terranav waits for attitude, streaming heartbeats.
    let child = terranav()
        .args(["run", "--base"])
        .arg(&base_path)
        .args(["--mavlink", &format!("udpin:127.0.0.1:{port}"), "--frames"])
        .arg(&frames_dir)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let status = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let out = wait_with_timeout(child, Duration::from_secs(20));
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    assert!(t.contains("interrupted (SIGINT)"), "{t}");
    assert!(t.contains("autopilot   never heard"), "{t}");
    assert!(t.contains("frames      11 total, 0 processed"), "{t}");
}

#[test]
fn bad_arguments_name_the_value() {
    let _serial = serial();
    let dir = common::temp_dir("bad");
    let base_path = build_base(&dir);
    let frames = dir.join("empty");
    std::fs::create_dir_all(&frames).unwrap();
    let run = |extra: &[&str]| {
        let out = terranav()
            .args(["run", "--base"])
            .arg(&base_path)
            .args(extra)
            .output()
            .unwrap();
        assert!(!out.status.success());
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let f = frames.to_str().unwrap();
    let e = run(&["--mavlink", "udp:127.0.0.1:1", "--frames", f]);
    assert!(
        e.contains("udp:127.0.0.1:1") && e.contains("unknown scheme"),
        "{e}"
    );
    let e = run(&["--mavlink", "udpin:127.0.0.1:14550", "--frames", f]);
    assert!(e.contains("no frame named"), "{e}");
    let e = run(&[
        "--mavlink",
        "udpin:127.0.0.1:14550",
        "--frames",
        f,
        "--emit",
        "odometry,telepathy",
    ]);
    assert!(e.contains("telepathy"), "{e}");
    let e = run(&[
        "--mavlink",
        "udpin:127.0.0.1:14550",
        "--frames",
        f,
        "--emit",
        "gps-input",
    ]);
    assert!(e.contains("--map"), "{e}");
    let e = run(&[
        "--mavlink",
        "udpin:127.0.0.1:14550",
        "--frames",
        f,
        "--rate-hz",
        "0",
    ]);
    assert!(e.contains("rate-hz"), "{e}");
    // Signing keys: a file open to group or others is refused by name and
    // mode, a file that is no key by name and size.
    let hex = "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff";
    let key = key_file(&dir, "key.hex", hex);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o644)).unwrap();
        let k = key.to_str().unwrap();
        let e = run(&[
            "--mavlink",
            "udpin:127.0.0.1:14550",
            "--frames",
            f,
            "--signing-key",
            k,
        ]);
        assert!(e.contains(k) && e.contains("mode 0644"), "{e}");
        assert!(!e.contains(hex), "{e}");
    }
    let short = key_file(&dir, "short.hex", &hex[..40]);
    let k = short.to_str().unwrap();
    let e = run(&[
        "--mavlink",
        "udpin:127.0.0.1:14550",
        "--frames",
        f,
        "--signing-key",
        k,
    ]);
    assert!(e.contains(k) && e.contains("41 bytes"), "{e}");
    let e = run(&[
        "--mavlink",
        "udpin:127.0.0.1:14550",
        "--frames",
        f,
        "--require-signing",
    ]);
    assert!(e.contains("--signing-key"), "{e}");
    let e = run(&[
        "--mavlink",
        "udpin:127.0.0.1:14550",
        "--frames",
        f,
        "--autopilot-compid",
        "1",
    ]);
    assert!(e.contains("--autopilot-sysid"), "{e}");
    let e = run(&[
        "--mavlink",
        "udpin:127.0.0.1:14550",
        "--frames",
        f,
        "--autopilot-sysid",
        "0",
    ]);
    assert!(
        e.contains("autopilot-sysid") && e.contains("broadcast"),
        "{e}"
    );
}

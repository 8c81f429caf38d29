//! The binary as a user runs it: experiment output, design, config errors.

use std::path::PathBuf;
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fuzzy-lqr-sitl"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flqr-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn experiment_all_writes_traces_metrics_and_plots() {
    let out = tmp("all");
    let o = bin()
        .args(["experiment", "all", "--out"])
        .arg(&out)
        .args([
            "--set",
            "scenario.duration_s=12",
            "--set",
            "scenario.episodes=2",
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("scenario: step") && stdout.contains("scenario: fault"));
    for sc in ["step", "fault"] {
        let d = out.join(sc);
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(d.join("metrics.json")).unwrap())
                .unwrap();
        assert_eq!(m["scenario"], sc);
        assert_eq!(m["controllers"]["lqr_best"]["q_scale"], 5.0);
        for c in [
            "lqr",
            "fuzzy_lqr",
            "fuzzy_lqr_frozen",
            "lqr_aug",
            "lqr_best",
            "fuzzy_lqr_t1",
        ] {
            let x = &m["controllers"][c];
            for k in [
                "overshoot_pct",
                "rise_time_s",
                "settling_time_s",
                "iae",
                "max_error_pct",
                "recovery_time_s",
                "peak_pwm",
                "saturated",
            ] {
                assert!(x.get(k).is_some(), "{sc}/{c} lacks {k}");
            }
        }
        let f = &m["controllers"]["fuzzy_lqr"];
        assert!(f["ekf_cost_first"].is_number() && f["ekf_cost_last"].is_number());
        assert_eq!(f["ekf_cost_by_episode"].as_array().unwrap().len(), 2);
        let csv = std::fs::read_to_string(d.join("fuzzy_lqr.csv")).unwrap();
        let mut lines = csv.lines();
        assert_eq!(
            lines.next().unwrap(),
            "t,setpoint,z,z_dot,pwm1,pwm2,pwm3,pwm4,T,k1,k2,k3,k4,z_est"
        );
        assert_eq!(lines.count(), 1201, "12 s at 1 kHz every 10th tick");
        for svg in ["t_history.svg", "membership_functions.svg"] {
            assert!(std::fs::read_to_string(d.join(svg))
                .unwrap()
                .starts_with("<svg"));
        }
        // report.html: self-contained, the recorded runs inside
        let html = std::fs::read_to_string(d.join("report.html")).unwrap();
        assert!(!html.contains("src=\"http") && !html.contains("href=\"http"));
        let data = html
            .split("window.FLQR_REPORT = ")
            .nth(1)
            .and_then(|s| s.split(";</script>").next())
            .expect("the report's data");
        let r: serde_json::Value = serde_json::from_str(data).unwrap();
        assert_eq!(r["scenario"], sc);
        let runs = r["runs"].as_array().unwrap();
        let names: Vec<&str> = runs.iter().map(|x| x["name"].as_str().unwrap()).collect();
        let in_metrics: Vec<&str> = m["controllers"]
            .as_object()
            .unwrap()
            .keys()
            .map(|k| k.as_str())
            .collect();
        let mut sorted = names.clone();
        sorted.sort();
        let mut want = in_metrics.clone();
        want.sort();
        assert_eq!(sorted, want);
        let fz = runs.iter().find(|x| x["name"] == "fuzzy_lqr").unwrap();
        assert_eq!(fz["t"].as_array().unwrap().len(), 1201);
        assert_eq!(fz["metrics"]["iae"], m["controllers"]["fuzzy_lqr"]["iae"]);
        assert_eq!(r["fuzzy"]["surface"]["T"].as_array().unwrap().len(), 25);
    }
    assert!(out.join("step/step_comparison.svg").exists());
    assert!(out.join("fault/fault_comparison.svg").exists());

    // learned MFs load back, frozen, and fly the fault test
    let mf = out.join("fault/mf_learned.json");
    let out2 = tmp("frozen");
    let o = bin()
        .args(["experiment", "fault", "--no-plots", "--out"])
        .arg(&out2)
        .args(["--set", "scenario.duration_s=12", "--set"])
        .arg(format!("controller.mf_file=\"{}\"", mf.display()))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out2.join("metrics.json")).unwrap()).unwrap();
    assert!(
        m["controllers"]["fuzzy_lqr_frozen"]["mean_t"]
            .as_f64()
            .unwrap()
            > 0.34
    );
    let _ = std::fs::remove_dir_all(&out);
    let _ = std::fs::remove_dir_all(&out2);
}

#[test]
fn bad_config_and_mf_files_exit_nonzero_with_the_field() {
    for (set, needle) in [
        ("plant.mass_kg=-1", "plant.mass_kg"),
        (
            "scenario.fault.effectiveness=NaN",
            "scenario.fault.effectiveness",
        ),
        ("plant.nonsense=3", "plant.nonsense"),
        ("service.speed=0", "service.speed"),
    ] {
        let o = bin().args(["check-config", "--set", set]).output().unwrap();
        assert!(!o.status.success(), "{set} accepted");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(needle), "{set}: {err}");
    }
    // a short step run needs no fault time; a fault run past its end is refused
    let short = tmp("short");
    let o = bin()
        .args(["experiment", "step", "--no-plots", "--out"])
        .arg(&short)
        .args(["--set", "scenario.duration_s=5"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let o = bin()
        .args(["experiment", "fault", "--no-plots", "--out"])
        .arg(&short)
        .args(["--set", "scenario.duration_s=5"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("scenario.fault.time_s"));
    let _ = std::fs::remove_dir_all(&short);
    let bad = tmp("badmf");
    std::fs::create_dir_all(&bad).unwrap();
    let f = bad.join("mf.json");
    std::fs::write(&f, r#"{"theta": [1, 2, 3]}"#).unwrap();
    let o = bin()
        .args(["experiment", "step", "--no-plots", "--out"])
        .arg(&bad)
        .arg("--set")
        .arg(format!("controller.mf_file=\"{}\"", f.display()))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("expected 42"));
    let _ = std::fs::remove_dir_all(&bad);
}

#[test]
fn design_json_prints_gains_and_poles() {
    let o = bin().args(["design", "--json"]).output().unwrap();
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let k0: Vec<f64> = v["K0"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect();
    assert!((k0[0] - 3.230895366).abs() < 1e-6);
    assert_eq!(v["closed_loop_poles"].as_array().unwrap().len(), 4);
    assert!(v["riccati_residuals"]
        .as_array()
        .unwrap()
        .iter()
        .all(|r| r.as_f64().unwrap() < 1e-9));
}

const KEY: &str = "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff";

fn check_config(args: &[&str]) -> (bool, serde_json::Value, String) {
    let o = bin().args(args).output().unwrap();
    let v = serde_json::from_slice(&o.stdout).unwrap_or(serde_json::Value::Null);
    (
        o.status.success(),
        v,
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn sets_before_and_after_the_subcommand_all_apply_in_order() {
    let key = format!("service.signing.gcs_key_hex={KEY}");
    // the issue's reproduction: the key before, another --set after
    let (ok, v, err) = check_config(&[
        "--set",
        &key,
        "check-config",
        "--set",
        "service.max_alt_m=50",
    ]);
    assert!(ok, "{err}");
    assert_eq!(v["service"]["signing"]["gcs_key_hex"], "(set, not shown)");
    assert_eq!(v["service"]["max_alt_m"], 50.0);
    // order: the later value of the same field wins
    let (ok, v, _) = check_config(&[
        "--set",
        "service.max_alt_m=40",
        "check-config",
        "--set",
        "service.max_alt_m=60",
    ]);
    assert!(ok);
    assert_eq!(v["service"]["max_alt_m"], 60.0);
    // two different config files is an error, not a silent choice
    let (ok, _, err) = check_config(&["--config", "a.json", "check-config", "--config", "b.json"]);
    assert!(!ok && err.contains("--config given twice"), "{err}");
}

#[test]
fn security_settings_that_cannot_apply_are_errors() {
    let key = format!("service.signing.gcs_key_hex={KEY}");
    let (ok, _, err) = check_config(&["check-config", "--set", &key, "--set", "service.gcs_bind="]);
    assert!(!ok && err.contains("service.signing.gcs_key_hex"), "{err}");
    assert!(!err.contains(KEY), "the key is echoed: {err}");
    let (ok, _, err) = check_config(&[
        "check-config",
        "--set",
        "service.signing.allow_unsigned=true",
    ]);
    assert!(
        !ok && err.contains("service.signing.allow_unsigned"),
        "{err}"
    );
    let (ok, _, err) = check_config(&["check-config", "--set", "service.command_sysids=[0]"]);
    assert!(!ok && err.contains("service.command_sysids"), "{err}");
    let (ok, v, _) = check_config(&["check-config", "--set", "service.command_sysids=[255, 245]"]);
    assert!(ok);
    assert_eq!(
        v["service"]["command_sysids"],
        serde_json::json!([255, 245])
    );
}

#[test]
fn config_edge_cases_are_refused_clearly() {
    // instance 255 would give system id 256 (it wrapped to 255 before)
    let (ok, _, err) = check_config(&["check-config", "--set", "service.instance=255"]);
    assert!(
        !ok && err.contains("service.instance") && err.contains("at most 254"),
        "{err}"
    );
    let (ok, _, _) = check_config(&["check-config", "--set", "service.instance=254"]);
    assert!(ok);
    // digits only in array indices ("+1" parsed as 1 before)
    let (ok, _, err) = check_config(&["check-config", "--set", "plant.inertia_kg_m2.+1=0.05"]);
    assert!(!ok && err.contains("plant.inertia_kg_m2.+1"), "{err}");
    // a huge offending value is echoed truncated
    let dir = tmp("huge");
    std::fs::create_dir_all(&dir).unwrap();
    let f = dir.join("huge.json");
    let big = vec!["1.0"; 200_000].join(",");
    std::fs::write(
        &f,
        format!(r#"{{"scenario": {{"fault": {{"motors": [{big}]}}}}}}"#),
    )
    .unwrap();
    let o = bin()
        .arg("check-config")
        .arg("--config")
        .arg(&f)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.len() < 1_000, "{} bytes of error", err.len());
    assert!(err.contains("scenario.fault.motors"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
    // a bad log filter is an error, not a silent `info`
    let (ok, _, err) = check_config(&["--log", "bogus[", "check-config"]);
    assert!(!ok && err.contains("--log"), "{err}");
}

#[cfg(unix)]
#[test]
fn sighup_is_ignored_and_sigterm_stops_cleanly() {
    use std::io::{BufRead, BufReader};
    let mut child = bin()
        .args([
            "serve",
            "--dashboard",
            "off",
            "--set",
            "service.gcs_bind=127.0.0.1:0",
            "--set",
            "service.api_bind=127.0.0.1:0",
            "--set",
            "service.payload_bind=",
            "--set",
            "service.gcs_target=",
            "--set",
            "service.api_target=",
        ])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    let v: serde_json::Value = serde_json::from_str(&line).unwrap();
    let gcs: std::net::SocketAddr = v["links"]["gcs"].as_str().unwrap().parse().unwrap();
    let kill = |sig: &str| {
        std::process::Command::new("kill")
            .args([sig, &child.id().to_string()])
            .status()
            .unwrap()
    };
    assert!(kill("-HUP").success());
    // still serving: a PING is answered
    let sock = std::net::UdpSocket::bind("127.0.0.1:0").unwrap();
    sock.set_read_timeout(Some(std::time::Duration::from_secs(5)))
        .unwrap();
    let ping = fuzzy_lqr_sitl::mavlink::frame::raw_v2_frame(
        0,
        255,
        190,
        4,
        &[1, 0, 0, 0, 0, 0, 0, 0, 7],
        237,
    );
    sock.send_to(&ping, gcs).unwrap();
    let mut buf = [0u8; 512];
    let (n, _) = sock.recv_from(&mut buf).expect("no answer after SIGHUP");
    assert!(n > 0);
    assert!(kill("-TERM").success());
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(0), "{status:?}");
}

#[test]
fn health_answers_0_for_a_running_service_and_1_without_one() {
    // a port free a moment ago, for both the service and the check
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let sets = [
        "--set".to_string(),
        format!("service.gcs_bind=127.0.0.1:{port}"),
        "--set".to_string(),
        "service.api_bind=".to_string(),
        "--set".to_string(),
        "service.payload_bind=".to_string(),
    ];
    let out = bin()
        .args(["health", "--timeout", "0.5"])
        .args(&sets)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "{out:?}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("no HEARTBEAT"));
    let mut svc = bin()
        .args(["serve", "--log", "warn", "--dashboard", "off"])
        .args(&sets)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // the service announces itself once its sockets are bound
    let mut line = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(svc.stdout.take().unwrap()),
        &mut line,
    )
    .unwrap();
    assert!(line.contains("listening"), "{line}");
    let out = bin()
        .args(["health", "--timeout", "5"])
        .args(&sets)
        .output()
        .unwrap();
    let _ = svc.kill();
    let _ = svc.wait();
    assert_eq!(out.status.code(), Some(0), "{out:?}");
    assert!(String::from_utf8_lossy(&out.stdout).contains("system 1"));
}

#[test]
fn a_closed_pipe_ends_the_output_quietly() {
    use std::process::{Command, Stdio};
    for args in [&["design"][..], &["check-config", "--params"][..]] {
        let mut child = Command::new(env!("CARGO_BIN_EXE_fuzzy-lqr-sitl"))
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // close the pipe before the child writes (it loads and designs
        // first), as `| head` does once it has its lines
        drop(child.stdout.take());
        let r = child.wait_with_output().unwrap();
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
}

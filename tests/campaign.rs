//! `campaign` as a user runs it: shards and merges that give the bytes of
//! one run whatever the thread count, `lqr_best` chosen on the training rows
//! only, spec and merge errors that say what is wrong.

use fuzzy_lqr_sitl::campaign::{read_rows, spec::Spec, summary};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_fuzzy-lqr-sitl"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("flqr-campaign-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A small campaign: 7 conditions, 6 s runs, faults in the climb and in
/// hover, five named controllers (PX4's cascade and INDI among them), a
/// three-point sweep and two-point gain sweeps of PX4 and INDI.
const SPEC: &str = r#"{
  "seed": 11,
  "conditions": 7,
  "held_out_fraction": 0.4,
  "duration_s": 6,
  "controllers": ["lqr_aug", "fuzzy_lqr", "fuzzy_lqr_t1", "px4", "indi"],
  "sweep": [1, 5, 20],
  "px4_sweep": [1, 1.2],
  "indi_sweep": [1, 2],
  "bootstrap": 200,
  "factors": {"step_m": [0.5, 2.0], "fault_time_s": [0.3, 5.5]}
}"#;

fn spec_file(dir: &Path) -> PathBuf {
    let p = dir.join("spec.in.json");
    std::fs::write(&p, SPEC).unwrap();
    p
}

fn run(args: &[&str], env: &[(&str, &str)]) -> std::process::Output {
    let mut c = bin();
    c.args(args);
    c.env_remove("JOB_COMPLETION_INDEX")
        .env_remove("SLURM_ARRAY_TASK_ID");
    for (k, v) in env {
        c.env(k, v);
    }
    c.output().unwrap()
}

fn ok(o: &std::process::Output) {
    assert!(
        o.status.success(),
        "stdout {}\nstderr {}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
}

fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file() && p.file_name().unwrap() != "shard.json")
        .map(|p| {
            (
                p.file_name().unwrap().to_string_lossy().into_owned(),
                std::fs::read(&p).unwrap(),
            )
        })
        .collect()
}

#[test]
fn shards_merge_to_the_bytes_of_one_run_whatever_the_threads() {
    let d = tmp("shards");
    let spec = spec_file(&d);
    let spec = spec.to_str().unwrap();
    let one = d.join("one");
    let two = d.join("two");
    ok(&run(
        &[
            "campaign",
            "--spec",
            spec,
            "--threads",
            "1",
            "--out",
            one.to_str().unwrap(),
        ],
        &[],
    ));
    ok(&run(
        &[
            "campaign",
            "--spec",
            spec,
            "--threads",
            "2",
            "--out",
            two.to_str().unwrap(),
        ],
        &[],
    ));
    let a = files(&one);
    for f in [
        "runs.csv",
        "spec.json",
        "summary.json",
        "pareto.svg",
        "robustness.svg",
    ] {
        assert!(a.contains_key(f), "{f} missing: {:?}", a.keys());
    }
    assert_eq!(a, files(&two), "the thread count changed a byte");
    // `campaign report` rewrites the summary and plots from the rows alone
    std::fs::remove_file(two.join("summary.json")).unwrap();
    std::fs::remove_file(two.join("pareto.svg")).unwrap();
    ok(&run(&["campaign", "report", two.to_str().unwrap()], &[]));
    assert_eq!(a, files(&two), "report differs from the run");

    // three shards: two by --shard, one by --shards with the Kubernetes index
    let s: Vec<PathBuf> = (0..3).map(|i| d.join(format!("s{i}"))).collect();
    ok(&run(
        &[
            "campaign",
            "--spec",
            spec,
            "--shard",
            "0/3",
            "--out",
            s[0].to_str().unwrap(),
        ],
        &[],
    ));
    ok(&run(
        &[
            "campaign",
            "--spec",
            spec,
            "--shard",
            "1/3",
            "--threads",
            "1",
            "--out",
            s[1].to_str().unwrap(),
        ],
        &[],
    ));
    ok(&run(
        &[
            "campaign",
            "--spec",
            spec,
            "--shards",
            "3",
            "--out",
            s[2].to_str().unwrap(),
        ],
        &[("JOB_COMPLETION_INDEX", "2")],
    ));
    // a shard holds only its rows: no summary of its own
    assert!(!s[0].join("summary.json").exists());
    let merged = d.join("merged");
    ok(&run(
        &[
            "campaign",
            "merge",
            "--out",
            merged.to_str().unwrap(),
            s[2].to_str().unwrap(),
            s[0].to_str().unwrap(),
            s[1].to_str().unwrap(),
        ],
        &[],
    ));
    assert_eq!(a, files(&merged), "merged shards differ from one run");

    // more shards than conditions: the empty ones merge too
    let many: Vec<PathBuf> = (0..9).map(|i| d.join(format!("n{i}"))).collect();
    for (i, dir) in many.iter().enumerate() {
        ok(&run(
            &[
                "campaign",
                "--spec",
                spec,
                "--shard",
                &format!("{i}/9"),
                "--out",
                dir.to_str().unwrap(),
            ],
            &[],
        ));
    }
    let merged9 = d.join("merged9");
    let mut args = vec!["campaign", "merge", "--out", merged9.to_str().unwrap()];
    args.extend(many.iter().map(|p| p.to_str().unwrap()));
    ok(&run(&args, &[]));
    assert_eq!(a, files(&merged9), "nine shards differ from one run");

    // the rows: every controller on every condition, paired by seed
    let rows = read_rows(&one.join("runs.csv")).unwrap();
    let sp = Spec::from_json("spec", SPEC).unwrap();
    assert_eq!(rows.len(), 7 * 12);
    for (k, r) in rows.iter().enumerate() {
        assert_eq!(r.run, k as u64);
        assert_eq!(r.condition as usize, k / 12);
    }
    for c in 0..7 {
        let of: Vec<_> = rows.iter().filter(|r| r.condition == c).collect();
        assert!(of
            .iter()
            .all(|r| r.seed == of[0].seed && r.mass_kg == of[0].mass_kg));
    }
    assert_eq!(
        rows.iter().filter(|r| r.split == "held_out").count(),
        3 * 12,
        "round(7 x 0.4) conditions held out"
    );
    // both kinds of fault happen in this spec
    let phases: std::collections::BTreeSet<_> =
        rows.iter().map(|r| r.fault_phase.as_str()).collect();
    assert!(
        phases.contains("climb") && phases.contains("hover"),
        "{phases:?}"
    );
    assert_eq!(sp.row_controllers().len(), 12);

    // another seed, other conditions
    let other = d.join("other");
    ok(&run(
        &[
            "campaign",
            "--spec",
            spec,
            "--seed",
            "12",
            "--out",
            other.to_str().unwrap(),
        ],
        &[],
    ));
    assert_ne!(a["runs.csv"], files(&other)["runs.csv"]);

    // merge errors: a shard missing, a shard of another spec
    let o = run(
        &[
            "campaign",
            "merge",
            "--out",
            d.join("m2").to_str().unwrap(),
            s[0].to_str().unwrap(),
            s[2].to_str().unwrap(),
        ],
        &[],
    );
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("shard 1/3 is missing"), "{e}");
    let alien = d.join("alien");
    ok(&run(
        &[
            "campaign",
            "--spec",
            spec,
            "--seed",
            "99",
            "--shard",
            "1/3",
            "--out",
            alien.to_str().unwrap(),
        ],
        &[],
    ));
    let o = run(
        &[
            "campaign",
            "merge",
            "--out",
            d.join("m3").to_str().unwrap(),
            s[0].to_str().unwrap(),
            alien.to_str().unwrap(),
            s[2].to_str().unwrap(),
        ],
        &[],
    );
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("different specs"));
    // merging into a shard's own folder is refused, and the shard keeps its rows
    let before = std::fs::read(s[0].join("runs.csv")).unwrap();
    let o = run(
        &[
            "campaign",
            "merge",
            "--out",
            s[0].to_str().unwrap(),
            s[0].to_str().unwrap(),
            s[1].to_str().unwrap(),
            s[2].to_str().unwrap(),
        ],
        &[],
    );
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("one of the shard folders"));
    assert_eq!(before, std::fs::read(s[0].join("runs.csv")).unwrap());
}

#[test]
fn lqr_best_is_the_sweep_minimum_of_the_cost_on_the_training_rows_only() {
    let d = tmp("best");
    let spec = spec_file(&d);
    let out = d.join("out");
    ok(&run(
        &[
            "campaign",
            "--spec",
            spec.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        &[],
    ));
    let rows = read_rows(&out.join("runs.csv")).unwrap();
    let sp = Spec::from_json("spec", SPEC).unwrap();
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    // recompute: mean IAE and mean peak PWM per sweep scale on training rows
    let mean = |c: &str, f: &dyn Fn(&fuzzy_lqr_sitl::campaign::Row) -> f64| {
        let v: Vec<f64> = rows
            .iter()
            .filter(|r| r.split == "training" && r.controller == c)
            .map(f)
            .collect();
        assert_eq!(v.len(), 4, "{c}");
        v.iter().sum::<f64>() / v.len() as f64
    };
    let budget = mean("fuzzy_lqr", &|r| r.peak_pwm);
    let mut best: Option<(f64, f64)> = None;
    for q in [1.0, 5.0, 20.0] {
        let name = format!("lqr_q{q}");
        let (iae, peak) = (mean(&name, &|r| r.iae), mean(&name, &|r| r.peak_pwm));
        if peak <= budget + 1e-12 && best.is_none_or(|(_, b)| iae < b) {
            best = Some((q, iae));
        }
    }
    let chosen = best.map(|b| b.0).unwrap_or(1.0);
    assert_eq!(s["lqr_best"]["q_scale"].as_f64(), Some(chosen));
    // px4_best and indi_best: the same rule over each gain sweep
    for (base, scales) in [("px4", [1.0, 1.2]), ("indi", [1.0, 2.0])] {
        let mut pbest: Option<(f64, f64)> = None;
        for g in scales {
            let name = format!("{base}_x{g}");
            let (iae, peak) = (mean(&name, &|r| r.iae), mean(&name, &|r| r.peak_pwm));
            if peak <= budget + 1e-12 && pbest.is_none_or(|(_, b)| iae < b) {
                pbest = Some((g, iae));
            }
        }
        let pchosen = pbest.map(|b| b.0).unwrap_or(1.0);
        assert_eq!(
            s["baseline_best"][format!("{base}_best")]["q_scale"].as_f64(),
            Some(pchosen),
            "{base}"
        );
    }
    // the baselines and their tuned twins are baselines of their own,
    // every named controller and lqr_best's rows paired against them
    for b in ["px4", "px4_best", "indi", "indi_best"] {
        for c in ["lqr_aug", "fuzzy_lqr", &format!("lqr_q{chosen}")] {
            assert!(
                s["paired"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .any(|p| p["baseline"] == b
                        && p["controller"] == c
                        && p["split"] == "held_out"
                        && p["metric"] == "iae"),
                "{c} against {b}"
            );
        }
    }
    assert_eq!(
        s["lqr_best"]["rows"].as_str(),
        Some(format!("lqr_q{chosen}").as_str())
    );
    // the held-out rows never choose: wreck them and the choice stays
    let mut wrecked = rows.clone();
    for r in wrecked.iter_mut().filter(|r| r.split == "held_out") {
        r.iae = if r.controller == "lqr_q20" { 0.0 } else { 1e9 };
        r.peak_pwm = 0.0;
    }
    assert_eq!(
        summary::choose_lqr_best(&sp, &wrecked).q_scale,
        Some(chosen)
    );
    // and the training rows do: make the largest scale the cheapest there
    let mut tilted = rows.clone();
    for r in tilted.iter_mut().filter(|r| r.split == "training") {
        if r.controller == "lqr_q20" {
            r.iae = 0.0;
            r.peak_pwm = 0.0;
        }
    }
    assert_eq!(summary::choose_lqr_best(&sp, &tilted).q_scale, Some(20.0));
    // the paired rows compare against the chosen rows
    let p = s["paired"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| {
            p["baseline"] == "lqr_best"
                && p["controller"] == "fuzzy_lqr"
                && p["split"] == "held_out"
                && p["metric"] == "iae"
        })
        .unwrap();
    let base = format!("lqr_q{chosen}");
    let diffs: Vec<f64> = (0..7)
        .filter_map(|c| {
            let a = rows
                .iter()
                .find(|r| r.condition == c && r.controller == "fuzzy_lqr")?;
            let b = rows
                .iter()
                .find(|r| r.condition == c && r.controller == base)?;
            (a.split == "held_out").then_some(a.iae - b.iae)
        })
        .collect();
    assert_eq!(p["n"].as_u64(), Some(diffs.len() as u64));
    let m = diffs.iter().sum::<f64>() / diffs.len() as f64;
    assert!((p["mean_diff"].as_f64().unwrap() - m).abs() <= 1e-12 * (1.0 + m.abs()));
    let ci = p["ci95"].as_array().unwrap();
    let (lo, hi) = (ci[0].as_f64().unwrap(), ci[1].as_f64().unwrap());
    let (dmin, dmax) = diffs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(*x), b.max(*x))
        });
    assert!(
        dmin <= lo && lo <= m && m <= hi && hi <= dmax,
        "{dmin} {lo} {m} {hi} {dmax}"
    );
}

#[test]
fn spec_and_shard_errors_name_what_is_wrong() {
    let d = tmp("errors");
    let cases: [(&str, &[&str]); 4] = [
        (
            r#"{"factors": {"mass_kg": [0.0, 2.0]}}"#,
            &["spec.factors.mass_kg", "[0.0,2.0]", "[0.05, 100] kg"],
        ),
        (
            r#"{"held_out_fraction": 0}"#,
            &["spec.held_out_fraction", "= 0", "(0, 1)"],
        ),
        (
            r#"{"controllers": ["fuzzy_lqr", "pid"]}"#,
            &["spec.controllers[1]", "\"pid\"", "one of"],
        ),
        (
            r#"{"duration_s": "long"}"#,
            &["spec.duration_s", "invalid type"],
        ),
    ];
    for (k, (text, want)) in cases.iter().enumerate() {
        let p = d.join(format!("bad{k}.json"));
        std::fs::write(&p, text).unwrap();
        let o = run(
            &[
                "campaign",
                "--spec",
                p.to_str().unwrap(),
                "--out",
                d.join("x").to_str().unwrap(),
            ],
            &[],
        );
        assert_eq!(o.status.code(), Some(2), "{text}");
        let e = String::from_utf8_lossy(&o.stderr);
        for w in *want {
            assert!(e.contains(w), "{text}: `{w}` not in {e}");
        }
    }
    for (args, env, want) in [
        (vec!["--shard", "3/3"], vec![], "index 3: must be in [0, 2]"),
        (vec!["--shard", "x"], vec![], "expected I/N"),
        (
            vec!["--threads", "5000"],
            vec![],
            "--threads 5000: must be 0",
        ),
        (vec!["--shards", "4"], vec![], "neither is set"),
        (
            vec!["--shards", "4"],
            vec![("SLURM_ARRAY_TASK_ID", "a")],
            "SLURM_ARRAY_TASK_ID = `a`",
        ),
        (
            vec!["--shards", "4"],
            vec![("SLURM_ARRAY_TASK_ID", "4")],
            "index 4",
        ),
    ] {
        let mut a = vec![
            "campaign",
            "--conditions",
            "4",
            "--out",
            "/nonexistent/never",
        ];
        a.extend(args);
        let o = run(&a, &env);
        assert_eq!(o.status.code(), Some(2));
        let e = String::from_utf8_lossy(&o.stderr);
        assert!(e.contains(want), "`{want}` not in {e}");
    }
}

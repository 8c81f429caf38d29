//! The paper's design and experiments against PAPER.md's reference values
//! (tests/data/reference-values.json, copied from shared/design) and the
//! targets of the control-core issue.
// Index loops read like the equations they check.
#![allow(clippy::needless_range_loop)]

use fuzzy_lqr_sitl::config::{self, Config};
use fuzzy_lqr_sitl::control::fuzzy::{FuzzySystem, N_PARAMS};
use fuzzy_lqr_sitl::control::lqr::{care, closed_loop_poles};
use fuzzy_lqr_sitl::sim::experiment::{run_scenario, Metrics, Scenario};
use fuzzy_lqr_sitl::sim::vehicle::gains_from_config;
use nalgebra::DMatrix;
use serde_json::Value;
use std::collections::HashMap;

fn reference() -> Value {
    serde_json::from_str(include_str!("data/reference-values.json")).unwrap()
}

fn arr(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(1e-12)
}

#[test]
fn gains_and_poles_match_the_reference() {
    let r = reference();
    let cfg = Config::default();
    let g = gains_from_config(&cfg).unwrap();
    let gr = &r["gains_design_units"];
    for (name, got) in [("K0", g.k0), ("Kmin", g.kmin), ("Kmax", g.kmax)] {
        let want = arr(&gr[name]);
        for i in 0..4 {
            assert!(
                rel(got[i], want[i]) < 1e-6,
                "{name}[{i}] = {} want {}",
                got[i],
                want[i]
            );
        }
    }
    for res in g.residuals {
        assert!(res < 1e-9, "residual {res}");
    }
    let k0 = DMatrix::from_row_slice(1, 4, &g.k0);
    let poles = closed_loop_poles(&g.model.a, &g.model.b, &k0);
    let mut want: Vec<(f64, f64)> = r["closed_loop_poles_K0"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (p[0].as_f64().unwrap(), p[1].as_f64().unwrap()))
        .collect();
    want.sort_by(|a, b| a.0.total_cmp(&b.0).then(b.1.total_cmp(&a.1)));
    for (p, w) in poles.iter().zip(&want) {
        assert!(
            (p.0 - w.0).abs() < 1e-6 && (p.1 - w.1).abs() < 1e-6,
            "{p:?} vs {w:?}"
        );
    }
    assert!((r["pwm_hover"].as_f64().unwrap() - 0.0286125).abs() < 1e-12);
}

#[test]
fn riccati_residual_is_tiny_on_random_stabilisable_systems() {
    // deterministic pseudo-random 4x4 systems
    let mut seed = 12345u64;
    let mut rnd = || {
        seed = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    for _ in 0..20 {
        let a = DMatrix::from_fn(4, 4, |_, _| rnd());
        let b = DMatrix::from_fn(4, 1, |_, _| rnd());
        let q = DMatrix::from_diagonal(&nalgebra::DVector::from_fn(4, |_, _| 0.1 + rnd().abs()));
        let r = DMatrix::from_element(1, 1, 0.5 + rnd().abs());
        let s = care(&a, &b, &q, &r).expect("random controllable system solves");
        assert!(s.residual < 1e-9, "residual {}", s.residual);
    }
}

#[test]
fn fuzzy_outputs_match_the_reference() {
    let r = reference();
    let f = FuzzySystem::from_config(&Config::default().fuzzy);
    let theta0 = arr(&r["fuzzy"]["theta0_eq15_order"]);
    for i in 0..N_PARAMS {
        assert!((f.theta[i] - theta0[i]).abs() < 1e-12, "theta0[{i}]");
    }
    let samples = r["fuzzy"]["samples"].as_array().unwrap();
    assert!(samples.len() >= 20);
    for s in samples {
        let e = s["e"].as_f64().unwrap();
        let ed = s["e_dot"].as_f64().unwrap();
        let o = f.output(e, ed);
        let y9 = s["y_eq9"].as_f64().unwrap();
        let t9 = s["T_eq9"].as_f64().unwrap();
        assert!((o.y - y9).abs() < 1e-9, "Eq.9 ({e},{ed}): {} vs {y9}", o.y);
        assert!((o.t - t9).abs() < 1e-9, "T ({e},{ed}): {} vs {t9}", o.t);
        let ym = f.output_maxmin(e, ed);
        let want = s["y_maxmin_exact"].as_f64().unwrap();
        assert!(
            (ym - want).abs() < 1e-9,
            "max-min ({e},{ed}): {ym} vs {want}"
        );
    }
}

/// Max-min centroid by brute-force numerical integration: an independent
/// computation of the same quantity.
fn maxmin_numeric(f: &FuzzySystem, e: f64, ed: f64) -> f64 {
    let (fe, fd) = f.memberships(e, ed);
    let mut alpha = [0.0f64; 4];
    for k in 0..5 {
        for i in 0..5 {
            let j = f.rules[k][i] as usize;
            alpha[j] = alpha[j].max(fe[i].min(fd[k]));
        }
    }
    let n = 400_000;
    let (mut a, mut m) = (0.0, 0.0);
    for s in 0..=n {
        let y = -1.0 + 2.0 * s as f64 / n as f64;
        let mut mu: f64 = 0.0;
        for j in 0..4 {
            let o = 30 + 3 * j;
            let t =
                fuzzy_lqr_sitl::control::fuzzy::tri(y, f.theta[o], f.theta[o + 1], f.theta[o + 2]);
            mu = mu.max(alpha[j].min(t));
        }
        let w = if s == 0 || s == n { 0.5 } else { 1.0 };
        a += w * mu;
        m += w * mu * y;
    }
    m / a
}

#[test]
fn exact_maxmin_agrees_with_numeric_integration_on_learned_shapes() {
    let base = FuzzySystem::from_config(&Config::default().fuzzy);
    let mut f = base.clone();
    // perturbed but valid shapes (asymmetric widths, shifted centres)
    for (i, t) in f.theta.iter_mut().enumerate() {
        *t *= 1.0 + 0.07 * ((i as f64) * 1.3).sin();
    }
    for (e, ed) in [
        (0.3, 1.1),
        (-1.7, 5.0),
        (2.9, -13.0),
        (0.0, 0.0),
        (3.9, 19.0),
    ] {
        let exact = f.output_maxmin(e, ed);
        let num = maxmin_numeric(&f, e, ed);
        assert!((exact - num).abs() < 1e-6, "({e},{ed}): {exact} vs {num}");
    }
}

#[test]
fn analytic_gradient_matches_finite_differences() {
    let mut f = FuzzySystem::from_config(&Config::default().fuzzy);
    for (i, t) in f.theta.iter_mut().enumerate() {
        *t *= 1.0 + 0.05 * ((i as f64) * 0.7).cos();
    }
    let mut g = [0.0; N_PARAMS];
    let mut checked = 0;
    for (e, ed) in [
        (0.37, 1.3),
        (-1.1, -4.2),
        (2.6, 7.7),
        (1.3, -12.2),
        (-3.1, 15.5),
    ] {
        let o = f.output_with_grad(e, ed, &mut g);
        assert!(o.t > 0.0 && o.t < 1.0);
        assert!((o.t - f.output(e, ed).t).abs() < 1e-15);
        for j in 0..N_PARAMS {
            let h = 1e-6 * f.theta[j].abs().max(1.0);
            let mut fp = f.clone();
            fp.theta[j] += h;
            let mut fm = f.clone();
            fm.theta[j] -= h;
            let fd = (fp.output(e, ed).t - fm.output(e, ed).t) / (2.0 * h);
            assert!(
                (fd - g[j]).abs() < 1e-6 * (1.0 + fd.abs()),
                "({e},{ed}) d/dtheta[{j}]: analytic {} fd {fd}",
                g[j]
            );
            if g[j] != 0.0 {
                checked += 1;
            }
        }
    }
    assert!(checked > 40, "only {checked} non-zero derivatives checked");
}

fn run(sets: &[&str], sc: Scenario) -> HashMap<&'static str, Metrics> {
    let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
    let cfg = config::load(None, &sets).unwrap();
    run_scenario(&cfg, sc, None, |_| {})
        .unwrap()
        .into_iter()
        .map(|r| (r.name, r.metrics))
        .collect()
}

#[test]
fn conventional_lqr_reproduces_the_reference_runs() {
    let s = run(&[], Scenario::Step);
    let l = &s["lqr"];
    assert!(
        (l.overshoot_pct - 44.3).abs() < 0.2,
        "overshoot {}",
        l.overshoot_pct
    );
    assert!((l.settling_time_s.unwrap() - 4.26).abs() < 0.02);
    let f = run(&[], Scenario::Fault);
    let l = &f["lqr"];
    assert!(
        (l.max_error_pct.unwrap() - 23.1).abs() < 0.2,
        "{:?}",
        l.max_error_pct
    );
    assert!((l.recovery_time_s.unwrap() - 3.95).abs() < 0.05);
    // the paper's method without our mechanisms lands near the reference's fuzzy-LQR
    let p = &f["fuzzy_lqr_paper"];
    assert!(p.max_error_pct.unwrap() < 10.0 && p.max_error_pct.unwrap() > 5.0);
}

#[test]
fn fuzzy_lqr_meets_the_targets_on_the_paper_tests() {
    let s = run(&[], Scenario::Step);
    let (fz, l) = (&s["fuzzy_lqr"], &s["lqr"]);
    assert!(l.overshoot_pct > 10.0, "LQR shows overshoot");
    assert!(fz.overshoot_pct <= 2.0, "overshoot {}", fz.overshoot_pct);
    assert!(fz.settling_time_s.unwrap() <= l.settling_time_s.unwrap());
    assert!(!fz.saturated);
    let f = run(&[], Scenario::Fault);
    let (fz, l) = (&f["fuzzy_lqr"], &f["lqr"]);
    assert!(
        l.max_error_pct.unwrap() >= 10.0,
        "LQR double-digit fault error"
    );
    assert!(fz.max_error_pct.unwrap() <= 4.0, "{:?}", fz.max_error_pct);
    assert!(
        fz.recovery_time_s.unwrap() <= 2.0,
        "{:?}",
        fz.recovery_time_s
    );
    assert!(!fz.saturated);
    // honest comparison: the LQR with the same mechanisms is also reported
    let aug = &f["lqr_aug"];
    assert!(fz.max_error_pct.unwrap() < aug.max_error_pct.unwrap());
    assert!(fz.iae < aug.iae);
}

#[test]
fn ekf_lowers_its_own_cost_over_episodes() {
    for sc in [Scenario::Step, Scenario::Fault] {
        let m = run(&[], sc);
        let ep = m["fuzzy_lqr"].ekf_cost_by_episode.clone().unwrap();
        assert!(ep.len() >= 2);
        assert!(
            ep[ep.len() - 1] < 0.95 * ep[0],
            "{sc:?}: cost by episode {ep:?}"
        );
        assert_eq!(m["fuzzy_lqr"].ekf_resets, Some(0));
    }
}

fn beats(f: &Metrics, l: &Metrics, what: &str) {
    assert!(
        f.overshoot_pct <= l.overshoot_pct,
        "{what}: overshoot {} vs {}",
        f.overshoot_pct,
        l.overshoot_pct
    );
    assert!(f.iae < l.iae, "{what}: IAE {} vs {}", f.iae, l.iae);
    if let (Some(a), Some(b)) = (f.max_error_pct, l.max_error_pct) {
        assert!(a < b, "{what}: max error {a} vs {b}");
    }
    assert!(!f.saturated, "{what}: saturated");
}

#[test]
fn fuzzy_lqr_beats_lqr_across_variations_without_retuning() {
    for mass in ["1.12", "1.4", "1.68"] {
        for step in ["0.5", "2", "5"] {
            let m = run(
                &[
                    &format!("plant.mass_kg={mass}"),
                    &format!("scenario.step_m={step}"),
                ],
                Scenario::Step,
            );
            beats(
                &m["fuzzy_lqr"],
                &m["lqr"],
                &format!("step m={mass} s={step}"),
            );
        }
        for eff in ["0.6", "0.75", "0.9"] {
            for motors in ["[1]", "[4]", "[1,2,3,4]"] {
                let m = run(
                    &[
                        &format!("plant.mass_kg={mass}"),
                        &format!("scenario.fault.effectiveness={eff}"),
                        &format!("scenario.fault.motors={motors}"),
                    ],
                    Scenario::Fault,
                );
                beats(
                    &m["fuzzy_lqr"],
                    &m["lqr"],
                    &format!("fault m={mass} e={eff} {motors}"),
                );
            }
        }
    }
}

#[test]
fn noisy_sensors_run_every_controller_over_seeds_with_mean_and_spread() {
    let cfg = config::load(
        None,
        &["sensors.profile=typical".into(), "scenario.seeds=3".into()],
    )
    .unwrap();
    assert!(cfg.is_random());
    let runs = run_scenario(&cfg, Scenario::Fault, None, |_| {}).unwrap();
    assert_eq!(
        runs.len(),
        15,
        "every controller, the baselines and their tuned twins among them"
    );
    for r in &runs {
        let o = r.over_seeds.as_ref().expect("spread over seeds");
        assert_eq!(
            o.seeds,
            vec![cfg.sensors.seed, cfg.sensors.seed + 1, cfg.sensors.seed + 2]
        );
        let iae = o.iae.as_ref().unwrap();
        // the first seed's run is one of the three
        assert!(iae.min <= r.metrics.iae && r.metrics.iae <= iae.max);
        assert!(iae.sd > 0.0, "{}: seeds gave identical runs", r.name);
        let est = o.est_error_rms_m.as_ref().unwrap();
        assert!(
            est.mean > 0.01 && est.mean < 0.5,
            "{}: estimate error {:?}",
            r.name,
            est
        );
        let jit = o.pwm_jitter.as_ref().unwrap();
        assert!(jit.mean > 0.0, "{}: no PWM jitter on noisy sensors", r.name);
        assert!(r.metrics.max_error_pct.unwrap() > 0.0);
    }
    // the paper's ideal sensors: one run, the truth, no jitter in hover
    let cfg = config::load(None, &[]).unwrap();
    assert!(!cfg.is_random());
    for r in run_scenario(&cfg, Scenario::Step, None, |_| {}).unwrap() {
        assert!(r.over_seeds.is_none());
        assert_eq!(r.metrics.est_error_rms_m, 0.0);
        assert!(
            r.metrics.pwm_jitter < 1e-4,
            "{}: {}",
            r.name,
            r.metrics.pwm_jitter
        );
    }
}

#[test]
fn lqr_best_is_the_sweeps_cheapest_scale_within_the_effort_budget_and_held_out_cases_do_not_move_it(
) {
    use fuzzy_lqr_sitl::sim::experiment::{lqr_best_sweep, LQR_SWEEP};
    let cfg = config::load(None, &[]).unwrap();
    let (best, pts) = lqr_best_sweep(&cfg).unwrap();
    assert_eq!(pts.len(), LQR_SWEEP.len());
    let allowed: Vec<_> = pts.iter().filter(|p| p.allowed).collect();
    assert!(!allowed.is_empty());
    let min = allowed
        .iter()
        .min_by(|a, b| a.cost.total_cmp(&b.cost))
        .unwrap();
    assert_eq!(best, min.q_scale);
    // the budget binds: a larger gain would track better but spends more
    let next = pts.iter().find(|p| p.q_scale > best).unwrap();
    assert!(!next.allowed && next.cost < min.cost, "{next:?} vs {min:?}");
    assert!(pts.iter().filter(|p| p.allowed).all(|p| !p.saturated));
    // the chosen scale comes from the training conditions only
    for sets in [
        vec!["plant.mass_kg=1.68", "scenario.step_m=5"],
        vec![
            "scenario.fault.effectiveness=0.6",
            "scenario.fault.motors=[1]",
        ],
    ] {
        let sets: Vec<String> = sets.iter().map(|s| s.to_string()).collect();
        let held_out = config::load(None, &sets).unwrap();
        assert_eq!(lqr_best_sweep(&held_out).unwrap().0, best);
    }
}

#[test]
fn fuzzy_lqr_t1_holds_k0_plus_dk_from_the_start() {
    use fuzzy_lqr_sitl::sim::experiment::{run_episode_with, Gain};
    let cfg = config::load(None, &[]).unwrap();
    let g = fuzzy_lqr_sitl::autopilot::gains_from_config(&cfg).unwrap();
    let dk = g.dk();
    let opts = fuzzy_lqr_sitl::control::altitude::AltOptions {
        mode: fuzzy_lqr_sitl::config::ControllerMode::Lqr,
        learning: false,
        ..fuzzy_lqr_sitl::sim::vehicle::options_from_config(&cfg)
    };
    let (v, tr) =
        run_episode_with(&cfg, Scenario::Step, opts, None, true, Gain::FullSchedule).unwrap();
    for i in 0..4 {
        assert!((v.autopilot.alt.gains.k0[i] - (g.k0[i] + dk[i])).abs() < 1e-12);
        // every recorded gain is that fixed one
        assert!(tr.k.iter().all(|k| (k[i] - (g.k0[i] + dk[i])).abs() < 1e-9));
    }
}

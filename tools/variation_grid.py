#!/usr/bin/env python3
"""Runs the experiments over the variations of the control-core issue and
prints a markdown table of LQR vs fuzzy-LQR (same defaults, no retuning):

    python3 tools/variation_grid.py [path/to/fuzzy-lqr-sitl]
"""

import json
import os
import subprocess
import sys
import tempfile

BIN = sys.argv[1] if len(sys.argv) > 1 else os.path.join(os.path.dirname(__file__), "..", "target", "release", "fuzzy-lqr-sitl")


def run(scenario, sets):
    with tempfile.TemporaryDirectory() as d:
        args = [BIN, "experiment", scenario, "--out", d, "--no-plots", "--csv-every", "1000"]
        for s in sets:
            args += ["--set", s]
        subprocess.run(args, check=True, stdout=subprocess.DEVNULL)
        with open(os.path.join(d, "metrics.json")) as f:
            return json.load(f)["controllers"]


def main():
    rows = []
    for mass in ("1.12", "1.4", "1.68"):
        for step in ("0.5", "1", "2", "5"):
            rows.append(("step", "m=%s kg, step %s m" % (mass, step), ["plant.mass_kg=" + mass, "scenario.step_m=" + step]))
    for mass in ("1.12", "1.4", "1.68"):
        for eff in ("0.6", "0.8", "0.9"):
            for motors in ("[1]", "[1,2,3,4]"):
                rows.append(("fault", "m=%s kg, eff %s, motors %s" % (mass, eff, motors),
                             ["plant.mass_kg=" + mass, "scenario.fault.effectiveness=" + eff, "scenario.fault.motors=" + motors]))
    print("| test | case | LQR overshoot % | fuzzy overshoot % | LQR max err % | fuzzy max err % | LQR IAE | fuzzy IAE | fuzzy recovery s | fuzzy wins |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    wins = 0
    for sc, name, sets in rows:
        c = run(sc, sets)
        l, f = c["lqr"], c["fuzzy_lqr"]
        ok = f["overshoot_pct"] <= l["overshoot_pct"] and f["iae"] < l["iae"] and not f["saturated"]
        if sc == "fault":
            ok = ok and f["max_error_pct"] < l["max_error_pct"]
        wins += ok
        fmt = lambda v: "-" if v is None else "%.2f" % v
        print("| %s | %s | %.2f | %.2f | %s | %s | %.4f | %.4f | %s | %s |" % (
            sc, name, l["overshoot_pct"], f["overshoot_pct"], fmt(l.get("max_error_pct")), fmt(f.get("max_error_pct")),
            l["iae"], f["iae"], fmt(f.get("recovery_time_s")), "yes" if ok else "NO"))
    print("\nfuzzy-LQR beats LQR in %d of %d cases" % (wins, len(rows)))
    held_out(rows)


def held_out(rows):
    """The learning fuzzy-LQR against the strongest fixed gains on the cases
    that did not choose them (all but the two training cases): `lqr_best`
    (the effort-matched best Q scale, chosen on the training cases) and
    `fuzzy_lqr_t1` (K0 + dK from the start)."""
    training = {"m=1.4 kg, step 1 m", "m=1.4 kg, eff 0.8, motors [1,2,3,4]"}
    print("\n| test | case | IAE fuzzy / best / t1 | max err %% fuzzy / best / t1 | peak PWM fuzzy / best / t1 |")
    print("|---|---|---|---|---|")
    tally = {k: [0, 0, 0] for k in ("iae vs lqr_best", "max_err vs lqr_best", "peak_pwm vs lqr_best",
                                     "iae vs fuzzy_lqr_t1", "max_err vs fuzzy_lqr_t1")}
    rel = {k: [] for k in tally}
    for sc, name, sets in rows:
        if name in training:
            continue
        c = run(sc, sets)
        f, b, t1 = c["fuzzy_lqr"], c["lqr_best"], c["fuzzy_lqr_t1"]
        fmt = lambda v: "-" if v is None else "%.2f" % v
        print("| %s | %s | %.4f / %.4f / %.4f | %s / %s / %s | %.4f / %.4f / %.4f |" % (
            sc, name, f["iae"], b["iae"], t1["iae"], fmt(f.get("max_error_pct")), fmt(b.get("max_error_pct")),
            fmt(t1.get("max_error_pct")), f["peak_pwm"], b["peak_pwm"], t1["peak_pwm"]))
        pairs = [("iae vs lqr_best", f["iae"], b["iae"]), ("peak_pwm vs lqr_best", f["peak_pwm"], b["peak_pwm"]),
                 ("iae vs fuzzy_lqr_t1", f["iae"], t1["iae"])]
        if sc == "fault":
            pairs += [("max_err vs lqr_best", f["max_error_pct"], b["max_error_pct"]),
                      ("max_err vs fuzzy_lqr_t1", f["max_error_pct"], t1["max_error_pct"])]
        for k, a, z in pairs:
            # lower is better; within 0.5 % counts as a tie
            d = (a - z) / z if z else 0.0
            rel[k].append(d)
            tally[k][0 if d < -0.005 else (2 if d > 0.005 else 1)] += 1
    print("\n| fuzzy-LQR against | cases | fuzzy better / tie / worse | median relative difference |")
    print("|---|---|---|---|")
    for k, (w, tie, l) in tally.items():
        r = sorted(rel[k])
        med = r[len(r) // 2] if r else float("nan")
        print("| %s | %d | %d / %d / %d | %+.1f %% |" % (k, len(r), w, tie, l, 100 * med))


if __name__ == "__main__":
    main()

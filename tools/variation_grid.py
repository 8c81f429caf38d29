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


if __name__ == "__main__":
    main()

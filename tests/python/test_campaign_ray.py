"""The Ray driver (tools/campaign_ray.py) against a local Ray instance: the
shards fan out as Ray tasks, come back as bytes, and merge into the same
files one unsharded `campaign` writes."""

import json
import os
import subprocess
import sys

from conftest import BIN, ROOT

SPEC = {
    "seed": 5,
    "conditions": 6,
    "held_out_fraction": 0.5,
    "duration_s": 5,
    "controllers": ["lqr_aug", "fuzzy_lqr", "fuzzy_lqr_t1"],
    "sweep": [1, 5],
    "bootstrap": 100,
    "factors": {"step_m": [0.5, 1.5], "fault_time_s": [0.5, 4.5]},
}


def top_files(d):
    return {
        n: open(os.path.join(d, n), "rb").read()
        for n in sorted(os.listdir(d))
        if os.path.isfile(os.path.join(d, n))
    }


def test_ray_driver_merges_to_the_bytes_of_one_run(tmp_path):
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps(SPEC))
    one = tmp_path / "one"
    subprocess.run([BIN, "campaign", "--spec", str(spec), "--out", str(one)],
                   check=True, capture_output=True)
    out = tmp_path / "ray"
    r = subprocess.run(
        [sys.executable, os.path.join(ROOT, "tools", "campaign_ray.py"),
         "--shards", "3", "--num-cpus", "2", "--bin", BIN,
         "--spec", str(spec), "--out", str(out)],
        capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "merged 3 shards" in r.stdout
    a, b = top_files(one), top_files(out)
    assert set(a) >= {"runs.csv", "spec.json", "summary.json", "pareto.svg"}
    assert a == b
    # every shard ran as its own task and came back with its slice
    for i in range(3):
        sh = json.loads((out / "shards" / str(i) / "shard.json").read_text())
        assert sh["shard"] == {"index": i, "count": 3}
        assert sh["runs"] == 2 * 5


def test_ray_driver_reports_a_failed_shard(tmp_path):
    spec = tmp_path / "spec.json"
    spec.write_text(json.dumps(dict(SPEC, conditions=4)))
    r = subprocess.run(
        [sys.executable, os.path.join(ROOT, "tools", "campaign_ray.py"),
         "--shards", "2", "--num-cpus", "2", "--bin", BIN,
         "--spec", str(spec), "--out", str(tmp_path / "x"),
         "--", "--set", "plant.mass_kg=-1"],
        capture_output=True, text=True, timeout=600)
    assert r.returncode != 0
    assert "plant.mass_kg" in r.stderr

#!/usr/bin/env python3
"""Fan a campaign's shards out over a Ray cluster and merge them.

Each shard is one Ray task that runs

    fuzzy-lqr-sitl campaign --shard I/N --threads T --out <tmp> [--spec ...]

on whichever node Ray picks, and hands back the shard's files (runs.csv,
spec.json, shard.json) as bytes, so no shared filesystem is needed. The
driver writes them to OUT/shards/I and runs `campaign merge`, which checks
that every shard is there once and was run from the same spec and
configuration, and writes the same files one unsharded run writes.

    python3 tools/campaign_ray.py --shards 16 --out results/ \
        [--spec spec.json] [--address auto] [--threads 1] [-- --set ...]

--address: `auto` joins a running cluster (`ray start --head` / KubeRay),
`local` (the default) starts Ray on this machine. The binary must be on every
node (the image has it at /usr/local/bin/fuzzy-lqr-sitl); --bin names it.
Arguments after `--` go to every shard (e.g. `--set sensors.profile=...`).
"""

import argparse
import os
import shutil
import subprocess
import sys
import tempfile


def run_shard(binary, spec_text, extra, index, count, threads):
    """One shard in a scratch folder; returns {file name: bytes}."""
    with tempfile.TemporaryDirectory(prefix=f"flqr-shard{index}-") as d:
        cmd = [binary, "campaign", "--shard", f"{index}/{count}",
               "--threads", str(threads), "--out", os.path.join(d, "out")]
        if spec_text is not None:
            p = os.path.join(d, "spec.json")
            with open(p, "w") as f:
                f.write(spec_text)
            cmd += ["--spec", p]
        cmd += extra
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"shard {index}/{count} failed ({r.returncode}): {r.stderr.strip()}")
        out = {}
        for name in ("runs.csv", "spec.json", "shard.json"):
            with open(os.path.join(d, "out", name), "rb") as f:
                out[name] = f.read()
        return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--shards", type=int, required=True, help="number of shards (Ray tasks)")
    ap.add_argument("--out", required=True, help="output folder of the merged campaign")
    ap.add_argument("--spec", help="spec file (JSON); the built-in default without it")
    ap.add_argument("--address", default="local", help="`local` (start Ray here) or a cluster address / `auto`")
    ap.add_argument("--threads", type=int, default=1, help="threads (and Ray CPUs) per shard")
    ap.add_argument("--bin", default=shutil.which("fuzzy-lqr-sitl") or "fuzzy-lqr-sitl",
                    help="the fuzzy-lqr-sitl binary on every node")
    ap.add_argument("--num-cpus", type=int, default=None, help="CPUs of a local Ray instance")
    ap.add_argument("extra", nargs=argparse.REMAINDER, help="after `--`: arguments for every shard")
    a = ap.parse_args(argv)
    if a.shards < 1:
        ap.error("--shards must be at least 1")
    if a.threads < 1:
        ap.error("--threads must be at least 1")
    extra = a.extra[1:] if a.extra[:1] == ["--"] else a.extra
    spec_text = None
    if a.spec:
        with open(a.spec) as f:
            spec_text = f.read()

    import ray  # imported here so --help works without Ray

    if a.address == "local":
        ray.init(num_cpus=a.num_cpus, include_dashboard=False, log_to_driver=False)
    else:
        ray.init(address=a.address, log_to_driver=False)
    try:
        task = ray.remote(num_cpus=a.threads, max_retries=2)(run_shard)
        refs = [task.remote(a.bin, spec_text, extra, i, a.shards, a.threads) for i in range(a.shards)]
        shard_dirs = []
        done = 0
        pending = list(refs)
        results = {}
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for r in ready:
                results[refs.index(r)] = ray.get(r)
                done += 1
                print(f"shard {refs.index(r)} done ({done}/{a.shards})", file=sys.stderr)
    finally:
        ray.shutdown()
    root = os.path.join(a.out, "shards")
    for i in range(a.shards):
        d = os.path.join(root, str(i))
        os.makedirs(d, exist_ok=True)
        for name, data in results[i].items():
            with open(os.path.join(d, name), "wb") as f:
                f.write(data)
        shard_dirs.append(d)
    r = subprocess.run([a.bin, "campaign", "merge", "--out", a.out] + shard_dirs)
    return r.returncode


if __name__ == "__main__":
    sys.exit(main())

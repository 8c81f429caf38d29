"""The shipped image, as a user runs it: built offline (docker/test.sh
builds it first), flown with pymavlink over real UDP, stopped by
`docker stop`, the experiments run in a container into a mounted folder,
and a three-vehicle compose fleet with one vehicle cut off the network.

Time windows are simulated time (the vehicles' time_boot_ms) wherever the
vehicle's behaviour is checked; wall-clock bounds are only generous
timeouts, and the one for `docker stop` (10 s) is the property under test."""

import json
import os
import random
import shutil
import socket
import struct
import subprocess
import threading
import time
import urllib.request
import uuid

import pytest
from pymavlink import mavutil

IMAGE = os.environ.get("FLQR_IMAGE", "fuzzy-lqr-sitl:latest")
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
NAN = float("nan")
SPEED = 4.0


def sh(*args, check=True, **kw):
    return subprocess.run(list(args), check=check, capture_output=True, text=True, **kw)


def free_udp_port(host="127.0.0.1"):
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind((host, 0))
    port = s.getsockname()[1]
    s.close()
    return port


class Vehicle:
    """One vehicle reached over UDP with pymavlink, with a ground-station
    heartbeat at 1 Hz (wall) while `beating`."""

    def __init__(self, url):
        self.m = mavutil.mavlink_connection(url, source_system=255, source_component=190)
        self.lock = threading.Lock()
        self.beating = True
        self.texts = []
        # the vehicle answers once it hears us: say hello until it does
        # (a container may still be binding its sockets)
        hb = None
        end = time.time() + 20
        while hb is None and time.time() < end:
            self.hb()
            hb = self.m.wait_heartbeat(timeout=1)
        assert hb is not None, "no heartbeat from %s" % url
        self.sysid = self.m.target_system
        self.t = threading.Thread(target=self._beat, daemon=True)
        self.t.start()

    def hb(self):
        with self.lock:
            self.m.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def _beat(self):
        while True:
            time.sleep(1.0)
            if self.beating:
                try:
                    self.hb()
                except OSError:
                    pass

    def recv(self, types, timeout):
        msg = self.m.recv_match(type=types + ["STATUSTEXT"], blocking=True, timeout=timeout)
        if msg is not None and msg.get_type() == "STATUSTEXT":
            self.texts.append(msg.text)
            return None if "STATUSTEXT" not in types else msg
        return msg

    def drain(self):
        """Reads what queued up while this vehicle was not being read."""
        while True:
            msg = self.m.recv_match(blocking=False)
            if msg is None:
                return
            if msg.get_type() == "STATUSTEXT":
                self.texts.append(msg.text)

    def command(self, cmd, *params, timeout=5):
        self.drain()
        p = list(params) + [0.0] * (7 - len(params))
        with self.lock:
            self.m.mav.command_long_send(self.sysid, 1, cmd, 0, *p)
        end = time.time() + timeout
        while time.time() < end:
            a = self.recv(["COMMAND_ACK"], 0.5)
            if a is not None and a.command == cmd:
                return a.result
        raise AssertionError("no ACK for command %d from %d (texts %s)" % (cmd, self.sysid, self.texts))

    def param_set_int(self, name, value):
        """An INT32 parameter, in PX4's bytewise encoding."""
        self.drain()
        raw = struct.unpack("<f", struct.pack("<i", value))[0]
        with self.lock:
            self.m.mav.param_set_send(self.sysid, 1, name.encode(), raw, mavutil.mavlink.MAV_PARAM_TYPE_INT32)
        end = time.time() + 5
        while time.time() < end:
            p = self.recv(["PARAM_VALUE"], 0.5)
            if p is not None and p.param_id == name:
                got = struct.unpack("<i", struct.pack("<f", p.param_value))[0]
                assert got == value, (name, got)
                return
        raise AssertionError("no PARAM_VALUE for %s" % name)

    def position(self, timeout=3):
        """(simulated seconds, relative altitude [m])"""
        self.drain()
        end = time.time() + timeout
        while time.time() < end:
            g = self.recv(["GLOBAL_POSITION_INT"], 0.5)
            if g is not None:
                return g.time_boot_ms / 1000.0, g.relative_alt / 1000.0
        raise AssertionError("no GLOBAL_POSITION_INT")

    def wait_altitude(self, target, tol, sim_s):
        t0, alt = self.position()
        while True:
            t, alt = self.position()
            if abs(alt - target) < tol:
                return t
            assert t - t0 < sim_s, "altitude %.2f never within %.2f of %.2f in %.0f s" % (alt, tol, target, sim_s)

    def hold_range(self, sim_s):
        """Lowest and highest altitude over `sim_s` simulated seconds."""
        t0, a = self.position()
        lo = hi = a
        t = t0
        while t - t0 < sim_s:
            t, a = self.position()
            lo, hi = min(lo, a), max(hi, a)
        return lo, hi

    def wait_disarmed(self, sim_s):
        t0, _ = self.position()
        while True:
            hb = self.recv(["HEARTBEAT"], 1.0)
            if hb is not None and hb.get_srcSystem() == self.sysid and not hb.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
                return
            t, _ = self.position()
            assert t - t0 < sim_s, "still armed after %.0f simulated s" % sim_s

    def take_off(self, alt):
        assert self.command(400, 1) == 0, "arm refused"
        assert self.command(22, NAN, NAN, NAN, NAN, NAN, NAN, alt) == 0, "takeoff refused"
        self.wait_altitude(alt, 0.3, 30)

    def close(self):
        self.beating = False
        self.m.close()


@pytest.fixture
def container():
    """A containerised vehicle on the host network, on a port of its own."""
    port = free_udp_port()
    name = "flqr-test-%s" % uuid.uuid4().hex[:8]
    sh("docker", "run", "-d", "--name", name, "--network", "host", IMAGE,
       "serve", "--speed", str(SPEED), "--dashboard", "127.0.0.1:%d" % port,
       "--set", "service.gcs_bind=127.0.0.1:%d" % port,
       "--set", "service.api_bind=", "--set", "service.payload_bind=", "--set", "service.gcs_target=")
    try:
        yield name, port
    finally:
        sh("docker", "rm", "-f", name, check=False)


def test_the_image_runs_as_a_non_root_user_with_a_health_check(container):
    name, port = container
    cfg = json.loads(sh("docker", "inspect", name).stdout)[0]["Config"]
    assert cfg["User"] == "sitl"
    assert "health" in " ".join(cfg["Healthcheck"]["Test"])
    assert {"18570/udp", "14580/udp", "14280/udp"} <= set(cfg["ExposedPorts"])
    end = time.time() + 40
    status = None
    while time.time() < end:
        status = json.loads(sh("docker", "inspect", name).stdout)[0]["State"]["Health"]["Status"]
        if status == "healthy":
            break
        time.sleep(1)
    assert status == "healthy"
    assert sh("docker", "exec", name, "id", "-u").stdout.strip() != "0"
    # the dashboard: exposed for a published port; here on the host's
    # loopback, as the image serves it by default (never on every interface)
    assert "8080/tcp" in cfg["ExposedPorts"]
    page = urllib.request.urlopen("http://127.0.0.1:%d/" % port, timeout=5).read().decode()
    assert "<canvas id=\"p-alt\"" in page
    vs = json.loads(urllib.request.urlopen("http://127.0.0.1:%d/api/vehicles" % port, timeout=5).read())
    assert [v["system_id"] for v in vs["vehicles"]] == [1]


def test_a_containerised_vehicle_flies_the_fault_and_lands_then_stops_cleanly(container):
    name, port = container
    v = Vehicle("udpout:127.0.0.1:%d" % port)
    try:
        v.take_off(5.0)
        # failure injection is off at PX4's default (SYS_FAILURE_EN 0):
        # refused, then switched on over MAVLink as a PX4 script does
        assert v.command(420, 101, 5, 0, 0.2) == 2  # MAV_RESULT_DENIED
        v.param_set_int("SYS_FAILURE_EN", 1)
        # the paper's 20 % loss on every motor (MAV_CMD_INJECT_FAILURE, motor, SLOW)
        assert v.command(420, 101, 5, 0, 0.2) == 0
        lo, hi = v.hold_range(8.0)
        assert lo > 4.5 and hi < 5.5, "altitude %.2f-%.2f under the fault" % (lo, hi)
        assert v.command(420, 101, 0, 0) == 0
        assert v.command(21, NAN, NAN, NAN, NAN, NAN, NAN, NAN) == 0
        v.wait_disarmed(60)
    finally:
        v.close()
    t0 = time.time()
    sh("docker", "stop", "-t", "10", name)
    took = time.time() - t0
    state = json.loads(sh("docker", "inspect", name).stdout)[0]["State"]
    assert state["ExitCode"] == 0, state
    assert took < 10.0, "docker stop took %.1f s" % took
    assert "shutting down" in sh("docker", "logs", name).stderr


def test_a_mounted_config_file_and_sets_are_both_honoured(tmp_path):
    cfg = tmp_path / "my.json"
    cfg.write_text(json.dumps({"service": {"takeoff_alt_m": 7.5}, "plant": {"mass_kg": 2.2}}))
    os.chmod(tmp_path, 0o755)
    os.chmod(cfg, 0o644)
    out = sh("docker", "run", "--rm", "-v", "%s:/config.json:ro" % cfg, IMAGE,
             "check-config", "--config", "/config.json", "--set", "plant.mass_kg=2.4").stdout
    shown = json.loads(out)
    assert shown["service"]["takeoff_alt_m"] == 7.5
    assert shown["plant"]["mass_kg"] == 2.4
    bad = sh("docker", "run", "--rm", IMAGE, "check-config", "--set", "plant.mass_kg=-1", check=False)
    assert bad.returncode == 2 and "plant.mass_kg" in bad.stderr


def test_the_experiments_run_in_a_container_into_a_mounted_folder(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    os.chmod(out, 0o777)
    sh("docker", "run", "--rm", "--user", "%d:%d" % (os.getuid(), os.getgid()),
       "-v", "%s:/out" % out, IMAGE, "experiment", "all", "--out", "/out", "--csv-every", "1000")
    for sc in ("step", "fault"):
        got = json.loads((out / sc / "metrics.json").read_text())
        want = json.load(open(os.path.join(ROOT, "tools", "figures", "%s_metrics.json" % sc)))
        # the paper's experiments are deterministic: the image gives the README's numbers
        assert got == want, sc
        assert (out / sc / "fuzzy_lqr.csv").stat().st_size > 0
        assert any(p.suffix == ".svg" for p in (out / sc).iterdir())


def test_the_kubernetes_indexed_job_runs_its_shards_and_merges_like_one_run(tmp_path):
    """Every pod of docker/campaign-job.yaml's Indexed Job, run with docker as
    the cluster would (JOB_COMPLETION_INDEX set, $(VAR) expanded, /results
    mounted), then the merge Job's wait and merge: the same bytes as one
    unsharded campaign in the same image."""
    import yaml

    docs = list(yaml.safe_load_all(open(os.path.join(ROOT, "docker", "campaign-job.yaml"))))
    shards, merge = docs
    assert shards["kind"] == "Job" and shards["spec"]["completionMode"] == "Indexed"
    n = shards["spec"]["completions"]
    pod = shards["spec"]["template"]["spec"]["containers"][0]
    args = list(pod["args"])
    assert args[args.index("--shards") + 1] == str(n), "completions and --shards differ"
    # a small campaign: fewer conditions than the manifest's, same shape
    args[args.index("--conditions") + 1] = "6"
    res = tmp_path / "results"
    res.mkdir()
    os.chmod(res, 0o777)
    user = ["--user", "%d:%d" % (os.getuid(), os.getgid())]
    for i in range(n):
        a = [x.replace("$(JOB_COMPLETION_INDEX)", str(i)) for x in args]
        sh("docker", "run", "--rm", *user, "-e", "JOB_COMPLETION_INDEX=%d" % i,
           "-v", "%s:/results" % res, IMAGE, *a)
    mspec = merge["spec"]["template"]["spec"]
    for c in mspec["initContainers"] + mspec["containers"]:
        sh("docker", "run", "--rm", *user, "-v", "%s:/results" % res,
           "--entrypoint", c["command"][0], IMAGE, *c["command"][1:], timeout=120)
    one = tmp_path / "one"
    one.mkdir()
    os.chmod(one, 0o777)
    sh("docker", "run", "--rm", *user, "-v", "%s:/one" % one, IMAGE,
       "campaign", "--threads", "1", "--conditions", "6", "--out", "/one")
    merged = res / "merged"
    names = sorted(p.name for p in one.iterdir())
    assert {"runs.csv", "summary.json", "spec.json", "pareto.svg"} <= set(names)
    assert names == sorted(p.name for p in merged.iterdir())
    for name in names:
        assert (one / name).read_bytes() == (merged / name).read_bytes(), name


def compose_cmd():
    """docker-compose (Debian's) or the compose plugin (docker compose)."""
    if shutil.which("docker-compose"):
        return ["docker-compose"]
    return ["docker", "compose"]


def compose(project, env, *args):
    return sh(*compose_cmd(), "-f", os.path.join(ROOT, "docker", "fleet.yaml"), "-p", project, *args, env=env)


def test_a_compose_fleet_of_three_is_seen_from_the_host_and_one_cut_off_fails_safe():
    net = "172.%d.%d" % (random.randint(20, 30), random.randint(1, 250))
    gcs_port = free_udp_port()
    project = "flqrfleet%s" % uuid.uuid4().hex[:6]
    env = dict(os.environ, FLQR_FLEET_NET=net, FLQR_GCS_PORT=str(gcs_port))
    compose(project, env, "up", "-d")
    vehicles = []
    try:
        # the ground station on the host, at the network's gateway
        gcs = mavutil.mavlink_connection("udpin:%s.1:%d" % (net, gcs_port), source_system=255)
        seen = set()
        end = time.time() + 20
        while time.time() < end and len(seen) < 3:
            hb = gcs.recv_match(type="HEARTBEAT", blocking=True, timeout=1)
            if hb is not None:
                seen.add(hb.get_srcSystem())
        assert seen == {1, 2, 3}, seen
        v2 = Vehicle("udpout:%s.12:18570" % net)
        v3 = Vehicle("udpout:%s.13:18570" % net)
        vehicles = [v2, v3]
        assert (v2.sysid, v3.sysid) == (2, 3)
        v3.param_set_int("COM_DL_LOSS_T", 2)
        v3.param_set_int("NAV_DLL_ACT", 3)
        v2.take_off(4.0)
        v3.take_off(4.0)
        container3 = "%s_vehicle3_1" % project
        network = "%s_fleet" % project
        sh("docker", "network", "disconnect", network, container3)
        # vehicle 3 no longer hears its ground station: after COM_DL_LOSS_T
        # it lands (its log shows the failsafe); vehicle 2 flies on
        end = time.time() + 60
        logs = ""
        while time.time() < end:
            logs = sh("docker", "logs", container3).stderr
            if "Ground station link lost" in logs:
                break
            time.sleep(1)
        assert "Ground station link lost" in logs and "landing" in logs, logs[-2000:]
        lo, hi = v2.hold_range(5.0)
        assert lo > 3.5 and hi < 4.5, "vehicle 2 at %.2f-%.2f m" % (lo, hi)
        sh("docker", "network", "connect", "--ip", "%s.13" % net, network, container3)
        # seen again, landing or landed
        end = time.time() + 20
        back = None
        while time.time() < end:
            hb = v3.recv(["HEARTBEAT"], 1.0)
            if hb is not None and hb.get_srcSystem() == 3:
                back = hb
                break
        assert back is not None, "vehicle 3 not seen after reconnecting"
        assert back.custom_mode in (0x06040000, 0x03040000), hex(back.custom_mode)
        assert v2.command(21, NAN, NAN, NAN, NAN, NAN, NAN, NAN) == 0
        v2.wait_disarmed(60)
    finally:
        for v in vehicles:
            v.close()
        compose(project, env, "down", "-t", "10")

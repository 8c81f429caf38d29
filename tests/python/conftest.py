"""Fixtures: start the real service binary on OS-chosen loopback ports."""

import json
import os
import signal
import socket
import subprocess
import threading
import time

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BIN = os.environ.get("FLQR_BIN", os.path.join(ROOT, "target", "release", "fuzzy-lqr-sitl"))
SPEED = float(os.environ.get("FLQR_TEST_SPEED", "4"))


def free_udp_port():
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


class SimClock:
    """The service's simulated time, read from its own telemetry (ATTITUDE
    time_boot_ms) on a connection of its own, so that waits are budgets of
    simulated time: a busy machine that slows the simulation does not make
    a test fail. It introduces itself as an onboard controller, so it does
    not keep the data-link-loss failsafe from noticing a lost ground station."""

    def __init__(self, port):
        from pymavlink import mavutil
        self.m = mavutil.mavlink_connection("udpout:127.0.0.1:%d" % port, source_system=250, source_component=191)
        self.t = None
        self.alive = True
        self.th = threading.Thread(target=self._run, daemon=True)
        self.th.start()

    def _hello(self):
        self.m.mav.heartbeat_send(18, 8, 0, 0, 0)  # MAV_TYPE_ONBOARD_CONTROLLER, MAV_AUTOPILOT_INVALID

    def _run(self):
        last = 0.0
        while self.alive:
            if time.time() - last > 1.0:
                try:
                    self._hello()
                except OSError:
                    pass
                last = time.time()
            try:
                msg = self.m.recv_match(type="ATTITUDE", blocking=True, timeout=0.2)
            except (OSError, ValueError):
                msg = None
            if msg is not None:
                self.t = msg.time_boot_ms / 1000.0

    def now(self, timeout=10):
        """Simulated seconds (waits for the first reading)."""
        end = time.time() + timeout
        while self.t is None and time.time() < end:
            time.sleep(0.01)
        if self.t is None:
            raise AssertionError("no telemetry to tell simulated time by")
        return self.t

    def close(self):
        self.alive = False
        self.th.join(timeout=2)
        self.m.close()


LAST = {"service": None}


class Service:
    def __init__(self, extra=(), bench=True, speed=None):
        """`bench`: failure injection on (SYS_FAILURE_EN 1, as PX4 SITL's
        rcS sets it for test benches); False: PX4's parameter default, 0.
        `speed`: the speed factor (None: the suite's, FLQR_TEST_SPEED)."""
        args = [
            BIN,
            "serve",
            "--speed",
            str(SPEED if speed is None else speed),
            "--log",
            "warn",
            "--set",
            "service.gcs_bind=127.0.0.1:0",
            "--set",
            "service.api_bind=127.0.0.1:0",
            "--set",
            "service.payload_bind=",
            "--set",
            "service.gcs_target=",
            "--set",
            "dashboard.bind=127.0.0.1:0",
        ]
        if bench:
            args += ["--set", "service.failure_injection=true"]
        for e in extra:
            args += ["--set", e]
        self.proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        line = self.proc.stdout.readline()
        if not line:
            raise RuntimeError("service did not start: " + self.proc.stderr.read())
        info = json.loads(line)
        assert info["event"] == "listening"
        self.gcs_port = int(info["links"]["gcs"].rsplit(":", 1)[1])
        self.api_port = int(info["links"]["api"].rsplit(":", 1)[1])
        self.speed = info["speed"]
        self.dashboard = info.get("dashboard")
        self._clock = None
        LAST["service"] = self

    @property
    def clock(self):
        if self._clock is None:
            self._clock = SimClock(self.gcs_port)
        return self._clock

    def stop(self):
        """SIGTERM and check a graceful, clean exit."""
        if self._clock is not None:
            self._clock.close()
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                rc = self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                raise AssertionError("service did not stop on SIGTERM")
            assert rc == 0, "exit code %s: %s" % (rc, self.proc.stderr.read())
        else:
            raise AssertionError("service died: " + self.proc.stderr.read())


@pytest.fixture
def service():
    s = Service(["service.api_target="])
    yield s
    s.stop()


@pytest.fixture
def service_api_target():
    """A service whose API link sends to a port MAVSDK listens on (PX4 convention)."""
    port = free_udp_port()
    s = Service(["service.api_target=127.0.0.1:%d" % port])
    s.mavsdk_port = port
    yield s
    s.stop()


def sim_sleep(service, seconds):
    """Sleep `seconds` of simulated time (as read from the telemetry)."""
    c = service.clock
    end = c.now() + seconds
    guard = time.time() + seconds / service.speed * 10 + 30
    while c.now() < end:
        assert time.time() < guard, "the simulation stopped"
        time.sleep(0.01)


def sim_deadline(sim_s, service=None):
    """A predicate that turns true once `sim_s` simulated seconds have
    passed (or, as a guard against a hang, 10 x that at the nominal speed
    plus 30 s of wall time)."""
    svc = service or LAST["service"]
    c = svc.clock
    end = c.now() + sim_s
    guard = time.time() + sim_s / svc.speed * 10 + 30
    return lambda: c.now() >= end or time.time() >= guard

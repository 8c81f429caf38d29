"""The live web view in a real browser (headless Chromium, Debian's
chromium and chromium-driver), beside pymavlink flying the same vehicle."""

import base64
import json
import os
import shutil
import time
import urllib.request

import pytest
from selenium import webdriver
from selenium.webdriver.chrome.service import Service as DriverService

from conftest import ROOT, sim_deadline
from test_pymavlink import NAN, command, connect, wait_altitude, wait_text

ARTIFACTS = os.environ.get("FLQR_ARTIFACTS", os.path.join(ROOT, "target", "artifacts"))


def find(*names):
    for n in names:
        p = shutil.which(n) or (n if os.path.exists(n) else None)
        if p:
            return p
    raise AssertionError("none of %s is installed (tools/test.sh installs chromium and chromium-driver)" % (names,))


@pytest.fixture
def browser():
    o = webdriver.ChromeOptions()
    o.binary_location = find("chromium", "/usr/bin/chromium")
    for a in ["--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--window-size=1400,2000"]:
        o.add_argument(a)
    d = webdriver.Chrome(service=DriverService(find("chromedriver", "/usr/bin/chromedriver")), options=o)
    d.set_script_timeout(10)
    yield d
    d.quit()


def js(d, expr):
    return d.execute_script("return " + expr)


def until(d, expr, service, sim_s, what):
    """Waits, on simulated time, until the page's `expr` is truthy."""
    over = sim_deadline(sim_s, service)
    while not over():
        v = js(d, expr)
        if v:
            return v
        time.sleep(0.05)
    raise AssertionError("%s: %s never held (page at t = %s s)" % (what, expr, js(d, "window.flqr.latest && window.flqr.latest.t")))


def canvas(d, cid):
    return js(d, "document.getElementById(%r).toDataURL()" % cid)


def open_page(d, service):
    assert service.dashboard, "the service reported no dashboard"
    d.get(service.dashboard)
    assert d.title == "fuzzy-lqr-sitl"
    until(d, "window.flqr.states > 3 && window.flqr.draws > 0", service, 5, "streaming")
    assert js(d, "document.getElementById('conn').textContent") == "live"


def test_page_follows_a_mavlink_takeoff_and_a_fault_from_its_button(service, browser):
    d = browser
    open_page(d, service)
    assert abs(float(js(d, "document.getElementById('alt-value').textContent").split()[0])) < 0.1
    m, _ = connect(service)
    assert command(m, 400, 1) == 0
    assert command(m, 22, NAN, NAN, NAN, NAN, NAN, NAN, 4.0) == 0
    # the page's altitude follows the climb
    until(d, "parseFloat(document.getElementById('alt-value').textContent) > 3.9", service, 20, "altitude")
    wait_altitude(m, 4.0, 0.05, 15, service)
    assert js(d, "window.flqr.latest.armed") is True
    assert "ARMED" in js(d, "document.getElementById('armed').textContent")
    # the learning has settled in hover: the MFs stand still
    updates = js(d, "window.flqr.latest.ekf_updates")
    theta = js(d, "window.flqr.latest.theta")
    mf_before = canvas(d, "p-mf")
    # the fault button: 30 % of every motor's thrust lost (the paper's fault,
    # larger), through the MAVLink path. (A 30 % loss on one of the x500's
    # four motors left too small a height error for the learning to update
    # within 5 s in about half the runs.)
    from selenium.webdriver.support.ui import Select
    Select(d.find_element("id", "c-motor")).select_by_value("0")
    f = d.find_element("id", "c-fraction")
    f.clear()
    f.send_keys("0.3")
    d.find_element("id", "c-fault").click()
    assert "all motors at 70 %" in wait_text(m, "Fault injected", timeout=5)
    until(d, "document.getElementById('c-result').textContent === 'fault injected'", service, 3, "control answer")
    until(d, "window.flqr.latest.eff_true.every(e => e < 0.71)", service, 3, "fault seen")
    # the EKF learns from the transient and a 1 m climb after it (in hover
    # alone the learning can sit with T at its clamp, where it makes no
    # updates: about a third of the runs): the MFs move and so does their plot
    assert command(m, 186, 5.0, 3) == 0  # DO_CHANGE_ALTITUDE, relative frame
    until(d, "window.flqr.latest.ekf_updates > %d" % updates, service, 15, "EKF updates")
    until(d, "JSON.stringify(window.flqr.latest.theta) !== %r" % json.dumps(theta, separators=(",", ":")), service, 5, "MFs learned")
    over = sim_deadline(5, service)
    while canvas(d, "p-mf") == mf_before:
        assert not over(), "the MF plot did not change while the EKF learned"
        time.sleep(0.1)
    # the messages panel shows the same STATUSTEXT
    until(d, "[...document.querySelectorAll('#status-feed li')].some(l => l.textContent.includes('Fault injected: all motors'))", service, 3, "feed")
    os.makedirs(ARTIFACTS, exist_ok=True)
    until(d, "window.flqr.states > 0", service, 1, "a last sample")
    assert d.save_screenshot(os.path.join(ARTIFACTS, "dashboard.png"))
    assert os.path.getsize(os.path.join(ARTIFACTS, "dashboard.png")) > 20000


def test_controls_reach_mavlink_as_parameters_and_text(service, browser):
    d = browser
    open_page(d, service)
    m, _ = connect(service)
    # learning off: ground stations see FLQR_LEARN change
    assert js(d, "window.flqr.latest.learning") is True
    d.find_element("id", "c-learning").click()
    over = sim_deadline(3, service)
    while True:
        assert not over(), "no PARAM_VALUE FLQR_LEARN = 0"
        p = m.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.5)
        if p is not None and p.param_id == "FLQR_LEARN":
            assert p.param_value == 0.0
            break
    until(d, "window.flqr.latest.learning === false", service, 3, "learning off")
    # LQR and back
    d.find_element("id", "c-mode").click()
    until(d, "window.flqr.latest.controller === 'lqr'", service, 3, "LQR")
    d.find_element("id", "c-mode").click()
    until(d, "window.flqr.latest.controller === 'fuzzy_lqr'", service, 3, "fuzzy-LQR")
    # a baseline from the list, as FLQR_MODE 2 (PX4's cascade), and back
    from selenium.webdriver.support.ui import Select
    Select(d.find_element("id", "c-select")).select_by_value("px4")
    until(d, "window.flqr.latest.controller === 'px4'", service, 3, "PX4 cascade")
    Select(d.find_element("id", "c-select")).select_by_value("fuzzy_lqr")
    until(d, "window.flqr.latest.controller === 'fuzzy_lqr'", service, 3, "fuzzy-LQR again")
    # reset: the same STATUSTEXT as PARAM_SET FLQR_RESET
    d.find_element("id", "c-reset").click()
    until(d, "document.getElementById('c-result').textContent.includes('FLQR_RESET')", service, 5,
          "reset answered")
    assert "reset" in wait_text(m, "membership functions reset", timeout=10)
    # the download is the MF file controller.mf_file loads
    href = js(d, "document.getElementById('c-download').href")
    mf = json.loads(urllib.request.urlopen(href, timeout=5).read())
    assert mf["format"] == "fuzzy-lqr-sitl/mf-v1" and len(mf["theta"]) == 42
    # a refused control is answered on the page, and the vehicle flies on
    r = js(d, """fetch('api/v/1/command', {method: 'POST', headers: {'Content-Type': 'application/json'},
        body: JSON.stringify({action: 'fault', motor: 7, fraction: 0.2})}).then(r => r.status)""")
    assert r == 400
    until(d, "window.flqr.states > 0 && document.getElementById('conn').textContent === 'live'", service, 1, "still live")


def test_fleet_lists_every_vehicle_and_opens_each(browser):
    from conftest import Service
    svc = Service(["service.api_target=", "service.vehicles=3"])
    try:
        d = browser
        d.get(svc.dashboard)
        until(d, "document.querySelectorAll('#vehicles tbody tr').length === 3", svc, 5, "vehicle list")
        links = js(d, "[...document.querySelectorAll('#vehicles a')].map(a => a.textContent)")
        assert links == ["vehicle 1", "vehicle 2", "vehicle 3"]
        d.find_element("link text", "vehicle 2").click()
        until(d, "window.flqr.latest && window.flqr.hello.system_id === 2", svc, 5, "vehicle 2 opened")
        assert js(d, "document.getElementById('vehicle-name').textContent") == "vehicle 2"
    finally:
        svc.stop()


def test_the_experiment_report_draws_in_the_browser(tmp_path, browser):
    import subprocess
    from conftest import BIN
    out = tmp_path / "exp"
    subprocess.run([BIN, "experiment", "fault", "--out", str(out)], check=True, capture_output=True)
    d = browser
    d.get("file://%s" % (out / "report.html"))
    runs = js(d, "window.FLQR_REPORT.runs.map(r => r.name)")
    assert "fuzzy_lqr" in runs and "lqr_best" in runs
    blank = js(d, "(() => { const c = document.createElement('canvas'); const o = document.getElementById('p-alt'); c.width = o.width; c.height = o.height; return c.toDataURL(); })()")
    for cid in ["p-alt", "p-gain", "p-mf", "p-surface", "p-pwm", "p-ekf"]:
        assert canvas(d, cid) != blank, cid
    assert len(js(d, "[...document.querySelectorAll('#r-metrics tr')]")) == len(runs) + 1
    # zooming redraws: the altitude plot of 9-13 s differs from the whole run
    whole = canvas(d, "p-alt")
    js(d, "(() => { const f = document.getElementById('r-from'); f.value = 9; f.dispatchEvent(new Event('input')); const t = document.getElementById('r-to'); t.value = 13; t.dispatchEvent(new Event('input')); return true; })()")
    assert canvas(d, "p-alt") != whole
    assert js(d, "document.getElementById('r-window').textContent") == "9.0-13.0 s"
    severe = [e for e in d.get_log("browser") if e["level"] == "SEVERE"]
    assert not severe, severe

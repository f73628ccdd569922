"""Flight and batch web pages (dapcf.report) as a person sees them: opened in headless Chromium
(Debian's chromium and chromium-driver, driven by selenium), with no console error, the 3-D
scene holding the tunnel, the flown path and the reference, the time plots their traces on one
time axis, and a screenshot that is not blank. A flight driven into the floor shows its collision
on the page and in the PNG figure. The checks are shown to fail on a page that lacks the path and
on a page that logs an error."""
import base64
import io
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

CHROMIUM = next((p for p in ("/usr/lib/chromium/chromium", shutil.which("chromium") or "") if p and os.access(p, os.X_OK)),
                None)
CHROMEDRIVER = shutil.which("chromedriver")
NO_BROWSER = "Debian's chromium and chromium-driver are not installed (scripts/setup.sh)"

# A tunnel whose floor climbs 0.2 m after the entry; the planner fails on the upper level, the
# vehicle holds, then lands towards the entry's floor height and meets the raised floor at its
# landing speed, which a touchdown speed of 1 cm/s turns into a collision (seed 2: always the same).
CLIMB = ("name: climb\nwidth_m: 0.6\nheight_m: 0.6\npieces:\n  - {kind: straight, length_m: 0.4}\n"
         "  - {kind: sloped, length_m: 0.8, rise_m: 0.2}\n  - {kind: straight, length_m: 2.4}\n")
CRASH_MISSION = ("tunnel_file: {tunnel}\nseed: 2\nparams:\n  faults: {{planner_failure_after_s: 4.5}}\n"
                 "  mission: {{hold_timeout_s: 2.0, touchdown_speed_m_s: 0.01}}\n")
TIME_TRACES = ("speed |v|", "v_max", "d(t)", "d_p (window peak)", "f̂_x (estimate)", "f_x (true)", "f̂_y (estimate)",
               "f_y (true)", "f̂_z (estimate)", "f_z (true)", "clearance", "tracking error |p − p_ref|",
               "odometry error |p̂ − p|")

# Plotly keeps numpy arrays as {dtype, bdata} (base64) in the DOM's data: decode them (glue only).
PLOTS_JS = """
const types = {f8: Float64Array, f4: Float32Array, i4: Int32Array, u4: Uint32Array, i2: Int16Array,
               u2: Uint16Array, i1: Int8Array, u1: Uint8Array};
function vals(a) {
  if (a === undefined || a === null) return [];
  if (a.bdata !== undefined) {
    const b = Uint8Array.from(atob(a.bdata), c => c.charCodeAt(0));
    return Array.from(new types[a.dtype.replace(/[<>|=]/, '')](b.buffer));
  }
  return Array.from(a);
}
return Array.from(document.querySelectorAll('.js-plotly-plot')).map(el => ({
  id: el.id, hovermode: el.layout.hovermode || null, shapes: (el.layout.shapes || []).length,
  webgl: el.querySelectorAll('canvas').length,
  traces: el.data.map(t => ({name: t.name, type: t.type, xaxis: t.xaxis || 'x', n: vals(t.x).length,
                             triangles: vals(t.i).length, text: vals(t.text).map(String),
                             first: [vals(t.x)[0], vals(t.y)[0], vals(t.z)[0]]}))}));
"""


def _env():
    return dict(os.environ)


def _run(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True, timeout=timeout, env=_env())


@pytest.fixture(scope="module")
def out_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("report")


@pytest.fixture(scope="module")
def browser():
    if CHROMIUM is None or CHROMEDRIVER is None:  # only the browser tests skip
        pytest.skip(NO_BROWSER)
    from selenium import webdriver
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    opts = Options()
    opts.binary_location = CHROMIUM
    for a in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1400,1400",
              "--enable-unsafe-swiftshader", "--hide-scrollbars", "--no-first-run", "--disable-extensions"):
        opts.add_argument(a)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    driver.set_page_load_timeout(120)
    yield driver
    driver.quit()


@pytest.fixture(scope="module")
def good_flight(out_dir):
    """One full successful flight, its log, page and figure (the issue's `fly --report --json`)."""
    log, page, png = out_dir / "straight.mcap", out_dir / "straight.html", out_dir / "straight.png"
    r = _run("dapcf.fly", "--tunnel", "straight", "--seed", "1", "--json", "--log", str(log), "--report", str(page),
             "--plot", str(png))
    assert r.returncode == 0, r.stderr
    return {"summary": json.loads(r.stdout), "log": log, "page": page, "png": png}


@pytest.fixture(scope="module")
def crash_flight(out_dir):
    tunnel = out_dir / "climb.yaml"
    tunnel.write_text(CLIMB)
    mission = out_dir / "crash.yaml"
    mission.write_text(CRASH_MISSION.format(tunnel=tunnel))
    log, page, png = out_dir / "crash.mcap", out_dir / "crash.html", out_dir / "crash.png"
    r = _run("dapcf.fly", "--mission", str(mission), "--json", "--log", str(log), "--report", str(page),
             "--plot", str(png))
    assert r.returncode == 1, r.stderr  # the flight failed, and still wrote its log, page and figure
    return {"summary": json.loads(r.stdout), "log": log, "page": page, "png": png}


def open_page(driver, path: Path, plots: int = 0) -> dict:
    """Load a page, wait for its ``plots`` plotly plots, return them with the page's title, text
    and SEVERE console entries."""
    from selenium.webdriver.support.ui import WebDriverWait

    driver.get_log("browser")  # drop what earlier pages logged
    url = path.resolve().as_uri()
    driver.get(url)
    WebDriverWait(driver, 90).until(lambda d: d.execute_script(
        "const p = Array.from(document.querySelectorAll('.js-plotly-plot'));"
        "return location.href === arguments[0] && document.readyState === 'complete' && p.length >= arguments[1]"
        " && p.every(e => e._fullLayout !== undefined)", url, plots))
    plots = {p["id"]: p for p in driver.execute_script(PLOTS_JS)}
    log = driver.get_log("browser")
    return {"plots": plots, "title": driver.title, "text": driver.find_element("tag name", "body").text,
            "errors": [e for e in log if e["level"] == "SEVERE"], "log": log}


def check_no_console_error(page: dict) -> None:
    assert not page["errors"], f"console errors: {page['errors']}"


def traces(plot: dict) -> dict:
    return {t["name"]: t for t in plot["traces"]}


def check_flight_page(page: dict, min_samples: int) -> None:
    """The 3-D scene holds the tunnel, the path and the reference; the time plots their traces."""
    check_no_console_error(page)
    assert "scene3d" in page["plots"] and "timeplots" in page["plots"], list(page["plots"])
    scene = traces(page["plots"]["scene3d"])
    assert scene.get("tunnel", {}).get("type") == "mesh3d", list(scene)
    assert scene["tunnel"]["triangles"] > 100 and scene["tunnel"]["n"] > 100
    for name in ("flown path", "reference"):
        assert name in scene, f"no {name!r} in the 3-D scene: {list(scene)}"
        assert scene[name]["type"] == "scatter3d" and scene[name]["n"] > 0.5 * min_samples, scene[name]
    assert scene.get("map points", {}).get("n", 0) > 100
    assert page["plots"]["scene3d"]["webgl"] > 0  # drawn with WebGL
    times = page["plots"]["timeplots"]
    assert times["hovermode"] == "x unified"
    t = traces(times)
    for name in TIME_TRACES:
        assert name in t, f"no {name!r} in the time plots: {list(t)}"
        assert t[name]["n"] >= min_samples and t[name]["xaxis"] == "x", (name, t[name])  # one shared time axis
    assert "WebGL is not supported" not in page["text"]


def check_not_blank(png: bytes, min_colors: int = 40, min_ink: float = 0.05) -> None:
    from PIL import Image

    im = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))
    packed = (im[:, :, 0].astype(np.int32) << 16) | (im[:, :, 1].astype(np.int32) << 8) | im[:, :, 2]
    colors = len(np.unique(packed))
    ink = float(np.mean(np.any(im < 235, axis=2)))
    assert colors >= min_colors and ink >= min_ink, f"blank screenshot: {colors} colours, {ink:.3f} non-white"


def screenshots(driver, out: Path, stem: str) -> None:
    """The page's top, then the 3-D scene and the time plots scrolled into the viewport (which
    holds each whole: a capture beyond it would resize the page and redraw every plot), each
    cropped to its plot and checked on its own."""
    from PIL import Image

    driver.execute_script("window.scrollTo(0, 0)")
    top = driver.get_screenshot_as_png()
    (out / f"{stem}-page.png").write_bytes(top)
    check_not_blank(top, min_colors=20, min_ink=0.03)
    for div in ("scene3d", "timeplots"):
        r = driver.execute_script(
            "const e = document.getElementById(arguments[0]); window.scrollTo(0, e.getBoundingClientRect().top + scrollY);"
            "const r = e.getBoundingClientRect(); return [r.left, r.top, r.right, r.bottom]", div)
        im = Image.open(io.BytesIO(driver.get_screenshot_as_png()))
        assert r[3] <= im.height + 1, f"{div} taller than the window"
        crop = io.BytesIO()
        im.crop(tuple(int(round(x)) for x in r)).save(crop, format="PNG")
        (out / f"{stem}-{div}.png").write_bytes(crop.getvalue())
        check_not_blank(crop.getvalue())


def test_flight_page_in_the_browser(browser, good_flight, out_dir):
    s = good_flight["summary"]
    assert s["success"]
    size = good_flight["page"].stat().st_size
    assert 1e6 < size < 20e6  # plotly inlined, the data subsampled
    page = open_page(browser, good_flight["page"], 2)
    check_flight_page(page, min_samples=800)
    assert "success" in page["title"] and "FAILED" not in page["title"]
    scene = traces(page["plots"]["scene3d"])
    assert "collision" not in scene
    assert "mission complete" in page["text"] and "Provenance" in page["text"]
    screenshots(browser, out_dir, "straight")


def test_failed_flight_page_marks_the_collision(browser, crash_flight, out_dir):
    s = crash_flight["summary"]
    assert s["collided"] and not s["success"] and s["reason"].startswith("collision at (")
    page = open_page(browser, crash_flight["page"], 2)
    check_flight_page(page, min_samples=400)
    assert "FAILED" in page["title"] and "collision" in page["title"]
    scene = traces(page["plots"]["scene3d"])
    hit = scene.get("collision")
    assert hit is not None and hit["n"] == 1, list(scene)
    point = [float(x) for x in s["reason"].split("(")[1].split(")")[0].split(",")]
    assert np.allclose(hit["first"], point, atol=1e-5)  # where the simulator saw the contact
    times = page["plots"]["timeplots"]
    assert "collision" in traces(times) and times["shapes"] >= 1  # marker and time line
    assert "abort: collision" in page["text"]
    screenshots(browser, out_dir, "crash")


def test_the_checks_fail_on_a_page_without_the_path(browser, good_flight, out_dir, monkeypatch):
    from dapcf import report

    scene_figure = report.scene_figure

    def without_path(*a, **kw):
        fig, notes = scene_figure(*a, **kw)
        fig.data = [t for t in fig.data if t.name != "flown path"]
        return fig, notes

    monkeypatch.setattr(report, "scene_figure", without_path)
    bad = out_dir / "no-path.html"
    report.write_flight_report(good_flight["log"], bad)
    page = open_page(browser, bad, 2)
    with pytest.raises(AssertionError, match="flown path"):
        check_flight_page(page, min_samples=800)


def test_the_checks_fail_on_a_console_error(browser, out_dir):
    bad = out_dir / "error.html"
    bad.write_text("<!DOCTYPE html><html><head><title>x</title></head><body><p>text</p>"
                   "<script>console.error('broken glue')</script></body></html>")
    page = open_page(browser, bad)
    with pytest.raises(AssertionError, match="console errors"):
        check_no_console_error(page)
    blank = base64.b64decode(browser.get_screenshot_as_base64())
    with pytest.raises(AssertionError, match="blank"):
        check_not_blank(blank)


def test_png_figure_marks_the_collision(good_flight, crash_flight):
    from PIL import Image

    def red(path):  # the collision's marker and time line are pure red, nothing else is
        im = np.asarray(Image.open(path).convert("RGB")).astype(int)
        return int(np.sum((im[:, :, 0] > 240) & (im[:, :, 1] < 30) & (im[:, :, 2] < 30)))

    assert red(crash_flight["png"]) > 100
    assert red(good_flight["png"]) == 0


def test_report_cli(good_flight, out_dir):
    from dapcf.report import write_flight_report

    out = out_dir / "cli.html"
    r = _run("dapcf.report", str(good_flight["log"]), "--out", str(out), "--tunnel", "straight", "--json")
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["out"] == str(out) and info["bytes"] == out.stat().st_size
    assert info["success"] and info["collisions"] == 0 and info["tunnel_surface"] == "world geometry"
    assert {"tunnel", "flown path", "reference", "map points"} <= set(info["scene_traces"])
    assert set(TIME_TRACES) <= set(info["time_traces"])
    assert 0 < info["map_points"]["shown"] <= info["map_points"]["total"]
    assert isinstance(info["provenance_missing"], list)  # what the log does not say of how it was made
    # The same log gives the same page (no random ids, no clock).
    from dapcf.tunnels import make_world

    again = out_dir / "cli-again.html"
    write_flight_report(good_flight["log"], again, world=make_world(tunnel="straight"))
    assert again.read_bytes() == out.read_bytes()
    # Without a world, the tunnel's surface comes from the outline that the log holds.
    assert write_flight_report(good_flight["log"], out_dir / "cli2.html")["tunnel_surface"] == "log /world/scene outline"


def test_report_cli_bad_input(good_flight, out_dir, capsys):
    from mcap.writer import Writer

    from dapcf import report

    text = out_dir / "not.mcap"
    text.write_text("hello\n")
    empty = out_dir / "empty.mcap"
    with open(empty, "wb") as f:
        w = Writer(f)
        w.start()
        w.finish()
    cases = [([str(out_dir / "missing.mcap")], "no such file"), ([str(text)], "not an MCAP file"),
             ([str(empty)], "no /telemetry"), ([str(out_dir)], "not a file"),
             ([str(good_flight["log"]), "--out", str(out_dir / "nodir" / "x.html")], "no such directory"),
             ([str(good_flight["log"]), "--tunnel", "nosuch"], "unknown preset"),
             ([str(good_flight["log"]), "--map-points", "-1"], "--map-points"),
             ([str(good_flight["log"]), "--bogus"], "unrecognized arguments")]
    for args, msg in cases:
        assert report.main(args) == 2, args
        cap = capsys.readouterr()
        assert cap.err.count("\n") == 1 and msg in cap.err and cap.out == "", (args, cap.err)
    r = _run("dapcf.report", str(text))  # the real exit status and its one line
    assert r.returncode == 2 and r.stderr.strip() == f"dapcf.report: {text}: not an MCAP file"
    assert _run("dapcf.report", "--help").returncode == 0
    r = _run("dapcf.fly", "--tunnel", "straight", "--report", str(out_dir / "nodir" / "x.html"))
    assert r.returncode == 2 and "--report: no such directory" in r.stderr  # checked before the flight
    from dapcf.experiments.cli import main as experiments

    assert experiments(["tunnels", "--report", str(out_dir / "nodir" / "x.html")]) == 2
    assert "--report: no such directory" in capsys.readouterr().err


def test_truncated_log_still_gives_a_page(good_flight, out_dir):
    cut = out_dir / "cut.mcap"
    data = good_flight["log"].read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    r = _run("dapcf.report", str(cut), "--out", str(out_dir / "cut.html"), "--json")
    assert r.returncode == 0, r.stderr
    info = json.loads(r.stdout)
    assert info["truncated_log"] and not info["success"] and "without the flight's outcome" in info["reason"]
    assert "flown path" in info["scene_traces"]


def test_log_decoding_matches_the_flight(out_dir):
    """The page's positions are the flight's: the protobuf poses read back equal the telemetry."""
    from dapcf.fly import FlightConfig, run_flight
    from dapcf.report import read_flight

    log = out_dir / "short.mcap"
    r = run_flight(FlightConfig(tunnel="straight", seed=3, log=str(log), params={"mission": {"max_duration_s": 2.0}}))
    d = read_flight(log)
    tel = r.telemetry
    assert len(d.t_s) == len(tel["t_s"])
    assert np.allclose(d.t_s, tel["t_s"], atol=1e-9)
    for mine, theirs in ((d.p_true, tel["p_true"]), (d.p_ref, tel["p_ref"]), (d.p_est, tel["p_est"])):
        ok = np.isfinite(theirs[:, 0])
        assert ok.sum() > 100 and np.array_equal(mine[ok], theirs[ok])
    assert np.allclose(d.telemetry["f_hat_W"], tel["f_hat_W"], equal_nan=True)
    assert [e.text for e in d.events] == [e[2] for e in r.events]


def test_outcome_from_the_supervisor_events():
    """Success, failure, collision and refusal as the log's events tell them (no browser)."""
    from dapcf.report import Event, FlightData, flight_outcome, flight_title

    def data(*texts):
        d = FlightData(path=Path("f.mcap"), size_bytes=0)
        d.t_s = np.array([0.0, 1.0, 2.0])
        d.p_true = d.p_est = np.array([[0.0, 0, 0.3], [1.0, 0, 0.3], [2.0, 0, 0.3]])
        d.events = [Event(0.0, "supervisor", "INFO", "mission start: tunnel narrow")] + [
            Event(t, src, "INFO", x) for t, (src, x) in zip((1.0, 1.5, 2.0, 2.0), texts)]
        return d

    ok = flight_outcome(data(("supervisor", "land -> landed: touchdown"), ("supervisor", "done: mission complete")))
    assert ok["success"] and not ok["collisions"] and not ok["refusals"]
    hit = flight_outcome(data(("supervisor", "traverse -> aborted: collision"),
                              ("supervisor", "abort: collision at (1.5, 0.25, 0.3), penetration 0.002 m")))
    assert not hit["success"] and hit["aborted"] and len(hit["collisions"]) == 1
    assert hit["collisions"][0]["point"] == [1.5, 0.25, 0.3]
    ref = data(("supervisor", "no passage: free width 0.150 m, needs 0.310 m"),
               ("supervisor", "traverse -> hold: no passage: backing off"),
               ("supervisor", "done: refused: no passage: free width 0.150 m, needs 0.310 m"))
    out = flight_outcome(ref)
    assert out["refused"] and not out["success"] and len(out["refusals"]) == 1
    assert out["refusals"][0]["point"] == [1.0, 0.0, 0.3]  # where the vehicle was when it refused
    assert flight_title(ref, out).startswith("Flight narrow: REFUSED: refused: no passage")
    cut = flight_outcome(data(("supervisor", "takeoff -> approach: take-off complete")))
    assert not cut["success"] and "without the flight's outcome" in cut["reason"]


def test_batch_page_in_the_browser(browser, out_dir):
    from dapcf.experiments import batches
    from dapcf.experiments.tasks import run_task
    from dapcf.report import write_batch_report

    spec = dict(batches.tunnel_spec(batches.FIGURE_TUNNEL, 0), series=True)
    results = {"tunnels": [run_task(spec)]}
    summaries = {"tunnels": batches.summarize_tunnels(results["tunnels"])}
    meta = {"command": "test", "trials": 1, "seed": 0, "wall_s": 1.0, "flights": 1, "runner": "test", "notes": []}
    out = out_dir / "batch.html"
    info = write_batch_report(out, ["tunnels"], results, summaries, meta)
    assert info["figures"] >= 2
    page = open_page(browser, out, 2)
    check_no_console_error(page)
    figs = [traces(p) for p in page["plots"].values()]
    assert any({"flown path", "reference", "tunnel walls"} <= set(f) for f in figs), figs
    row = next(r for r in summaries["tunnels"]["table"] if r["tunnel"] == batches.FIGURE_TUNNEL)
    assert f"{row['avg_speed_m_s']:.2f}" in page["text"] and "Tunnels (paper Table III)" in page["text"]
    check_not_blank(browser.get_screenshot_as_png())

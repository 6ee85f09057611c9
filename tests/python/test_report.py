"""The HTML report: SVG plot helpers against known answers, and the page in a REAL headless Chromium.

The browser test drives Debian's ``chromium`` over the DevTools protocol: the page must load with no
console error and no network request other than the file itself, the 3D canvas must render non-blank
pixels, and moving the pose slider must move the robot. Screenshots are kept in build/test-artifacts/.
"""

from __future__ import annotations

import base64
import io
import json
import os
import re
import shutil
import subprocess
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from hp6glue.report import (
    Check,
    Curve,
    Plot,
    ReportData,
    Scene,
    angle_plots,
    box_mesh,
    clearance_plot,
    joint_plots,
    render_report,
    singularity_plot,
    speed_plot,
    three_js_source,
    write_report,
)
from hp6glue.report.svg import decimate, nice_ticks, render_plot

ARTIFACTS = Path(__file__).resolve().parents[2] / "build" / "test-artifacts"
BACKGROUND = np.array([0xF3, 0xF5, 0xF8])


# ---------------------------------------------------------------- plot helpers
def test_nice_ticks_cover_range_with_round_steps():
    ticks = nice_ticks(-3.2, 47.9)
    assert list(ticks) == [0, 20, 40]  # range 51.1 / 5 intervals = 10.2 -> the next round step is 20
    assert list(nice_ticks(-3.2, 47.9, count=7)) == [0, 10, 20, 30, 40]
    t = nice_ticks(0.0012, 0.0093)
    step = np.diff(t)
    assert np.allclose(step, 0.002) and t[0] >= 0.0012 - 1e-12 and t[-1] <= 0.0093


def test_decimate_keeps_extremes_and_order():
    x = np.linspace(0, 1, 100_000)
    y = np.sin(40 * x)
    y[54_321] = 7.0  # a spike must survive decimation
    xd, yd = decimate(x, y, 800)
    assert len(xd) <= 800
    assert yd.max() == 7.0 and np.isclose(yd.min(), y.min())
    assert np.all(np.diff(xd) >= 0)


def test_plot_svg_maps_values_into_the_frame():
    svg = render_plot(Plot("t", "x", "y", [Curve("c", [0, 1], [0, 1])]), "p")
    pts = re.search(r'points="([^"]+)"', svg).group(1).split()
    (x0, y0), (x1, y1) = (tuple(map(float, p.split(","))) for p in pts)
    assert x0 < x1 and y0 > y1  # y grows upwards on screen
    assert svg.startswith('<figure class="plot"') and "</svg>" in svg


def test_missing_plot_says_why():
    svg = render_plot(Plot("Clearance", "s", "mm", missing="no collision model"), "p")
    assert "Not available: no collision model" in svg


def test_nan_splits_a_curve_into_runs():
    y = np.array([0.0, 1.0, np.nan, 2.0, 3.0])
    svg = render_plot(Plot("t", "x", "y", [Curve("c", np.arange(5.0), y)]), "p")
    assert svg.count("<polyline") == 2


def test_failures_listed_first_and_verdict():
    data = ReportData(
        "J",
        checks=[
            Check.result("reach", True, margin=3.0, unit="mm"),
            Check.result("clearance", False, margin=-2.5, unit="mm", where="waypoint 7"),
        ],
    )
    assert not data.ok and data.verdict == "UNSAFE"
    html = render_report(data)
    assert "UNSAFE" in html and "clearance" in html
    assert html.index(">clearance<") < html.index(">reach<")
    assert "-2.5 mm" in html
    ok = ReportData("J", checks=[Check.result("reach", True, margin=3.0, unit="mm")])
    assert ok.ok and "SAFE to run" in render_report(ok)
    assert not ReportData("J").ok and "NOT VALIDATED" in render_report(ReportData("J"))
    # a check that could not run: listed with its reason, and the job is not safe
    skipped = ReportData("J", checks=[*ok.checks, Check.skipped("collision", "no pulse data in the cell")])
    html = render_report(skipped)
    assert not skipped.ok and skipped.verdict == "NOT VALIDATED"
    assert "NOT VALIDATED" in html and "NOT RUN" in html and "no pulse data in the cell" in html
    assert "SAFE to run" not in html
    assert html.index(">collision<") < html.index(">reach<")
    # every failing instance is listed under the aggregated checks
    detailed = ReportData(
        "J",
        checks=data.checks,
        failures=[
            Check.result(
                "clearance", False, margin=-2.5, unit="mm", detail="gun-glass", where=f"segment {i}-{i + 1}"
            )
            for i in range(3)
        ],
    )
    html = render_report(detailed)
    assert "All 3 failing waypoint and segment checks" in html and "segment 2-3" in html


def test_text_is_escaped():
    data = ReportData("<script>alert(1)</script>", notes=["a < b & c"])
    html = render_report(data)
    assert "<script>alert(1)" not in html and "a &lt; b &amp; c" in html


def test_curve_shapes_are_checked():
    with pytest.raises(ValueError, match="x has 3 values, y has 2"):
        Curve("c", [0, 1, 2], [0, 1])
    with pytest.raises(ValueError, match="robot_points"):
        Scene(robot_points=np.zeros((3, 4)))


# ---------------------------------------------------------------- a synthetic cell
def synthetic_report(n_poses: int = 24) -> ReportData:
    """A made-up cell: table, fixture, curved glass, a rectangular bead, and a 7-point arm sweeping over it."""
    table = box_mesh("table", (1.2, 0.8, 0.04), _translate(0.9, 0.0, 0.70), "#8b6f47")
    fixture = box_mesh("fixture", (0.85, 0.5, 0.1), _translate(0.9, 0.0, 0.77), "#607080")
    # Glass: a cylindrical patch (radius 2 m) 0.8 x 0.45 m.
    u, v = np.meshgrid(np.linspace(-0.4, 0.4, 21), np.linspace(-0.225, 0.225, 11), indexing="ij")
    z = 0.83 + 2.0 - np.sqrt(2.0**2 - u**2)
    verts = np.stack([0.9 + u, v, -z + 2 * 0.83], -1).reshape(-1, 3)
    faces = []
    for i in range(20):
        for j in range(10):
            a, b, c, d = i * 11 + j, (i + 1) * 11 + j, (i + 1) * 11 + j + 1, i * 11 + j + 1
            faces += [[a, b, c], [a, c, d]]
    from hp6glue.report import SceneMesh

    glass = SceneMesh("glass", verts, np.array(faces), "#88b8d8", 0.5)
    t = np.linspace(0, 2 * np.pi, 200)
    bead = np.stack([0.9 + 0.37 * np.cos(t), 0.2 * np.sin(t), np.full_like(t, 0.84)], -1)
    k = np.arange(n_poses)
    ang = k / max(n_poses - 1, 1) * 2 * np.pi
    tip = np.stack([0.9 + 0.37 * np.cos(ang), 0.2 * np.sin(ang), np.full_like(ang, 0.86)], -1)
    shoulder, elbow = np.array([0.0, 0.0, 0.45]), np.array([0.15, 0.0, 0.45])
    up = np.array([0.0, 0.0, 1.0])
    pts = np.stack(
        [
            np.zeros_like(tip),
            np.broadcast_to(shoulder, tip.shape),
            np.broadcast_to(elbow, tip.shape),
            0.5 * elbow + 0.5 * tip + 0.6 * up,
            tip + 0.3 * up,
            tip + 0.12 * up,
            tip,
        ],
        axis=1,
    )
    tools = np.tile(np.eye(4), (n_poses, 1, 1))
    tools[:, :3, 3] = tip
    tools[:, :3, :3] = np.diag([1.0, -1.0, -1.0])
    scene = Scene([table, fixture, glass], [bead], pts, tools, tools[::3], [f"waypoint {i + 1}" for i in k])
    s = np.linspace(0, 1.8, 500)
    plots = [
        *angle_plots(
            {
                "demonstration (raw)": (
                    s,
                    np.radians(10 + np.random.default_rng(0).normal(0, 1, 500)),
                    np.radians(15 + 0 * s),
                ),
                "smoothed": (s, np.radians(10 + 0 * s), np.radians(15 + 0 * s)),
                "program": (s[::25], np.radians(10 + 0 * s[::25]), np.radians(15 + 0 * s[::25])),
            }
        ),
        speed_plot({"program": (s, 0.05 + 0.01 * np.sin(4 * s))}, v_max=0.25),
        *joint_plots(
            np.linspace(0, 30, 50),
            np.radians(np.linspace(-30, 30, 50))[:, None] * np.ones(6),
            np.radians([-170, -90, -170, -180, -135, -360]),
            np.radians([170, 155, 190, 180, 135, 360]),
        ),
        clearance_plot(s, 0.02 + 0.01 * np.cos(s), 0.01),
        singularity_plot(s, 0.05 + 0.0 * s, 0.01),
    ]
    checks = [
        Check.result("reach", True, margin=12.0, unit="mm", detail="every waypoint inside the workspace"),
        Check.result(
            "clearance",
            True,
            margin=9.6,
            unit="mm",
            detail="smallest distance beyond the 10 mm margin",
            where="waypoint 3",
        ),
    ]
    return ReportData(
        "SYNTH", checks, [("job", "SYNTH.JBI")], ["a synthetic cell"], plots, scene, "2026-01-01"
    )


def _translate(x, y, z):
    t = np.eye(4)
    t[:3, 3] = (x, y, z)
    return t


def test_report_is_self_contained(tmp_path):
    path = write_report(synthetic_report(), tmp_path / "report.html")
    html = path.read_text(encoding="utf-8")
    # No external resource of any kind: scripts, styles, images and fonts are all inline.
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", html)
    assert "@import" not in html and "url(http" not in html
    assert three_js_source() in html and html.count("<svg") == 2 + 1 + 6 + 1 + 1
    scene = json.loads(
        re.search(r'<script type="application/json" id="hp6glue-scene">(.*?)</script>', html, re.S)
        .group(1)
        .replace("<\\/", "</")
    )
    assert scene["robot"]["K"] == 24 and scene["robot"]["P"] == 7 and len(scene["meshes"]) == 3


def test_scene_refuses_nan(tmp_path):
    rep = synthetic_report(3)
    rep.scene.robot_points[1, 2, 0] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        render_report(rep)


# ---------------------------------------------------------------- the real browser
class Chromium:
    """Debian's chromium, headless, driven over the DevTools protocol (websocket-client)."""

    def __init__(self, workdir: Path, size=(1280, 900)):
        import websocket

        exe = shutil.which("chromium") or shutil.which("chromium-browser")
        if exe is None:
            pytest.fail("chromium is not installed (tools/dev.sh setup installs Debian's chromium)")
        profile = workdir / "chromium-profile"
        profile.mkdir(parents=True, exist_ok=True)
        self.log = open(workdir / "chromium.log", "wb")
        self.proc = subprocess.Popen(
            [
                exe,
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--remote-debugging-port=0",
                f"--user-data-dir={profile}",
                f"--window-size={size[0]},{size[1]}",
                "--no-first-run",
                "--disable-extensions",
                "--disable-background-networking",
                "about:blank",
            ],
            stdout=self.log,
            stderr=subprocess.STDOUT,
            env={**os.environ, "TMPDIR": str(workdir)},  # its own scratch folders there, not in /tmp
        )
        port_file = profile / "DevToolsActivePort"
        deadline = time.monotonic() + 30
        while not (port_file.exists() and port_file.read_text().strip()):
            if time.monotonic() > deadline or self.proc.poll() is not None:
                self.close()
                pytest.fail(f"chromium did not start; see {workdir / 'chromium.log'}")
            time.sleep(0.05)
        port = int(port_file.read_text().split()[0])
        targets = json.load(urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10))
        page = next(t for t in targets if t["type"] == "page")
        self.ws = websocket.create_connection(page["webSocketDebuggerUrl"], timeout=30, suppress_origin=True)
        self.next_id = 0
        self.events: list[dict] = []
        for domain in ("Page", "Runtime", "Log", "Network"):
            self.call(f"{domain}.enable")

    def call(self, method: str, **params):
        self.next_id += 1
        mid = self.next_id
        self.ws.send(json.dumps({"id": mid, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv())
            if msg.get("id") == mid:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            self.events.append(msg)

    def evaluate(self, expression: str):
        res = self.call("Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in res:
            raise RuntimeError(f"{expression}: {res['exceptionDetails']}")
        return res["result"].get("value")

    def open(self, url: str, ready: str, timeout: float = 40.0):
        self.call("Page.navigate", url=url)
        deadline = time.monotonic() + timeout
        while not self.evaluate(f"document.readyState === 'complete' && !!({ready})"):
            if time.monotonic() > deadline:
                raise AssertionError(f"page not ready ({ready}) after {timeout} s: {self.errors()}")
            time.sleep(0.1)

    def errors(self) -> list[str]:
        out = []
        for e in self.events:
            m, p = e.get("method"), e.get("params", {})
            if m == "Runtime.exceptionThrown":
                out.append(json.dumps(p["exceptionDetails"])[:400])
            elif m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                out.append(" ".join(str(a.get("value", a.get("description"))) for a in p.get("args", [])))
            elif m == "Log.entryAdded" and p["entry"]["level"] == "error":
                out.append(p["entry"]["text"])
        return out

    def requests(self) -> list[str]:
        return [
            e["params"]["request"]["url"]
            for e in self.events
            if e.get("method") == "Network.requestWillBeSent"
        ]

    def screenshot(self, path: Path) -> bytes:
        png = base64.b64decode(self.call("Page.captureScreenshot", format="png")["data"])
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(png)
        return png

    def canvas_pixels(self) -> np.ndarray:
        from PIL import Image

        url = self.evaluate("hp6glueView.render(), hp6glueView.canvas.toDataURL('image/png')")
        img = Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1]))).convert("RGB")
        return np.asarray(img)

    def close(self):
        try:
            if hasattr(self, "ws"):
                self.ws.close()
        finally:
            self.proc.terminate()
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
            self.log.close()


@pytest.fixture(scope="module")
def browser(tmp_path_factory):
    b = Chromium(tmp_path_factory.mktemp("chromium"))
    yield b
    b.close()


def check_page_in_browser(browser: Chromium, html_path: Path, shot_name: str) -> dict:
    """Load a report in Chromium and assert what a user would see; returns facts for further checks."""
    browser.events.clear()
    browser.open(html_path.resolve().as_uri(), "window.hp6glueView && window.hp6glueView.ready")
    shot = browser.screenshot(ARTIFACTS / shot_name)
    assert shot[:8] == b"\x89PNG\r\n\x1a\n"
    assert browser.errors() == []
    foreign = [u for u in browser.requests() if not u.startswith(("file:", "data:", "blob:", "about:"))]
    assert foreign == [], f"the page loaded from the network: {foreign}"
    px = browser.canvas_pixels()
    h, w, _ = px.shape
    assert w > 300 and h > 300
    drawn = np.abs(px.astype(int) - BACKGROUND).sum(-1) > 30
    assert drawn.mean() > 0.03, f"the 3D canvas is (nearly) blank: {drawn.mean():.4f} of pixels drawn"
    assert len(np.unique(px.reshape(-1, 3), axis=0)) > 50  # shaded geometry, not a flat fill
    poses = browser.evaluate("hp6glueView.poses")
    first = px
    browser.evaluate(f"hp6glueView.setPose({poses // 2})")
    last = browser.canvas_pixels()
    return {
        "poses": poses,
        "drawn": drawn.mean(),
        "changed": (np.abs(first.astype(int) - last).sum(-1) > 30).mean(),
    }


def test_report_renders_in_headless_chromium(browser, tmp_path):
    path = write_report(synthetic_report(), tmp_path / "report.html")
    facts = check_page_in_browser(browser, path, "report-synthetic.png")
    assert facts["poses"] == 24
    assert facts["changed"] > 0.002, "moving the slider did not move the robot"
    # The slider is a real control bound to the robot: set it like a user would.
    browser.evaluate(
        "(() => { const s = document.getElementById('pose-slider'); s.value = 5;"
        " s.dispatchEvent(new Event('input')); })()"
    )
    assert browser.evaluate("document.getElementById('pose-label').textContent") == "waypoint 6"
    assert browser.evaluate("document.querySelectorAll('figure.plot svg').length") == 11


def test_view_only_page_renders(browser, tmp_path):
    path = write_report(synthetic_report(5), tmp_path / "view.html", view_only=True)
    facts = check_page_in_browser(browser, path, "view-synthetic.png")
    assert facts["poses"] == 5
    assert browser.evaluate("document.querySelectorAll('svg').length") == 0


def test_real_hp6_meshes_posed_along_a_program(browser, tmp_path):
    """The bundled HP6's link meshes, posed by FK at each pose: the slider moves the real robot."""
    import hp6glue
    from hp6glue.pipeline import robot_scene

    robot = hp6glue.Robot.hp6()
    q = np.zeros((30, 6))
    q[:, 0] = np.linspace(-0.8, 0.8, 30)
    q[:, 1], q[:, 2], q[:, 4] = 0.3, -0.2, -1.0
    scene = robot_scene(robot, q, np.eye(4), T_flange_tcp=_translate(0, 0, 0.45))
    assert scene.link_poses.shape == (30, 7, 4, 4) and len(scene.robot_meshes) == 7
    # The TCP frames drawn are FK of the program's joints composed with the tool.
    np.testing.assert_allclose(scene.tool_poses, robot.fk(q, "tool0") @ _translate(0, 0, 0.45), atol=1e-12)
    path = write_report(ReportData("HP6", scene=scene), tmp_path / "hp6.html", view_only=True)
    facts = check_page_in_browser(browser, path, "view-hp6.png")
    assert facts["poses"] == 30 and facts["changed"] > 0.005

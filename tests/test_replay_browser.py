"""The HTML replay in a real headless Chromium (issue 8).

Chromium is driven over the DevTools protocol on ``--remote-debugging-pipe``
(NUL-separated JSON on file descriptors 3 and 4), so no extra Python package and
no network port are needed.
"""

from __future__ import annotations

import base64
import contextlib
import fcntl
import io
import json
import os
import queue
import shutil
import subprocess
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from PIL import Image

from vah.viz import write_replay
from vah.viz.render import ROBOT_COLORS

pytestmark = pytest.mark.browser

CHROMIUM = next(
    (p for p in ("/usr/bin/chromium", shutil.which("chromium") or "") if p and os.path.exists(p)),
    None,
)
FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-background-timer-throttling",
    "--disable-renderer-backgrounding",
    "--disable-backgrounding-occluded-windows",
    "--remote-debugging-pipe",
]
VIEW_W, VIEW_H = 1400, 1000


class Browser:
    """A minimal DevTools client: one Chromium process, commands answered in order."""

    def __init__(self, exe: str) -> None:
        self.profile = tempfile.mkdtemp(prefix="vah-chromium-")  # a fresh --user-data-dir
        cmd_r, self._cmd_w = os.pipe()
        self._out_r, out_w = os.pipe()

        def wire() -> None:  # runs in the child: put the pipe ends on fds 3 (in) and 4 (out)
            a = fcntl.fcntl(cmd_r, fcntl.F_DUPFD, 10)
            b = fcntl.fcntl(out_w, fcntl.F_DUPFD, 10)
            os.dup2(a, 3)
            os.dup2(b, 4)

        self._log = open(os.path.join(self.profile, "stderr.log"), "wb")  # noqa: SIM115 (closed in close())
        self.proc = subprocess.Popen(
            [exe, *FLAGS, f"--user-data-dir={self.profile}", "about:blank"],
            preexec_fn=wire,
            close_fds=False,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=self._log,
        )
        os.close(cmd_r)
        os.close(out_w)
        self._q: queue.Queue[dict | None] = queue.Queue()
        self.events: list[dict] = []
        self._id = 0
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        buf = b""
        while True:
            try:
                chunk = os.read(self._out_r, 1 << 16)
            except OSError:
                chunk = b""
            if not chunk:
                self._q.put(None)
                return
            buf += chunk
            *msgs, buf = buf.split(b"\0")
            for m in msgs:
                self._q.put(json.loads(m))

    def send(
        self,
        method: str,
        params: dict | None = None,
        session: str | None = None,
        timeout: float = 15.0,
    ) -> dict:
        self._id += 1
        msg: dict[str, Any] = {"id": self._id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self._cmd_w, json.dumps(msg).encode() + b"\0")
        end = time.monotonic() + timeout
        while True:
            m = self._q.get(timeout=max(0.01, end - time.monotonic()))
            if m is None:
                raise RuntimeError(f"chromium exited; stderr in {self.profile}/stderr.log")
            if m.get("id") == self._id:
                if "error" in m:
                    raise RuntimeError(f"{method}: {m['error']}")
                return m.get("result", {})
            self.events.append(m)

    def wait_event(self, method: str, session: str, timeout: float = 15.0) -> dict:
        end = time.monotonic() + timeout
        while True:
            for k, e in enumerate(self.events):
                if e.get("method") == method and e.get("sessionId") == session:
                    return self.events.pop(k)
            m = self._q.get(timeout=max(0.01, end - time.monotonic()))
            if m is None:
                raise RuntimeError("chromium exited")
            self.events.append(m)

    def close(self) -> None:
        with contextlib.suppress(Exception):
            self.send("Browser.close", timeout=5)
        try:
            self.proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self.proc.kill()  # our own child, by pid
            self.proc.wait()
        os.close(self._cmd_w)
        self._reader.join(timeout=5)  # EOF once chromium is gone; then its pipe end can close
        if not self._reader.is_alive():
            os.close(self._out_r)
        self._log.close()
        shutil.rmtree(self.profile, ignore_errors=True)


class Page:
    """One tab showing a local file, recording console errors and uncaught exceptions."""

    def __init__(self, browser: Browser, path: Path) -> None:
        self.b = browser
        tid = browser.send("Target.createTarget", {"url": "about:blank"})["targetId"]
        self.sid = browser.send("Target.attachToTarget", {"targetId": tid, "flatten": True})[
            "sessionId"
        ]
        for m in ("Runtime.enable", "Log.enable", "Page.enable", "Network.enable"):
            self.send(m)
        self.send(
            "Emulation.setDeviceMetricsOverride",
            {"width": VIEW_W, "height": VIEW_H, "deviceScaleFactor": 1, "mobile": False},
        )
        self.send("Page.navigate", {"url": path.resolve().as_uri()})
        browser.wait_event("Page.loadEventFired", self.sid)

    def send(self, method: str, params: dict | None = None) -> dict:
        return self.b.send(method, params, session=self.sid)

    def js(self, expr: str) -> Any:
        r = self.send(
            "Runtime.evaluate", {"expression": expr, "returnByValue": True, "awaitPromise": True}
        )
        if "exceptionDetails" in r:
            raise AssertionError(f"JS error in {expr!r}: {r['exceptionDetails']}")
        return r["result"].get("value")

    def errors(self) -> list[dict]:
        self.js("0")  # flush: pending events arrive before this answer
        out = []
        for e in self.b.events:
            if e.get("sessionId") != self.sid:
                continue
            p = e.get("params", {})
            if (
                e["method"] == "Runtime.exceptionThrown"
                or (
                    e["method"] == "Runtime.consoleAPICalled"
                    and p.get("type") in ("error", "assert")
                )
                or (e["method"] == "Log.entryAdded" and p.get("entry", {}).get("level") == "error")
            ):
                out.append(e)
        return out

    def requests(self) -> list[str]:
        """Every URL the page asked for."""
        self.js("0")
        return [
            e["params"]["request"]["url"]
            for e in self.b.events
            if e.get("sessionId") == self.sid and e["method"] == "Network.requestWillBeSent"
        ]

    def robots(self, trace: int) -> list[list[int]]:
        """Robot cells read back from the DOM, in robot order."""
        return self.js(
            f"[...document.querySelectorAll('g.robot[data-trace=\"{trace}\"]')]"
            ".sort((a, b) => a.dataset.robot - b.dataset.robot)"
            ".map(g => [Number(g.dataset.x), Number(g.dataset.y)])"
        )

    def slide(self, t: int) -> None:
        """Move the slider the way a drag does: set its value, fire 'input'."""
        self.js(
            f"(() => {{ const s = document.getElementById('slider'); s.value = '{t}';"
            " s.dispatchEvent(new Event('input', {bubbles: true})); })()"
        )

    def key(self, key: str, code: int) -> None:
        for kind in ("keyDown", "keyUp"):
            self.send(
                "Input.dispatchKeyEvent",
                {"type": kind, "key": key, "code": key, "windowsVirtualKeyCode": code},
            )

    def click(self, x: float, y: float) -> None:
        for kind in ("mousePressed", "mouseReleased"):
            self.send(
                "Input.dispatchMouseEvent",
                {"type": kind, "x": x, "y": y, "button": "left", "clickCount": 1},
            )

    def screenshot(self) -> np.ndarray:
        data = self.send("Page.captureScreenshot", {"format": "png"})["data"]
        return np.asarray(Image.open(io.BytesIO(base64.b64decode(data))).convert("RGB"))


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    if CHROMIUM is None:
        if os.environ.get("CI"):  # CI installs chromium: its absence there is a failure, not a skip
            pytest.fail("chromium is not installed on CI (apt-get install -y chromium)")
        pytest.skip("chromium is not installed (apt-get install -y chromium)")
    b = Browser(CHROMIUM)
    try:
        yield b
    finally:
        b.close()


@pytest.fixture(scope="module")
def real_pair() -> list[dict]:
    """Naive Replan and Nominal on the same small mixed-claim scenario."""
    from vah import api

    cfg = api.RunConfig(robots=4, seed=2, method="naive", category="mixed")
    results = api.run_methods(cfg, ["naive", "nominal"])
    assert [r.status for r in results] == ["ok", "ok"]
    return [r.trace for r in results]


def _soc_until(trace: dict, t: int) -> int:
    """Moves since t_H up to step t, straight from the positions."""
    steps, t0 = trace["steps"], trace["t_H"] or 0
    return sum(
        a != b
        for k in range(t0 + 1, t + 1)
        for a, b in zip(steps[k - 1]["positions"], steps[k]["positions"], strict=True)
    )


def test_side_by_side_replay(browser: Browser, real_pair: list[dict], tmp_path: Path) -> None:
    path = write_replay(real_pair, tmp_path / "pair.html", names=["naive.json", "nominal.json"])
    page = Page(browser, path)
    assert page.errors() == []
    # Self-contained: the page itself is the only thing fetched (data: URIs never hit the network).
    assert [u for u in page.requests() if not u.startswith("data:")] == [path.resolve().as_uri()]
    assert page.js("document.querySelectorAll('section.panel').length") == 2
    n_steps = max(len(t["steps"]) for t in real_pair)
    assert page.js("Number(document.getElementById('slider').max)") == n_steps - 1
    t_h = real_pair[0]["t_H"]
    for t in (0, t_h, t_h + 7, n_steps - 1):
        page.slide(t)
        assert page.js("document.body.dataset.step") == str(t)
        for k, tr in enumerate(real_pair):
            tt = min(t, len(tr["steps"]) - 1)  # a shorter run holds its last state
            assert page.robots(k) == tr["steps"][tt]["positions"], (k, t)
            soc = page.js(
                f"document.querySelector('[data-counter=soc][data-trace=\"{k}\"]').textContent"
            )
            assert int(soc) == _soc_until(tr, tt)
            unres = page.js(
                f"document.querySelector('[data-counter=unresolved][data-trace=\"{k}\"]').textContent"
            )
            assert int(unres) == len(tr["steps"][tt]["unresolved"])
    # At T_M the live SOC is the run's metric (computed independently by vah.metrics).
    naive = real_pair[0]
    page.slide(naive["metrics"]["T_M"])
    assert (
        int(page.js("document.querySelector('[data-counter=soc][data-trace=\"0\"]').textContent"))
        == naive["metrics"]["soc"]
    )
    # Sliding moved robots, and claimed cells appear only from t_H.
    page.slide(0)
    start = page.robots(0)
    assert page.js("document.querySelectorAll('g.claim').length") == 0
    page.slide(t_h + 7)
    assert page.robots(0) != start
    assert page.js("document.querySelectorAll('.panel[data-trace=\"0\"] g.claim').length") == len(
        naive["claim"]
    )
    assert page.errors() == []


def test_real_input_and_screenshot(browser: Browser, real_pair: list[dict], tmp_path: Path) -> None:
    tr = real_pair[0]
    page = Page(browser, write_replay([tr], tmp_path / "one.html"))
    # Keyboard: the arrow key steps once, through real input events.
    page.slide(5)
    page.key("ArrowRight", 39)
    assert page.js("vahReplay.step()") == 6
    assert page.robots(0) == tr["steps"][6]["positions"]
    page.key("ArrowLeft", 37)
    page.key("ArrowLeft", 37)
    assert page.js("vahReplay.step()") == 4
    # Mouse: clicking near the slider's right end jumps there.
    box = page.js(
        "(() => { const r = document.getElementById('slider').getBoundingClientRect();"
        " return [r.left, r.top, r.width, r.height]; })()"
    )
    page.click(box[0] + box[2] - 3, box[1] + box[3] / 2)
    t = page.js("vahReplay.step()")
    last = len(tr["steps"]) - 1
    assert t >= last - 2
    assert page.robots(0) == tr["steps"][t]["positions"]
    # Play advances by itself; pause stops it.
    page.slide(0)
    page.js("document.getElementById('play').click()")
    end = time.monotonic() + 5  # poll: a loaded CI machine may run timers late
    while page.js("vahReplay.step()") < 2 and time.monotonic() < end:
        time.sleep(0.05)
    page.js("document.getElementById('play').click()")
    played = page.js("vahReplay.step()")
    assert played >= 2
    assert page.robots(0) == tr["steps"][played]["positions"]
    time.sleep(0.4)
    assert page.js("vahReplay.step()") == played
    # The screenshot shows the grid: many colours, robot 0's colour and the claim red.
    page.slide(tr["t_H"] + 1)
    img = page.screenshot()
    assert img.shape == (VIEW_H, VIEW_W, 3)
    flat = img.reshape(-1, 3).astype(int)
    assert flat.std() > 30
    assert len(np.unique(flat[::7], axis=0)) > 50
    robot0 = np.array([int(ROBOT_COLORS[0][i : i + 2], 16) for i in (1, 3, 5)])
    assert (np.abs(flat - robot0).max(axis=1) < 12).sum() > 50
    assert (np.abs(flat - np.array([214, 39, 40])).max(axis=1) < 12).sum() > 20
    assert page.errors() == []


def test_vah_fields_in_page(browser: Browser, tmp_path: Path) -> None:
    """Roles, stand-offs, E0..E3 and V's calls and answers (hand-made: methods may lag)."""
    import test_viz

    tr = test_viz.vah_like(test_viz.small_trace())
    page = Page(browser, write_replay([tr], tmp_path / "vah.html"))
    page.slide(3)
    roles = page.js(
        "[...document.querySelectorAll('g.robot')].map(g => g.dataset.role + ':' +"
        " g.querySelector('text.role').textContent)"
    )
    assert roles == ["Adapt:A", "Verify:V"]
    assert page.js("document.querySelectorAll('path.standoff[data-robot=\"1\"]').length") == 1
    log = page.js(
        "[...document.querySelectorAll('ol.log li')].map(li => li.className + '|' + li.textContent)"
    )
    text = "\n".join(log)
    assert (
        "E0 (incidental scan): robots [1]" in text and "E2 (robot drop-off): robots [0, 1]" in text
    )
    assert (
        "V call #0 on E0" in text
        and "r0 Adapt, r1 Verify \u2192 (5, 3)" in text
        and "one verifier suffices" in text
        and "valid: true" in text
    )
    assert any(e.startswith("future|") and "E2" in e for e in log)  # t = 4 is still ahead at t = 3
    assert (
        page.js("document.querySelector('[data-counter=roles]').textContent") == "Adapt 1, Verify 1"
    )
    page.slide(1)
    assert page.js("document.querySelectorAll('path.standoff').length") == 0
    assert page.js("document.querySelector('[data-counter=coverage]').textContent") == "-"
    page.slide(4)
    assert page.js("document.querySelector('[data-counter=coverage]').textContent") == "0.50"
    assert page.js("document.querySelectorAll('g.claim.resolved').length") == 1
    assert page.errors() == []
    # A page error would be caught: the check is live, not vacuous.
    page.js(
        "setTimeout(() => { throw new Error('boom'); }, 0); new Promise(r => setTimeout(r, 50))"
    )
    assert any(e["method"] == "Runtime.exceptionThrown" for e in page.errors())


@pytest.fixture(scope="module")
def cascade_pair() -> list[dict]:
    """Naive Replan and Verify-Min (its robots Resume) on one mixed claim."""
    from vah import api

    cfg = api.RunConfig(robots=6, seed=1, method="naive", category="mixed")
    results = api.run_methods(cfg, ["naive", "verify-min"])
    assert [r.status for r in results] == ["ok", "ok"]
    return [r.trace for r in results]


def test_replay_shows_the_cascade(
    browser: Browser, cascade_pair: list[dict], tmp_path: Path
) -> None:
    """Ids, the nominal-vs-actual overlay, changed routes, route / verified events, the strip, the
    legend."""
    from vah.viz.replay import derived

    path = write_replay(cascade_pair, tmp_path / "cascade.html", names=["naive", "verify-min"])
    page = Page(browser, path)
    assert page.errors() == []
    assert [u for u in page.requests() if not u.startswith("data:")] == [path.resolve().as_uri()]
    naive, vmin = cascade_pair
    d0, d1 = derived(naive), derived(vmin)
    t_h, n = naive["t_H"], len(naive["robots"])
    # robot ids on the map
    assert page.js(
        "[...document.querySelectorAll('g.robot[data-trace=\"0\"] text.rid')].map(e => "
        "e.textContent)"
    ) == [str(i) for i in range(n)]
    # the log says how many routes changed at t_H, and which clusters got verified
    log0 = page.js(
        "[...document.querySelectorAll('ol.log[data-trace=\"0\"] li')].map(li => li.textContent)"
    )
    (t_first, robots_first) = d0["routes"][0]
    assert t_first == t_h
    want = (
        f"{len(robots_first)} route{'s' if len(robots_first) != 1 else ''} changed at t_H: robots "
        f"[{', '.join(map(str, robots_first))}]"
    )
    assert any(want in e for e in log0), log0[:5]
    log1 = "\n".join(
        page.js(
            "[...document.querySelectorAll('ol.log[data-trace=\"1\"] li')].map(li => "
            "li.textContent)"
        )
    )
    assert d1["verified"] and all(
        f"cluster {q} verified (I(q) = {i}" in log1 for _, q, i, _ in d1["verified"]
    )
    # changed robots are highlighted from their first change on, and counted
    page.slide(t_h - 1)
    assert page.js("document.querySelectorAll('g.robot[data-changed=\"1\"]').length") == 0
    page.slide(t_h + 1)
    changed = page.js(
        "[...document.querySelectorAll('g.robot[data-trace=\"0\"]')].filter(g => "
        "g.dataset.changed === '1').map(g => Number(g.dataset.robot))"
    )
    assert changed == robots_first
    assert page.js(
        "document.querySelector('[data-counter=changed][data-trace=\"0\"]').textContent"
    ) == str(len(robots_first))
    # the overlay is off, then on: one nominal path per robot (the t = 0 plan), the actual cells so
    # far
    assert (
        page.js(
            'getComputedStyle(document.querySelector(\'.panel[data-trace="0"] '
            "g.layer-overlay')).display"
        )
        == "none"
    )
    page.js("document.querySelector('input[data-layer=overlay]').click()")
    assert (
        page.js(
            'getComputedStyle(document.querySelector(\'.panel[data-trace="0"] '
            "g.layer-overlay')).display"
        )
        != "none"
    )
    assert (
        page.js("document.querySelectorAll('.panel[data-trace=\"0\"] polyline.nominal').length")
        == n
    )
    t = t_h + 5
    page.slide(t)
    pts = page.js(
        'document.querySelector(\'.panel[data-trace="0"] '
        "polyline.actual[data-robot=\"2\"]').getAttribute('points')"
    )
    assert len(pts.split()) == t + 1
    nom = page.js(
        'document.querySelector(\'.panel[data-trace="0"] '
        "polyline.nominal[data-robot=\"2\"]').getAttribute('points')"
    )
    assert len(nom.split()) == len(naive["steps"][0]["plans"]["2"])
    # the strip shows the series at the current step; excess moves end at D_m
    for k, (tr, d) in enumerate(((naive, d0), (vmin, d1))):
        page.slide(t)
        for name in ("excess", "unresolved", "coverage"):
            v = page.js(
                "document.querySelector('svg.strip "
                f'text.now[data-series={name}][data-trace="{k}"]\').dataset.value'
            )
            want_v = d["series"][name][min(t, len(tr["steps"]) - 1)]
            assert (v == "" and want_v is None) or float(v) == pytest.approx(want_v), (k, name)
        page.slide(tr["metrics"]["T_M"])
        v = page.js(
            "document.querySelector('svg.strip "
            f'text.now[data-series=excess][data-trace="{k}"]\').dataset.value'
        )
        assert int(v) == tr["metrics"]["excess"]
    # Verify-Min's Resume is drawn Rs, never R (Rest); the legend names every role
    hits = [k for k, s in enumerate(vmin["steps"]) if "Resume" in (s.get("roles") or [])]
    assert hits
    page.slide(hits[0])
    drawn = page.js(
        "[...document.querySelectorAll('g.robot[data-trace=\"1\"]')].filter(g => g.dataset.role "
        "=== 'Resume').map(g => g.querySelector('text.role').textContent)"
    )
    assert drawn and set(drawn) == {"Rs"}
    legend = page.js("document.getElementById('legend-roles').textContent")
    for word in (
        "Rs = Resume",
        "R = Rest",
        "V = Verify",
        "A = Adapt",
        "H = Hold",
        "S = Stop",
        "W = Wait",
        "I = Idle",
    ):
        assert word in legend
    assert page.errors() == []


def test_real_cells_and_later_claims_in_page(browser: Browser, tmp_path: Path) -> None:
    """Real cells get their own glyph and legend entry; a later claim appears at its step."""
    import test_viz

    tr = test_viz.with_later_claim(test_viz.small_trace())
    page = Page(browser, write_replay([tr], tmp_path / "real.html"))
    page.slide(3)
    assert page.js("document.querySelectorAll('g.claim').length") == 2
    assert page.js(
        "[...document.querySelectorAll('g.claim.real')].map(g => g.dataset.x + ',' + g.dataset.y)"
    ) == ["4,3"]
    page.slide(4)
    assert page.js("document.querySelectorAll('g.claim').length") == 3
    assert page.js("document.querySelectorAll('g.claim.real').length") == 2
    assert page.js("document.querySelector('[data-counter=coverage]').textContent") == "0.33"
    assert page.js("document.querySelectorAll('#legend .legend-real').length") == 1
    assert page.errors() == []
    plain = Page(browser, write_replay([test_viz.small_trace()], tmp_path / "plain.html"))
    assert plain.js("document.querySelectorAll('#legend .legend-real').length") == 0

"""The design report: content, self-containment, and a real headless browser."""

import re
import shutil
import time

import pytest

import middeck
from middeck import cli
from middeck.core import sources


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    # a nose-forward envelope, which DICE holds (belly forward at 200 km it does not: see
    # test_readme and docs/verification.md)
    envelope = {
        "maxiter": 3,
        "seeds": 1,
        "confirm": 1,
        "orbit.altitude_km": {"low": 200.0, "high": 450.0},
        "cabin.pressure_psi": {"low": 10.2, "high": 14.7},
        "disturbances.air_jets.model": ["momentum", "heald1997"],
        "disturbances.air_jets.fans_on": {"subset_of": ["F1", "F5", "A5"]},
    }
    s = middeck.preset(
        "dice-shuttle-1997", {"simulation.duration_s": 120.0, "survey.duration_s": 60.0}
    ).with_overrides({"envelope": envelope})
    return middeck.report(s, out)  # the Python API, as the README shows it


def _page(path) -> str:
    """The page without the inlined plotly.js bundle (a library, checked on its own)."""
    html = path.read_text()
    start = html.index('<script id="plotly-bundle">')
    return html[:start] + html[html.index("</script>", start) :]


def test_report_api_refuses_to_overwrite(report):
    s = middeck.preset("dice-shuttle-1997")
    with pytest.raises(FileExistsError, match="force=True"):
        middeck.report(s, report.parent)
    from middeck.reporting import build  # importing the modules leaves middeck.report a function

    assert callable(middeck.report) and callable(build.build_report)


def test_report_has_every_section_and_is_self_contained(report):
    html = _page(report)
    anchors = ("verdict", "cabin", "environment", "sensitivity", "actuators", "control")
    for anchor in (*anchors, "provenance"):
        assert f'id="{anchor}"' in html
    assert html.index('id="verdict"') < html.index('id="cabin"') < html.index('id="environment"')
    # every section after the verdict is numbered in page order
    numbers = [int(n) for n in re.findall(r"<h2>(\d+)\. ", html)]
    assert numbers == list(range(1, len(anchors) + 2))
    assert "PASS: DICE holds station over its operating envelope" in " ".join(html.split())
    # section 1 leads with the envelope's worst cases, the nominal case beside
    assert 'id="envelope-verdict"' in html and 'id="nominal-verdict"' in html
    import json

    verdict = json.loads((report.parent / "verdict.json").read_text())
    assert verdict["ok"] is True and verdict["envelope"]["kind"] == "verify"
    assert verdict["headline"].startswith("PASS")
    # every requirement line shows its number and its limit
    for words in (
        "authority margin, force along x",
        "runaway impact energy",
        "peak speed",
        "hold error",
    ):
        assert words in html
    assert "&lt;= 0.5 J" in html and "&gt;= 1" in html
    # no external resource: every image is inline and nothing is fetched
    assert not re.search(r'(src|href)="(https?:)?//', html)
    assert html.count('src="data:image/png;base64,') >= 10
    for model in ("momentum", "heald1997", "nrlmsis", "10.2"):
        assert model in html
    assert "middeck " + middeck.__version__ in html and "[orbit]" in html
    # the cabin: two views, the 3-D div and its data, the jets' widths
    assert 'alt="cabin top view"' in html and 'alt="cabin side view"' in html
    assert 'id="cabin3d"' in html and '"type":"scatter3d"' in html and "time [s]" in html
    assert 'id="jets"' in html and "2 sigma half-width" in html
    # sensitivity labels are words, not variable names; zero shares say 0
    assert "|force_air_jets|" not in html and "peak cabin air jets force [N]" in html


def test_report_has_the_per_axis_budget(report):
    html = _page(report)
    for q, frame in (("force", "C"), ("torque", "D")):
        table = html[html.index(f'id="budget-{q}"') :]
        table = table[: table.index("</table>")]
        assert f"{q} in {frame}" in table and "t* =" in table and "authority" in table
        rows = re.findall(r"<tr><td>([^<]+)</td>((?:<td class=\"num\">[^<]*</td>){9})</tr>", table)
        names = sources.FORCE_SOURCES if q == "force" else sources.TORQUE_SOURCES
        assert [r[0] for r in rows] == [sources.label(n) for n in names]
        cells = re.findall(r"<td class=\"num\">([^<]*)</td>", rows[0][1])
        assert cells[0][0] in "+-0" and cells[2].endswith("%") or cells[2] == "0"


def test_report_plotly_bundle_only_has_dead_links(report):
    # the bundle mentions plotly.com and map tiles in code we do not run (no map traces, no
    # logo: displaylogo is off); the browser test checks that nothing is fetched
    html = report.read_text()
    start = html.index('<script id="plotly-bundle">')
    bundle = html[start : html.index("</script>", start)]
    assert len(bundle) > 1_000_000 and "Plotly" in bundle
    assert '"displaylogo": false' in html
    assert 'Plotly.newPlot("cabin3d"' in html


def test_report_cli_writes_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "r"
    out.mkdir()
    (out / "index.html").write_text("old")
    assert cli.main(["report", "--preset", "dice-shuttle-1997", "--out", str(out)]) == 2
    assert "--force" in capsys.readouterr().err
    assert (out / "index.html").read_text() == "old"


@pytest.mark.slow
def test_iss_report_compares_with_dice(tmp_path):
    out = tmp_path / "iss"
    argv = ["report", "--preset", "iss-freeflyer", "--compare", "dice-shuttle-1997"]
    argv += ["--set", "simulation.duration_s=60", "--set", "survey.duration_s=60"]
    argv += ["--no-envelope"]
    assert cli.main([*argv, "--out", str(out), "--quiet"]) == 0
    html = " ".join((out / "index.html").read_text().split())
    assert 'id="comparison"' in html and 'id="comparison-margins"' in html
    assert "cabin-air drag in iss-freeflyer" in html
    assert "cabin air jets in dice-shuttle-1997" in html
    assert "12 (redistribute)" in html and "6 (scale)" in html
    # the ISS nozzles' runaway energy fails DICE's 0.5 J limit, and the verdict says so
    assert "FAIL: Astrobee does not hold station" in html
    assert "Runaway impact energy 3.71 J, limit &lt;= 0.5 J" in html  # the failing one is named
    # --strict makes the failed verdict the exit status
    assert cli.main([*argv, "--out", str(tmp_path / "strict"), "--quiet", "--strict"]) == 1
    assert "Against the thesis" not in html  # the thesis's cases are Shuttle cases
    assert html.count('src="data:image/png;base64,') >= 12
    # margins in significant figures, "> 1000" when huge; the section is numbered
    margins = html[html.index('id="comparison-margins"') :]
    margins = margins[: margins.index("</table>")]
    assert "&gt; 1000" in margins
    assert not re.search(r"<td class=\"num\">\d{5,}", margins)
    assert re.search(r"<h2>\d+\. Comparison", html)
    assert "diffuser fwd" in html  # the ISS cabin's diffusers are in the cabin views
    # pass or fail per requirement beside each design: the ISS flyer's 3.71 J runaway is
    # flagged, DICE's 0.122 J passes (issue 25)
    table = html[html.index('id="comparison-requirements"') :]
    table = table[: table.index("</table>")]
    row = next(r for r in table.split("<tr>") if "runaway impact energy" in r)
    assert re.search(r"3\.71 J.*?class=\"bad\">FAIL.*?0\.122 J.*?class=\"ok\">pass", row), row


def _driver():
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    driver = shutil.which("chromedriver")
    if not (chromium and driver):
        pytest.skip(
            "headless Chromium is not installed (Debian packages chromium and "
            "chromium-driver; .ci/run installs them)"
        )
    webdriver = pytest.importorskip("selenium.webdriver")
    from selenium.webdriver.chrome.options import Options
    from selenium.webdriver.chrome.service import Service

    opts = Options()
    for a in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--enable-unsafe-swiftshader",  # software WebGL for the 3-D view
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        "--window-size=1280,800",
    ):
        opts.add_argument(a)
    opts.binary_location = chromium
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    return webdriver.Chrome(service=Service(driver), options=opts)


@pytest.mark.browser
def test_report_in_a_real_browser(report, tmp_path):
    d = _driver()
    try:
        d.get(report.as_uri())
        for _ in range(50):
            if d.execute_script("return document.readyState") == "complete":
                break
            time.sleep(0.1)
        broken = d.execute_script(
            "return Array.from(document.images).filter(i => !i.complete || i.naturalWidth === 0)"
            ".map(i => i.alt)"
        )
        assert broken == []
        assert d.execute_script("return document.images.length") >= 10
        errors = [e for e in d.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]
        assert errors == []
        box = d.execute_script(
            "const r = document.getElementById('verdict-line').getBoundingClientRect();"
            "return [r.top, r.bottom, window.innerHeight];"
        )
        assert 0 <= box[0] and box[1] <= box[2]  # the verdict is in the first screen
        shot = tmp_path / "shot.png"
        d.save_screenshot(str(shot))
        import numpy as np
        from PIL import Image

        img = np.asarray(Image.open(shot).convert("L"), dtype=float)
        assert img.max() - img.min() > 100  # not blank
        assert img.std() > 10 and len(np.unique(img)) > 20
        # nothing was fetched: every resource is inline
        fetched = d.execute_script(
            "return performance.getEntriesByType('resource').map(e => e.name)"
        )
        assert [u for u in fetched if not u.startswith(("data:", "blob:"))] == []
    finally:
        d.quit()


@pytest.mark.browser
def test_cabin_3d_view_renders_in_a_real_browser(report, tmp_path):
    import numpy as np
    from PIL import Image

    d = _driver()
    try:
        d.get(report.as_uri())
        state = None
        for _ in range(600):  # drawn after the load event; software WebGL takes a few seconds
            state = d.execute_script(
                """
                const gd = document.getElementById('cabin3d');
                if (!gd || !gd._fullLayout || !gd._fullLayout.scene) return null;
                const c = gd.querySelector('canvas');
                const gl = c && (c.getContext('webgl') || c.getContext('experimental-webgl'));
                return {canvas: !!c, w: c ? c.width : 0, h: c ? c.height : 0, gl: !!gl,
                        lost: gl ? gl.isContextLost() : true, traces: gd._fullData.length,
                        text: gd.innerText};
                """
            )
            if state and state["canvas"]:
                break
            time.sleep(0.1)
        assert state and state["canvas"] and state["gl"] and not state["lost"], state
        assert state["w"] > 400 and state["h"] > 300
        assert "WebGL is not supported" not in state["text"]
        assert state["traces"] >= 8  # box, home, fans, jets, flyer, thrusters, two paths
        el = d.find_element("id", "cabin3d")
        d.execute_script("arguments[0].scrollIntoView({block: 'center'})", el)
        time.sleep(1.0)
        shot = tmp_path / "cabin3d.png"
        shot.write_bytes(el.screenshot_as_png)
        img = np.asarray(Image.open(shot).convert("RGB"), dtype=float)
        h, w, _ = img.shape
        # the middle of the plot is drawn by WebGL alone (legend top left, colour bar right)
        middle = img[h // 4 : 3 * h // 4, w // 3 : 2 * w // 3]
        assert middle.std() > 8 and len(np.unique(middle.reshape(-1, 3), axis=0)) > 50
        # the scene is interactive: a drag turns the camera
        before = d.execute_script(
            "return JSON.stringify(document.getElementById('cabin3d')._fullLayout.scene.camera.eye)"
        )
        from selenium.webdriver.common.action_chains import ActionChains

        ActionChains(d).move_to_element(el).click_and_hold().move_by_offset(
            120, 40
        ).release().perform()
        time.sleep(0.5)
        after = d.execute_script(
            "const s = document.getElementById('cabin3d')._fullLayout.scene;"
            "return JSON.stringify(s._scene.getCamera().eye)"
        )
        assert after != before
        errors = [e for e in d.get_log("browser") if e["level"] in ("SEVERE", "ERROR")]
        assert errors == []
    finally:
        d.quit()

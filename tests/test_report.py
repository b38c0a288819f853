"""``vida report``: contents, numbers, offline rendering in Chromium, bad inputs.

One short simulated fit (60 s at 30 fps, a reduced sampler) is built per
session and reused; each report costs a few seconds.
"""
from __future__ import annotations

import json
import re
import shutil
import subprocess
import tempfile
from html.parser import HTMLParser
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from vida_bayes.cli import main

ROOT = Path(__file__).resolve().parents[1]
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
SECTIONS = ("input", "resonance", "oscillator", "snr", "force", "criticism", "table", "diagnostics", "provenance")
PAPER_SECTIONS = ("input", "resonance", "snr", "force", "table", "provenance")


def _quick_card(tmp: Path) -> Path:
    text = (ROOT / "models" / "generic_oscillator.toml").read_text(encoding="utf-8")
    text = text.replace('name = "generic_oscillator"', 'name = "report_test"')
    text = re.sub(r"(?m)^min_steps = \d+", "min_steps = 500", text)
    text = re.sub(r"(?m)^max_steps = \d+", "max_steps = 3000", text)
    text = re.sub(r"(?m)^n_starts = \d+", "n_starts = 3", text)
    card = tmp / "report_test.toml"
    card.write_text(text, encoding="utf-8")
    return card


def _write_video_and_sidecar(sim: Path) -> None:
    """A tiny video and a tracks.json sidecar, as `vida track` would leave next to the CSV."""
    import cv2

    video = sim / "scene.avi"
    writer = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (160, 120))
    for k in range(5):
        frame = np.full((120, 160, 3), 60 + 20 * k, np.uint8)
        cv2.circle(frame, (80, 60), 12, (255, 255, 255), -1)
        writer.write(frame)
    writer.release()
    side = {"video": str(video), "points": [[80.0, 60.0]], "patch": 31, "first_frame": 0}
    (sim / "tracks.json").write_text(json.dumps(side), encoding="utf-8")


@pytest.fixture(scope="module")
def fits(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("report")
    sim, fit, paper = tmp / "sim", tmp / "fit", tmp / "fitpaper"
    assert main(["simulate", "--duration", "60", "--fps", "30", "--seed", "3", "--out", str(sim)]) == 0
    _write_video_and_sidecar(sim)
    card = _quick_card(tmp)
    assert main(["fit", str(sim / "tracks.csv"), "--model", str(card), "--no-progress", "--out", str(fit)]) == 0
    assert main(["fit", str(sim / "tracks.csv"), "--method", "paper", "--out", str(paper)]) == 0
    return SimpleNamespace(tmp=tmp, sim=sim, fit=fit, paper=paper)


@pytest.fixture(scope="module")
def report(fits):
    out = fits.tmp / "rep"
    assert main(["report", str(fits.fit), "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def paper_report(fits):
    out = fits.tmp / "rep_paper"
    assert main(["report", str(fits.paper), "--out", str(out)]) == 0
    return out


class _Page(HTMLParser):
    """Section ids, image sources, and table cells (text, data-key, data-value) by table id."""

    def __init__(self):
        super().__init__()
        self.sections, self.images, self.links, self.tables = [], [], [], {}
        self._table = self._row = self._cell = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "section":
            self.sections.append(a.get("id"))
        elif tag == "img":
            self.images.append(a["src"])
        elif tag in ("link", "script"):
            self.links.append(a.get("href") or a.get("src"))
        elif tag == "table":
            self._table = self.tables.setdefault(a.get("id"), [])
        elif tag == "tr" and self._table is not None:
            self._row = []
            self._table.append(self._row)
        elif tag in ("td", "th") and self._row is not None:
            self._cell = {"text": "", "key": a.get("data-key"), "value": a.get("data-value")}
            self._row.append(self._cell)

    def handle_endtag(self, tag):
        if tag in ("td", "th"):
            self._cell = None
        elif tag == "table":
            self._table = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell["text"] += data


def _parse(index: Path) -> _Page:
    page = _Page()
    page.feed(index.read_text(encoding="utf-8"))
    return page


def _check_png(path: Path) -> None:
    import matplotlib.image as mpimg

    assert path.read_bytes()[:8] == PNG_SIGNATURE, path
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[0] > 100 and img.shape[1] > 100, (path, img.shape)
    assert float(np.std(img)) > 0.01, f"{path} is blank"


def test_report_has_every_section_and_valid_images(report):
    page = _parse(report / "index.html")
    assert page.sections == list(SECTIONS)
    assert not [x for x in page.links if x], "the page must not load stylesheets or scripts"
    assert len(page.images) >= 9
    assert "figures/input_first_frame.png" in page.images  # the sidecar's video
    for src in page.images:
        assert not re.match(r"(?i)^(https?:)?//", src), src
        _check_png(report / src)
    assert json.loads((report / "summary.json").read_text()) == json.loads((report.parent / "fit" / "summary.json").read_text())
    html = (report / "index.html").read_text(encoding="utf-8")
    assert "http://" not in html and "https://" not in html


def test_table_numbers_equal_summary(report, fits):
    from vida_bayes.report.sections import fmt

    summary = json.loads((fits.fit / "summary.json").read_text())
    rows = _parse(report / "index.html").tables["table-parameters"]
    header = [c["text"] for c in rows[0]]
    assert header[:5] == ["quantity", "units", "median", "5 %", "95 %"]
    body = {r[0]["text"]: r for r in rows[1:]}
    assert set(body) == set(summary["parameters"])
    for name, s in summary["parameters"].items():
        cells = {c["key"]: c for c in body[name] if c["key"]}
        for key in ("q50", "q05", "q95", "mean", "sd", "r_hat", "ess_bulk"):
            c = cells[key]
            if s[key] is None:
                assert c["value"] == "" and c["text"] == "–"
                continue
            assert float(c["value"]) == s[key], (name, key)  # exactly summary.json's number
            if key != "ess_bulk":
                assert c["text"] == fmt(s[key]), (name, key)
        assert float(cells["paper"]["value"]) == summary["paper"][name] if name in summary["paper"] else True
        # 25/75 % from the draws: between the 5 and 95 % and around the median
        if s["sd"]:
            q25, q75 = float(cells["q25"]["value"]), float(cells["q75"]["value"])
            assert s["q05"] <= q25 <= s["q50"] <= q75 <= s["q95"]


def test_no_warning_box_unless_a_diagnostic_fails(report, fits):
    summary = json.loads((fits.fit / "summary.json").read_text())
    html = (report / "index.html").read_text(encoding="utf-8")
    if summary["warnings"]:
        assert 'id="warnings"' in html
        for w in summary["warnings"]:
            assert w.replace("'", "&#39;").replace(">", "&gt;").replace("<", "&lt;") in html or w in html


def test_warnings_are_shown_at_the_top(fits, tmp_path):
    bad = tmp_path / "fit"
    shutil.copytree(fits.fit, bad)
    s = json.loads((bad / "summary.json").read_text())
    s["parameters"]["gamma"]["r_hat"] = 1.2
    s["sampler"]["cap_hit"] = True
    s["sampler"]["walkers_excluded"] = [3]
    s["warnings"] = ["the posterior of gamma is 90% as wide as its prior: the data hardly constrain it"]
    (bad / "summary.json").write_text(json.dumps(s))
    out = tmp_path / "rep"
    assert main(["report", str(bad), "--out", str(out)]) == 0
    html = (out / "index.html").read_text(encoding="utf-8")
    box = html[html.index('id="warnings"') : html.index("</div>", html.index('id="warnings"'))]
    assert html.index('id="warnings"') < html.index('<section id="input"')
    assert "r_hat of gamma is 1.200" in box
    assert "step cap" in box and "walkers [3]" in box and "as wide as its prior" in box


def test_model_check_section_shows_the_check(report, fits):
    crit = json.loads((fits.fit / "summary.json").read_text())["criticism"]
    page = _parse(report / "index.html")
    assert "figures/criticism.png" in page.images
    _check_png(report / "figures" / "criticism.png")
    rows = page.tables["table-criticism"]
    body = {r[0]["text"]: r for r in rows[1:]}
    assert set(crit["p_values"]) < set(body)
    for name, p in crit["p_values"].items():
        assert float(next(c for c in body[name] if c["key"] == "p")["value"]) == p
    combined = next(c for c in rows[-1] if c["key"] == "p")
    assert float(combined["value"]) == crit["p_value"]
    html = (report / "index.html").read_text(encoding="utf-8")
    section = html[html.index('<section id="criticism"') : html.index("</section>", html.index('<section id="criticism"'))]
    assert ("departs from the card" in section) == crit["misfit"]


def test_misfit_warning_shows_in_the_box_and_the_section(fits, tmp_path):
    bad = tmp_path / "fit"
    shutil.copytree(fits.fit, bad)
    s = json.loads((bad / "summary.json").read_text())
    s["criticism"].update(p_value=0.0, misfit=True)
    warning = "model misfit: the periodogram departs from the card's model more than its posterior predicts (test)"
    s["warnings"] = [warning]
    (bad / "summary.json").write_text(json.dumps(s))
    out = tmp_path / "rep"
    assert main(["report", str(bad), "--out", str(out)]) == 0
    html = (out / "index.html").read_text(encoding="utf-8")
    box = html[html.index('id="warnings"') : html.index("</div>", html.index('id="warnings"'))]
    assert "model misfit: the periodogram departs from the card&#39;s model" in box
    section = html[html.index('<section id="criticism"') :]
    assert "departs from the card&#39;s model more than its posterior predicts (p &lt; " in section


def test_a_fit_folder_without_the_residuals_table_still_reports(fits, tmp_path):
    old = tmp_path / "fit"
    shutil.copytree(fits.fit, old)
    (old / "criticism.csv").unlink()
    out = tmp_path / "rep"
    assert main(["report", str(old), "--out", str(out)]) == 0
    page = _parse(out / "index.html")
    assert "criticism" in page.sections and "figures/criticism.png" not in page.images
    assert "holds no criticism.csv" in (out / "index.html").read_text(encoding="utf-8")


def test_paper_method_report(paper_report):
    page = _parse(paper_report / "index.html")
    assert page.sections == list(PAPER_SECTIONS)
    for src in page.images:
        _check_png(paper_report / src)
    rows = page.tables["table-parameters"]
    assert [c["text"] for c in rows[0]] == ["quantity", "units", "estimate"]


def test_phenomenon_registry():
    from vida_bayes.report import sections as SEC

    ctx = SimpleNamespace(summary={"parameters": {}})
    assert SEC.phenomenon_section(ctx) is None  # no phenomenon: nothing
    ctx.summary["phenomenon"] = {"kind": "test_kind_unregistered"}
    note = SEC.phenomenon_section(ctx)
    assert "no report section is registered" in note.notes[0]
    try:
        @SEC.register_phenomenon("test_kind")
        def _section(c):
            return SEC.Section("phenomenon", "The wind", ["V = 3 m/s.", "Gusty."])

        ctx.summary["phenomenon"] = {"kind": "test_kind"}
        assert SEC.phenomenon_section(ctx).title == "The wind"
    finally:
        SEC.PHENOMENON_SECTIONS.pop("test_kind", None)


def _one_line_error(capsys, argv, out: Path, needle: str):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("vida report: error:"), err
    assert needle in err, err
    assert not out.exists()
    assert not list(out.parent.glob(f".{out.name}.*")), "staging folder left behind"


def test_bad_inputs(fits, tmp_path, capsys):
    out = tmp_path / "out"
    empty = tmp_path / "empty"
    empty.mkdir()
    _one_line_error(capsys, ["report", str(empty), "--out", str(out)], out, "not a fit folder")
    _one_line_error(capsys, ["report", str(tmp_path / "nope"), "--out", str(out)], out, "not a folder")

    newer = tmp_path / "newer"
    shutil.copytree(fits.fit, newer)
    s = json.loads((newer / "summary.json").read_text())
    s["format_version"] = 99
    (newer / "summary.json").write_text(json.dumps(s))
    _one_line_error(capsys, ["report", str(newer), "--out", str(out)], out, "newer")

    other = tmp_path / "other"
    shutil.copytree(fits.fit, other)
    import arviz as az

    az.from_dict(posterior={"mu": np.zeros((2, 10))}).to_netcdf(str(other / "posterior.nc"))
    _one_line_error(capsys, ["report", str(other), "--out", str(out)], out, "not written by vida_bayes")

    moved = tmp_path / "moved"
    shutil.copytree(fits.fit, moved)
    s = json.loads((moved / "summary.json").read_text())
    s["input"]["path"] = str(tmp_path / "gone" / "tracks.csv")
    (moved / "summary.json").write_text(json.dumps(s))
    _one_line_error(capsys, ["report", str(moved), "--out", str(out)], out, "no longer exists")


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync", "--hide-scrollbars"]
CHECK = """<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var bad = imgs.filter(function (i) { return !i.complete || i.naturalWidth === 0; });
  document.body.setAttribute('data-n-images', imgs.length);
  document.body.setAttribute('data-broken', bad.map(function (i) { return i.getAttribute('src'); }).join(' ') || 'none');
});
</script></body>"""


def _chromium(args, timeout=90):
    with tempfile.TemporaryDirectory() as profile:
        return subprocess.run([CHROMIUM, *FLAGS, f"--user-data-dir={profile}", *args],
                              capture_output=True, text=True, timeout=timeout)


def test_renders_in_headless_chromium(report, tmp_path):
    if CHROMIUM is None:
        pytest.skip("Chromium is not installed (apt-get install chromium): the headless render check was skipped")
    import matplotlib.image as mpimg

    shot = tmp_path / "page.png"
    res = _chromium([f"--screenshot={shot}", "--window-size=1280,4000", (report / "index.html").as_uri()])
    assert shot.is_file(), res.stderr[-2000:]
    img = mpimg.imread(shot)
    assert img.shape[:2] == (4000, 1280)
    assert float(np.std(img[..., :3])) > 0.05, "blank render"
    # broken images: a copy of the page with a small load-time check, read back with --dump-dom
    probe = report / "_probe.html"
    probe.write_text((report / "index.html").read_text(encoding="utf-8").replace("</body>", CHECK), encoding="utf-8")
    try:
        dom = _chromium(["--virtual-time-budget=5000", "--dump-dom", probe.as_uri()]).stdout
    finally:
        probe.unlink()
    m = re.search(r'data-n-images="(\d+)"[^>]*data-broken="([^"]*)"', dom)
    assert m, dom[-1000:]
    assert int(m.group(1)) >= 9
    assert m.group(2) == "none", f"broken images: {m.group(2)}"

"""The built report in headless Chromium at 1400 px (marked slow): what a reader sees.

A copy of the repository with the shipped logs runs ``snakemake --cores 2 report``; then Chromium
(the Debian package; ``.ci/run`` installs it) loads the report and checks:

- no element is wider than the viewport (wide tables scroll inside their own box), none clips its text;
- no ``&lt;``/``&gt;`` (double-escaped markup) in the text;
- every figure has a title that is visible when its section and tab are open;
- the default view (sections open or collapsed as built) is under 15 000 px tall;
- every table's CSV link points to a file in results/tables, and every CSV there is linked.

No browser driver is needed: a copy of the report gets a small script that measures the page after
it has loaded (images decoded) and writes the numbers as JSON into ``<pre id="rigenergy-measure">``,
and ``chromium --dump-dom`` prints the DOM after a fixed virtual-time budget. Screenshots (the
default view and everything open) are written with ``--screenshot`` next to the copy, and to
``$RIGENERGY_SCREENSHOTS`` when set. As a script, ``python tests/workflow/test_browser.py
reports/report.html OUTDIR`` prints the measurements and writes the screenshots to OUTDIR.
"""


from __future__ import annotations

import html
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

WIDTH = 1400
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--hide-scrollbars",
         "--force-device-scale-factor=1")

#: Measures the page in one state: its height and width, elements that stick out of the viewport
#: (outside a box that scrolls), boxes that clip their content, the figures' titles, escaped markup.
MEASURE_JS = r"""
(function () {
  function scrolls(el) {
    for (let p = el.parentElement; p && p !== document.body; p = p.parentElement) {
      const o = getComputedStyle(p).overflowX;
      if (o === 'auto' || o === 'scroll') return true;
    }
    return false;
  }
  function name(el) {
    return el.tagName.toLowerCase() + (el.id ? '#' + el.id : '') +
      (el.className && typeof el.className === 'string' ? '.' + el.className.trim().split(/\s+/).join('.') : '') +
      ' "' + (el.textContent || '').trim().slice(0, 40) + '"';
  }
  function state() {
    const vw = document.documentElement.clientWidth;
    const wide = [], clipped = [], figures = [];
    for (const el of document.body.querySelectorAll('*')) {
      const r = el.getBoundingClientRect();
      if (r.width === 0 && r.height === 0) continue;
      if ((r.right > vw + 1 || r.left < -1) && !scrolls(el)) wide.push(name(el));
      const s = getComputedStyle(el);
      if ((s.overflowX === 'hidden' || s.overflowX === 'clip') && el.scrollWidth > el.clientWidth + 1) clipped.push(name(el));
    }
    for (const f of document.querySelectorAll('figure')) {
      const r = f.getBoundingClientRect();
      const t = f.querySelector('figcaption .figure-title');
      const tr = t ? t.getBoundingClientRect() : null;
      figures.push({id: f.id || '', shown: r.height > 0, title: t ? t.textContent.trim() : '',
                    title_visible: !!(tr && tr.height > 0 && tr.width > 0 && tr.right <= vw + 1 && tr.left >= -1)});
    }
    return {viewport: vw, height: document.documentElement.scrollHeight, scroll_width: document.documentElement.scrollWidth,
            wide: wide.slice(0, 50), n_wide: wide.length, clipped: clipped.slice(0, 50), figures: figures};
  }
  const out = {default: state()};
  const text = document.body.innerText;
  out.escaped_markup = (text.match(/&(lt|gt|amp);/g) || []).length;
  out.escaped_context = (text.match(/.{0,40}&(lt|gt|amp);.{0,40}/g) || []).slice(0, 5);
  document.querySelectorAll('details').forEach(d => { d.open = true; });
  document.body.classList.add('show-all');
  out.all_open = state();
  document.querySelectorAll('details').forEach(d => { d.open = d.hasAttribute('data-default-open'); });
  document.body.classList.remove('show-all');
  const pre = document.createElement('pre');
  pre.id = 'rigenergy-measure';
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
})();
"""

#: Opens every section and shows every tab (for the screenshot of the whole content).
OPEN_ALL_JS = "document.querySelectorAll('details').forEach(d => { d.open = true; }); document.body.classList.add('show-all');"


def chromium() -> str | None:
    """The Chromium executable, or None."""
    for name in ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable"):
        found = shutil.which(name)
        if found:
            return found
    return None


def _with_script(html: str, js: str) -> str:
    tag = f"<script>window.addEventListener('load', function () {{ {js} }});</script>"
    return html.replace("</body>", tag + "</body>", 1) if "</body>" in html else html + tag


def _run(exe: str, args: list[str], profile: Path, timeout: float = 180) -> subprocess.CompletedProcess:
    return subprocess.run([exe, *FLAGS, f"--user-data-dir={profile}", *args], capture_output=True, text=True,
                          timeout=timeout, check=False)


def measure(report: Path, exe: str | None = None, tmp: Path | None = None) -> dict:
    """The measurements of ``report`` at 1400 px: default view, and with every section and tab open."""
    exe = exe or chromium()
    tmp = Path(tmp or tempfile.mkdtemp(prefix="rigenergy-browser-"))
    page = tmp / "measure.html"
    page.write_text(_with_script(Path(report).read_text(encoding="utf-8"), MEASURE_JS), encoding="utf-8")
    proc = _run(exe, ["--dump-dom", "--virtual-time-budget=15000", f"--window-size={WIDTH},1000", page.as_uri()],
                tmp / "profile-measure")
    m = re.search(r'<pre id="rigenergy-measure">(.*?)</pre>', proc.stdout, re.S)
    if not m:
        raise RuntimeError(f"no measurement from Chromium (exit {proc.returncode}): {proc.stderr[-2000:]}")
    return json.loads(html.unescape(m.group(1)))


def screenshot(report: Path, out: Path, height: int, *, open_all: bool = False, exe: str | None = None,
               tmp: Path | None = None) -> Path:
    """A PNG of ``report`` at 1400 px wide and ``height`` px tall (the default view, or everything open)."""
    exe = exe or chromium()
    tmp = Path(tmp or tempfile.mkdtemp(prefix="rigenergy-browser-"))
    page = tmp / ("open.html" if open_all else "default.html")
    text = Path(report).read_text(encoding="utf-8")
    page.write_text(_with_script(text, OPEN_ALL_JS) if open_all else text, encoding="utf-8")
    out = Path(out)
    _run(exe, [f"--screenshot={out}", "--virtual-time-budget=15000", f"--window-size={WIDTH},{int(height)}",
               page.as_uri()], tmp / f"profile-{out.stem}")
    if not out.is_file():
        raise RuntimeError(f"Chromium wrote no screenshot {out}")
    return out


# ----------------------------------------------------------------------------- the test

MAX_HEIGHT_PX = 15000


@pytest.fixture(scope="module")
def built_report(shipped_build) -> Path:
    """A copy of the repository (shipped logs, default profile) in which the report was built
    (``snakemake --cores 2 report``; the session's ``shipped_build``, which these tests only read)."""
    if chromium() is None:
        pytest.skip("chromium is not installed (apt-get install chromium; .ci/run does)")
    return shipped_build


def _shots_dir(repo: Path) -> Path:
    out = Path(os.environ.get("RIGENERGY_SCREENSHOTS") or repo / "screenshots")
    out.mkdir(parents=True, exist_ok=True)
    return out


def test_report_reads_well_in_chromium_at_1400_px(built_report):
    report = built_report / "reports" / "report.html"
    shots = _shots_dir(built_report)
    m = measure(report, tmp=shots)
    default, opened = m["default"], m["all_open"]
    assert default["viewport"] == WIDTH
    for state in (default, opened):
        assert state["scroll_width"] <= state["viewport"], f"the page scrolls sideways: {state['scroll_width']} px"
        assert state["n_wide"] == 0, f"elements wider than the viewport: {state['wide']}"
        assert not state["clipped"], f"boxes that clip their content: {state['clipped']}"
    assert m["escaped_markup"] == 0, f"double-escaped markup in the text: {m['escaped_context']}"
    figures = opened["figures"]
    assert len(figures) >= 20
    untitled = [f["id"] for f in figures if not (f["title"] and f["title_visible"])]
    assert not untitled, f"figures without a visible title: {untitled}"
    shown = [f for f in default["figures"] if f["shown"]]
    assert shown and all(f["title_visible"] for f in shown)
    assert default["height"] < MAX_HEIGHT_PX, f"default view {default['height']} px tall"
    assert opened["height"] > default["height"]  # the collapsed sections hold content
    for name, height, open_all in (("default", default["height"], False), ("open", opened["height"], True)):
        png = screenshot(report, shots / f"report_{name}.png", min(height, 16000), open_all=open_all, tmp=shots)
        assert png.stat().st_size > 10_000


def test_every_report_table_is_a_linked_csv(built_report):
    html_text = (built_report / "reports" / "report.html").read_text(encoding="utf-8")
    linked = set(re.findall(r'href="\.\./results/tables/([\w-]+)\.csv"', html_text))
    on_disk = {p.stem for p in (built_report / "results" / "tables").glob("*.csv")}
    assert len(linked) >= 15
    assert linked == on_disk
    for name in on_disk:
        header = (built_report / "results" / "tables" / f"{name}.csv").read_text(encoding="utf-8").splitlines()[0]
        assert header, name
    header = (built_report / "results" / "tables" / "simulation_runs.csv").read_text(encoding="utf-8").splitlines()[0]
    assert "Battery energy [kWh]" in header


def main(argv=None) -> int:  # pragma: no cover - a tool for looking at the report
    argv = sys.argv[1:] if argv is None else argv
    report, outdir = Path(argv[0]), Path(argv[1])
    outdir.mkdir(parents=True, exist_ok=True)
    m = measure(report, tmp=outdir)
    print(json.dumps({k: (v if not isinstance(v, dict) else {kk: vv for kk, vv in v.items() if kk != "figures"})
                      for k, v in m.items()}, indent=1))
    screenshot(report, outdir / "default.png", min(m["default"]["height"], 16000), tmp=outdir)
    screenshot(report, outdir / "open.png", min(m["all_open"]["height"], 16000), open_all=True, tmp=outdir)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

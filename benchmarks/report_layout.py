"""A run's report.html as a reader sees it: headless Chromium at a window width,
the page's width against the window's (no horizontal overflow), and the text
searched for Markdown that was not rendered; a screenshot beside.

    python benchmarks/report_layout.py RUN_DIR [--width 1400] [--screenshot FILE]

Needs Chromium (Debian: `apt-get install chromium`); exits 1 when the page
overflows or shows Markdown syntax.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

PROBE = """<script>
// bold, code, links, headings left as Markdown (the stars of significance are content)
const MARKDOWN = /\\*\\*[A-Za-z][^*\\n]*\\*\\*|`[^`\\n]+`|\\]\\([^)]+\\)|^#{1,6} /gm;
window.addEventListener('load', () => {
  const text = document.body.innerText;
  const wide = [...document.querySelectorAll('body *')]
    .filter(e => e.getBoundingClientRect().right > window.innerWidth + 1)
    .map(e => e.tagName.toLowerCase()).slice(0, 10);
  const probe = document.createElement('pre');
  probe.id = 'layout-probe';
  probe.textContent = JSON.stringify({
    page: document.documentElement.scrollWidth, window: window.innerWidth,
    height: document.documentElement.scrollHeight, wide: wide,
    markdown: (text.match(MARKDOWN) || []).slice(0, 10),
    images: [...document.images]
      .map(i => [i.naturalWidth, Math.round(i.getBoundingClientRect().width)]),
  });
  document.body.appendChild(probe);
});
</script>"""

FLAGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
    "--disable-background-networking", "--disable-component-update", "--disable-sync",
]  # fmt: skip


def chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return name
    sys.exit("report_layout: no Chromium found (apt-get install chromium)")


def measure(page: Path, width: int, screenshot: Path | None) -> dict:
    browser = chromium()
    with tempfile.TemporaryDirectory() as tmp:
        probe = Path(tmp) / "report.html"
        html = page.read_text()
        probe.write_text(
            html.replace("</body>", PROBE + "</body>") if "</body>" in html else html + PROBE
        )
        common = [browser, *FLAGS, f"--user-data-dir={tmp}/profile", f"--window-size={width},1000"]
        dom = subprocess.run(
            [*common, "--virtual-time-budget=5000", "--dump-dom", probe.as_uri()],
            capture_output=True, text=True, timeout=120,
        ).stdout  # fmt: skip
        if screenshot:
            shot = f"--screenshot={screenshot.resolve()}"
            subprocess.run(
                [*common, shot, page.resolve().as_uri()], capture_output=True, timeout=120
            )
    m = re.search(r'<pre id="layout-probe">(.*?)</pre>', dom, re.S)
    if m is None:
        sys.exit("report_layout: the page did not load in Chromium")
    return json.loads(m.group(1).replace("&quot;", '"').replace("&amp;", "&"))


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run_dir", help="a run folder with report.html")
    p.add_argument("--width", type=int, default=1400, help="window width, px")
    p.add_argument("--screenshot", help="also save a screenshot (PNG) of the page's top")
    args = p.parse_args()
    page = Path(args.run_dir) / "report.html"
    shot = Path(args.screenshot) if args.screenshot else None
    r = measure(page, args.width, shot)
    overflow = r["page"] > r["window"]
    shown = max((w for _, w in r["images"]), default=0)
    natural = max((n for n, _ in r["images"]), default=0)
    print(f"{page}: page {r['page']} px wide in a {r['window']} px window "
          f"({'overflows' if overflow else 'fits'}), {r['height']} px tall; "
          f"{len(r['images'])} figures, widest shown {shown} px of natural {natural} px; "
          f"Markdown left in the text: {r['markdown'] or 'none'}")  # fmt: skip
    if r["wide"]:
        print(f"  elements past the window's edge: {', '.join(r['wide'])}")
    return 1 if overflow or r["markdown"] else 0


if __name__ == "__main__":
    sys.exit(main())

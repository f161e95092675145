#!/usr/bin/env python3
"""rapid report pages opened in a real browser (headless Debian Chromium).

For each report kind (sweep trial, aborted trial, spin-down calibration, lot) the page is
produced by the real `rapid`, loaded by Chromium, and its DOM (--dump-dom: what the browser
parsed, not our text) and screenshot are checked:
  * the parameter table holds the r that `rapid run --json` printed;
  * the Fig. 5.5 SVG has two series whose point counts match the caption (after decimation);
  * every chart kind is there, with its axis labels and units;
  * a motor whose model and serial contain "</script><b>" shows them as text, adds no element;
  * the screenshot is not blank (enough non-white pixels, several colours).
Then a 600,000-row trial: its report stays under 5 MB and is drawn decimated.

usage: browser_test.py RAPID SOURCE_DIR WORK_DIR [--keep-screenshots DIR]
"""

import glob
import json
import math
import os
import re
import shutil
import subprocess
import sys
from html.parser import HTMLParser

from PIL import Image

RAPID, SOURCE, WORK = (os.path.abspath(a) for a in sys.argv[1:4])
KEEP = sys.argv[5] if len(sys.argv) > 5 and sys.argv[4] == "--keep-screenshots" else None
EVIL = "EV</script><b>bold</b>1"
CHROMIUM = shutil.which("chromium")
failures = []


def check(ok, what):
    if not ok:
        failures.append(what)
        print("FAIL:", what)


def rapid(*args, expect=0):
    p = subprocess.run([RAPID, *args], cwd=WORK, capture_output=True, text=True)
    if p.returncode != expect:
        sys.exit(f"rapid {' '.join(args)}: exit {p.returncode}, expected {expect}\n{p.stderr}")
    return p


def browser(*args):
    return subprocess.run([CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu",
                           "--disable-background-networking", *args],
                          capture_output=True, text=True, timeout=120)


class Dom(HTMLParser):
    """The elements of a page with their attributes, the text under each <svg> and <table>."""

    def __init__(self):
        super().__init__()
        self.elements = []  # (tag, attrs, enclosing svg id, enclosing table id)
        self.text = []
        self.svg = None
        self.table = None
        self.table_rows = {}  # table id -> list of rows of cell texts
        self.cell = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "svg":
            self.svg = a.get("id")
        if tag == "table":
            self.table = a.get("id")
            self.table_rows.setdefault(self.table, [])
        if tag == "tr" and self.table is not None:
            self.table_rows[self.table].append([])
        if tag in ("td", "th"):
            self.cell = ""
        self.elements.append((tag, a, self.svg, self.table))

    def handle_endtag(self, tag):
        if tag == "svg":
            self.svg = None
        if tag == "table":
            self.table = None
        if tag in ("td", "th") and self.cell is not None and self.table is not None:
            self.table_rows[self.table][-1].append(self.cell)
            self.cell = None

    def handle_data(self, data):
        self.text.append(data)
        if self.cell is not None:
            self.cell += data

    def svgs(self):
        return {a.get("id") for t, a, _, _ in self.elements if t == "svg"}

    def series(self, svg_id):
        return [a for t, a, s, _ in self.elements
                if s == svg_id and t == "polyline" and a.get("class") == "series"]

    def all_text(self):
        return "".join(self.text)


def open_page(html, name):
    """Loads `html` in Chromium: its DOM, and a screenshot checked for content."""
    url = "file://" + os.path.abspath(html)
    dom_run = browser("--dump-dom", url)
    check(dom_run.returncode == 0 and "<svg" in dom_run.stdout, f"{name}: Chromium dumped no DOM")
    dom = Dom()
    dom.feed(dom_run.stdout)
    png = os.path.join(WORK, name + ".png")
    shot = browser("--window-size=1100,1500", "--hide-scrollbars", f"--screenshot={png}", url)
    check(shot.returncode == 0 and os.path.exists(png), f"{name}: no screenshot")
    if os.path.exists(png):
        img = Image.open(png).convert("RGB")
        pixels = list(img.getdata())
        inked = sum(1 for p in pixels if min(p) < 200)
        colours = {(p[0] // 32, p[1] // 32, p[2] // 32) for p in pixels if min(p) < 200}
        check(inked > 0.02 * len(pixels), f"{name}: screenshot nearly blank ({inked} inked pixels)")
        check(len(colours) >= 4, f"{name}: screenshot has only {len(colours)} colours")
        if KEEP:
            shutil.copy(png, os.path.join(KEEP, f"report-{name}.png"))
    # Text from data never becomes markup: no <b>, no <script> in any report.
    check(not any(t in ("b", "script") for t, *_ in dom.elements), f"{name}: markup from data")
    return dom


def series_matches_caption(dom, svg_id, html_text):
    series = dom.series(svg_id)
    caption = re.search(r'data-chart="%s">(.*?)</p>' % re.escape(svg_id), html_text, re.S)
    drawn = [int(n) for n in re.findall(r'class="drawn">(\d+)<', caption.group(1))] if caption else []
    counts = [int(a["data-points"]) for a in series]
    actual = [len(a["points"].split()) for a in series]
    check(counts == drawn and counts == actual,
          f"{svg_id}: series points {actual}, data-points {counts}, caption {drawn}")
    return series, counts


os.makedirs(WORK, exist_ok=True)
for f in glob.glob(os.path.join(WORK, "*")):
    if os.path.isfile(f):
        os.remove(f)
db = os.path.join(WORK, "report.db")
fixtures = os.path.join(SOURCE, "fixtures")
if CHROMIUM is None:
    sys.exit("chromium not found: scripts/install-deps.sh installs it")

# A motor whose name would be markup.
motor = json.load(open(os.path.join(fixtures, "motors", "maxon-amax22-64.json")))
motor["model"] = "Evil </script><b>bold</b> 64:1"
json.dump(motor, open(os.path.join(WORK, "evil.json"), "w"))

# 1. A sweep trial, stored by `rapid run`, reported from the store.
run = json.loads(rapid("run", "--motor", "evil.json", "--serial", EVIL, "--bolts", "4",
                       "--duration", "20", "--out", "t.csv", "--db", db, "--json").stdout)
r_json = run["identification"]["r_ohm"]
trial_id = run["stored"]["trial_id"]
rapid("report", "--trial", str(trial_id), "--db", db, "--out", "trial.html")
html = open(os.path.join(WORK, "trial.html")).read()
dom = open_page(os.path.join(WORK, "trial.html"), "trial")
rows = dom.table_rows.get("parameters", [])
r_row = [row for row in rows if row and row[0] == "r"]
check(r_row and math.isclose(float(r_row[0][1]), r_json, rel_tol=1e-7),
      f"trial: r in the table {r_row} is not --json's {r_json}")
for svg in ("fig-5-5", "fig-5-6", "residual-voltage", "histogram-voltage", "residual-torque",
            "histogram-torque", "input-duty", "input-voltage", "current", "speed",
            "acceleration"):
    check(svg in dom.svgs(), f"trial: no chart {svg}")
series, counts = series_matches_caption(dom, "fig-5-5", html)
rows_in_trial = sum(1 for line in open(os.path.join(WORK, "t.csv")) if line[0].isdigit())
check(len(series) == 2 and all(0 < c <= rows_in_trial for c in counts),
      f"trial: Fig. 5.5 has {len(series)} series of {counts} points ({rows_in_trial} rows)")
check("shades" in {a.get("class") for t, a, s, _ in dom.elements if s == "fig-5-5"},
      "trial: Fig. 5.5 shades no excluded samples")
text = dom.all_text()
check("time t [s]" in text and "voltage [V]" in text and "torque [N*m]" in text,
      "trial: axis labels with units missing")
check(EVIL in text and motor["model"] in text, "trial: the motor's name is not shown as text")

# 2. An aborted trial: the report is written, exit 4, with the reason and the raw signals.
aborted = json.loads(rapid("run", "--motor", "maxon-amax22-64", "--serial", "AB-1", "--bolts",
                           "4", "--duration", "20", "--max-current", "0.05", "--out", "ab.csv",
                           "--db", db, "--json", expect=6).stdout)
check(aborted["stored"] is not None and aborted["aborted"] is not None,
      "aborted run: not stored as aborted")
rapid("report", "--trial", str(aborted["stored"]["trial_id"]), "--db", db, "--out",
      "refused.html", expect=4)
dom = open_page(os.path.join(WORK, "refused.html"), "refused")
check(any(t == "div" and a.get("id") == "refused" for t, a, *_ in dom.elements),
      "refused: no reason box")
check("current limit" in dom.all_text() and "What to change" in dom.all_text(),
      "refused: the reason or the advice is missing")
for svg in ("input-duty", "current", "speed"):
    check(svg in dom.svgs(), f"refused: no raw-signal chart {svg}")

# 3. A spin-down calibration, stored by `rapid spindown`.
spin = rapid("spindown", *sorted(glob.glob(os.path.join(fixtures, "spindown", "*.csv"))),
             "--db", db, "--out", "rig.json").stdout
rig_id = re.search(r"rig calibration (\d+)", spin).group(1)
rapid("report", "--rig-calibration", rig_id, "--db", db, "--out", "spindown.html")
dom = open_page(os.path.join(WORK, "spindown.html"), "spindown")
jb = json.load(open(os.path.join(WORK, "rig.json")))["jb_kgm2"]
rig_rows = dom.table_rows.get("rig", [])
check(any(row[0] == "J_B" and math.isclose(float(row[1]), jb, rel_tol=1e-5) for row in rig_rows),
      f"spindown: J_B {jb} not in the table {rig_rows}")
coasts = dom.series("fig-2-1")
check(len(coasts) == 12, f"spindown: {len(coasts)} series in Fig. 2.1, expected 6 trials + 6 fits")
check("slope-vs-inertia" in dom.svgs(), "spindown: no slope-vs-inertia chart")

# 4. A lot (the evil trial in it too), with a spec line.
rapid("batch", "--lot", "L<b>1", "--db", db, *sorted(glob.glob(os.path.join(fixtures, "trials", "*.csv"))),
      os.path.join(WORK, "t.csv"))
rapid("report", "--lot", "L<b>1", "--db", db, "--out", "lot.html", "--spec",
      os.path.join(fixtures, "motors", "maxon-amax22-64.json"))
dom = open_page(os.path.join(WORK, "lot.html"), "lot")
for key in ("r_ohm", "k_nm_per_a", "b_nm_s"):
    check(f"lot-{key}" in dom.svgs(), f"lot: no strip plot for {key}")
check(any(t == "line" and a.get("class") == "ref" and s == "lot-r_ohm"
          for t, a, s, _ in dom.elements), "lot: no spec line")
check(EVIL in dom.all_text() and "L<b>1" in dom.all_text(), "lot: names not shown as text")
check("lot-summary" in dom.table_rows, "lot: no summary table")

# 4b. A lot of 500 motors, written through the store API (report_synthetic_lot, no fits): the
# report must stay readable: a distribution view per quantity (not 500 labelled columns), only
# a few outliers named and their labels apart, bounded tables, under 5 MB.
maker = os.environ.get("RAPID_SYNTHETIC_LOT")
check(maker is not None, "RAPID_SYNTHETIC_LOT is not set (ctest sets it)")
if maker:
    lot_db = os.path.join(WORK, "lot500.db")
    subprocess.run([maker, lot_db, "L500", "500", "7"], check=True, capture_output=True)
    rapid("report", "--lot", "L500", "--db", lot_db, "--out", "lot500.html")
    size = os.path.getsize(os.path.join(WORK, "lot500.html"))
    check(size < 5e6, f"lot500: report is {size} bytes")
    dom = open_page(os.path.join(WORK, "lot500.html"), "lot500")
    for key in ("r_ohm", "k_nm_per_a", "je_kgm2", "b_nm_s", "cm_nm"):
        svg = f"lot-{key}"
        check(svg in dom.svgs(), f"lot500: no chart for {key}")
        texts = [a for t, a, s, _ in dom.elements if s == svg and t == "text"]
        named = [a for a in texts if a.get("fill") == "#d62728"]
        check(len(texts) <= 40, f"lot500: {svg} has {len(texts)} text labels (per-motor labels?)")
        check(len(named) <= 8, f"lot500: {svg} names {len(named)} outliers")
        for i, a in enumerate(named):
            for b in named[i + 1:]:
                dx = abs(float(a["x"]) - float(b["x"]))
                dy = abs(float(a["y"]) - float(b["y"]))
                check(dx >= 60 or dy >= 11, f"lot500: {svg} outlier labels overlap: {a} {b}")
        points = [int(a["data-points"]) for t, a, s, _ in dom.elements
                  if s == svg and a.get("class") == "series"]
        check(points == [500], f"lot500: {svg} series {points}, expected the 500 motor means")
    # The injected outliers (report_synthetic_lot): r of SYN-017, b of SYN-233, c_M of SYN-401.
    outliers = dom.table_rows.get("outliers", [])
    for serial, quantity in (("SYN-017", "r"), ("SYN-233", "b"), ("SYN-401", "c_M")):
        check(any(row and row[0] == serial and row[1].startswith(quantity + " ") for row in outliers),
              f"lot500: {serial} not in the outlier table for {quantity}")
    rows = sum(len(r) for r in dom.table_rows.values())
    check(rows <= 60, f"lot500: {rows} table rows on the page (not one per motor)")
    check("sorted by their mean" in dom.all_text(), "lot500: the distribution view is not said")
    print(f"lot500: {size} bytes, {rows} table rows")

# 5. 600,000 rows at 1 kHz (ten minutes): the report stays under 5 MB and says it decimated.
big = os.path.join(WORK, "big.csv")
with open(big, "w") as f:
    f.write("# rapid-trial: 1\n# trial_kind: sweep\n# motor: Synthetic 1:1\n# motor_serial: BIG\n"
            "# disc_bolts: 0\n# disc_nuts: 0\n# sample_rate_hz: 1000\n# encoder_cpr: 2500\n"
            "time_s,duty,supply_v,current_a,encoder_counts\n")
    r, k, J, b, c = 4.0, 0.36, 2e-3, 1e-3, 8e-3
    per_count = 2 * math.pi / 10000
    wa, wb = 2 * math.pi / 20, 2 * math.pi / 3  # rad/s: a slow and a faster swing
    for n in range(600000):
        t = n / 1000
        w = 8 * math.sin(wa * t) + 4 * math.sin(wb * t)
        a = 8 * wa * math.cos(wa * t) + 4 * wb * math.cos(wb * t)
        theta = 8 / wa * (1 - math.cos(wa * t)) + 4 / wb * (1 - math.cos(wb * t))
        i = (J * a + b * w + c * (1 if w > 0 else -1)) / k  # torque balance, eq. 2.10
        f.write(f"{t:.3f},{(r * i + k * w) / 9:.6f},9,{i:.5f},{round(theta / per_count)}\n")
p = subprocess.run([RAPID, "report", big, "--out", "big.html"], cwd=WORK, capture_output=True,
                   text=True)
check(p.returncode in (0, 4), f"big trial: exit {p.returncode}: {p.stderr}")
size = os.path.getsize(os.path.join(WORK, "big.html"))
check(size < 5e6, f"big trial: report is {size} bytes")
big_html = open(os.path.join(WORK, "big.html")).read()
check("decimated min/max per pixel column" in big_html, "big trial: decimation not stated")
counts = [int(n) for n in re.findall(r'data-points="(\d+)"', big_html)]
check(counts and max(counts) <= 4 * 666, f"big trial: up to {max(counts or [0])} points drawn")
print(f"big trial: {size} bytes, at most {max(counts or [0])} points per series")

if failures:
    sys.exit(f"{len(failures)} check(s) failed")
print("all report pages checked in Chromium")

"""`primo plan|drive --html` pages judged in headless Chromium (scripts/html/check.sh runs it).

For each case the page is written beside the samples file of the same run (`--out`), loaded
with `#selftest` and `--dump-dom`: the page moves its slider to the first, middle and last
sample and records the ego's pose and each obstacle's outline centre there. They must be the
samples file's positions and the scenario's obstacle poses interpolated here (to the page's
millimetre), the ego must move between the frames, no script error may occur, and a
screenshot of the page must not be blank.
"""

import argparse
import csv
import html
import json
import math
import re
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

from PIL import Image

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--disable-dev-shm-usage", "--enable-logging=stderr", "--v=0"]

# Only a hang guard, far above any load (a page loads and draws in 1-2 s; its self-test runs in
# the browser's virtual time, `--virtual-time-budget`, so no result depends on the wall clock).
HANG = 900

CASES = [
    # (command, scenario): a closed loop past a slower car, a selection round a moving truck, a
    # replay among recorded traffic.
    ("drive", "scenarios/overtaking.toml"),
    ("plan", "scenarios/select_lane_change.toml"),
    ("drive", "scenarios/ngsim/lane_change_008.toml"),
]


def pose_at(traj, hold, t):
    """The obstacle's pose at t: linear between its poses (the scenario's trajectory)."""
    if t < traj[0][0] or t > traj[-1][0]:
        if not hold:
            return None
        p = traj[0] if t < traj[0][0] else traj[-1]
        return p[1], p[2], p[3]
    for a, b in zip(traj, traj[1:]):
        if a[0] <= t <= b[0]:
            u = 0.0 if b[0] == a[0] else (t - a[0]) / (b[0] - a[0])
            dh = math.atan2(math.sin(b[3] - a[3]), math.cos(b[3] - a[3]))
            return a[1] + u * (b[1] - a[1]), a[2] + u * (b[2] - a[2]), a[3] + u * dh
    return traj[-1][1], traj[-1][2], traj[-1][3]


def centre_of(o, t):
    """Where the page must draw a box's or circle's outline centre at t (None: not there)."""
    local = o["center"]
    traj = o.get("trajectory") or []
    if not traj:
        return local
    pose = pose_at(traj, o.get("hold", False), t)
    if pose is None:
        return None
    x, y, h = pose
    c, s = math.cos(h), math.sin(h)
    return [x + c * local[0] - s * local[1], y + s * local[0] + c * local[1]]


def run(args, cmd, scenario, work):
    page, samples = work / "page.html", work / "samples.csv"
    p = subprocess.run([args.primo, cmd, scenario, "--library", "library", "--out", str(samples),
                        "--html", str(page)], capture_output=True, text=True)
    if p.returncode not in (0, 1):
        return [f"{cmd} {scenario}: exit {p.returncode}: {p.stderr.strip()[-300:]}"]
    problems = []
    browser = subprocess.run(
        [args.browser, *FLAGS, f"--user-data-dir={work / 'profile'}", "--virtual-time-budget=5000",
         "--dump-dom", page.as_uri() + "#selftest"],
        capture_output=True, text=True, timeout=HANG)
    dom = browser.stdout
    m = re.search(r'<pre id="selftest">(.*?)</pre>', dom, re.S)
    if not m or not m.group(1).strip():
        return [f"{scenario}: the page recorded no self-test (its script did not run); the "
                f"browser said: {browser.stderr.strip()[-500:]}"]
    st = json.loads(html.unescape(m.group(1)))
    if st["errors"]:
        problems.append(f"{scenario}: script errors {st['errors']}")
    # What the page wrote to its console at error level (Chromium's log of it).
    console = [line for line in browser.stderr.splitlines()
               if "CONSOLE" in line and ("Uncaught" in line or "ERROR:CONSOLE" in line)]
    if console:
        problems.append(f"{scenario}: console errors {console[:3]}")
    rows = list(csv.DictReader(samples.open()))
    if st["samples"] != len(rows):
        problems.append(f"{scenario}: the page has {st['samples']} samples, the file {len(rows)}")
    want = [0, (len(rows) - 1) // 2, len(rows) - 1]
    if [f["index"] for f in st["frames"]] != want:
        problems.append(f"{scenario}: the slider reached {[f['index'] for f in st['frames']]}, not {want}")
    with open(scenario, "rb") as f:
        sc = tomllib.load(f)
    obstacles = {o["id"]: o for o in sc.get("obstacles", [])}
    checked = 0
    for fr in st["frames"]:
        r = rows[fr["index"]]
        t, x, y = float(r["t"]), float(r["x"]), float(r["y"])
        if abs(fr["t"] - t) > 1e-6 or math.hypot(fr["ego"]["x"] - x, fr["ego"]["y"] - y) > 2e-3:
            problems.append(f"{scenario}: at t = {t} the page draws the ego at "
                            f"({fr['ego']['x']}, {fr['ego']['y']}), the samples say ({x}, {y})")
        unknown = set(fr["obstacles"]) - set(obstacles)
        if unknown:
            problems.append(f"{scenario}: the page draws obstacles the scenario has not: {unknown}")
        # Every moving box and circle is drawn exactly when its trajectory puts it there, where
        # it puts it.
        for oid, o in obstacles.items():
            if o["shape"] not in ("box", "circle") or not o.get("trajectory"):
                continue
            expect = centre_of(o, t)
            c = fr["obstacles"].get(oid)
            checked += 1
            if (expect is None) != (c is None) or (
                    c is not None and math.hypot(c[0] - expect[0], c[1] - expect[1]) > 3e-3):
                problems.append(f"{scenario}: at t = {t} obstacle {oid} is drawn at {c}, its "
                                f"trajectory puts it at {expect}")
        # The footprint drawn there has its own colour (blue) at its centre.
        r_, g_, b_ = fr["ego"]["pixel"][:3]
        if not b_ > r_ + 60:
            problems.append(f"{scenario}: at t = {t} the pixel at the ego's centre is {fr['ego']['pixel']}")
        if fr["inked"] < 500:
            problems.append(f"{scenario}: the scene at t = {t} is almost blank ({fr['inked']} pixels)")
    egos = {(f["ego"]["x"], f["ego"]["y"]) for f in st["frames"]}
    if len(egos) < 3:
        problems.append(f"{scenario}: moving the slider did not move the vehicle: {egos}")
    moving = [o for o in obstacles.values() if o.get("trajectory")]
    if moving and checked == 0:
        problems.append(f"{scenario}: no moving obstacle was checked")
    shot = work / "shot.png"
    subprocess.run([args.browser, *FLAGS, f"--user-data-dir={work / 'profile2'}",
                    "--window-size=1000,900", f"--screenshot={shot}", page.as_uri()],
                   capture_output=True, timeout=HANG)
    if not shot.exists():
        problems.append(f"{scenario}: no screenshot")
    else:
        img = Image.open(shot).convert("RGB")
        # The scene's canvas alone: the page's text and borders are there without its script.
        left, top, width, height = (int(round(v)) for v in st["scene"])
        scene = img.crop((left + 2, top + 2, left + width - 2, top + height - 2))
        counts = scene.getcolors(maxcolors=1 << 24)
        inked = sum(n for n, c in counts if min(c) < 240)
        if inked < 0.002 * scene.width * scene.height or len(counts) < 4:
            problems.append(f"{scenario}: the screenshot's scene is blank ({inked} inked pixels, "
                            f"{len(counts)} colours)")
    print(f"{cmd} {scenario}: {len(rows)} samples, {checked} obstacle positions checked, "
          f"ego at {sorted(egos)[:1]}..., {'ok' if not problems else 'BROKEN'}")
    return problems


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--primo", required=True)
    ap.add_argument("--browser", default="chromium")
    a = ap.parse_args()
    broken = []
    for cmd, scenario in CASES:
        with tempfile.TemporaryDirectory(prefix="primo-html-") as d:
            broken += run(a, cmd, scenario, Path(d))
    if broken:
        print("\n".join(["BROKEN:"] + broken), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())

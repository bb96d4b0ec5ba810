"""`stokes report`'s report.html as a browser shows it: headless Chromium
(Debian's `chromium`; .ci/run installs it) loads the page from the file,
without a server or network, and

- its DOM (read by a probe script added to a copy of the page; the page
  itself has no scripts) has the sweep table with a row per run and every
  image decoded (naturalWidth > 0), each image's box on the page;
- its screenshot shows, in each image's box, that very PNG (compared pixel
  by pixel with the PNG file of the same name, scaled to the box), and the
  table's header and rows.

Without chromium the test fails under CI (CI=true) and skips loudly elsewhere.
"""
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT, run_stokes

SCENE = ROOT / "data" / "scenes" / "white-led.toml"
WIDTH = 1280


def chromium_or_fail():
    for name in ("chromium", "chromium-browser"):
        path = shutil.which(name)
        if path:
            return path
    why = "chromium not found; install Debian's package with `apt-get install chromium` (.ci/run does)"
    if os.environ.get("CI") == "true":
        pytest.fail(f"REPORT HTML TEST CANNOT RUN IN CI: {why}")
    print(f"\n{'!' * 72}\nREPORT HTML TEST SKIPPED: {why}\n{'!' * 72}", file=sys.stderr)
    pytest.skip(why)


def chromium(exe, tmp_path, *args):
    """Headless chromium as root on a closed network (no background traffic)."""
    profile = tmp_path / f"profile-{len(list(tmp_path.glob('profile-*')))}"
    cmd = [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           "--hide-scrollbars", "--force-device-scale-factor=1",
           f"--user-data-dir={profile}", *args]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    assert p.returncode == 0, f"{' '.join(cmd[:3])} … failed ({p.returncode}):\n{p.stderr[-3000:]}"
    return p.stdout


def write_far_field(run_dir):
    """farfield.csv and color_over_angle.csv in the schema of `stokes analyze`
    (docs/reference.md), made by hand: a Lambertian I = 10 cd · cos θ in 10° × 90° bins,
    Δu′v′ rising with θ."""
    quantities = ["intensity_w_sr", "intensity_cd", "x", "y", "u_prime", "v_prime", "cct_k"]
    head = ["theta_min_deg", "theta_max_deg", "phi_min_deg", "phi_max_deg"]
    head += [c for q in quantities for c in (q, f"{q}_stderr")]
    rows = [",".join(head)]
    for t in range(0, 180, 10):
        i_cd = max(0.0, 10.0 * math.cos(math.radians(t + 5)))
        for p in range(0, 360, 90):
            vals = [i_cd / 300, i_cd / 3000, i_cd, 0.1, 0.33, 0.002, 0.34, 0.002,
                    0.21, 0.002, 0.48, 0.002, 5000 + 20 * t, 40]
            rows.append(",".join(map(str, [t, t + 10, p, p + 90, *vals])))
    (run_dir / "farfield.csv").write_text("\n".join(rows) + "\n")
    coa = ["theta_min_deg,theta_max_deg,delta_uv,delta_uv_stderr,cct_k,cct_k_stderr"]
    for t in range(0, 90, 10):
        coa.append(f"{t},{t + 10},{0.0004 * t / 10},{0.0003},{5000 + 20 * t},40")
    (run_dir / "color_over_angle.csv").write_text("\n".join(coa) + "\n")


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("report_html")
    runs = []
    for c in ("0.06", "0.09", "0.12", "0.15", "0.18"):
        d = tmp / f"c{c}"
        run_stokes("run", SCENE, "-o", d, "--photons", "20000", "--concentration", c,
                   "--threads", "1", "-q")
        write_far_field(d)
        runs.append(d)
    # A reweighted run (mono, one trace for 9 … 15 %): its curve goes into the report.
    curve = tmp / "curve"
    run_stokes("run", SCENE, "-o", curve, "--photons", "20000", "--concentration", "0.12",
               "--mode", "mono", "--reweight", "0.75..1.25:13", "--threads", "1", "-q")
    out = tmp / "report"
    run_stokes("report", *runs, "--curve", curve, "-o", out, "-q")
    return out, [d.name for d in runs]


def test_report_html_is_one_self_contained_page(report):
    out, runs = report
    html = (out / "report.html").read_text()
    assert "<script" not in html.lower()
    # No address the page would fetch: every image is a data: URI.
    assert "http://" not in html and "https://" not in html
    srcs = [s.split('"', 1)[0] for s in html.split(' src="')[1:]]
    assert srcs and all(s.startswith("data:image/png;base64,") for s in srcs)
    for name in ("rgbd", "curve", "spectra", "angular", "chromaticity", "polar", "color_over_angle"):
        assert f'id="fig-{name}"' in html, name
        assert (out / f"{name}.png").exists() and (out / f"{name}.svg").exists()
    assert 'id="fig-montage"' in html
    for r in runs:
        assert f'<td class="name">{r}</td>' in html


PROBE = """
<script>
window.addEventListener('load', () => {
  const box = el => { const r = el.getBoundingClientRect();
    return [r.left + scrollX, r.top + scrollY, r.width, r.height]; };
  const t = document.getElementById('sweep');
  const probe = {
    height: document.documentElement.scrollHeight,
    table: t ? box(t) : null,
    rows: Array.from(document.querySelectorAll('#sweep tr.run')).map(
      r => Array.from(r.cells).map(c => c.textContent)),
    row_boxes: Array.from(document.querySelectorAll('#sweep tr.run')).map(box),
    head_box: t ? box(t.tHead.rows[0]) : null,
    images: Array.from(document.images).map(i => ({id: i.id, natural: i.naturalWidth,
      complete: i.complete, box: box(i)})),
  };
  const pre = document.createElement('pre');
  pre.id = 'probe';
  pre.textContent = JSON.stringify(probe);
  document.body.appendChild(pre);
});
</script>
"""


def test_chromium_shows_the_table_and_every_image(report, tmp_path):
    from PIL import Image, ImageChops, ImageStat

    exe = chromium_or_fail()
    out, runs = report
    page = out / "report.html"
    probe_page = tmp_path / "probe.html"
    probe_page.write_text(page.read_text().replace("</body>", PROBE + "</body>"))
    dom = chromium(exe, tmp_path, f"--window-size={WIDTH},1000", "--virtual-time-budget=10000",
                   "--dump-dom", probe_page.as_uri())
    start = dom.index('<pre id="probe">') + len('<pre id="probe">')
    probe = json.loads(dom[start:dom.index("</pre>", start)].replace("&quot;", '"').replace("&amp;", "&"))

    # The DOM: a row per run, with the run's name and its numbers.
    assert [r[0] for r in probe["rows"]] == runs
    assert all(len(r) == 1 + 1 + 7 and all(c.strip() for c in r) for r in probe["rows"]), probe["rows"]
    images = {i["id"]: i for i in probe["images"]}
    expected = ["fig-rgbd", "fig-curve", "fig-spectra", "fig-angular", "fig-chromaticity", "fig-polar",
                "fig-color_over_angle", "fig-montage"]
    assert sorted(images) == sorted(expected)
    for i in images.values():
        assert i["complete"] and i["natural"] > 0, f"{i['id']} did not decode: {i}"

    # The screenshot of the page as it is (no probe), tall enough for all of it.
    shot = tmp_path / "report.png"
    chromium(exe, tmp_path, f"--window-size={WIDTH},{probe['height']}", f"--screenshot={shot}",
             "--virtual-time-budget=10000", page.as_uri())
    img = Image.open(shot).convert("RGB")
    print(f"screenshot: {shot} ({img.size[0]} × {img.size[1]})")
    assert img.size[0] == WIDTH

    def crop(box):
        x, y, w, h = (round(v) for v in box)
        return img.crop((x, y, x + w, y + h))

    # Each image's box shows that image: the PNG file scaled to the box
    # differs from the screenshot by little, a blank box by much more.
    for id_ in expected:
        box = images[id_]["box"]
        shown = crop(box)
        name = id_.removeprefix("fig-")
        ref = Image.open(out / f"{name}.png").convert("RGB").resize(shown.size, Image.Resampling.BILINEAR)
        diff = sum(ImageStat.Stat(ImageChops.difference(shown, ref)).mean) / 3
        blank = sum(ImageStat.Stat(ImageChops.difference(
            ref, Image.new("RGB", shown.size, (250, 250, 250)))).mean) / 3
        assert shown.size[0] > 200 and shown.size[1] > 100, (id_, shown.size)
        assert diff < 6 and diff < 0.25 * blank, f"{id_}: differs from {name}.png by {diff:.1f} (blank: {blank:.1f})"

    # The table: its header's dark blue band, and ink (text) in every run's row.
    tx, ty, tw, th = probe["table"]
    assert tw > 500 and th > 20 * (len(runs) + 2)
    head = crop(probe["head_box"])
    blue = sum(1 for p in head.getdata()
               if abs(p[0] - 0x2b) < 12 and abs(p[1] - 0x4a) < 12 and abs(p[2] - 0x6f) < 12)
    assert blue > 0.5 * head.size[0] * head.size[1], f"the header band is not drawn ({blue} px)"
    for name, box in zip(runs, probe["row_boxes"]):
        row = crop(box)
        ink = sum(1 for p in row.getdata() if sum(p) < 300)
        assert ink > 150, f"the row of {name} shows no text ({ink} dark pixels)"

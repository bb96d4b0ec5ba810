"""image.exr / image.png of `stokes analyze`: readable by OpenImageIO's
oiiotool (the spectral layout of Fichet et al. 2021 plus R,G,B and X,Y,Z),
and consistent with metrics.json; the PNG decodes, is 8-bit RGB of the
image size and normalised to its own maximum (max pixel 255).

Uses a synthetic tally (`stokes analyze --write-synthetic-tally`, a toy LED
with a square spot) so the test does not need transport."""
import json
import math
import re
import shutil
import struct
import subprocess
import zlib

import numpy as np
import pytest

from conftest import run_stokes

PIXELS = 48
OIIOTOOL = shutil.which("oiiotool")


@pytest.fixture(scope="module")
def analysed(tmp_path_factory):
    d = tmp_path_factory.mktemp("exr")
    run_stokes("analyze", "--write-synthetic-tally", d / "s.tally", "--synthetic-pixels", PIXELS,
               "--synthetic-photons", 100000)
    run_stokes("analyze", "-q", d / "s.tally", "-o", d / "out")
    return d / "out"


def decode_png(path):
    """Minimal PNG decoder (8-bit RGB, non-interlaced): returns (w, h, array)."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, w = 8, b"", None
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos:pos + 4])
        kind, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        pos += 12 + n
        if kind == b"IHDR":
            w, h, depth, ctype, _, _, interlace = struct.unpack(">IIBBBBB", body)
            assert (depth, ctype, interlace) == (8, 2, 0), "expected 8-bit RGB"
        elif kind == b"IDAT":
            idat += body
    raw = zlib.decompress(idat)
    stride, bpp = 3 * w, 3
    out = np.zeros((h, stride), dtype=np.int64)
    prev = np.zeros(stride, dtype=np.int64)
    for y in range(h):
        f = raw[y * (stride + 1)]
        line = np.frombuffer(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)], dtype=np.uint8).astype(np.int64)
        cur = np.zeros(stride, dtype=np.int64)
        for x in range(stride):
            a = cur[x - bpp] if x >= bpp else 0
            b = prev[x]
            c = prev[x - bpp] if x >= bpp else 0
            if f == 0:
                p = 0
            elif f == 1:
                p = a
            elif f == 2:
                p = b
            elif f == 3:
                p = (a + b) // 2
            else:
                pa, pb, pc = abs(b - c), abs(a - c), abs(a + b - 2 * c)
                p = a if pa <= pb and pa <= pc else (b if pb <= pc else c)
            cur[x] = (line[x] + p) & 0xFF
        out[y] = cur
        prev = cur
    return w, h, out.reshape(h, w, 3)


@pytest.mark.skipif(OIIOTOOL is None, reason="oiiotool (openimageio-tools) not installed")
def test_oiiotool_lists_spectral_and_rgb_channels(analysed):
    info = subprocess.run([OIIOTOOL, "--info", "-v", str(analysed / "image.exr")],
                          capture_output=True, text=True, check=True).stdout
    m = re.search(r"channel list: (.*)", info)
    assert m, info
    names = m.group(1)
    spectral = re.findall(r"S0\.(\d+),(\d{6})nm", names)
    assert len(spectral) == 81, names
    lambdas = sorted(float(f"{a}.{b}") for a, b in spectral)
    assert lambdas == [380.0 + 5 * i for i in range(81)]
    for c in ["R", "G", "B", "X", "Y", "Z"]:
        assert re.search(rf"(^|, ){c}(,|$)", names), (c, names)
    assert re.search(rf"{PIXELS}\s+x\s+{PIXELS}", info), info
    assert 'spectralLayoutVersion: "1.0"' in info
    assert 'emissiveUnits: "W.m^-2.sr^-1"' in info


@pytest.mark.skipif(OIIOTOOL is None, reason="oiiotool (openimageio-tools) not installed")
def test_exr_luminance_integrates_to_the_top_face_lumens(analysed):
    """Y is luminance (cd/m^2) of the hemispherical mean radiance, so
    sum(Y) * pixel area * pi = the top face's luminous flux in metrics.json."""
    m = json.loads((analysed / "metrics.json").read_text())
    out = subprocess.run([OIIOTOOL, str(analysed / "image.exr"), "--ch", "Y", "--printstats"],
                         capture_output=True, text=True, check=True).stdout
    avg = float(re.search(r"Stats Avg: ([-0-9.e+]+)", out).group(1))
    pixel_m2 = (2 * 1.25e-3 / PIXELS) ** 2
    lm = avg * PIXELS * PIXELS * pixel_m2 * math.pi
    # oiiotool prints ~6 significant digits; float32 channels.
    assert lm == pytest.approx(m["top"]["luminous_lm"], rel=1e-4)


def test_png_decodes_with_max_255(analysed):
    w, h, px = decode_png(analysed / "image.png")
    assert (w, h) == (PIXELS, PIXELS)
    assert px.max() == 255
    # The synthetic spot is a 1 x 1 mm square in the middle of a 2.5 mm image:
    # the centre pixel is bright, a corner is (nearly) dark.
    assert px[h // 2, w // 2].sum() > 3 * px[0, 0].sum()

"""The .tally file read from numpy exactly as its `# Format` docs say
(crates/tally/src/file.rs): offsets, block sizes, checksum, the image
block in whichever encoding the file chose, and the photon books of the
totals and batch records."""
import hashlib
import os

import numpy as np
import pytest

from conftest import ROOT, run_stokes

SCENE = ROOT / "data" / "scenes" / "white-led-kasha.toml"


def traced(d, photons, batch):
    run_stokes("trace", SCENE, "-o", d / f"t{photons}.tally", "--spectra", d / "scene.spectra", "--mesh", d / "scene.ply",
               "--photons", photons, "--batch-photons", batch, "--quiet")
    return (d / f"t{photons}.tally").read_bytes()


@pytest.fixture(scope="module")
def tallies(tmp_path_factory):
    d = tmp_path_factory.mktemp("tally")
    run_stokes("spectra", SCENE, "-o", d / "scene.spectra")
    run_stokes("mesh", SCENE, "-o", d / "scene.ply")
    # 2000 photons leave most of the image empty (a sparse block); 100 000
    # photons of one batch fill more of it.
    return {2000: traced(d, 2000, 200), 100000: traced(d, 100000, 10000)}


def read_image(raw):
    """The numpy recipe of the `# Format` docs, verbatim; also returns the block's words."""
    version = int(np.frombuffer(raw, "<u4", count=1, offset=8)[0])
    n, p, a, nb, photons, T = (int(v) for v in np.frombuffer(raw, "<u8", count=6, offset=16))
    off = T + 8 * (11 + 4 * n)
    flat = np.zeros(p * p * n, "<u8")
    if version == 1:
        enc, m, body = 0, p * p * n, off
    else:
        enc, m = (int(v) for v in np.frombuffer(raw, "<u8", count=2, offset=off))
        body = off + 16
    if enc == 0:
        flat[:] = np.frombuffer(raw, "<u8", count=m, offset=body)
    else:
        idx = np.frombuffer(raw, "<u8", count=m, offset=body)
        vals = np.frombuffer(raw, "<u8", count=m * n if enc == 1 else m, offset=body + 8 * m)
        if enc == 1:
            flat.reshape(p * p, n)[idx] = vals.reshape(m, n)
        else:
            flat[idx] = vals
    image = flat.reshape(p, p, n) / 2.0**32 / photons   # [iy, ix, k], per launched photon
    words = {0: m, 1: m * (1 + n), 2: 2 * m}[enc] + (2 if version >= 2 else 0)
    return image, enc, words


def doc_recipe():
    """The numpy snippet of the `# Format` section of crates/tally/src/file.rs."""
    src = (ROOT / "crates" / "tally" / "src" / "file.rs").read_text()
    lines = [l[4:] if l.startswith("//! ") else l[3:] for l in src.splitlines() if l.startswith("//!")]
    start = lines.index("```python") + 1
    return "\n".join(lines[start : lines.index("```", start)])


@pytest.mark.parametrize("photons", [2000, 100000])
def test_the_docs_numpy_recipe_runs(tallies, photons, tmp_path):
    (tmp_path / "scene.tally").write_bytes(tallies[photons])
    ns = {}
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        exec(doc_recipe(), ns)
    finally:
        os.chdir(cwd)
    image, _, _ = read_image(tallies[photons])
    np.testing.assert_array_equal(ns["image"], image)
    assert image.sum() > 0


@pytest.mark.parametrize("photons", [2000, 100000])
def test_documented_layout_reads_from_numpy(tallies, photons):
    raw = tallies[photons]
    assert raw[:8] == b"STOKESTL"
    assert np.frombuffer(raw, "<u4", count=1, offset=8)[0] == 2
    header_len = int(np.frombuffer(raw, "<u4", count=1, offset=12)[0])
    n, p, a, nb, photons_done, T = (int(v) for v in np.frombuffer(raw, "<u8", count=6, offset=16))
    assert (n, p, a, nb, photons_done) == (81, 128, 18, 10, photons)
    assert T % 8 == 0 and T >= 64 + header_len

    image, enc, image_words = read_image(raw)
    # Whichever encoding is smallest: a short run's image is mostly empty.
    nonzero = int(np.count_nonzero(image))
    pixels = int(np.count_nonzero(image.reshape(p * p, n).any(axis=1)))
    assert image_words == 2 + min(p * p * n, pixels * (1 + n), 2 * nonzero)
    if photons == 2000:
        assert enc == 2

    # Sizes: totals block, batch records, checksum fill the file exactly.
    totals_words = 11 + 4 * n + image_words + a * n
    record_words = 12 + 4 * n
    end = T + 8 * (totals_words + nb * record_words)
    assert end + 32 == len(raw)
    assert hashlib.sha256(raw[:end]).digest() == raw[end:]

    head = np.frombuffer(raw, "<u8", count=11 + 4 * n, offset=T)
    assert head[0] == photons
    buckets, events = head[1:8], head[8:11]
    assert buckets.sum() == photons  # every photon in exactly one bucket
    face = head[11 : 11 + 3 * n].reshape(3, n) / 2.0**32
    # The image spans the whole (round) top face: it holds every top exit.
    np.testing.assert_allclose(image.sum(axis=(0, 1)) * photons, face[0], rtol=1e-9, atol=1e-6)
    off_angular = T + 8 * (11 + 4 * n + image_words)
    angular = np.frombuffer(raw, "<u8", count=a * n, offset=off_angular).reshape(a, n) / 2.0**32
    np.testing.assert_allclose(angular.sum(), face.sum(), rtol=1e-9)

    # Batch records add up to the totals.
    rec = np.frombuffer(raw, "<u8", count=nb * record_words, offset=T + 8 * totals_words).reshape(nb, record_words)
    assert list(rec[:, 0]) == list(range(nb))
    assert rec[:, 1].sum() == photons
    assert (rec[:, 2:9].sum(axis=0) == buckets).all()
    assert (rec[:, 9:12].sum(axis=0) == events).all()
    spectra = rec[:, 12:].copy().view("<f8").reshape(nb, 4, n)
    np.testing.assert_allclose(spectra[:, :3].sum(axis=0), face, rtol=1e-9, atol=1e-6)

"""The .tally file read from numpy exactly as its `# Format` docs say
(crates/trace/src/tally_file.rs): offsets, block sizes, checksum, and the
photon books of the totals and batch records."""
import hashlib

import numpy as np
import pytest

from conftest import ROOT, run_stokes

SCENE = ROOT / "data" / "scenes" / "white-led-kasha.toml"


@pytest.fixture(scope="module")
def tally(tmp_path_factory):
    d = tmp_path_factory.mktemp("tally")
    run_stokes("spectra", SCENE, "-o", d / "scene.spectra")
    run_stokes("mesh", SCENE, "-o", d / "scene.ply")
    run_stokes("trace", SCENE, "-o", d / "scene.tally", "--photons", 2000, "--batch-photons", 200, "--quiet")
    return (d / "scene.tally").read_bytes()


def test_documented_layout_reads_from_numpy(tally):
    raw = tally
    assert raw[:8] == b"STOKESTL"
    assert np.frombuffer(raw, "<u4", count=1, offset=8)[0] == 1
    header_len = int(np.frombuffer(raw, "<u4", count=1, offset=12)[0])
    n, p, a, nb, photons, T = (int(v) for v in np.frombuffer(raw, "<u8", count=6, offset=16))
    assert (n, p, a, nb, photons) == (81, 128, 18, 10, 2000)
    assert T % 8 == 0 and T >= 64 + header_len

    # Sizes: totals block, batch records, checksum fill the file exactly.
    totals_words = 11 + 4 * n + p * p * n + a * n
    record_words = 12 + 4 * n
    end = T + 8 * (totals_words + nb * record_words)
    assert end + 32 == len(raw)
    assert hashlib.sha256(raw[:end]).digest() == raw[end:]

    tot = np.frombuffer(raw, "<u8", count=totals_words, offset=T)
    assert tot[0] == photons
    buckets, events = tot[1:8], tot[8:11]
    assert buckets.sum() == photons  # every photon in exactly one bucket
    face = tot[11 : 11 + 3 * n].reshape(3, n) / 2.0**32
    # The numpy recipe of the docs.
    off_image = T + 8 * (11 + 4 * n)
    image = np.frombuffer(raw, "<u8", count=p * p * n, offset=off_image).reshape(p, p, n) / 2.0**32
    # The image spans the whole (round) top face: it holds every top exit.
    np.testing.assert_allclose(image.sum(axis=(0, 1)), face[0], rtol=1e-9, atol=1e-6)
    angular = np.frombuffer(raw, "<u8", count=a * n, offset=off_image + 8 * p * p * n).reshape(a, n) / 2.0**32
    np.testing.assert_allclose(angular.sum(), face.sum(), rtol=1e-9)

    # Batch records add up to the totals.
    rec = np.frombuffer(raw, "<u8", count=nb * record_words, offset=T + 8 * totals_words).reshape(nb, record_words)
    assert list(rec[:, 0]) == list(range(nb))
    assert rec[:, 1].sum() == photons
    assert (rec[:, 2:9].sum(axis=0) == buckets).all()
    assert (rec[:, 9:12].sum(axis=0) == events).all()
    spectra = rec[:, 12:].copy().view("<f8").reshape(nb, 4, n)
    np.testing.assert_allclose(spectra[:, :3].sum(axis=0), face, rtol=1e-9, atol=1e-6)

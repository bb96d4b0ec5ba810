#!/usr/bin/env python3
"""Writes data/scenes/white-led-eem.csv, the reference EEM of physics §3.

For excitation wavelength λx (380–540 nm every 5 nm) the emission is a
Gaussian with centre 545 + 0.5·(λx − 400) nm and σ = 45 + 0.25·(λx − 400) nm,
zero below λx, sampled on 380–780 nm every 5 nm, and scaled so that the
photon yield of the row — its trapezoid integral over emission wavelength,
which is how `stokes` reads it — is exactly 1 (all absorbed light re-emitted).
Values are photons emitted per nm per photon absorbed.

Standard library only.  Usage: python3 pipelines/make_eem.py [OUT.csv]
(default: data/scenes/white-led-eem.csv next to this repository's root).
The Rust test `medium/tests/reference_eem.rs` checks the file against the
same formula.
"""
import math
import os
import sys

EXCITATION_NM = list(range(380, 541, 5))
EMISSION_NM = list(range(380, 781, 5))


def row(lx):
    centre = 545.0 + 0.5 * (lx - 400.0)
    sigma = 45.0 + 0.25 * (lx - 400.0)
    vals = [math.exp(-0.5 * ((le - centre) / sigma) ** 2) if le >= lx else 0.0 for le in EMISSION_NM]
    integral = sum(0.5 * (EMISSION_NM[i + 1] - EMISSION_NM[i]) * (vals[i] + vals[i + 1])
                   for i in range(len(vals) - 1))
    return [v / integral for v in vals]


def main():
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    out = sys.argv[1] if len(sys.argv) > 1 else os.path.join(root, "data", "scenes", "white-led-eem.csv")
    lines = [
        "# Reference excitation-emission matrix of physics §3 (written by pipelines/make_eem.py).",
        "# Row: excitation wavelength (nm); columns: emission wavelength (nm);",
        "# value: photons emitted per nm per photon absorbed; each row's photon yield is 1.",
        "excitation_nm," + ",".join(str(e) for e in EMISSION_NM),
    ]
    for lx in EXCITATION_NM:
        lines.append(str(lx) + "," + ",".join("%.9g" % v for v in row(lx)))
    tmp = out + ".tmp"
    with open(tmp, "w", encoding="ascii", newline="\n") as f:
        f.write("\n".join(lines) + "\n")
    os.replace(tmp, out)


if __name__ == "__main__":
    main()

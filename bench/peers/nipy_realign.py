#!/usr/bin/python3
"""nipy's Realign4d (Debian python3-nipy) on a 4D run: the peer of prep's realignment.

    nipy_realign.py RUN.nii.gz OUT.tsv [--truth simulation.json] [--ref first|mean]

Writes the per-volume rigid parameters in fMRIPrep's conventions (trans_x..z in mm along the
world's RAS axes, rot_x..z in radians, R = Rz*Ry*Rx about the centre c: a still point p is
at R(p - c) + c + t in the volume), the centre taken from --truth when given (the simulator's
functional grid centre) or the grid's centre. Prints the wall time of the estimation and, with
--truth, the RMS error against the simulated motion (mm, degrees) as JSON on stdout.
"""
import argparse
import json
import sys
import time

import numpy as np
import nibabel as nib
from nipy.algorithms.registration import Realign4d


def euler_zyx(R):
    """Angles (x, y, z) with R = Rz(z) Ry(y) Rx(x)."""
    y = np.arcsin(-np.clip(R[2, 0], -1.0, 1.0))
    x = np.arctan2(R[2, 1], R[2, 2])
    z = np.arctan2(R[1, 0], R[0, 0])
    return x, y, z


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("run")
    ap.add_argument("out")
    ap.add_argument("--truth")
    ap.add_argument("--ref", default="mean", choices=["first", "mean"])
    a = ap.parse_args()

    img = nib.load(a.run)
    shape = img.shape
    if len(shape) != 4 or shape[3] < 3:
        sys.exit(f"{a.run}: dim = {shape}: needs a 4D run of at least 3 volumes")
    affine = img.affine
    truth = json.load(open(a.truth))["motion"] if a.truth else None
    centre = np.array(truth["centreMm"]) if truth else affine[:3, :3] @ ((np.array(shape[:3]) - 1) / 2.0) + affine[:3, 3]

    t0 = time.perf_counter()
    # TR does not matter for motion alone; slice_times=None: no slice timing.
    r = Realign4d(img, tr=1.0, slice_times=None)
    r.estimate(refscan=0 if a.ref == "first" else None)
    seconds = time.perf_counter() - t0

    rows = []
    for T in r._transforms[0]:
        A = T.as_affine()  # world -> world: where the reference's point lies in this volume
        R = A[:3, :3]
        t = A[:3, 3] + R @ centre - centre
        rx, ry, rz = euler_zyx(R)
        rows.append([t[0], t[1], t[2], rx, ry, rz])
    est = np.array(rows)
    with open(a.out, "w") as f:
        f.write("trans_x\ttrans_y\ttrans_z\trot_x\trot_y\trot_z\n")
        for row in est:
            f.write("\t".join(f"{v:.10g}" for v in row) + "\n")

    result = {"seconds": seconds, "volumes": shape[3]}
    if truth:
        p = truth["parameters"]
        true = np.array([p[k] for k in ("trans_x", "trans_y", "trans_z", "rot_x", "rot_y", "rot_z")]).T
        # Both relative to their own reference: compare motion relative to the first volume.
        de = est - est[0]
        dt = true - true[0]
        result["rms_mm"] = float(np.sqrt(np.mean(np.sum((de[:, :3] - dt[:, :3]) ** 2, axis=1) / 3)))
        result["rms_deg"] = float(np.degrees(np.sqrt(np.mean(np.sum((de[:, 3:] - dt[:, 3:]) ** 2, axis=1) / 3))))
    print(json.dumps(result))


if __name__ == "__main__":
    main()

#!/usr/bin/python3
"""nipy's HistogramRegistration (Debian python3-nipy) rigid, by NMI: the peer of prep's coregistration.

    nipy_coregister.py DIR [--reps N]

DIR is a `boldcast simulate -o DIR --coreg-offset MM,DEG` run. The functional mean (over
func_raw.nii.gz when there, else func.nii.gz) is registered to struct.nii.gz, from the headers,
in the mask where the mean is above a fifth of its 99th percentile (as bench_coregister's), with
nipy's defaults otherwise (256 bins, partial-volume interpolation, Powell). Prints one JSON line:
the median wall time of the estimation over --reps runs, the correction in simulation.json's
"coregistration" conventions (world -> world from the functional header's world to the
structural's, C(p) = R(p - c) + c + t, R = Rz*Ry*Rx, c its centre_mm; trans_* mm, rot_* radians)
and its error against the truth: the translation of c (mm) and the rotation angle of
C_est^-1 * C_true (degrees).
"""
import argparse
import contextlib
import json
import os
import sys
import time

import numpy as np
import nibabel as nib
from nipy.algorithms.registration import HistogramRegistration
from nipy.algorithms.registration import histogram_registration

histogram_registration.VERBOSE = False  # it prints each step on stdout, where the JSON line goes


def euler_zyx(R):
    """Angles (x, y, z) with R = Rz(z) Ry(y) Rx(x)."""
    y = np.arcsin(-np.clip(R[2, 0], -1.0, 1.0))
    x = np.arctan2(R[2, 1], R[2, 2])
    z = np.arctan2(R[1, 0], R[0, 0])
    return x, y, z


def rotation(axis, a):
    c, s = np.cos(a), np.sin(a)
    i, j = (axis + 1) % 3, (axis + 2) % 3
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def rigid(p, centre):
    """The 4x4 of MotionParameters p (trans_x..rot_z) about centre."""
    R = rotation(2, p[5]) @ rotation(1, p[4]) @ rotation(0, p[3])
    A = np.eye(4)
    A[:3, :3] = R
    A[:3, 3] = centre + np.asarray(p[:3]) - R @ centre
    return A


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("dir")
    ap.add_argument("--reps", type=int, default=1)
    a = ap.parse_args()

    raw = os.path.join(a.dir, "func_raw.nii.gz")
    func_path = raw if os.path.exists(raw) else os.path.join(a.dir, "func.nii.gz")
    sim = json.load(open(os.path.join(a.dir, "simulation.json")))
    if "coregistration" not in sim:
        sys.exit(f"{a.dir}/simulation.json: coregistration: missing (simulate with --coreg-offset MM,DEG)")
    truth = sim["coregistration"]
    centre = np.array(truth["centre_mm"])

    func = nib.load(func_path)
    data = np.asanyarray(func.dataobj).astype(np.float64)
    mean = data.mean(axis=3) if data.ndim == 4 else data
    mean_img = nib.Nifti1Image(mean.astype(np.float32), func.affine)
    mask = mean > 0.2 * np.percentile(mean, 99)  # nipy takes the mask as a boolean array
    struct = nib.load(os.path.join(a.dir, "struct.nii.gz"))

    seconds = []
    for _ in range(a.reps):
        t0 = time.perf_counter()
        with contextlib.redirect_stdout(sys.stderr):  # scipy's Powell reports on stdout
            reg = HistogramRegistration(mean_img, struct, from_mask=mask, similarity="nmi")
            T = reg.optimize("rigid")
        seconds.append(time.perf_counter() - t0)
    A = T.as_affine()  # the functional's world -> the structural's
    R = A[:3, :3]
    t = A[:3, 3] + R @ centre - centre
    rx, ry, rz = euler_zyx(R)
    est = [t[0], t[1], t[2], rx, ry, rz]

    C_true = rigid([truth[k] for k in ("trans_x", "trans_y", "trans_z", "rot_x", "rot_y", "rot_z")], centre)
    D = np.linalg.inv(A) @ C_true
    moved = D[:3, :3] @ centre + D[:3, 3]
    err_mm = float(np.linalg.norm(moved - centre))
    err_deg = float(np.degrees(np.arccos(np.clip((np.trace(D[:3, :3]) - 1) / 2, -1.0, 1.0))))
    names = ("trans_x", "trans_y", "trans_z", "rot_x", "rot_y", "rot_z")
    print(json.dumps({"tool": "nipy HistogramRegistration (nmi, rigid)", "seconds": float(np.median(seconds)),
                      "reps": a.reps, "correction": dict(zip(names, map(float, est))),
                      "error_mm": err_mm, "error_deg": err_deg}))


if __name__ == "__main__":
    main()

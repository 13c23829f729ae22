#!/usr/bin/python3
"""nipy's GLM with the AR(1) noise model (Debian python3-nipy) on a run and a design: the peer
of prep's prewhitened events-mode GLM.

    nipy_glm_ar1.py FUNC.nii.gz DESIGN.tsv OUT_T.nii.gz [--mask M.nii.gz] [--contrast COLUMN]
                    [--skip-volumes K]

DESIGN.tsv is the design prep fitted (`prep --design-out`): a header row naming the regressors,
one row per kept volume, tab separated; both then fit the same columns. Its last column,
`censored`, marks the volumes prep left out of the fit (--fd-censor): they are left out here too,
rows of the design and volumes of the run alike. The volumes of FUNC after the first K
(--skip-volumes, as prep's flag) must match its rows one to one. The fit is
nipy.modalities.fmri.glm.GeneralLinearModel(X).fit(Y, model='ar1', steps=100): OLS, each voxel's
lag-1 autocorrelation of the residuals binned to 1/100, then GLS for each bin. The t contrast is
of COLUMN alone (default: the first column, prep's first task regressor). Voxels fitted: the
mask's nonzero voxels (a NIfTI on FUNC's grid), or without --mask every voxel whose series is
finite and not constant. Writes the t map as float32 on FUNC's grid (0 elsewhere) and prints
one JSON line: the fit's and the contrast's seconds, the voxels, the volumes and the column.
"""
import argparse
import json
import sys
import time

import numpy as np
import nibabel as nib
from nipy.modalities.fmri.glm import GeneralLinearModel


def read_design(path):
    with open(path) as f:
        lines = [l.rstrip("\r\n") for l in f if l.strip()]
    if len(lines) < 2:
        sys.exit(f"{path}: {len(lines)} lines: needs a header row and at least one row of values")
    names = lines[0].split("\t")
    rows = []
    for n, line in enumerate(lines[1:], start=2):
        cells = line.split("\t")
        if len(cells) != len(names):
            sys.exit(f"{path} line {n}: {len(cells)} values, the header names {len(names)} columns")
        try:
            rows.append([float(v) for v in cells])
        except ValueError:
            sys.exit(f"{path} line {n}: a value is not a number: {line!r}")
    X = np.array(rows, dtype=np.float64)
    if not np.all(np.isfinite(X)):
        sys.exit(f"{path}: the design has non-finite values")
    return names, X


def main():
    ap = argparse.ArgumentParser(description="nipy's AR(1) GLM t map on a run and a design TSV")
    ap.add_argument("func")
    ap.add_argument("design")
    ap.add_argument("out")
    ap.add_argument("--mask")
    ap.add_argument("--contrast", help="the design column to test (default: the first)")
    ap.add_argument("--skip-volumes", type=int, default=0)
    a = ap.parse_args()

    names, X = read_design(a.design)
    keep = np.ones(X.shape[0], dtype=bool)
    if names and names[-1] == "censored":
        keep = X[:, -1] == 0
        names, X = names[:-1], X[:, :-1]
    column = a.contrast if a.contrast is not None else names[0]
    if column not in names:
        sys.exit(f"--contrast: no column '{column}' in {a.design} (columns: {', '.join(names)})")
    if np.linalg.matrix_rank(X) < X.shape[1]:
        sys.exit(f"{a.design}: the design's {X.shape[1]} columns are rank deficient")

    img = nib.load(a.func)
    if len(img.shape) != 4:
        sys.exit(f"{a.func}: dim = {img.shape}: needs a 4D run")
    if not 0 <= a.skip_volumes < img.shape[3]:
        sys.exit(f"--skip-volumes: {a.skip_volumes} is not within the run's {img.shape[3]} volumes")
    kept = img.shape[3] - a.skip_volumes
    if kept != X.shape[0]:
        sys.exit(f"{a.design}: {X.shape[0]} rows, but {a.func} keeps {kept} volumes after --skip-volumes {a.skip_volumes}")
    data = np.asarray(img.dataobj, dtype=np.float64)[..., a.skip_volumes:][..., keep]
    X = X[keep]
    shape = data.shape[:3]

    if a.mask:
        m = nib.load(a.mask)
        if m.shape[:3] != shape:
            sys.exit(f"--mask: {a.mask} is {m.shape[:3]}, {a.func}'s grid is {shape}")
        inside = np.asarray(m.dataobj).reshape(shape) != 0
    else:
        inside = np.ones(shape, dtype=bool)
    # A constant or non-finite series has no residual to model (nipy would divide by zero).
    usable = np.all(np.isfinite(data), axis=3) & (np.ptp(data, axis=3) > 0)
    inside &= usable
    Y = data[inside].T  # (volumes, voxels)
    if Y.shape[1] == 0:
        sys.exit(f"{a.func}: no voxel to fit (the mask is empty or every series is constant)")

    con = np.zeros(X.shape[1])
    con[names.index(column)] = 1.0
    t0 = time.perf_counter()
    glm = GeneralLinearModel(X)
    glm.fit(Y, model="ar1", steps=100)
    fit_seconds = time.perf_counter() - t0
    t = glm.contrast(con).stat()
    seconds = time.perf_counter() - t0

    tmap = np.zeros(shape, dtype=np.float32)
    tmap[inside] = t.astype(np.float32)
    out = nib.Nifti1Image(tmap, img.affine)
    out.header.set_qform(img.affine, int(img.header["qform_code"]) or 1)
    out.header.set_sform(img.affine, int(img.header["sform_code"]) or 1)
    out.header["descrip"] = b"nipy GLM ar1 t"
    nib.save(out, a.out)
    print(json.dumps({"seconds": seconds, "fit_seconds": fit_seconds, "voxels": int(Y.shape[1]),
                      "volumes": int(Y.shape[0]), "contrast": column, "ar1_bins": int(len(glm.results_))}))


if __name__ == "__main__":
    main()

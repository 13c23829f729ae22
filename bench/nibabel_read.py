#!/usr/bin/python3
"""Times nibabel reading a NIfTI file to floating point, as bench_nifti_read does for boldcast.

    /usr/bin/python3 bench/nibabel_read.py FILE N [--warmup W]

Each repetition is a fresh nib.load(FILE) followed by get_fdata() with caching
off (caching="unchanged"), once with dtype=np.float32 (the equivalent of
boldcast's readNifti + toFloat32) and once with nibabel's default float64; the
two alternate. Prints one JSON object with every time and the median/minimum
of each, in milliseconds.
"""
import json
import statistics
import sys
import time

import numpy as np
import nibabel as nib


def once(path, dtype):
    t0 = time.perf_counter()
    img = nib.load(path)
    data = img.get_fdata(dtype=dtype, caching="unchanged")
    ms = (time.perf_counter() - t0) * 1e3
    step = max(1, data.size // 4096)
    checksum = float(data.reshape(-1, order="F")[::step].sum(dtype=np.float64))  # NIfTI order, as ours
    shape = data.shape
    del data, img
    return ms, checksum, shape


def main(argv):
    if len(argv) < 3:
        print(__doc__, file=sys.stderr)
        return 2
    path, reps = argv[1], int(argv[2])
    warmup = 1
    if len(argv) >= 5 and argv[3] == "--warmup":
        warmup = int(argv[4])
    for _ in range(warmup):
        once(path, np.float32)
    f32, f64 = [], []
    checksum = 0.0
    shape = ()
    for _ in range(reps):
        ms, checksum, shape = once(path, np.float32)
        f32.append(ms)
        ms, _, _ = once(path, np.float64)
        f64.append(ms)
    print(json.dumps({
        "file": path, "reader": "nibabel " + nib.__version__, "shape": list(shape), "reps": reps,
        "float32_times_ms": f32, "float32_median_ms": statistics.median(f32), "float32_min_ms": min(f32),
        "float64_times_ms": f64, "float64_median_ms": statistics.median(f64), "float64_min_ms": min(f64),
        "checksum": checksum,
    }))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

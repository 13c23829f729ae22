#!/usr/bin/python3
"""Agreement of `boldcast info --json --stats` with nibabel on real files.

Usage (CTest runs it this way, with Debian's /usr/bin/python3, which has
python3-nibabel and numpy):

    /usr/bin/python3 tests/nibabel_agreement.py BOLDCAST_EXE MRICRON_TEMPLATES_DIR [NIFTI_DIR]

NIFTI_DIR defaults to FIXTURES/nifti, FIXTURES being the environment variable
BOLDCAST_FIXTURES or else ../shared/data beside the repository (as for the C++
tests). When it does not exist the script prints why and exits 77, which CTest
reports as skipped.

Files checked:
  * every image in NIFTI_DIR/njs (a .hdr/.img pair is checked once,
    through its .hdr path; not-nifti.nii must be rejected by both readers),
  * an evenly spaced sample of 6 files from NIFTI_DIR/orientation,
  * every *.nii.gz in MRICRON_TEMPLATES_DIR.

For each file the JSON printed by boldcast is compared with nibabel: shape,
datatype, bitpix, pixdim, vox_offset and scl_slope/scl_inter as stored (from
the raw header, since a loaded image's header resets them), q/sform codes,
the chosen affine (vs img.affine) and where it came from, units, TR,
extensions, and the voxel statistics (vs numpy over img.get_fdata(float64)).

Prints one line per file (OK / MISMATCH with the differing keys; details go
to stderr) and a last line "N passed, M failed". Exits 1 on any failure.
"""

import gzip
import io
import json
import math
import os
import struct
import subprocess
import sys
import warnings

import numpy as np

try:
    import nibabel as nib
except ImportError as e:  # pragma: no cover - environment problem
    print(f"cannot import nibabel ({e}); run with /usr/bin/python3 (Debian python3-nibabel)")
    print("0 passed, 1 failed")
    sys.exit(1)

ORIENTATION_SAMPLE = 6
BOLDCAST_TIMEOUT_S = 300
AFFINE_ATOL = 1e-4
STATS_RTOL = 1e-9
HEADER_RTOL = 1e-6  # header floats may be float32; allow a printed-precision slack

DATATYPE_NAMES = {
    2: "uint8", 4: "int16", 8: "int32", 16: "float32", 32: "complex64",
    64: "float64", 128: "rgb24", 256: "int8", 512: "uint16", 768: "uint32",
    1024: "int64", 1280: "uint64", 1792: "complex128", 2304: "rgba32",
}
# xyzt_units codes, labelled as boldcast prints them (nibabel's labels in comments).
SPACE_UNITS = {0: "unknown", 1: "m", 2: "mm", 3: "um"}  # meter, mm, micron
TIME_UNITS = {0: "unknown", 8: "s", 16: "ms", 24: "us",  # sec, msec, usec
              32: "hz", 40: "ppm", 48: "rad/s"}          # hz, ppm, rads
# Unknown (0) is taken as seconds, the convention FSL and nibabel users follow
# (nibabel's get_zooms()[3] is pixdim[4] as stored); hz/ppm/rad/s give no TR.
TIME_TO_SECONDS = {0: 1.0, 8: 1.0, 16: 1e-3, 24: 1e-6}


# ----------------------------------------------------------------------------
# Raw header access (what is stored, before nibabel's load-time fixes)

def open_maybe_gzip(path):
    with open(path, "rb") as f:
        magic = f.read(2)
    if magic == b"\x1f\x8b":
        return gzip.open(path, "rb")
    return open(path, "rb")


def raw_header(path):
    """Returns (format, byte_order, header, stored_extensions, header_bytes_len).

    header is a nibabel Nifti1Header / Nifti2Header / AnalyzeHeader built
    straight from the file's bytes with check=False (nothing fixed), and
    stored_extensions the (code, esize) pairs exactly as stored.
    """
    with open_maybe_gzip(path) as f:
        head = f.read(1 << 20)  # headers + extensions; enough for any test file
    if len(head) < 348:
        raise ValueError(f"only {len(head)} bytes, shorter than a header")
    le = struct.unpack("<i", head[:4])[0]
    be = struct.unpack(">i", head[:4])[0]
    if 540 in (le, be):
        fmt, klass, hsize = "nifti2", nib.Nifti2Header, 540
        order = "little" if le == 540 else "big"
    elif 348 in (le, be):
        order = "little" if le == 348 else "big"
        magic = head[344:348]
        if magic in (b"n+1\x00", b"ni1\x00"):
            fmt, klass = "nifti1", nib.Nifti1Header
        else:
            fmt, klass = "analyze75", nib.AnalyzeHeader
        hsize = 348
    else:
        raise ValueError(f"sizeof_hdr {le} is neither 348 nor 540")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        hdr = klass.from_fileobj(io.BytesIO(head), check=False)

    # Stored extensions, walked the way nibabel walks them (nibabel strips the
    # trailing NULs of each extension's content, so its get_sizeondisk() can be
    # smaller than the esize on disk; boldcast reports esize as stored).
    exts = []
    if fmt != "analyze75" and len(head) >= hsize + 4 and head[hsize] != 0:
        endian = "<" if order == "little" else ">"
        single = (fmt == "nifti1" and head[344:348] == b"n+1\x00") or \
                 (fmt == "nifti2" and head[4:8] == b"n+2\x00")
        if single:
            end = int(hdr["vox_offset"])
        else:
            end = len(head)
        pos = hsize + 4
        while pos + 8 <= min(end, len(head)) and (not single or end - pos >= 16):
            esize, ecode = struct.unpack(endian + "ii", head[pos:pos + 8])
            if esize < 8:
                break
            exts.append((ecode, esize))
            pos += esize
    return fmt, order, hdr, exts


# ----------------------------------------------------------------------------
# Expected values from nibabel

def scalar(x):
    return x.item() if hasattr(x, "item") else x


def expected_from_nibabel(path):
    """What nibabel says about path, in boldcast's JSON vocabulary."""
    fmt, order, hdr, stored_exts = raw_header(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        img = nib.load(path)
    exp = {}
    exp["format"] = fmt
    exp["byte_order"] = order
    ndim = int(hdr["dim"][0])
    exp["dims"] = [int(d) for d in img.shape]
    code = int(hdr["datatype"])
    exp["datatype"] = DATATYPE_NAMES.get(code, f"code {code}")
    exp["bitpix"] = int(hdr["bitpix"])
    exp["pixdim"] = [float(p) for p in hdr["pixdim"][1:ndim + 1]]
    stored_off = float(hdr["vox_offset"])
    exp["vox_offset"] = stored_off
    # The offset nibabel actually reads the voxels from (accepted too).
    exp["_vox_offset_effective"] = float(getattr(img.dataobj, "offset", stored_off))
    names = hdr.structarr.dtype.names
    if "scl_slope" in names:
        exp["scl_slope"] = float(hdr["scl_slope"])
        exp["scl_inter"] = float(hdr["scl_inter"])
    qcode = int(hdr["qform_code"]) if "qform_code" in names else 0
    scode = int(hdr["sform_code"]) if "sform_code" in names else 0
    exp["qform_code"] = qcode
    exp["sform_code"] = scode
    exp["affine"] = np.asarray(img.affine, dtype=np.float64)
    # nibabel's get_best_affine: sform if sform_code != 0, else qform, else base.
    exp["affine_source"] = "sform" if scode != 0 else ("qform" if qcode != 0 else "pixdim")
    xyzt = int(hdr["xyzt_units"]) if "xyzt_units" in names else 0
    exp["space_units"] = SPACE_UNITS.get(xyzt & 0x07, "unknown")
    exp["time_units"] = TIME_UNITS.get(xyzt & 0x38, "unknown")
    tr = None
    if ndim >= 4 and (xyzt & 0x38) in TIME_TO_SECONDS:
        tr = float(hdr["pixdim"][4]) * TIME_TO_SECONDS[xyzt & 0x38]
        if not (math.isfinite(tr) and tr >= 0):
            tr = None  # a negative or non-finite TR is no TR
    exp["tr_seconds"] = tr
    nib_exts = list(getattr(hdr, "extensions", []) or [])
    exp["extensions"] = [{"code": int(c), "size": int(s)} for c, s in stored_exts]
    exp["_nib_extension_codes"] = [int(e.get_code()) for e in nib_exts]
    if "descrip" in names:
        d = hdr["descrip"]
        d = bytes(scalar(d)) if not isinstance(d, bytes) else d
        exp["description"] = d.split(b"\x00")[0].decode("utf-8", "replace")

    # Statistics over the scaled values of all voxels.
    raw = np.asanyarray(img.dataobj)
    if raw.dtype.names:  # rgb24 / rgba32: no scalar value
        exp["stats"] = None
    else:
        if np.iscomplexobj(raw):
            data = np.abs(raw.astype(np.complex128))
        else:
            data = img.get_fdata(dtype=np.float64, caching="unchanged")
        del raw
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            nan = int(np.count_nonzero(np.isnan(data)))
            finite_any = data.size - nan > 0
            exp["stats"] = {
                "min": float(np.nanmin(data)) if finite_any else None,
                "max": float(np.nanmax(data)) if finite_any else None,
                "mean": float(np.nanmean(data)) if finite_any else None,
                "nonzero": int(np.count_nonzero(data)),
                "nan": nan,
            }
        del data
    return exp


# ----------------------------------------------------------------------------
# Comparison

def is_missing_number(v):
    return v is None or (isinstance(v, float) and not math.isfinite(v))


def close(a, b, rtol, atol=0.0):
    if a is None or b is None:
        return a is None and b is None
    if isinstance(a, bool) or isinstance(b, bool):
        return a == b
    a, b = float(a), float(b)
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    if math.isinf(a) or math.isinf(b):
        return a == b
    return abs(a - b) <= atol + rtol * max(abs(a), abs(b))


def short(v, n=160):
    s = json.dumps(v.tolist() if isinstance(v, np.ndarray) else v, default=str)
    return s if len(s) <= n else s[:n] + "..."


def compare(ours, exp):
    """Returns {key: (ours, expected)} for every key that differs."""
    bad = {}

    def diff(key, o, e):
        bad[key] = (o, e)

    for key in ("format", "byte_order", "datatype", "bitpix", "qform_code", "sform_code",
                "affine_source", "space_units", "time_units", "description"):
        if key not in exp:
            continue
        if key not in ours:
            diff(key, "<missing>", exp[key])
        elif ours[key] != exp[key]:
            diff(key, ours[key], exp[key])

    o = ours.get("dims")
    if not isinstance(o, list) or [int(x) for x in o] != exp["dims"]:
        diff("dims", o, exp["dims"])

    o = ours.get("pixdim")
    if not (isinstance(o, list) and len(o) == len(exp["pixdim"]) and
            all(close(a, b, HEADER_RTOL, 1e-12) for a, b in zip(o, exp["pixdim"]))):
        diff("pixdim", o, exp["pixdim"])

    o = ours.get("vox_offset")
    if not (isinstance(o, (int, float)) and
            (o == exp["vox_offset"] or o == exp["_vox_offset_effective"])):
        diff("vox_offset", o, exp["vox_offset"])

    for key in ("scl_slope", "scl_inter"):
        if key not in exp:
            continue
        o, e = ours.get(key, "<missing>"), exp[key]
        if o == "<missing>":
            ok = False
        elif not math.isfinite(e):
            # Non-finite values are printed as JSON null (or NaN/Infinity).
            ok = is_missing_number(o) and (o is None or math.isnan(e) == math.isnan(o))
        else:
            ok = isinstance(o, (int, float)) and close(o, e, HEADER_RTOL, 1e-30)
        if not ok:
            diff(key, o, e)

    o = ours.get("affine")
    try:
        a = np.asarray(o, dtype=np.float64)
        ok = a.shape == (4, 4) and np.allclose(a, exp["affine"], rtol=0, atol=AFFINE_ATOL)
    except (TypeError, ValueError):
        ok = False
    if not ok:
        diff("affine", o, exp["affine"])

    o, e = ours.get("tr_seconds", "<missing>"), exp["tr_seconds"]
    if o == "<missing>" or not close(None if is_missing_number(o) else o, e, HEADER_RTOL, 1e-12):
        diff("tr_seconds", o, e)

    o = ours.get("extensions")
    ok = isinstance(o, list) and len(o) == len(exp["extensions"])
    if ok:
        for x, y in zip(o, exp["extensions"]):
            if not isinstance(x, dict) or x.get("code") != y["code"] or x.get("size") != y["size"]:
                ok = False
    if ok and [x.get("code") for x in o] != exp["_nib_extension_codes"]:
        ok = False
    if not ok:
        diff("extensions", o, {"stored": exp["extensions"],
                               "nibabel_codes": exp["_nib_extension_codes"]})

    e = exp.get("stats")
    o = ours.get("stats", "<missing>")
    if e is None:
        pass  # colour data: nibabel has no scalar view; boldcast may print null or omit
    elif not isinstance(o, dict):
        diff("stats", o, e)
    else:
        scale = max(abs(e["min"] or 0.0), abs(e["max"] or 0.0), 1e-300)
        for k in ("min", "max", "mean"):
            ov = o.get(k, "<missing>")
            ev = e[k]
            if ov == "<missing>":
                diff("stats." + k, ov, ev)
            elif ev is None:
                if not is_missing_number(ov):
                    diff("stats." + k, ov, ev)
            elif not (isinstance(ov, (int, float)) and
                      close(ov, ev, STATS_RTOL, 1e-12 * scale if k == "mean" else 0.0)):
                diff("stats." + k, ov, ev)
        for k in ("nonzero", "nan"):
            if o.get(k) != e[k]:
                diff("stats." + k, o.get(k, "<missing>"), e[k])
    return bad


# ----------------------------------------------------------------------------
# Running boldcast

def run_boldcast(exe, path):
    """Returns (returncode, parsed_json_or_None, stdout, stderr)."""
    try:
        p = subprocess.run([exe, "info", "--json", "--stats", path], capture_output=True,
                           timeout=BOLDCAST_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        return "timeout", None, "", f"timed out after {BOLDCAST_TIMEOUT_S} s"
    out = p.stdout.decode("utf-8", "replace")
    err = p.stderr.decode("utf-8", "replace")
    doc = None
    if p.returncode == 0:
        try:
            doc = json.loads(out)
        except ValueError:
            doc = None
    return p.returncode, doc, out, err


def clean_error(rc, err, path):
    """None when boldcast failed the way a user should see a failure, else why not."""
    if rc == "timeout":
        return "boldcast timed out"
    if rc < 0:
        return f"boldcast died from signal {-rc}"
    if rc == 0:
        return "boldcast exited 0"
    lines = [ln for ln in err.splitlines() if ln.strip()]
    if len(lines) != 1:
        return f"expected a one-line error, got {len(lines)} lines: {short(err, 300)}"
    if os.path.basename(path) not in lines[0]:
        return f"error does not name the file: {lines[0]!r}"
    return None


# ----------------------------------------------------------------------------

def collect_files(shared, templates):
    files, problems = [], []
    njs = os.path.join(shared, "njs")
    if os.path.isdir(njs):
        for name in sorted(os.listdir(njs)):
            low = name.lower()
            if low.endswith((".img", ".img.gz")):
                continue  # the pair is checked through its .hdr
            if low.endswith((".nii", ".nii.gz", ".hdr", ".hdr.gz")):
                files.append(os.path.join(njs, name))
    else:
        problems.append(njs)
    ori = os.path.join(shared, "orientation")
    if os.path.isdir(ori):
        names = sorted(n for n in os.listdir(ori) if n.endswith((".nii", ".nii.gz")))
        if names:
            k = min(ORIENTATION_SAMPLE, len(names))
            picks = sorted({round(i * (len(names) - 1) / max(k - 1, 1)) for i in range(k)})
            files += [os.path.join(ori, names[i]) for i in picks]
    else:
        problems.append(ori)
    if os.path.isdir(templates):
        files += [os.path.join(templates, n) for n in sorted(os.listdir(templates))
                  if n.endswith(".nii.gz")]
    else:
        problems.append(templates)
    return files, problems


def label(path, shared, templates):
    for root, tag in ((shared, ""), (templates, "templates/")):
        try:
            rel = os.path.relpath(path, root)
        except ValueError:
            continue
        if not rel.startswith(".."):
            return tag + rel
    return path


SKIP_RETURN_CODE = 77


def default_nifti_dir():
    fixtures = os.environ.get("BOLDCAST_FIXTURES") or os.path.join(
        os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "..", "shared", "data")
    return os.path.normpath(os.path.join(fixtures, "nifti"))


def main(argv):
    if len(argv) not in (3, 4):
        print(__doc__.strip().splitlines()[0])
        print("usage: nibabel_agreement.py BOLDCAST_EXE MRICRON_TEMPLATES_DIR [NIFTI_DIR]")
        return 2
    exe, templates = argv[1:3]
    shared = argv[3] if len(argv) == 4 else default_nifti_dir()
    if not os.path.isdir(shared):
        print(f"skipped: the fixtures {shared} are not here (set BOLDCAST_FIXTURES to the folder that holds nifti/)")
        return SKIP_RETURN_CODE
    if not (os.path.isfile(exe) and os.access(exe, os.X_OK)):
        print(f"MISSING boldcast executable {exe}")
        print("0 passed, 1 failed")
        return 1

    files, problems = collect_files(shared, templates)
    passed = failed = 0
    for d in problems:
        print(f"MISSING {d}: no such directory")
        failed += 1

    for path in files:
        name = label(path, shared, templates)
        rc, doc, out, err = run_boldcast(exe, path)

        if os.path.basename(path) == "not-nifti.nii":
            why = clean_error(rc, err, path)
            nib_rejects = True
            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    nib.load(path)
                nib_rejects = False
            except Exception:  # noqa: BLE001 - any rejection will do
                pass
            if why is None and nib_rejects:
                passed += 1
                print(f"OK {name} (rejected by both: {err.strip()})")
            else:
                failed += 1
                keys = []
                if why:
                    keys.append("boldcast_error")
                    print(f"    {name}: {why}", file=sys.stderr)
                if not nib_rejects:
                    keys.append("nibabel_accepts")
                print(f"MISMATCH {name}: {', '.join(keys)}")
            continue

        try:
            exp = expected_from_nibabel(path)
        except Exception as e:  # noqa: BLE001 - nibabel cannot read it
            reason = f"{type(e).__name__}: {e}"
            if rc == 0 and doc is not None:
                passed += 1
                print(f"OK {name} (nibabel cannot read it: {reason}; boldcast read it; not compared)")
            else:
                why = clean_error(rc, err, path) if rc != 0 else "boldcast printed invalid JSON"
                if why is None:
                    passed += 1
                    print(f"OK {name} (nibabel cannot read it: {reason}; "
                          f"boldcast rejected it cleanly: {err.strip()})")
                else:
                    failed += 1
                    print(f"MISMATCH {name}: boldcast_error (nibabel cannot read it either: {reason})")
                    print(f"    {name}: {why}", file=sys.stderr)
            continue

        if rc != 0 or doc is None:
            failed += 1
            what = f"exit {rc}" if rc != 0 else "invalid JSON on stdout"
            print(f"MISMATCH {name}: boldcast_failed ({what})")
            print(f"    {name}: stderr: {short(err.strip(), 400)}", file=sys.stderr)
            if rc == 0:
                print(f"    {name}: stdout: {short(out, 400)}", file=sys.stderr)
            continue
        if not isinstance(doc, dict):
            failed += 1
            print(f"MISMATCH {name}: json_not_object")
            continue

        bad = compare(doc, exp)
        if bad:
            failed += 1
            print(f"MISMATCH {name}: {', '.join(bad)}")
            for k, (o, e) in bad.items():
                print(f"    {name}: {k}: boldcast {short(o)} nibabel {short(e)}", file=sys.stderr)
        else:
            passed += 1
            print(f"OK {name}")
        sys.stdout.flush()

    print(f"{passed} passed, {failed} failed")
    return 1 if failed or passed == 0 else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

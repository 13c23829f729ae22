#!/usr/bin/python3
"""Writes the NIfTI regression corpus into fuzz/corpus/nifti/.

    /usr/bin/python3 fuzz/make_corpus.py [OUT_DIR]

Seeds are built by hand (struct.pack, 348-byte NIfTI-1 and 540-byte NIfTI-2
headers, tiny dims such as 4x3x2): NIfTI-1 little- and big-endian, NIfTI-2,
NIfTI-1 with an extension, gzip, concatenated gzip members, and one valid
file per datatype. Mutations are deterministic (fixed seed): every header
field that decides how bytes are read set to boundary values, truncations
at many offsets, random byte flips, gzip truncations and bit flips.

Generated files are named gen-*; the script replaces all gen-* files and
leaves every other file (crashers added by hand, see fuzz/README.md) alone.
The corpus stays well under 1 MB.
"""

import gzip
import math
import os
import random
import struct
import sys
import zlib

import numpy as np

SEED = 20240611
BUDGET_BYTES = 1_000_000

# ----------------------------------------------------------------------------
# Header layouts: name -> (offset, struct format of one item, count)

N1_FIELDS = {
    "sizeof_hdr": (0, "i", 1), "data_type": (4, "10s", 1), "db_name": (14, "18s", 1),
    "extents": (32, "i", 1), "session_error": (36, "h", 1), "regular": (38, "c", 1),
    "dim_info": (39, "B", 1), "dim": (40, "h", 8), "intent_p1": (56, "f", 1),
    "intent_p2": (60, "f", 1), "intent_p3": (64, "f", 1), "intent_code": (68, "h", 1),
    "datatype": (70, "h", 1), "bitpix": (72, "h", 1), "slice_start": (74, "h", 1),
    "pixdim": (76, "f", 8), "vox_offset": (108, "f", 1), "scl_slope": (112, "f", 1),
    "scl_inter": (116, "f", 1), "slice_end": (120, "h", 1), "slice_code": (122, "B", 1),
    "xyzt_units": (123, "B", 1), "cal_max": (124, "f", 1), "cal_min": (128, "f", 1),
    "slice_duration": (132, "f", 1), "toffset": (136, "f", 1), "glmax": (140, "i", 1),
    "glmin": (144, "i", 1), "descrip": (148, "80s", 1), "aux_file": (228, "24s", 1),
    "qform_code": (252, "h", 1), "sform_code": (254, "h", 1), "quatern_b": (256, "f", 1),
    "quatern_c": (260, "f", 1), "quatern_d": (264, "f", 1), "qoffset_x": (268, "f", 1),
    "qoffset_y": (272, "f", 1), "qoffset_z": (276, "f", 1), "srow_x": (280, "f", 4),
    "srow_y": (296, "f", 4), "srow_z": (312, "f", 4), "intent_name": (328, "16s", 1),
    "magic": (344, "4s", 1),
}
N1_SIZE = 348

N2_FIELDS = {
    "sizeof_hdr": (0, "i", 1), "magic": (4, "8s", 1), "datatype": (12, "h", 1),
    "bitpix": (14, "h", 1), "dim": (16, "q", 8), "intent_p1": (80, "d", 1),
    "intent_p2": (88, "d", 1), "intent_p3": (96, "d", 1), "pixdim": (104, "d", 8),
    "vox_offset": (168, "q", 1), "scl_slope": (176, "d", 1), "scl_inter": (184, "d", 1),
    "cal_max": (192, "d", 1), "cal_min": (200, "d", 1), "slice_duration": (208, "d", 1),
    "toffset": (216, "d", 1), "slice_start": (224, "q", 1), "slice_end": (232, "q", 1),
    "descrip": (240, "80s", 1), "aux_file": (320, "24s", 1), "qform_code": (344, "i", 1),
    "sform_code": (348, "i", 1), "quatern_b": (352, "d", 1), "quatern_c": (360, "d", 1),
    "quatern_d": (368, "d", 1), "qoffset_x": (376, "d", 1), "qoffset_y": (384, "d", 1),
    "qoffset_z": (392, "d", 1), "srow_x": (400, "d", 4), "srow_y": (432, "d", 4),
    "srow_z": (464, "d", 4), "slice_code": (496, "i", 1), "xyzt_units": (500, "i", 1),
    "intent_code": (504, "i", 1), "intent_name": (508, "16s", 1), "dim_info": (524, "B", 1),
    "unused_str": (525, "15s", 1),
}
N2_SIZE = 540

# datatype code -> (bitpix, numpy dtype of one voxel's components, components)
DATATYPES = {
    2: (8, "u1", 1), 4: (16, "i2", 1), 8: (32, "i4", 1), 16: (32, "f4", 1),
    32: (64, "f4", 2), 64: (64, "f8", 1), 128: (24, "u1", 3), 256: (8, "i1", 1),
    512: (16, "u2", 1), 768: (32, "u4", 1), 1024: (64, "i8", 1), 1280: (64, "u8", 1),
    1792: (128, "f8", 2), 2304: (32, "u1", 4),
}


class Image:
    """A single-file NIfTI image as header fields + extensions + voxel bytes."""

    def __init__(self, version=1, endian="<", dims=(4, 3, 2), datatype=4, data=None,
                 extensions=(), slope=1.0, inter=0.0):
        self.version = version
        self.endian = endian
        self.fields_def = N1_FIELDS if version == 1 else N2_FIELDS
        self.size = N1_SIZE if version == 1 else N2_SIZE
        self.extensions = list(extensions)  # (code, content bytes)
        bitpix, comp, ncomp = DATATYPES[datatype]
        nvox = int(np.prod(dims))
        if data is None:
            vals = (np.arange(nvox * ncomp) * 7 % 23).astype(comp)
            data = vals.astype(np.dtype(comp).newbyteorder(endian)).tobytes()
        self.data = data
        f = {}
        f["sizeof_hdr"] = self.size
        f["dim"] = [len(dims)] + list(dims) + [1] * (7 - len(dims))
        f["datatype"] = datatype
        f["bitpix"] = bitpix
        f["pixdim"] = [1.0, 2.0, 2.5, 3.0, 1.5, 1.0, 1.0, 1.0]
        f["scl_slope"] = slope
        f["scl_inter"] = inter
        f["xyzt_units"] = 2 | 8
        f["qform_code"] = 1
        f["sform_code"] = 2
        f["quatern_b"], f["quatern_c"], f["quatern_d"] = 0.0, 0.0, 0.0
        f["qoffset_x"], f["qoffset_y"], f["qoffset_z"] = -4.0, -3.0, -2.0
        f["srow_x"] = [2.0, 0.0, 0.0, -4.0]
        f["srow_y"] = [0.0, 2.5, 0.0, -3.0]
        f["srow_z"] = [0.0, 0.0, 3.0, -2.0]
        f["descrip"] = b"boldcast fuzz seed"
        f["magic"] = b"n+1\x00" if version == 1 else b"n+2\x00\r\n\x1a\n"
        self.fields = f
        self.vox_offset = None  # computed unless set

    def ext_bytes(self):
        out = b""
        for code, content in self.extensions:
            esize = 8 + len(content)
            esize += (-esize) % 16
            out += struct.pack(self.endian + "ii", esize, code) + content.ljust(esize - 8, b"\x00")
        return out

    def header_bytes(self):
        b = bytearray(self.size)
        for name, value in self.fields.items():
            off, fmt, count = self.fields_def[name]
            vals = value if count > 1 else [value]
            if fmt.endswith("s"):
                struct.pack_into(fmt, b, off, vals[0])
            else:
                struct.pack_into(self.endian + fmt * count, b, off, *vals)
        return b

    def bytes(self):
        ext = self.ext_bytes()
        extender = bytes([1 if self.extensions else 0, 0, 0, 0])
        off = self.vox_offset
        if off is None:
            off = self.size + 4 + len(ext)
            off += (-off) % 16
        hdr = self.header_bytes()
        voff_def = self.fields_def["vox_offset"]
        struct.pack_into(self.endian + voff_def[1], hdr, voff_def[0], off)
        body = bytes(hdr) + extender + ext
        body = body.ljust(off, b"\x00") if off >= len(body) else body
        return body + self.data


def set_field(buf, version, endian, name, value, index=None):
    """Overwrites one header field (or one element of an array field) in buf."""
    off, fmt, count = (N1_FIELDS if version == 1 else N2_FIELDS)[name]
    if index is not None:
        off += index * struct.calcsize(fmt)
        count = 1
    b = bytearray(buf)
    if fmt.endswith("s"):
        struct.pack_into(fmt, b, off, value)
    elif fmt in "fd":
        struct.pack_into(endian + fmt, b, off, value)
    else:
        # Integers: wrap to the field's width so any boundary value fits.
        bits = struct.calcsize(fmt) * 8
        v = int(value) & ((1 << bits) - 1)
        struct.pack_into(endian + fmt.upper() if fmt != "B" else "B", b, off, v)
    return bytes(b)


def gz(data, level=6, mtime=0):
    return gzip.compress(data, compresslevel=level, mtime=mtime)


# ----------------------------------------------------------------------------

def build(out_dir):
    rng = random.Random(SEED)
    files = {}

    def add(name, data):
        assert "gen-" + name not in files, name
        files["gen-" + name] = data

    # --- seeds ---------------------------------------------------------------
    n1le = Image(1, "<", (4, 3, 2), datatype=4, slope=2.0, inter=1.0).bytes()
    be = Image(1, ">", (4, 3, 2, 2), datatype=16)
    be.fields["sform_code"] = 0
    n1be = be.bytes()
    n2 = Image(2, "<", (4, 3, 2), datatype=2).bytes()
    ext = Image(1, "<", (3, 2, 2), datatype=64,
                extensions=[(6, b"a comment extension"), (4, b"<afni/>")]).bytes()
    n2ext_be = Image(2, ">", (2, 2, 2), datatype=512, extensions=[(0, b"x" * 20)]).bytes()
    seeds = {"n1le": (n1le, 1, "<"), "n1be": (n1be, 1, ">"), "n2le": (n2, 2, "<"),
             "n1ext": (ext, 1, "<"), "n2ext-be": (n2ext_be, 2, ">")}
    for name, (data, _, _) in seeds.items():
        add(f"seed-{name}.nii", data)
    add("seed-n1le.nii.gz", gz(n1le))
    add("seed-n2le.nii.gz", gz(n2, 9))
    add("seed-n1ext.nii.gz", gz(ext, 1))
    # Concatenated gzip members (the reader must join them), and a split mid-header.
    add("seed-n1be-2members.nii.gz", gz(n1be[:200]) + gz(n1be[200:]))
    add("seed-n1le-3members.nii.gz", gz(n1le[:100]) + gz(n1le[100:360]) + gz(n1le[360:]))

    # One valid file per datatype (NIfTI-1 LE for all; BE for a few).
    for code in DATATYPES:
        add(f"type-{code}.nii", Image(1, "<", (4, 3, 2), datatype=code, slope=1.5, inter=-2.0).bytes())
    for code in (4, 32, 128, 1792):
        add(f"type-{code}-be.nii", Image(1, ">", (3, 2, 2), datatype=code).bytes())
    # Special values in float data: NaN, +-Inf, denormals, -0.
    fl = np.array([np.nan, np.inf, -np.inf, 1e-45, -0.0, 3.4e38, -3.4e38, 1.0] * 3, dtype="<f4")
    add("float-specials.nii", Image(1, "<", (4, 3, 2), datatype=16, data=fl.tobytes()).bytes())
    dv = np.array([np.nan, np.inf, -np.inf, 5e-324, -0.0, 1.7e308, -1.7e308, 1.0] * 3, dtype="<f8")
    add("double-specials.nii", Image(2, "<", (4, 3, 2), datatype=64, data=dv.tobytes(),
                                     slope=1e300, inter=1e300).bytes())
    # 1D, 7D, a 1-voxel image, 5D; an Analyze-style single file (no magic).
    add("dims-1d.nii", Image(1, "<", (24,), datatype=4).bytes())
    add("dims-7d.nii", Image(1, "<", (2, 1, 2, 1, 3, 1, 2), datatype=2).bytes())
    add("dims-1vox.nii", Image(1, "<", (1, 1, 1), datatype=16).bytes())
    add("dims-5d.nii", Image(2, "<", (2, 3, 1, 1, 2), datatype=8).bytes())
    analyze = Image(1, "<", (4, 3, 2), datatype=4)
    analyze.fields["magic"] = b"\x00\x00\x00\x00"
    add("analyze-in-nii.nii", analyze.bytes())
    # Compressible but larger (4 MB of zeros -> ~4 KB gzip): the inflate path.
    big = Image(1, "<", (256, 256, 64), datatype=2, data=bytes(256 * 256 * 64))
    add("big-zeros.nii.gz", gz(big.bytes(), 9))

    # --- header field boundary values ----------------------------------------
    nan, inf = float("nan"), float("inf")
    n1_cases = [
        ("sizeof_hdr", None, [0, 347, 540, -1, 0x5C010000]),
        ("dim", 0, [0, 8, -1, 7, 0x0300]),
        ("dim", 1, [0, -1, 32767]),
        ("dim", 3, [32767]),
        ("dim", 4, [0, -5]),
        ("datatype", None, [0, 1, 3, 1536, 2048, -1]),
        ("bitpix", None, [0, 7, 15, 64]),
        ("vox_offset", None, [0.0, 100.0, 351.0, 353.0, 1e9, -352.0, nan, inf]),
        ("scl_slope", None, [nan, inf, -inf, 0.0, 3.4e38, -1e-40]),
        ("scl_inter", None, [nan, inf]),
        ("pixdim", 0, [0.0, -1.0, nan]),
        ("pixdim", 1, [0.0, -1.0, nan]),
        ("pixdim", 4, [0.0, nan]),
        ("qform_code", None, [-1, 5]),
        ("sform_code", None, [-1, 5]),
        ("quatern_b", None, [1.5, nan]),
        ("xyzt_units", None, [255]),
        ("slice_code", None, [255]),
        ("slice_start", None, [-1]),
        ("dim_info", None, [255]),
        ("intent_code", None, [32767]),
        ("magic", None, [b"ni1\x00", b"n+2\x00", b"xxxx", b"\x00\x00\x00\x00"]),
        ("descrip", None, [b"D" * 80]),
    ]
    data, ver, end = seeds["n1le"]
    for name, idx, values in n1_cases:
        for v in values:
            tag = f"{name}{'' if idx is None else idx}"
            vs = v.hex() if isinstance(v, bytes) else (repr(v) if isinstance(v, float) else str(v))
            add(f"n1le-{tag}-{vs.replace('-', 'm').replace('.', 'p')}.nii",
                set_field(data, ver, end, name, v, idx))
    # srow all zero (singular sform), srow NaN/Inf.
    z = data
    for i in range(4):
        for row in ("srow_x", "srow_y", "srow_z"):
            z = set_field(z, 1, "<", row, 0.0, i)
    add("n1le-srow-zero.nii", z)
    add("n1le-srow-nan.nii", set_field(data, 1, "<", "srow_y", nan, 1))
    add("n1le-srow-inf.nii", set_field(data, 1, "<", "srow_x", inf, 3))
    # Product of dims overflowing 64 bits (32767^7) and 32 bits.
    d = data
    for i in range(1, 8):
        d = set_field(d, 1, "<", "dim", 32767, i)
    add("n1le-dims-all-32767.nii", set_field(d, 1, "<", "dim", 7, 0))
    add("n1le-dims-2g.nii", set_field(set_field(data, 1, "<", "dim", 32767, 1), 1, "<", "dim", 32767, 2))
    # Same boundaries on the big-endian seed, on the fields that read data.
    data, ver, end = seeds["n1be"]
    for name, idx, values in [("dim", 0, [8]), ("datatype", None, [3, 128]),
                              ("bitpix", None, [8]), ("vox_offset", None, [1e9, -1.0]),
                              ("scl_slope", None, [nan]), ("sizeof_hdr", None, [0x5C010000])]:
        for v in values:
            vs = repr(v) if isinstance(v, float) else str(v)
            add(f"n1be-{name}{'' if idx is None else idx}-{vs.replace('-', 'm').replace('.', 'p')}.nii",
                set_field(data, ver, end, name, v, idx))

    # NIfTI-2: 64-bit fields.
    data, ver, end = seeds["n2le"]
    n2_cases = [
        ("sizeof_hdr", None, [539, 348]),
        ("dim", 0, [0, 8, -1]),
        ("dim", 1, [0, -1, 1 << 62, (1 << 63) - 1]),
        ("dim", 2, [1 << 31]),
        ("datatype", None, [3, 1536]),
        ("bitpix", None, [16]),
        ("vox_offset", None, [0, 540, 543, 545, -544, 1 << 40, (1 << 63) - 1, -(1 << 63)]),
        ("scl_slope", None, [nan, inf]),
        ("qform_code", None, [1 << 30]),
        ("sform_code", None, [1 << 31]),
        ("slice_start", None, [(1 << 63) - 1]),
        ("xyzt_units", None, [-1]),
        ("magic", None, [b"n+2\x00\n\n\n\n", b"n+1\x00\r\n\x1a\n", b"ni2\x00\r\n\x1a\n", b"\x00" * 8]),
    ]
    for name, idx, values in n2_cases:
        for v in values:
            tag = f"{name}{'' if idx is None else idx}"
            vs = v.hex() if isinstance(v, bytes) else (repr(v) if isinstance(v, float) else str(v))
            add(f"n2le-{tag}-{vs.replace('-', 'm').replace('.', 'p')}.nii",
                set_field(data, ver, end, name, v, idx))
    # dims whose product overflows 64 bits: 2^22 x 2^22 x 2^22.
    d = data
    for i in (1, 2, 3):
        d = set_field(d, 2, "<", "dim", 1 << 22, i)
    add("n2le-dims-overflow.nii", d)

    # --- extensions -----------------------------------------------------------
    data, ver, end = seeds["n1ext"]
    first = N1_SIZE + 4  # esize of the first extension
    second = first + 32  # the comment extension is 32 bytes

    def put_i32(buf, off, v):
        b = bytearray(buf)
        struct.pack_into("<I", b, off, v & 0xFFFFFFFF)
        return bytes(b)

    for v in (0, 8, 7, 17, 24, -16, 0x7FFFFFFF, 400):
        add(f"ext-esize-{str(v).replace('-', 'm')}.nii", put_i32(data, first, v))
    for v in (0, 12, 1000):
        add(f"ext-second-esize-{str(v).replace('-', 'm')}.nii", put_i32(data, second, v))
    add("ext-ecode-neg.nii", put_i32(data, first + 4, -1))
    add("ext-ecode-huge.nii", put_i32(data, first + 4, 0xFFFF))
    # extender set but no room for extensions; extender clear with extensions present.
    b = bytearray(seeds["n1le"][0])
    b[348] = 1
    add("ext-extender-no-room.nii", bytes(b))
    b = bytearray(data)
    b[348] = 0
    add("ext-extender-clear.nii", bytes(b))
    # vox_offset inside the extensions, and just before their end.
    add("ext-voxoff-inside.nii", set_field(data, 1, "<", "vox_offset", 368.0))
    add("ext-voxoff-short.nii", set_field(data, 1, "<", "vox_offset", float(len(data) - 200)))
    add("ext-n2-esize-huge.nii", bytes(seeds["n2ext-be"][0][:544]) + struct.pack(">i", 0x7FFFFFF0)
        + seeds["n2ext-be"][0][548:])

    # --- truncations ------------------------------------------------------------
    for name in ("n1le", "n2le", "n1ext"):
        data = seeds[name][0]
        if seeds[name][1] == 1:
            cuts = {0, 3, 100, 347, 348, 351, 352, 353, len(data) - 1}
        else:
            cuts = {4, 200, 539, 540, 543, 544, len(data) - 1}
        cuts |= {rng.randrange(1, len(data)) for _ in range(2)}
        for c in sorted(x for x in cuts if 0 <= x < len(data)):
            add(f"trunc-{name}-{c:04d}.nii", data[:c])

    # --- random byte flips (header-weighted) ------------------------------------
    for name, (data, _, _) in seeds.items():
        for k in range(5):
            b = bytearray(data)
            for _ in range(rng.randint(1, 4)):
                pos = rng.randrange(len(b)) if rng.random() < 0.25 else rng.randrange(min(len(b), 352))
                b[pos] = rng.randrange(256)
            add(f"flip-{name}-{k}.nii", bytes(b))

    # --- gzip damage --------------------------------------------------------------
    g = gz(seeds["n1le"][0])
    for c in sorted({2, 10, 20, len(g) // 2, len(g) - 8, len(g) - 4, len(g) - 1}):
        add(f"gz-trunc-{c:04d}.nii.gz", g[:c])
    for k in range(8):
        b = bytearray(g)
        pos = rng.randrange(10, len(b))
        b[pos] ^= 1 << rng.randrange(8)
        add(f"gz-bitflip-{k}-{pos:04d}.nii.gz", bytes(b))
    b = bytearray(g)
    b[-8] ^= 0xFF  # CRC
    add("gz-bad-crc.nii.gz", bytes(b))
    b = bytearray(g)
    b[-4] ^= 0x01  # ISIZE
    add("gz-bad-isize.nii.gz", bytes(b))
    b = bytearray(g)
    b[3] = 0x04 | 0x08  # FEXTRA | FNAME with no such fields: header parse runs into the stream
    add("gz-bad-flags.nii.gz", bytes(b))
    b = bytearray(g)
    b[2] = 7  # compression method other than deflate
    add("gz-bad-method.nii.gz", bytes(b))
    add("gz-trailing-garbage.nii.gz", g + b"garbage!")
    add("gz-trailing-zeros.nii.gz", g + bytes(64))
    add("gz-empty-member.nii.gz", gz(b""))
    add("gz-empty-then-image.nii.gz", gz(b"") + g)
    add("gz-of-truncated.nii.gz", gz(seeds["n1le"][0][:300]))
    add("gz-raw-zlib.nii.gz", zlib.compress(seeds["n1le"][0]))
    add("gz-magic-only.nii.gz", b"\x1f\x8b")
    add("gz-n2-member-cut.nii.gz", gz(seeds["n2le"][0])[:-3] + gz(seeds["n2le"][0]))
    big_g = files["gen-big-zeros.nii.gz"]
    add("gz-big-truncated.nii.gz", big_g[: len(big_g) // 2])
    # An image that claims more voxels than the stream holds.
    add("gz-claims-more.nii.gz", gz(set_field(seeds["n1le"][0], 1, "<", "dim", 400, 1)))

    # --- other odd inputs ---------------------------------------------------------
    add("empty.nii", b"")
    add("zeros-348.nii", bytes(348))
    add("zeros-540.nii", bytes(540))
    add("ff-352.nii", b"\xff" * 352)
    add("just-sizeof-348.nii", struct.pack("<i", 348))
    add("just-sizeof-540.nii", struct.pack("<i", 540))

    # --- write ----------------------------------------------------------------------
    os.makedirs(out_dir, exist_ok=True)
    for old in os.listdir(out_dir):
        if old.startswith("gen-"):
            os.remove(os.path.join(out_dir, old))
    total = 0
    for name in sorted(files):
        with open(os.path.join(out_dir, name), "wb") as f:
            f.write(files[name])
        total += len(files[name])
    if total > BUDGET_BYTES:
        raise SystemExit(f"corpus is {total} bytes, over the {BUDGET_BYTES}-byte budget")
    print(f"wrote {len(files)} files, {total} bytes, into {out_dir}")


def main(argv):
    here = os.path.dirname(os.path.abspath(__file__))
    out_dir = argv[1] if len(argv) > 1 else os.path.join(here, "corpus", "nifti")
    build(out_dir)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))

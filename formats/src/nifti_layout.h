// Byte offsets of the NIfTI-1 (348-byte; Analyze 7.5 shares the first 148 bytes
// and the size) and NIfTI-2 (540-byte) headers, from nifti1.h and nifti2.h.
#pragma once

#include <cstddef>

namespace boldcast::nifti_layout {

namespace n1 {
constexpr int size = 348;
constexpr size_t sizeof_hdr = 0, dim_info = 39, dim = 40, intent_p1 = 56, intent_code = 68, datatype = 70,
                 bitpix = 72, slice_start = 74, pixdim = 76, vox_offset = 108, scl_slope = 112, scl_inter = 116,
                 slice_end = 120, slice_code = 122, xyzt_units = 123, cal_max = 124, cal_min = 128,
                 slice_duration = 132, toffset = 136, descrip = 148, aux_file = 228, qform_code = 252,
                 sform_code = 254, quatern_b = 256, quatern_c = 260, quatern_d = 264, qoffset_x = 268,
                 qoffset_y = 272, qoffset_z = 276, srow_x = 280, srow_y = 296, srow_z = 312, intent_name = 328,
                 magic = 344;
static_assert(magic + 4 == size, "NIfTI-1 header is 348 bytes");
}  // namespace n1

namespace n2 {
constexpr int size = 540;
constexpr size_t sizeof_hdr = 0, magic = 4, datatype = 12, bitpix = 14, dim = 16, intent_p1 = 80, pixdim = 104,
                 vox_offset = 168, scl_slope = 176, scl_inter = 184, cal_max = 192, cal_min = 200,
                 slice_duration = 208, toffset = 216, slice_start = 224, slice_end = 232, descrip = 240,
                 aux_file = 320, qform_code = 344, sform_code = 348, quatern_b = 352, quatern_c = 360,
                 quatern_d = 368, qoffset_x = 376, qoffset_y = 384, qoffset_z = 392, srow_x = 400, srow_y = 432,
                 srow_z = 464, slice_code = 496, xyzt_units = 500, intent_code = 504, intent_name = 508,
                 dim_info = 524, unused_str = 525;
static_assert(unused_str + 15 == size, "NIfTI-2 header is 540 bytes");
static_assert(dim + 8 * 8 == intent_p1 && pixdim + 8 * 8 == vox_offset && srow_x + 3 * 32 == slice_code,
              "NIfTI-2 array fields are contiguous");
}  // namespace n2

}  // namespace boldcast::nifti_layout

#pragma once
/// \file
/// The NPY format, version 1.0 (numpy's `np.save` / `np.load`), for little-endian float32 and
/// int32 arrays in C order. Tiny on purpose: a 10-byte preamble (magic, version, header length),
/// a Python-literal dict `{'descr': '<f4', 'fortran_order': False, 'shape': (T, 4), }` padded
/// with spaces to a multiple of 64 bytes and ended by '\n', then the raw data.
///
/// A (T, d) C-order array is exactly an Eigen d x T column-major matrix, so observations load
/// straight into the obs_dim x T layout the rest of elemental uses.
///
/// Reading checks the magic, the version, the dtype, the order and that the file holds exactly
/// the bytes the shape promises, and throws `io_error` tagged `elemental.io.demo_npy` or
/// `elemental.io.demo_truncated` with the file name and the problem.
#include <elemental/util/error.hpp>

#include <bit>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

namespace elemental::npy {

static_assert(std::endian::native == std::endian::little, "the NPY writer assumes a little-endian host");

/// A loaded array: its shape and its raw little-endian values.
struct array {
    std::string descr; ///< "<f4" or "<i4"
    std::vector<std::int64_t> shape;
    std::string data;  ///< raw bytes, C order

    [[nodiscard]] std::int64_t count() const {
        std::int64_t n = 1;
        for (auto s : shape) n *= s;
        return n;
    }
};

namespace detail {

inline std::string header(std::string_view descr, const std::vector<std::int64_t>& shape) {
    std::string dict = "{'descr': '" + std::string(descr) + "', 'fortran_order': False, 'shape': (";
    for (std::size_t i = 0; i < shape.size(); ++i) {
        dict += std::to_string(shape[i]);
        if (shape.size() == 1 || i + 1 < shape.size()) dict += ",";
        if (i + 1 < shape.size()) dict += " ";
    }
    dict += "), }";
    // Pad so that preamble (10 bytes) + dict + '\n' is a multiple of 64 (numpy's alignment).
    const std::size_t total = 10 + dict.size() + 1;
    dict.append((64 - total % 64) % 64, ' ');
    dict += '\n';
    std::string out("\x93NUMPY\x01\x00", 8);
    out.push_back(static_cast<char>(dict.size() & 0xff));
    out.push_back(static_cast<char>((dict.size() >> 8) & 0xff));
    return out + dict;
}

[[noreturn]] inline void fail(std::string_view tag, const std::string& file, const std::string& what) {
    throw io_error(tag, file + ": " + what);
}

/// The value text of `'key': value` in a header dict (without surrounding spaces).
inline std::string field(const std::string& dict, const std::string& key, const std::string& file) {
    const auto k = dict.find("'" + key + "'");
    if (k == std::string::npos) fail("elemental.io.demo_npy", file, "NPY header has no '" + key + "' entry");
    auto p = dict.find(':', k);
    if (p == std::string::npos) fail("elemental.io.demo_npy", file, "NPY header entry '" + key + "' has no value");
    ++p;
    while (p < dict.size() && dict[p] == ' ') ++p;
    std::size_t e = p;
    if (p < dict.size() && dict[p] == '(') e = dict.find(')', p) + 1;
    else if (p < dict.size() && dict[p] == '\'') e = dict.find('\'', p + 1) + 1;
    else
        while (e < dict.size() && dict[e] != ',' && dict[e] != '}') ++e;
    if (e == std::string::npos || e == 0 || e > dict.size())
        fail("elemental.io.demo_npy", file, "NPY header entry '" + key + "' is malformed");
    return dict.substr(p, e - p);
}

} // namespace detail

/// The bytes of an NPY v1.0 file holding `count` values of `descr` ("<f4" or "<i4") of `shape`.
inline std::string encode(std::string_view descr, const std::vector<std::int64_t>& shape, const void* data,
                          std::size_t bytes) {
    std::string out = detail::header(descr, shape);
    out.append(static_cast<const char*>(data), bytes);
    return out;
}

/// float32 array of `shape` from `values` (C order).
inline std::string encode_f32(const std::vector<std::int64_t>& shape, const float* values, std::size_t count) {
    return encode("<f4", shape, values, count * sizeof(float));
}
/// int32 array of `shape` from `values`.
inline std::string encode_i32(const std::vector<std::int64_t>& shape, const std::int32_t* values, std::size_t count) {
    return encode("<i4", shape, values, count * sizeof(std::int32_t));
}

/// Parses NPY bytes (`file` names them in errors). Accepts versions 1.0 and 2.0 (numpy writes
/// 2.0 only for headers over 64 KiB), C order only.
inline array decode(const std::string& bytes, const std::string& file) {
    using detail::fail;
    if (bytes.size() < 10 || bytes.compare(0, 6, "\x93NUMPY") != 0)
        fail("elemental.io.demo_npy", file, "not an NPY file (missing the \\x93NUMPY magic)");
    const auto major = static_cast<unsigned char>(bytes[6]);
    std::size_t header_len = 0, pre = 0;
    if (major == 1) {
        header_len = static_cast<unsigned char>(bytes[8]) | (static_cast<std::size_t>(static_cast<unsigned char>(bytes[9])) << 8);
        pre = 10;
    } else if (major == 2 || major == 3) {
        if (bytes.size() < 12) fail("elemental.io.demo_truncated", file, "file ends inside the NPY preamble");
        for (int i = 0; i < 4; ++i)
            header_len |= static_cast<std::size_t>(static_cast<unsigned char>(bytes[8 + static_cast<std::size_t>(i)])) << (8 * i);
        pre = 12;
    } else {
        fail("elemental.io.demo_npy", file, "NPY format version " + std::to_string(major) + " is not supported (1 or 2)");
    }
    if (bytes.size() < pre + header_len) fail("elemental.io.demo_truncated", file, "file ends inside the NPY header");
    const std::string dict = bytes.substr(pre, header_len);
    array a;
    std::string descr = detail::field(dict, "descr", file);
    if (descr.size() < 2) fail("elemental.io.demo_npy", file, "NPY descr " + descr + " is malformed");
    a.descr = descr.substr(1, descr.size() - 2);
    if (a.descr != "<f4" && a.descr != "<i4")
        fail("elemental.io.demo_dtype", file, "dtype '" + a.descr + "' is not supported (expected '<f4' or '<i4')");
    if (detail::field(dict, "fortran_order", file) != "False")
        fail("elemental.io.demo_npy", file, "Fortran-order arrays are not supported (save with C order)");
    const std::string shape = detail::field(dict, "shape", file);
    std::size_t p = 1;
    while (p < shape.size()) {
        while (p < shape.size() && (shape[p] == ' ' || shape[p] == ',')) ++p;
        if (p >= shape.size() || shape[p] == ')') break;
        std::size_t used = 0;
        long long v = 0;
        try {
            v = std::stoll(shape.substr(p), &used);
        } catch (const std::exception&) {
            fail("elemental.io.demo_npy", file, "NPY shape " + shape + " is malformed");
        }
        if (v < 0) fail("elemental.io.demo_npy", file, "NPY shape " + shape + " has a negative dimension");
        a.shape.push_back(v);
        p += used;
    }
    const std::size_t want = static_cast<std::size_t>(a.count()) * 4;
    const std::size_t have = bytes.size() - pre - header_len;
    if (have < want)
        fail("elemental.io.demo_truncated", file,
             "truncated: shape " + shape + " needs " + std::to_string(want) + " data bytes, the file has " +
                 std::to_string(have));
    if (have > want)
        fail("elemental.io.demo_npy", file,
             std::to_string(have - want) + " bytes after the data of shape " + shape);
    a.data = bytes.substr(pre + header_len);
    return a;
}

/// Values of a float32 array.
inline std::vector<float> as_f32(const array& a, const std::string& file) {
    if (a.descr != "<f4") detail::fail("elemental.io.demo_dtype", file, "dtype '" + a.descr + "', expected '<f4'");
    std::vector<float> v(static_cast<std::size_t>(a.count()));
    std::memcpy(v.data(), a.data.data(), v.size() * sizeof(float));
    return v;
}
/// Values of an int32 array.
inline std::vector<std::int32_t> as_i32(const array& a, const std::string& file) {
    if (a.descr != "<i4") detail::fail("elemental.io.demo_dtype", file, "dtype '" + a.descr + "', expected '<i4'");
    std::vector<std::int32_t> v(static_cast<std::size_t>(a.count()));
    std::memcpy(v.data(), a.data.data(), v.size() * sizeof(std::int32_t));
    return v;
}

} // namespace elemental::npy

#pragma once
/// \file
/// Byte encodings the VLM layer needs: base64 for image data URIs (util/base64.hpp) and SHA-256 (OpenSSL's EVP,
/// already a dependency of the core target, in util/sha256.hpp) for content addresses.
#include <elemental/util/base64.hpp>
#include <elemental/util/sha256.hpp>

#include <cstdint>
#include <string>
#include <string_view>

namespace elemental::vlm {

/// Standard base64 (util/base64.hpp).
using elemental::base64_encode;

/// SHA-256 as 64 lowercase hex digits (util/sha256.hpp).
using elemental::sha256_hex;

} // namespace elemental::vlm

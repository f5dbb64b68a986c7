#pragma once
/// \file
/// SHA-256 through OpenSSL's EVP interface: the content address of the module cache and of
/// the VLM record (vlm/cache.hpp).
#include <elemental/util/error.hpp>

#include <openssl/evp.h>

#include <memory>
#include <string>
#include <string_view>

namespace elemental {

/// Incremental SHA-256; `hex()` finishes it and returns 64 lowercase hex digits.
class sha256 {
public:
    sha256() : ctx_(EVP_MD_CTX_new(), &EVP_MD_CTX_free) {
        if (!ctx_ || EVP_DigestInit_ex(ctx_.get(), EVP_sha256(), nullptr) != 1)
            throw error("elemental.internal.sha256", "OpenSSL could not initialise SHA-256");
    }
    /// Adds `data`. Fields of a composite key are framed with their length so that ("ab", "c")
    /// and ("a", "bc") never hash alike.
    sha256& field(std::string_view data) {
        const std::string len = std::to_string(data.size()) + ":";
        update(len);
        update(data);
        return *this;
    }
    sha256& update(std::string_view data) {
        if (EVP_DigestUpdate(ctx_.get(), data.data(), data.size()) != 1)
            throw error("elemental.internal.sha256", "OpenSSL SHA-256 update failed");
        return *this;
    }
    [[nodiscard]] std::string hex() {
        unsigned char md[EVP_MAX_MD_SIZE];
        unsigned int n = 0;
        if (EVP_DigestFinal_ex(ctx_.get(), md, &n) != 1)
            throw error("elemental.internal.sha256", "OpenSSL SHA-256 final failed");
        static constexpr char digits[] = "0123456789abcdef";
        std::string out(2 * n, '0');
        for (unsigned int i = 0; i < n; ++i) {
            out[2 * i] = digits[md[i] >> 4];
            out[2 * i + 1] = digits[md[i] & 15];
        }
        return out;
    }

private:
    std::unique_ptr<EVP_MD_CTX, void (*)(EVP_MD_CTX*)> ctx_;
};

/// SHA-256 of one string, hex.
inline std::string sha256_hex(std::string_view data) { return sha256().update(data).hex(); }

} // namespace elemental

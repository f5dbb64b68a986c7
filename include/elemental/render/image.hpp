#pragma once
/// \file
/// Images in memory and their PNG encoding. An `image` is 8-bit RGBA, rows top to bottom; the
/// alpha channel of a rendered frame holds the robot's coverage (0 = background or ground,
/// 1 = robot, fractions along anti-aliased edges), which the composer uses to superimpose frames.
///
/// PNG goes through stb_image_write (libstb-dev), compiled here with `STB_IMAGE_WRITE_STATIC`
/// so every translation unit gets its own private copy and the header stays header-only safe.
/// A translation unit that also includes stb_image_write.h itself must include it *after* this
/// header (the include guard then keeps our static implementation). This header needs neither
/// OSMesa nor Bullet.
#include <elemental/util/atomic_file.hpp>
#include <elemental/util/error.hpp>

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#ifndef STB_IMAGE_WRITE_IMPLEMENTATION
#define ELEMENTAL_STB_OWN_IMPLEMENTATION
#define STB_IMAGE_WRITE_STATIC
#define STB_IMAGE_WRITE_IMPLEMENTATION
#endif
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wconversion"
#pragma GCC diagnostic ignored "-Wpedantic"
#include <stb/stb_image_write.h>
#pragma GCC diagnostic pop
#ifdef ELEMENTAL_STB_OWN_IMPLEMENTATION
#undef STB_IMAGE_WRITE_IMPLEMENTATION
#undef ELEMENTAL_STB_OWN_IMPLEMENTATION
#endif

namespace elemental::render {

/// 8-bit RGBA pixels, row-major, top row first.
struct image {
    int width = 0;
    int height = 0;
    std::vector<std::uint8_t> rgba; ///< width * height * 4

    image() = default;
    image(int w, int h) : width(w), height(h), rgba(static_cast<std::size_t>(w) * static_cast<std::size_t>(h) * 4, 0) {}

    [[nodiscard]] bool empty() const noexcept { return width == 0 || height == 0; }
    [[nodiscard]] std::uint8_t* at(int x, int y) noexcept {
        return rgba.data() + (static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x)) * 4;
    }
    [[nodiscard]] const std::uint8_t* at(int x, int y) const noexcept {
        return rgba.data() + (static_cast<std::size_t>(y) * static_cast<std::size_t>(width) + static_cast<std::size_t>(x)) * 4;
    }
    /// Fills every pixel with one colour.
    void fill(std::uint8_t r, std::uint8_t g, std::uint8_t b, std::uint8_t a = 255) {
        for (std::size_t i = 0; i < rgba.size(); i += 4) {
            rgba[i] = r;
            rgba[i + 1] = g;
            rgba[i + 2] = b;
            rgba[i + 3] = a;
        }
    }
};

/// Copies `src` into `dst` with its top-left corner at (x0, y0) (clipped to `dst`).
inline void blit(const image& src, image& dst, int x0, int y0) {
    for (int y = 0; y < src.height; ++y) {
        const int dy = y0 + y;
        if (dy < 0 || dy >= dst.height) continue;
        for (int x = 0; x < src.width; ++x) {
            const int dx = x0 + x;
            if (dx < 0 || dx >= dst.width) continue;
            const auto* s = src.at(x, y);
            auto* d = dst.at(dx, dy);
            for (int c = 0; c < 4; ++c) d[c] = s[c];
        }
    }
}

/// PNG bytes of `img`. `keep_alpha = false` writes RGB (what a VLM and a browser want: rendered
/// frames carry coverage, not transparency, in their alpha).
inline std::string encode_png(const image& img, bool keep_alpha = false) {
    if (img.empty()) throw io_error("elemental.render.empty_image", "cannot encode an empty image as PNG");
    const int comp = keep_alpha ? 4 : 3;
    std::vector<std::uint8_t> packed;
    const std::uint8_t* data = img.rgba.data();
    if (!keep_alpha) {
        packed.resize(static_cast<std::size_t>(img.width) * static_cast<std::size_t>(img.height) * 3);
        for (std::size_t i = 0, j = 0; i < img.rgba.size(); i += 4, j += 3) {
            packed[j] = img.rgba[i];
            packed[j + 1] = img.rgba[i + 1];
            packed[j + 2] = img.rgba[i + 2];
        }
        data = packed.data();
    }
    std::string out;
    auto sink = [](void* ctx, void* bytes, int n) {
        static_cast<std::string*>(ctx)->append(static_cast<const char*>(bytes), static_cast<std::size_t>(n));
    };
    if (!stbi_write_png_to_func(sink, &out, img.width, img.height, comp, data, img.width * comp))
        throw io_error("elemental.render.png_encode",
                       "stb_image_write could not encode a " + std::to_string(img.width) + "x" +
                           std::to_string(img.height) + " image");
    return out;
}

/// Writes `img` as a PNG file, atomically.
inline void write_png(const std::filesystem::path& path, const image& img, bool keep_alpha = false) {
    write_file_atomic(path, encode_png(img, keep_alpha));
}

} // namespace elemental::render

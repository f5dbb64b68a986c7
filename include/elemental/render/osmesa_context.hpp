#pragma once
/// \file
/// An offscreen OpenGL context through OSMesa (Mesa's llvmpipe on these machines): no display,
/// no GPU. RAII: the context and its colour buffer live and die together. A context is current
/// in one thread at a time; `make_current()` binds it to the calling thread (the renderer calls
/// it before every frame, so several renderers can share a thread).
#include <elemental/util/error.hpp>

#include <GL/gl.h>
#include <GL/osmesa.h>

#include <cstdint>
#include <string>
#include <vector>

namespace elemental::render {

class osmesa_context {
public:
    /// A width x height RGBA8 context with a 24-bit depth buffer. Throws
    /// `[elemental.render.osmesa]` when Mesa refuses (size beyond OSMESA_MAX_WIDTH, no memory).
    osmesa_context(int width, int height) : width_(width), height_(height) {
        if (width < 1 || height < 1 || width > 16384 || height > 16384)
            throw config_error("elemental.render.size", "render target " + std::to_string(width) + "x" +
                                                            std::to_string(height) + " must be within 1..16384 pixels");
        ctx_ = OSMesaCreateContextExt(OSMESA_RGBA, 24, 0, 0, nullptr);
        if (!ctx_) throw error("elemental.render.osmesa", "OSMesaCreateContextExt failed (is libosmesa6 installed?)");
        buffer_.assign(static_cast<std::size_t>(width) * static_cast<std::size_t>(height) * 4, 0);
        make_current();
    }
    osmesa_context(const osmesa_context&) = delete;
    osmesa_context& operator=(const osmesa_context&) = delete;
    ~osmesa_context() {
        if (ctx_) OSMesaDestroyContext(ctx_);
    }

    /// Binds this context and its buffer to the calling thread.
    void make_current() {
        if (!OSMesaMakeCurrent(ctx_, buffer_.data(), GL_UNSIGNED_BYTE, width_, height_))
            throw error("elemental.render.osmesa", "OSMesaMakeCurrent failed for a " + std::to_string(width_) + "x" +
                                                       std::to_string(height_) + " buffer");
    }

    /// The colour buffer after `glFinish()`: RGBA8, bottom row first (OpenGL's convention).
    [[nodiscard]] const std::uint8_t* pixels() const noexcept { return buffer_.data(); }
    [[nodiscard]] int width() const noexcept { return width_; }
    [[nodiscard]] int height() const noexcept { return height_; }

private:
    int width_;
    int height_;
    OSMesaContext ctx_ = nullptr;
    std::vector<std::uint8_t> buffer_;
};

} // namespace elemental::render

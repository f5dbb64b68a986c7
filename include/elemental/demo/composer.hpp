#pragma once
/// \file
/// Composing one picture from the frames of an episode (paper, Fig. "visual demonstrations"):
///
/// - superimposed (locomotion): K frames sampled evenly along the episode are laid over one
///   background, earliest first. Frame k enters with opacity `min_alpha + (1 - min_alpha) k/(K-1)`,
///   so earlier poses are fainter and the last pose is solid: shading shows time. Each rendered
///   frame's alpha is the robot's coverage, and the robot is composited premultiplied
///   (`frame - background * (1 - coverage)`), so anti-aliased edges stay clean.
/// - keyframes (manipulation): four frames tiled 2 x 2 in reading order, each with a thin bar
///   along its bottom edge filled to the keyframe's time in the episode.
///
/// Pure pixel arithmetic: no OSMesa, no Bullet. The renderer-driven side is visual_demo.hpp.
#include <elemental/render/image.hpp>
#include <elemental/util/error.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

namespace elemental::demo {

/// K indices spread evenly over [0, T) including the first and the last (all of them if T <= K).
inline std::vector<int> evenly_spaced(int T, int K) {
    std::vector<int> out;
    if (T <= 0 || K <= 0) return out;
    if (T <= K) {
        for (int t = 0; t < T; ++t) out.push_back(t);
        return out;
    }
    for (int k = 0; k < K; ++k)
        out.push_back(K == 1 ? T - 1 : static_cast<int>(std::lround(static_cast<double>(k) * (T - 1) / (K - 1))));
    return out;
}

/// Indices of the frames at `fractions` (each in [0, 1]) of an episode of T frames.
inline std::vector<int> at_fractions(int T, const std::vector<double>& fractions) {
    std::vector<int> out;
    for (double f : fractions) {
        if (!(f >= 0.0 && f <= 1.0))
            throw config_error("elemental.config.range", "keyframe fraction " + std::to_string(f) + " is outside [0, 1]");
        out.push_back(std::clamp(static_cast<int>(std::lround(f * (T - 1))), 0, std::max(0, T - 1)));
    }
    return out;
}

/// Lays `frames` (same size as `background`, alpha = robot coverage) over `background`, the
/// earliest faintest. `min_alpha` in (0, 1] is the first frame's opacity.
inline render::image superimpose(const render::image& background, const std::vector<render::image>& frames,
                                 double min_alpha = 0.25) {
    if (!(min_alpha > 0.0 && min_alpha <= 1.0))
        throw config_error("elemental.config.range", "visual.min_alpha = " + std::to_string(min_alpha) + " is outside (0, 1]");
    render::image out = background;
    for (std::size_t i = 3; i < out.rgba.size(); i += 4) out.rgba[i] = 255;
    const auto K = frames.size();
    for (std::size_t k = 0; k < K; ++k) {
        const auto& f = frames[k];
        if (f.width != background.width || f.height != background.height)
            throw config_error("elemental.render.frame_size", "frame " + std::to_string(k) + " is " +
                                                                  std::to_string(f.width) + "x" + std::to_string(f.height) +
                                                                  ", the background " + std::to_string(background.width) +
                                                                  "x" + std::to_string(background.height));
        const float w = K == 1 ? 1.0f
                               : static_cast<float>(min_alpha + (1.0 - min_alpha) * static_cast<double>(k) /
                                                                    static_cast<double>(K - 1));
        for (std::size_t p = 0; p < f.rgba.size(); p += 4) {
            const int cov = f.rgba[p + 3];
            if (cov == 0) continue;
            const float a = static_cast<float>(cov) * (1.0f / 255.0f), wa = w * a;
            for (std::size_t c = 0; c < 3; ++c) {
                const float robot_premul = std::max(0.0f, f.rgba[p + c] - background.rgba[p + c] * (1.0f - a));
                const float v = out.rgba[p + c] * (1.0f - wa) + w * robot_premul;
                out.rgba[p + c] = static_cast<std::uint8_t>(std::clamp(v + 0.5f, 0.0f, 255.0f));
            }
        }
    }
    return out;
}

/// Tiles frames (all the same size) in `columns` columns, reading order, with 2-pixel white
/// separators; `times` (fractions of the episode, one per frame) draw a progress bar in each
/// tile when given.
inline render::image tile(const std::vector<render::image>& frames, int columns, const std::vector<double>& times = {}) {
    if (frames.empty()) throw config_error("elemental.render.no_frames", "no frames to tile");
    const int w = frames[0].width, h = frames[0].height;
    const int cols = std::max(1, columns), rows = (static_cast<int>(frames.size()) + cols - 1) / cols;
    const int gap = 2;
    render::image out(cols * w + (cols - 1) * gap, rows * h + (rows - 1) * gap);
    out.fill(255, 255, 255);
    for (std::size_t k = 0; k < frames.size(); ++k) {
        const auto& f = frames[k];
        if (f.width != w || f.height != h)
            throw config_error("elemental.render.frame_size", "keyframe " + std::to_string(k) + " is " +
                                                                  std::to_string(f.width) + "x" + std::to_string(f.height) +
                                                                  ", keyframe 0 " + std::to_string(w) + "x" + std::to_string(h));
        const int x0 = static_cast<int>(k % static_cast<std::size_t>(cols)) * (w + gap);
        const int y0 = static_cast<int>(k / static_cast<std::size_t>(cols)) * (h + gap);
        render::blit(f, out, x0, y0);
        if (k < times.size()) {
            const int bar = std::min(h, std::max(3, h / 80)), filled = static_cast<int>(std::lround(std::clamp(times[k], 0.0, 1.0) * w));
            for (int y = y0 + h - bar; y < y0 + h; ++y)
                for (int x = x0; x < x0 + w; ++x) {
                    auto* px = out.at(x, y);
                    const bool on = x - x0 < filled;
                    px[0] = on ? 40 : 200;
                    px[1] = on ? 40 : 200;
                    px[2] = on ? 40 : 200;
                }
        }
    }
    for (std::size_t i = 3; i < out.rgba.size(); i += 4) out.rgba[i] = 255;
    return out;
}

} // namespace elemental::demo

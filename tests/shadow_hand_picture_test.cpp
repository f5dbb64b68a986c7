// ShadowHand's keyframe picture (the manipulation branch's visual demonstration): a scripted
// episode (the four fingers curl under the pen and lift its far end) rendered as the demos command
// renders an expert's (per-step snapshots, the task's keyframes and camera, 2 x 2 tiles), written
// to the build tree, and measured on its pixels: every tile shows the pen (light blue) and the
// goal pen beside the hand (green), and the pen has turned between the first and the last tile.
#include <elemental/demo/visual_demo.hpp>
#include <elemental/sim/vec_env.hpp>
#include <tasks/shadow_hand/shadow_hand.hpp>

#include <doctest/doctest.h>

#include <array>
#include <cstdio>
#include <filesystem>

using namespace elemental;
using tasks::shadow_hand;

namespace {

struct tile_counts {
    int pen = 0, goal = 0;
};
tile_counts count(const render::image& img, int x0, int y0, int w, int h) {
    tile_counts c;
    for (int y = y0; y < y0 + h; ++y)
        for (int x = x0; x < x0 + w; ++x) {
            const auto* p = img.at(x, y);
            const int r = p[0], g = p[1], b = p[2];
            if (b > 120 && b - r > 50 && b - g > 25) ++c.pen;
            if (g > 120 && g - r > 50 && g - b > 50) ++c.goal;
        }
    return c;
}

} // namespace

TEST_CASE("keyframe picture: a scripted episode shows the hand, the pen and the goal pen in all four tiles") {
    auto cfg = shadow_hand::config::from_json({{"max_episode_length", 100}});
    vec_env<shadow_hand> env(cfg, {.num_envs = 1, .threads = 1, .seed = 1});
    env.reset();
    auto& w = env.world(0);
    std::array<double, 24> q{}, qd{};
    w.set_state(q, qd, shadow_hand::object_start(cfg), shadow_hand::randomize_rotation_pen(0), shadow_hand::randomize_rotation(0.3, 0.4));
    std::vector<render::scene_snapshot> frames{render::snapshot_of(w)};
    Eigen::MatrixXf a(20, 1);
    int steps = 0;
    const btQuaternion start = w.object_orientation();
    btQuaternion before_end = start;
    for (; steps < 100; ++steps) {
        const double s = std::clamp((steps - 20) / 50.0, 0.0, 1.0);
        for (int j : {3, 4, 7, 8, 11, 12, 16, 17}) q[static_cast<std::size_t>(j)] = 0.8 * s;
        for (int k = 0; k < 20; ++k) {
            const int j = tasks::shadow_model::actuated[static_cast<std::size_t>(k)];
            a(k, 0) = static_cast<float>(2.0 * (q[static_cast<std::size_t>(j)] - shadow_hand::lower(j)) /
                                             (shadow_hand::upper(j) - shadow_hand::lower(j)) - 1.0);
        }
        before_end = w.object_orientation();
        if (env.step(a).done[0]) break;
        frames.push_back(render::snapshot_of(w));
    }
    const auto keys = demo::keyframes_of(w, {});
    REQUIRE(keys.size() == 4);
    demo::visual_options vo;
    const render::image pic = demo::compose_picture(frames, visual_demo_kind::keyframes, w.camera_hint(), keys, vo);
    const auto out = std::filesystem::path(ELEMENTAL_TEST_BINARY_DIR) / "shadow_hand_scripted_keyframes.png";
    render::write_png(out, pic);
    std::printf("scripted episode of %d steps, keyframes %.3f %.3f %.3f %.3f -> %s\n", steps + 1, keys[0], keys[1], keys[2],
                keys[3], out.c_str());
    const int tw = (pic.width - 2) / 2, th = (pic.height - 2) / 2;
    for (int k = 0; k < 4; ++k) {
        const tile_counts c = count(pic, (k % 2) * (tw + 2), (k / 2) * (th + 2), tw, th);
        std::printf("tile %d: %d pen pixels, %d goal pixels\n", k, c.pen, c.goal);
        CHECK(c.pen > 150);
        CHECK(c.goal > 150);
    }
    const btQuaternion d = before_end * start.inverse();
    CHECK(2.0 * std::asin(std::min(1.0, static_cast<double>(btVector3(d.x(), d.y(), d.z()).length()))) > 0.5);
}

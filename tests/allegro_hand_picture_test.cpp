// AllegroHand's keyframe picture (the manipulation branch's visual demonstration): a scripted
// episode (the three fingers under the cube curl and turn it towards the palm) rendered as the
// demos command renders an expert's (per-step snapshots, the task's keyframes and camera, 2 x 2
// tiles), written to the build tree, and measured on its pixels: every tile shows the cube (blue)
// and the goal cube beside the hand (green), and the cube has turned between the first and the
// last tile.
#include <elemental/demo/visual_demo.hpp>
#include <elemental/sim/vec_env.hpp>
#include <tasks/allegro_hand/allegro_hand.hpp>

#include <doctest/doctest.h>

#include <array>
#include <cstdio>
#include <filesystem>

using namespace elemental;
using tasks::allegro_hand;

namespace {

struct tile_counts {
    int cube = 0, goal = 0;
};
tile_counts count(const render::image& img, int x0, int y0, int w, int h) {
    tile_counts c;
    for (int y = y0; y < y0 + h; ++y)
        for (int x = x0; x < x0 + w; ++x) {
            const auto* p = img.at(x, y);
            const int r = p[0], g = p[1], b = p[2];
            if (b > 120 && b - r > 60 && b - g > 25) ++c.cube;
            if (g > 120 && g - r > 50 && g - b > 50) ++c.goal;
        }
    return c;
}

} // namespace

TEST_CASE("keyframe picture: a scripted episode shows the hand, the cube and the goal cube in all four tiles") {
    auto cfg = allegro_hand::config::from_json({{"max_episode_length", 80}});
    vec_env<allegro_hand> env(cfg, {.num_envs = 1, .threads = 1, .seed = 1});
    env.reset();
    auto& w = env.world(0);
    std::array<double, 16> q{}, qd{};
    q[12] = allegro_hand::lower(12);
    w.set_state(q, qd, allegro_hand::object_start, btQuaternion::getIdentity(), btQuaternion(btVector3(1, 0, 0), 1.2));
    std::vector<render::scene_snapshot> frames{render::snapshot_of(w)};
    Eigen::MatrixXf a(16, 1);
    int steps = 0;
    const btQuaternion start = w.object_orientation();
    btQuaternion before_end = start;
    for (; steps < 80; ++steps) {
        const double s = std::clamp((steps - 10) / 30.0, 0.0, 1.0);
        for (int f = 0; f < 3; ++f) q[static_cast<std::size_t>(4 * f + 1)] = q[static_cast<std::size_t>(4 * f + 2)] = 0.8 * s;
        for (int j = 0; j < 16; ++j)
            a(j, 0) = static_cast<float>(2.0 * (q[static_cast<std::size_t>(j)] - allegro_hand::lower(j)) /
                                             (allegro_hand::upper(j) - allegro_hand::lower(j)) - 1.0);
        before_end = w.object_orientation();
        if (env.step(a).done[0]) break;
        frames.push_back(render::snapshot_of(w));
    }
    const auto keys = demo::keyframes_of(w, {});
    REQUIRE(keys.size() == 4);
    demo::visual_options vo;
    const render::image pic = demo::compose_picture(frames, visual_demo_kind::keyframes, w.camera_hint(), keys, vo);
    const auto out = std::filesystem::path(ELEMENTAL_TEST_BINARY_DIR) / "allegro_hand_scripted_keyframes.png";
    render::write_png(out, pic);
    std::printf("scripted episode of %d steps, keyframes %.3f %.3f %.3f %.3f -> %s\n", steps + 1, keys[0], keys[1], keys[2],
                keys[3], out.c_str());
    const int tw = (pic.width - 2) / 2, th = (pic.height - 2) / 2;
    for (int k = 0; k < 4; ++k) {
        const tile_counts c = count(pic, (k % 2) * (tw + 2), (k / 2) * (th + 2), tw, th);
        std::printf("tile %d: %d cube pixels, %d goal pixels\n", k, c.cube, c.goal);
        CHECK(c.cube > 300);
        CHECK(c.goal > 300);
    }
    const btQuaternion d = before_end * start.inverse();
    CHECK(2.0 * std::asin(std::min(1.0, static_cast<double>(btVector3(d.x(), d.y(), d.z()).length()))) > 0.5);
}

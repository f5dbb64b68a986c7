// FrankaCabinet's keyframe picture (the manipulation branch's visual demonstration): the
// scripted grasp-and-pull episode rendered as the demos command renders an expert's (per-step
// snapshots, the task's keyframes and camera, 2 x 2 tiles with time bars), written to the build
// tree, and measured on its pixels: every tile shows the gripper's fingers (orange) and the top
// drawer (pale wood), and the drawer's pale area grows from the first tile to the last (it opens).
#include "franka_cabinet_scripted.hpp"

#include <elemental/demo/visual_demo.hpp>
#include <elemental/sim/vec_env.hpp>

#include <doctest/doctest.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>

using namespace elemental;
using tasks::franka_cabinet;

namespace {

struct tile_counts {
    int finger = 0, drawer = 0;
};

/// Finger pixels: strongly orange (r high, g mid, b low). Drawer pixels: pale warm wood (the
/// drawer's colour, lighter than the carcass).
tile_counts count(const render::image& img, int x0, int y0, int w, int h) {
    tile_counts c;
    for (int y = y0; y < y0 + h; ++y)
        for (int x = x0; x < x0 + w; ++x) {
            const auto* p = img.at(x, y);
            const int r = p[0], g = p[1], b = p[2];
            if (r > 150 && r - g > 50 && g - b > 25 && b < 90) ++c.finger;
            if (r > 170 && g > 140 && b > 90 && r - b > 50 && r - b < 110 && r - g < 45) ++c.drawer;
        }
    return c;
}

} // namespace

TEST_CASE("keyframe picture: the scripted demonstration shows gripper and drawer in all four tiles, the drawer opening") {
    vec_env<franka_cabinet> env(franka_cabinet::config{}, {.num_envs = 1, .threads = 1, .seed = 1});
    env.reset();
    std::vector<render::scene_snapshot> frames{render::snapshot_of(env.world(0))};
    franka_script::controller ctl;
    Eigen::MatrixXf a(9, 1);
    int steps = 0;
    for (; steps < 499; ++steps) {
        ctl.act(env.world(0), a.data());
        const auto& b = env.step(a);
        if (b.done[0]) break;
        frames.push_back(render::snapshot_of(env.world(0)));
    }
    // the state that ended the episode was reset away; its predecessor is the last frame drawn
    const auto& w = env.world(0);
    const auto keys = demo::keyframes_of(w, {});
    REQUIRE(keys.size() == 4);
    demo::visual_options vo;
    const render::image pic = demo::compose_picture(frames, visual_demo_kind::keyframes, w.camera_hint(), keys, vo);
    const auto out = std::filesystem::path(ELEMENTAL_TEST_BINARY_DIR) / "franka_cabinet_scripted_keyframes.png";
    render::write_png(out, pic);
    std::printf("scripted episode of %d steps, keyframes %.3f %.3f %.3f %.3f -> %s\n", steps + 1, keys[0], keys[1], keys[2],
                keys[3], out.c_str());
    const int tw = (pic.width - 2) / 2, th = (pic.height - 2) / 2;
    std::array<tile_counts, 4> c;
    for (int k = 0; k < 4; ++k) {
        c[static_cast<std::size_t>(k)] = count(pic, (k % 2) * (tw + 2), (k / 2) * (th + 2), tw, th);
        std::printf("tile %d: %d finger pixels, %d drawer pixels\n", k, c[static_cast<std::size_t>(k)].finger,
                    c[static_cast<std::size_t>(k)].drawer);
        CHECK(c[static_cast<std::size_t>(k)].finger > 8);
        CHECK(c[static_cast<std::size_t>(k)].drawer > 300);
    }
    CHECK(c[3].drawer > c[0].drawer);
}

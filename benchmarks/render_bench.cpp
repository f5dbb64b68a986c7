// Offscreen rendering (OSMesa / llvmpipe, no GPU): milliseconds per 512x512 frame of the Cartpole
// and the Ant at supersampling 1, 2 (the default) and 3 (draw, glFinish and the box filter
// down to 512x512 included), both for a frame with a view of its own (new_view:1, sky and ground
// drawn) and for a frame of a picture, whose frames share a view (new_view:0, the renderer reuses
// the background and draws only the robot); milliseconds per superimposed image (8 poses + background rendered
// and composited, the renderer's context creation included, as `compose_picture` does it once
// per picture) and per keyframe image; the composite alone; PNG encoding of a 512x512 picture;
// a snapshot of a world. llvmpipe rasterises on as many threads as the machine has cores
// (LP_NUM_THREADS overrides it). The README's figures were taken on the project's 2-core
// Debian 12 VM (see README, "Performance").
#include <elemental/demo/visual_demo.hpp>
#include <elemental/render/renderer.hpp>
#include <tasks/ant/ant.hpp>
#include <tasks/cartpole/cartpole.hpp>

#include <benchmark/benchmark.h>

#include <algorithm>

using namespace elemental;

namespace {

template <class World>
std::vector<render::scene_snapshot> episode(vec_env<World>& env, int steps) {
    std::vector<render::scene_snapshot> frames;
    env.reset();
    rng g(2);
    Eigen::MatrixXf a(env.spec().act_dim, 1);
    for (int t = 0; t < steps; ++t) {
        frames.push_back(render::snapshot_of(env.world(0)));
        for (int i = 0; i < a.rows(); ++i) a(i, 0) = uniform(g, -0.2f, 0.2f);
        env.step(a);
    }
    return frames;
}

/// range(0) = supersampling; range(1) = 1: every frame has a new view (sky and ground redrawn),
/// 0: frames share a view, as the frames of one picture do (the background is drawn once).
template <class World>
void frame(benchmark::State& state) {
    vec_env<World> env({}, {.num_envs = 1, .threads = 1, .seed = 1});
    const auto frames = episode(env, 20);
    render::renderer r(512, 512, static_cast<int>(state.range(0)));
    render::view v;
    const auto bounds = render::robot_bounds(frames);
    v.camera = render::frame_box(bounds, {}, 1.0);
    v.ground_z = render::default_ground_z(bounds, {});
    benchmark::DoNotOptimize(r.draw(frames.back(), v).rgba.data()); // llvmpipe compiles its shaders here
    std::size_t k = 0;
    const bool new_view = state.range(1) != 0;
    for (auto _ : state) {
        if (new_view) r.invalidate_background();
        benchmark::DoNotOptimize(r.draw(frames[k++ % frames.size()], v).rgba.data());
    }
    state.SetItemsProcessed(state.iterations());
}

template <class World>
void picture(benchmark::State& state) {
    vec_env<World> env({}, {.num_envs = 1, .threads = 1, .seed = 1});
    const auto frames = episode(env, 200);
    demo::visual_options vo;
    const auto kind = state.range(0) == 0 ? visual_demo_kind::superimposed : visual_demo_kind::keyframes;
    for (auto _ : state)
        benchmark::DoNotOptimize(demo::compose_picture(frames, kind, {}, vo.keyframes, vo).rgba.data());
}

void superimpose_only(benchmark::State& state) {
    vec_env<tasks::cartpole> env({}, {.num_envs = 1, .threads = 1, .seed = 1});
    const auto frames = episode(env, 8);
    render::renderer r(512, 512, 2);
    render::view v;
    v.camera = render::frame_box(render::robot_bounds(frames), {}, 1.0);
    v.ground_z = 0;
    std::vector<render::image> images;
    for (const auto& f : frames) images.push_back(r.draw(f, v));
    v.draw_robot = false;
    const auto bg = r.draw(frames[0], v);
    for (auto _ : state) benchmark::DoNotOptimize(demo::superimpose(bg, images).rgba.data());
}

void png_encode(benchmark::State& state) {
    vec_env<tasks::cartpole> env({}, {.num_envs = 1, .threads = 1, .seed = 1});
    const auto frames = episode(env, 200);
    demo::visual_options vo;
    const auto img = demo::compose_picture(frames, visual_demo_kind::superimposed, {}, vo.keyframes, vo);
    std::size_t bytes = 0;
    for (auto _ : state) bytes = render::encode_png(img).size();
    state.counters["png_bytes"] = static_cast<double>(bytes);
}

template <class World>
void snapshot(benchmark::State& state) {
    vec_env<World> env({}, {.num_envs = 1, .threads = 1, .seed = 1});
    env.reset();
    for (auto _ : state) benchmark::DoNotOptimize(render::snapshot_of(env.world(0)).objects.data());
}

/// The fastest repetition: on a shared machine the other tenants only ever add time, so with
/// --benchmark_repetitions=N the minimum is the best estimate of the renderer's own cost.
double fastest(const std::vector<double>& v) { return *std::min_element(v.begin(), v.end()); }

} // namespace

BENCHMARK(frame<tasks::cartpole>)->Name("frame_512/cartpole")->ArgNames({"supersample", "new_view"})
    ->ArgsProduct({{1, 2, 3}, {1, 0}})->UseRealTime()->ComputeStatistics("min", fastest)->Unit(benchmark::kMillisecond);
BENCHMARK(frame<tasks::ant>)->Name("frame_512/ant")->ArgNames({"supersample", "new_view"})
    ->ArgsProduct({{1, 2, 3}, {1, 0}})->UseRealTime()->ComputeStatistics("min", fastest)->Unit(benchmark::kMillisecond);
BENCHMARK(picture<tasks::cartpole>)->Name("picture_512/cartpole")->ArgName("keyframes")->Arg(0)->Arg(1)
    ->UseRealTime()->ComputeStatistics("min", fastest)->Unit(benchmark::kMillisecond);
BENCHMARK(picture<tasks::ant>)->Name("picture_512/ant")->ArgName("keyframes")->Arg(0)
    ->UseRealTime()->ComputeStatistics("min", fastest)->Unit(benchmark::kMillisecond);
BENCHMARK(superimpose_only)->Name("superimpose_only_512x8")->UseRealTime()->ComputeStatistics("min", fastest)->Unit(benchmark::kMillisecond);
BENCHMARK(png_encode)->Name("png_encode_512")->UseRealTime()->ComputeStatistics("min", fastest)->Unit(benchmark::kMillisecond);
BENCHMARK(snapshot<tasks::cartpole>)->Name("snapshot/cartpole")->Unit(benchmark::kNanosecond);
BENCHMARK(snapshot<tasks::ant>)->Name("snapshot/ant")->Unit(benchmark::kNanosecond);

BENCHMARK_MAIN();

#pragma once
/// \file
/// The visual demonstration: roll out an episode, snapshot the Bullet world at every step, render
/// the frames the picture needs with OSMesa and compose them (composer.hpp) as the task declares
/// (`task_spec::visual`): one superimposed image for locomotion, four keyframes for manipulation.
/// The same code draws any policy's episode, so a report shows the demonstration beside the
/// learned behaviour with the same camera logic, and the random visual demo (ablation) is the
/// same picture of a random policy.
///
/// A World may customise its picture with optional members, detected at compile time:
///   `render::camera_hint camera_hint() const`        where the camera stands (render/camera.hpp)
///   `std::vector<double> keyframe_fractions() const` keyframe times as fractions of the episode
///
/// Includes OSMesa and Bullet (through the renderer); link `elemental::render`.
#include <elemental/demo/composer.hpp>
#include <elemental/demo/rollout.hpp>
#include <elemental/render/renderer.hpp>
#include <elemental/render/scene.hpp>

#include <algorithm>
#include <exception>
#include <functional>
#include <limits>
#include <memory>
#include <numeric>
#include <optional>
#include <string>
#include <vector>

namespace elemental::demo {

/// How a picture is made.
struct visual_options {
    int width = 512;
    int height = 512;
    int supersample = 2;   ///< per-axis supersampling of the renderer
    int frames = 8;        ///< superimposed: poses laid over each other
    double min_alpha = 0.25; ///< superimposed: opacity of the first pose (the last is 1)
    /// superimposed: each pose's projected height at least this fraction of the picture's; when
    /// the whole episode framed at once leaves the robot smaller (a robot that travels), the
    /// picture shows the longest window of the episode's middle that keeps it this large
    /// (`superimposed_frames`).
    double min_fill = 0.25;
    /// superimposed, travelling robot: poses spaced about this many robot lengths apart (so
    /// they overlap a little), at most `frames` of them and at least 3.
    double pose_spacing = 0.6;
    std::vector<double> keyframes = {0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0}; ///< fractions of the episode
    std::optional<visual_demo_kind> kind;      ///< default: the task's `spec.visual`
    std::optional<render::camera_hint> camera; ///< default: the World's `camera_hint()`, else defaults

    static visual_options from_json(const json& j) {
        visual_options o;
        config_reader r(j, "visual");
        o.width = r.number("width", o.width, 16, 4096);
        o.height = r.number("height", o.height, 16, 4096);
        o.supersample = r.number("supersample", o.supersample, 1, 4);
        o.frames = r.number("frames", o.frames, 1, 64);
        o.min_alpha = r.number("min_alpha", o.min_alpha, 0.01, 1.0);
        o.min_fill = r.number("min_fill", o.min_fill, 0.0, 0.9);
        o.pose_spacing = r.number("pose_spacing", o.pose_spacing, 0.05, 10.0);
        const std::string kind = r.string("kind", "task", {"task", "superimposed", "keyframes"});
        if (kind == "superimposed") o.kind = visual_demo_kind::superimposed;
        if (kind == "keyframes") o.kind = visual_demo_kind::keyframes;
        r.finish();
        return o;
    }
};

/// The World's keyframe times when it names them, else `fallback`.
template <class World>
std::vector<double> keyframes_of(const World& w, const std::vector<double>& fallback) {
    if constexpr (requires { { w.keyframe_fractions() } -> std::convertible_to<std::vector<double>>; })
        return w.keyframe_fractions();
    else
        return fallback;
}

/// A renderer for pictures of `o`'s size, kept per thread: creating an OSMesa context and
/// letting llvmpipe compile its shaders costs tens of milliseconds, more than the frames.
inline render::renderer& picture_renderer(int w, int h, int supersample) {
    thread_local std::unique_ptr<render::renderer> r;
    if (!r || r->width() != w || r->height() != h || r->supersample() != supersample)
        r = std::make_unique<render::renderer>(w, h, supersample);
    return *r;
}

/// Height in pixels of the smallest of `poses` as the camera frames all of them: each part of
/// the robot (every drawable inside the pose's robot box) has its bounding box projected corner by
/// corner, and a pose's height is the span of those projections, close to its silhouette's (the
/// box of the whole robot would count an ant's splayed legs as height).
inline double smallest_pose_height(const std::vector<render::scene_snapshot>& poses, const render::camera_hint& hint,
                                   int w, int h) {
    const render::camera cam = render::frame_box(render::robot_bounds(poses), hint, static_cast<double>(w) / h);
    double smallest = std::numeric_limits<double>::infinity();
    for (const auto& p : poses) {
        const render::aabb& robot = p.robot_bounds;
        if (!robot.valid()) continue;
        double lo = std::numeric_limits<double>::infinity(), hi = -lo;
        for (const auto& d : p.objects) {
            btVector3 blo, bhi;
            d.shape->getAabb(d.pose, blo, bhi);
            const Eigen::Vector3d a(blo.x(), blo.y(), blo.z()), b(bhi.x(), bhi.y(), bhi.z());
            if ((a.array() < robot.lo.array() - 1e-6).any() || (b.array() > robot.hi.array() + 1e-6).any()) continue;
            for (int c = 0; c < 8; ++c) {
                const Eigen::Vector3d corner((c & 1) ? b.x() : a.x(), (c & 2) ? b.y() : a.y(), (c & 4) ? b.z() : a.z());
                if (const auto px = render::project(cam, w, h, corner)) {
                    lo = std::min(lo, px->y());
                    hi = std::max(hi, px->y());
                }
            }
        }
        if (hi > lo) smallest = std::min(smallest, hi - lo);
    }
    return smallest;
}

/// The frames a superimposed picture of an episode draws. A robot that stays in one place (it
/// balances, hovers) is framed over the whole episode: `frames` poses spread evenly. A robot that
/// travels would shrink to a speck when its whole path is framed, so the picture takes the
/// longest window around the episode's middle in which every drawn pose, framed together, is at
/// least `min_fill` of the picture's height, and spaces the poses about `pose_spacing` robot
/// lengths apart (3 to `frames` of them): the gait is visible, the poses overlap a little, and
/// the fainter earlier poses show where the robot came from.
///
/// `pose_height(poses)` is the height in pixels of the smallest of `poses` framed together; by
/// default the estimate from the parts' projected boxes (`smallest_pose_height`). A tilted
/// capsule's box is taller than its silhouette, so `compose_picture` passes the height it
/// measures on the rendered poses, and the picture keeps its promise pixel for pixel.
using pose_height_fn = std::function<double(const std::vector<render::scene_snapshot>&)>;

inline std::vector<int> superimposed_frames(const std::vector<render::scene_snapshot>& frames,
                                            const render::camera_hint& hint, int w, int h, const visual_options& o,
                                            const pose_height_fn& pose_height = {}) {
    const int T = static_cast<int>(frames.size());
    auto pick = [&](int b, int e, int k) {
        std::vector<int> idx = evenly_spaced(e - b + 1, k);
        for (int& i : idx) i += b;
        return idx;
    };
    auto poses = [&](const std::vector<int>& idx) {
        std::vector<render::scene_snapshot> out;
        for (int t : idx) out.push_back(frames[static_cast<std::size_t>(t)]);
        return out;
    };
    auto large_enough = [&](const std::vector<int>& idx) {
        const auto p = poses(idx);
        return (pose_height ? pose_height(p) : smallest_pose_height(p, hint, w, h)) >= o.min_fill * h;
    };
    const std::vector<int> whole = pick(0, T - 1, o.frames);
    if (T <= 2 || o.min_fill <= 0 || large_enough(whole)) return whole;
    // The robot's length: the median over the episode of its box's larger horizontal side.
    std::vector<double> lengths;
    for (const auto& f : frames)
        if (f.robot_bounds.valid()) lengths.push_back(std::max(f.robot_bounds.size().x(), f.robot_bounds.size().y()));
    std::nth_element(lengths.begin(), lengths.begin() + static_cast<std::ptrdiff_t>(lengths.size() / 2), lengths.end());
    const double length = lengths.empty() ? 1.0 : std::max(1e-3, lengths[lengths.size() / 2]);
    auto window = [&](int len) {
        const int b = std::clamp(T / 2 - len / 2, 0, T - 1 - len);
        const Eigen::Vector3d travel = frames[static_cast<std::size_t>(b + len)].robot_bounds.center() -
                                       frames[static_cast<std::size_t>(b)].robot_bounds.center();
        const double spans = Eigen::Vector2d(travel.x(), travel.y()).norm() / (o.pose_spacing * length);
        const int k = std::clamp(static_cast<int>(std::lround(spans)) + 1, std::min(3, o.frames), o.frames);
        return pick(b, b + len, k);
    };
    // Longest window (in steps) that keeps the poses large: bisection on its length.
    int good = 1, bad = T - 1;
    if (!large_enough(window(good))) return window(good);
    while (bad - good > 1) {
        const int mid = (good + bad) / 2;
        (large_enough(window(mid)) ? good : bad) = mid;
    }
    return window(good);
}

/// Composes the picture of one episode from its per-step snapshots (`frames[t]` = the world at
/// s_t). `hint` places the camera; the camera frames the robot over every pose drawn.
inline render::image compose_picture(const std::vector<render::scene_snapshot>& frames, visual_demo_kind kind,
                                     const render::camera_hint& hint, const std::vector<double>& keyframes,
                                     const visual_options& o) {
    if (frames.empty()) throw config_error("elemental.render.no_frames", "the episode has no frames to draw");
    const int T = static_cast<int>(frames.size());
    const bool tiled = kind == visual_demo_kind::keyframes;
    // Keyframes: 2 x 2 tiles with 2-pixel separators fill width x height.
    const int w = tiled ? (o.width - 2) / 2 : o.width, h = tiled ? (o.height - 2) / 2 : o.height;
    render::renderer& r = picture_renderer(w, h, o.supersample);
    // The smallest rendered pose's height when the poses are framed together: rows holding a
    // pixel the robot covers at least half.
    auto rendered_height = [&](const std::vector<render::scene_snapshot>& poses) {
        const render::aabb b = render::robot_bounds(poses);
        render::view pv;
        pv.camera = render::frame_box(b, hint, static_cast<double>(w) / h);
        pv.ground_z = render::default_ground_z(b, hint);
        double smallest = std::numeric_limits<double>::infinity();
        for (const auto& s : poses) {
            const render::image im = r.draw(s, pv);
            int top = -1, bottom = -1;
            for (int y = 0; y < im.height; ++y)
                for (int x = 0; x < im.width; ++x)
                    if (im.at(x, y)[3] >= 128) {
                        if (top < 0) top = y;
                        bottom = y;
                        break;
                    }
            smallest = std::min(smallest, top < 0 ? 0.0 : static_cast<double>(bottom - top + 1));
        }
        return smallest;
    };
    const std::vector<int> idx = tiled ? at_fractions(T, keyframes) : superimposed_frames(frames, hint, w, h, o, rendered_height);
    std::vector<render::scene_snapshot> drawn;
    for (int t : idx) drawn.push_back(frames[static_cast<std::size_t>(t)]);
    const render::aabb bounds = render::robot_bounds(drawn);
    render::view v;
    v.camera = render::frame_box(bounds, hint, static_cast<double>(w) / h);
    v.ground_z = render::default_ground_z(bounds, hint);
    std::vector<render::image> images;
    images.reserve(drawn.size());
    for (const auto& s : drawn) images.push_back(r.draw(s, v));
    if (tiled) {
        std::vector<double> times;
        for (int t : idx) times.push_back(T > 1 ? static_cast<double>(t) / (T - 1) : 1.0);
        return tile(images, 2, times);
    }
    v.draw_robot = false;
    const render::image background = r.draw(drawn.front(), v);
    return superimpose(background, images, o.min_alpha);
}

/// Demonstrations and the picture of one of them.
struct demos_with_picture {
    demo_set demos;
    render::image picture;
    int pictured = 0; ///< which trajectory the picture shows
};

/// Which demonstration a picture shows: a trajectory index, or one chosen from the outcomes.
struct picture_choice {
    enum kind_t { index, best, longest } kind = index;
    int which = 0; ///< kind index: the trajectory
    /// "first" (trajectory 0), "best" (the highest success, demo_set::success_of; the longest among
    /// equals), "longest" (the most steps; the highest success among equals), or an index "N".
    /// `what` names the setting in the error (a flag or a config key).
    static picture_choice parse(const std::string& s, const std::string& what) {
        if (s == "first") return {};
        if (s == "best") return {best, 0};
        if (s == "longest") return {longest, 0};
        std::size_t used = 0;
        int n = -1;
        try {
            n = std::stoi(s, &used);
        } catch (const std::exception&) {
            used = 0;
        }
        if (used != s.size() || s.empty() || n < 0)
            throw config_error("elemental.config.choice", what + " = \"" + s + "\" is not first, best, longest or a trajectory index");
        return {index, n};
    }
    /// The trajectory of `d` this choice picks.
    [[nodiscard]] int pick(const demo_set& d) const {
        if (kind == index) return which;
        int at = 0;
        for (int i = 1; i < d.size(); ++i) {
            const double s = d.success_of(i), s0 = d.success_of(at);
            const int l = d.trajectories[static_cast<std::size_t>(i)].length(), l0 = d.trajectories[static_cast<std::size_t>(at)].length();
            const bool better = kind == best ? (s > s0 || (s == s0 && l > l0)) : (l > l0 || (l == l0 && s > s0));
            if (better) at = i;
        }
        return at;
    }
};

/// Rolls out `ro.num_demos` demonstrations of `World` under `policy` and draws the one `choice`
/// picks (DESIGN.md: the visual demonstration is a picture of a demonstration; the default is
/// trajectory 0).
template <class World>
demos_with_picture record_demos(const typename World::config& cfg, const policy_fn& policy,
                                const rollout_options& ro, const visual_options& vo, picture_choice choice = {}) {
    ro.check();
    if (choice.kind == picture_choice::index && (choice.which < 0 || choice.which >= ro.num_demos))
        throw config_error("elemental.config.range", "pictured trajectory " + std::to_string(choice.which) + " of " +
                                                         std::to_string(ro.num_demos));
    const int episodes = ro.episodes();
    vec_env<World> env(cfg, {.num_envs = episodes, .threads = ro.threads, .seed = ro.seed});
    // Snapshots of the trajectory to draw, or of every one when the choice or the selection waits
    // for the outcomes.
    const bool all = choice.kind != picture_choice::index || ro.best_of > 0;
    std::vector<std::vector<render::scene_snapshot>> frames(static_cast<std::size_t>(all ? episodes : 1));
    demos_with_picture out;
    out.demos = rollout_demos(env, policy, ro, [&](const vec_env<World>& e, int i, int) {
        if (all) frames[static_cast<std::size_t>(i)].push_back(render::snapshot_of(e.world(i)));
        else if (i == choice.which) frames[0].push_back(render::snapshot_of(e.world(i)));
    });
    // The kept episodes' indices among those rolled out (every one without a selection).
    std::vector<int> kept(static_cast<std::size_t>(episodes));
    std::iota(kept.begin(), kept.end(), 0);
    if (ro.best_of > 0) {
        kept = out.demos.most_successful(ro.num_demos);
        out.demos.keep_only(kept);
    }
    out.pictured = choice.pick(out.demos); // an index into the kept set
    const int rolled = kept[static_cast<std::size_t>(out.pictured)];
    const World& w = env.world(rolled);
    out.picture = compose_picture(frames[all ? static_cast<std::size_t>(rolled) : 0], vo.kind.value_or(env.spec().visual),
                                  vo.camera.value_or(render::camera_hint_of(w)), keyframes_of(w, vo.keyframes), vo);
    return out;
}

/// The picture of one episode of `policy` (a learned policy for the report, or
/// `random_policy(seed)` for the random visual demo), seeded like the demonstrations.
template <class World>
render::image picture_of_policy(const typename World::config& cfg, const policy_fn& policy, std::uint64_t seed,
                                const visual_options& vo) {
    rollout_options ro;
    ro.num_demos = 1;
    ro.seed = seed;
    return record_demos<World>(cfg, policy, ro, vo).picture;
}

} // namespace elemental::demo

#pragma once
/// \file
/// The `World` concept: what one simulated instance of a task must provide so that
/// `vec_env<World>` can vectorise it (EnvPool's shape: a compile-time spec beside a runtime
/// config). Built from small named pieces so that a failed check names the missing member in a
/// sentence (`check_world<W>()`, called at `vec_env`'s entry). Pictures additionally need
/// `physics()` (`RenderableWorld`, checked where a picture is drawn).
#include <elemental/sim/task_spec.hpp>
#include <elemental/util/rng.hpp>

#include <concepts>
#include <string_view>
#include <type_traits>

namespace elemental {

/// `using config = ...;` with `static config from_json(const json&)` and reference defaults.
template <class W>
concept WorldHasConfig = requires { typename W::config; } && std::default_initializable<typename W::config>;
/// `static task_spec make_spec(const config&)`: names, dimensions, control rate, layout, metric.
template <class W>
concept WorldHasSpec = WorldHasConfig<W> && requires(const typename W::config& c) {
    { W::make_spec(c) } -> std::convertible_to<task_spec>;
};
/// `static std::string_view observation_source()`: the observation code shown to the VLM.
template <class W>
concept WorldShowsObservationSource = requires {
    { W::observation_source() } -> std::convertible_to<std::string_view>;
};
/// `World(const config&, const task_spec&)`: builds its physics world.
template <class W>
concept WorldConstructible = WorldHasConfig<W> && std::constructible_from<W, const typename W::config&, const task_spec&>;
/// `void reset(rng&)`: a new episode from the world's own generator.
template <class W>
concept WorldResettable = requires(W& w, rng& g) { w.reset(g); };
/// `void step(const float* action)`: apply act_dim clamped actions for one control step.
template <class W>
concept WorldSteppable = requires(W& w, const float* a) { w.step(a); };
/// `void observe(float* obs) const`: write obs_dim floats.
template <class W>
concept WorldObserves = requires(const W& w, float* o) { w.observe(o); };
/// `bool evaluate(const float* obs, const float* action, float& reward, float& success) const`:
/// the ground-truth reward and success signal of reaching `obs`; true = the episode failed.
template <class W>
concept WorldEvaluates = requires(const W& w, const float* o, const float* a, float& r, float& s) {
    { w.evaluate(o, a, r, s) } -> std::convertible_to<bool>;
};

template <class W>
concept World = WorldHasSpec<W> && WorldShowsObservationSource<W> && WorldConstructible<W> && WorldResettable<W> &&
                WorldSteppable<W> && WorldObserves<W> && WorldEvaluates<W>;

/// `physics()` returning the world's Bullet base (`const bullet_world&`), which the renderer
/// draws; optional `camera_hint()` and `keyframe_fractions()` (render/scene.hpp).
template <class W>
concept RenderableWorld = World<W> && requires(const W& w) { w.physics(); };

/// The observation code the model reads for a World run with `c`: the World's optional
/// `static std::string observation_source(const config&)` (a variant that changes the
/// observation shows the code as that variant runs it, as the paper's variants edit the code the
/// model sees), else its `observation_source()`.
template <class W>
std::string observation_source_for(const typename W::config& c) {
    if constexpr (requires { { W::observation_source(c) } -> std::convertible_to<std::string>; })
        return std::string(W::observation_source(c));
    else
        return std::string(W::observation_source());
}

/// One static_assert per piece, so the compiler's first error is a sentence naming the member.
template <class W>
constexpr bool check_world() {
    static_assert(WorldHasConfig<W>, "elemental: the World needs `using config = ...;` (default-constructible, with the reference values as defaults)");
    static_assert(WorldHasSpec<W>, "elemental: the World needs `static task_spec make_spec(const config&)`");
    static_assert(WorldShowsObservationSource<W>, "elemental: the World needs `static std::string_view observation_source()` (the observation code shown to the VLM: cut_marked_source(__FILE__))");
    static_assert(WorldConstructible<W>, "elemental: the World needs a constructor `World(const config&, const task_spec&)`");
    static_assert(WorldResettable<W>, "elemental: the World needs `void reset(rng&)`");
    static_assert(WorldSteppable<W>, "elemental: the World needs `void step(const float* action)`");
    static_assert(WorldObserves<W>, "elemental: the World needs `void observe(float* obs) const`");
    static_assert(WorldEvaluates<W>, "elemental: the World needs `bool evaluate(const float* obs, const float* action, float& reward, float& success) const`");
    return true;
}
template <class W>
constexpr bool check_renderable_world() {
    static_assert(check_world<W>());
    static_assert(RenderableWorld<W>, "elemental: pictures need the World's `const bullet_world& physics() const` (the renderer draws its collision shapes)");
    return true;
}

} // namespace elemental

#pragma once
/// \file
/// The text-demo ablation (paper, Sec. "Ablations", after Peng et al. 2024): instead of a
/// picture, the model reads ten observation vectors evenly subsampled from one demonstration,
/// each written field by field with the task's layout names, e.g.
///
///   step 0: cart_position=0.0412, cart_velocity=-0.1153, pole_angle=0.0634, pole_angular_velocity=0.2011
///
/// Multi-index fields print as lists (`dof_pos=[0.1, -0.3, ...]`); indices no field claims print
/// as `obs[i]`. No OSMesa, no Bullet.
#include <elemental/demo/composer.hpp>
#include <elemental/demo/dataset.hpp>

#include <cstdio>
#include <string>

namespace elemental::demo {

namespace detail {
inline std::string number(float v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.4g", static_cast<double>(v));
    return buf;
}
} // namespace detail

/// One observation written with the layout's names.
inline std::string describe_observation(const float* obs, int obs_dim, const std::vector<obs_field>& layout) {
    std::string s;
    auto sep = [&] {
        if (!s.empty()) s += ", ";
    };
    for (int i = 0; i < obs_dim;) {
        const obs_field* f = nullptr;
        for (const auto& g : layout)
            if (i >= g.begin && i < g.end) f = &g;
        sep();
        if (!f || f->begin != i) {
            s += "obs[" + std::to_string(i) + "]=" + detail::number(obs[i]);
            ++i;
            continue;
        }
        s += f->name + "=";
        const int end = std::min(f->end, obs_dim);
        if (end - f->begin == 1) s += detail::number(obs[i]);
        else {
            s += "[";
            for (int k = f->begin; k < end; ++k) s += (k > f->begin ? ", " : "") + detail::number(obs[k]);
            s += "]";
        }
        i = end;
    }
    return s;
}

/// `count` states evenly subsampled from `t` (its s_0 .. s_{T-1}), one line each.
inline std::string text_demo(const demo_trajectory& t, const std::vector<obs_field>& layout, int count = 10) {
    const auto idx = evenly_spaced(t.length(), count);
    std::string s = std::to_string(idx.size()) + " states evenly subsampled from a demonstration of " +
                    std::to_string(t.length()) + " steps (observation fields by name):\n";
    for (int k : idx)
        s += "step " + std::to_string(k) + ": " +
             describe_observation(t.obs.col(k).data(), static_cast<int>(t.obs.rows()), layout) + "\n";
    return s;
}

/// The text demo of trajectory `which` of a set.
inline std::string text_demo(const demo_set& d, int which = 0, int count = 10) {
    if (which < 0 || which >= d.size())
        throw config_error("elemental.config.range", "text demo of trajectory " + std::to_string(which) + ", the set has " +
                                                         std::to_string(d.size()));
    return text_demo(d.trajectories[static_cast<std::size_t>(which)], d.layout, count);
}

} // namespace elemental::demo

#pragma once
/// \file
/// The one call the loop makes per candidate: model reply -> extracted source -> checked ->
/// compiled (or cached) -> probed in the sandbox -> loaded. Model faults come back as a
/// `diagnostic` (its `str()` is the re-prompt's traceback), never as exceptions; only faults of
/// the host (no compiler, unwritable cache) throw.
///
/// ```cpp
/// elemental::jit_compiler jit;                         // one per loop: caches identities
/// auto cand = elemental::build_features(jit, reply, env.spec(), demo_states);
/// if (!cand.ok()) reprompt(cand.diag.str());
/// else use(*cand.module);                              // a FeatureFn
/// ```
#include <elemental/features/compiler.hpp>
#include <elemental/features/contract.hpp>
#include <elemental/features/diagnostic.hpp>
#include <elemental/features/extract.hpp>
#include <elemental/features/module.hpp>
#include <elemental/features/probe.hpp>
#include <elemental/features/source_scan.hpp>
#include <elemental/sim/task_spec.hpp>

#include <Eigen/Core>

#include <optional>
#include <string>
#include <string_view>
#include <type_traits>

namespace elemental {

/// Everything known about one candidate, usable or not (the run directory records all of it).
template <class Module>
struct module_candidate {
    std::optional<Module> module; ///< set when usable
    diagnostic diag;              ///< set when not
    std::string source;           ///< the extracted source (empty if extraction failed)
    std::string extraction_note;  ///< which block(s) the source came from
    std::string key;              ///< the module's cache key
    bool cache_hit = false;
    std::vector<std::string> names;    ///< as the probe reported them
    Eigen::MatrixXf probe_values;      ///< outputs on the probe states (num x N)
    std::vector<std::string> warnings; ///< constant features, huge values
    std::string sandbox_note;          ///< empty when the probe ran under seccomp
    double compile_seconds = 0, probe_seconds = 0;
    [[nodiscard]] bool ok() const noexcept { return diag.ok() && module.has_value(); }
};

using feature_candidate = module_candidate<feature_module>;
using reward_candidate = module_candidate<reward_module>;

namespace detail {

template <class Module>
module_candidate<Module> build_module(const jit_compiler& jit, const contract& c, std::string_view reply, int obs_dim,
                                      int act_dim, const Eigen::MatrixXf& probe_obs, const Eigen::MatrixXf* probe_act) {
    module_candidate<Module> out;
    auto ex = extract_code(reply, c);
    out.extraction_note = ex.note;
    if (!ex.ok()) {
        out.diag = ex.diag;
        return out;
    }
    out.source = std::move(ex.source);
    if (auto d = check_source(out.source, c, obs_dim, act_dim); !d.ok()) {
        out.diag = d;
        return out;
    }
    for (int attempt = 0; attempt < 2; ++attempt) {
        const auto cr = jit.compile(c, out.source, obs_dim, act_dim);
        out.key = cr.key;
        out.cache_hit = cr.cache_hit;
        out.compile_seconds += cr.seconds;
        if (!cr.ok()) {
            out.diag = cr.diag;
            return out;
        }
        auto pr = probe_module(cr.module_path, c, probe_obs, jit.options().probe, probe_act);
        out.probe_seconds += pr.seconds;
        if (!pr.ok() && pr.diag.tag == "elemental.probe.load" && cr.cache_hit && attempt == 0) {
            jit.forget(cr.key); // a damaged cache entry: rebuild once
            continue;
        }
        out.names = pr.names;
        out.probe_values = std::move(pr.values);
        out.warnings = std::move(pr.warnings);
        out.sandbox_note = std::move(pr.sandbox_note);
        if (!pr.ok()) {
            out.diag = pr.diag;
            if (const int calls = output_calls(out.source, c); out.diag.tag == "elemental.probe.no_features" && calls > 0)
                out.diag.text = "the function stopped before defining any " + std::string(c.output_noun) +
                                ": its code has " + std::to_string(calls) + " call" + (calls == 1 ? "" : "s") +
                                " like f(\"name\") = value;, but it returned before reaching any of them. Undefined "
                                "behaviour (a null-pointer read, an index out of range, a helper that does not return a "
                                "value, an endless loop) lets the compiler remove the code after it; so does an early return.";
            return out;
        }
        try {
            if constexpr (std::is_same_v<Module, reward_module>)
                out.module.emplace(cr.module_path, obs_dim, act_dim, out.names, jit.options().isolation, jit.options().probe);
            else
                out.module.emplace(cr.module_path, obs_dim, out.names, jit.options().isolation, jit.options().probe);
        } catch (const error& e) {
            out.diag = make_diagnostic(e.tag(), e.what());
        }
        return out;
    }
    return out;
}

} // namespace detail

/// Builds ELEMENTAL's feature function from a model reply, probing it on `probe_obs`
/// (obs_dim x N real observations of the task: demonstration states, or random-rollout states).
inline feature_candidate build_features(const jit_compiler& jit, std::string_view model_reply, const task_spec& spec,
                                        const Eigen::MatrixXf& probe_obs) {
    return detail::build_module<feature_module>(jit, feature_contract(), model_reply, spec.obs_dim, 0, probe_obs, nullptr);
}

/// The same with a compiler made for this call from `options`.
inline feature_candidate build_features(std::string_view model_reply, const task_spec& spec,
                                        const Eigen::MatrixXf& probe_obs, const jit_options& options = {}) {
    const jit_compiler jit(options);
    return build_features(jit, model_reply, spec, probe_obs);
}

/// Builds the EUREKA baseline's reward function from a model reply, probing it on observations
/// and the actions taken in them (act_dim x N).
inline reward_candidate build_reward(const jit_compiler& jit, std::string_view model_reply, const task_spec& spec,
                                     const Eigen::MatrixXf& probe_obs, const Eigen::MatrixXf& probe_actions) {
    return detail::build_module<reward_module>(jit, reward_contract(), model_reply, spec.obs_dim, spec.act_dim, probe_obs,
                                               &probe_actions);
}

} // namespace elemental

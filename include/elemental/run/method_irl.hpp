#pragma once
/// \file
/// `--method irl`: the same approximate MaxEnt IRL as ELEMENTAL (m, k, alpha, normalisations)
/// with the raw observation as features: one candidate, no model asked.
#include <elemental/features/raw_observation.hpp>
#include <elemental/loop/elemental_loop.hpp>
#include <elemental/run/method.hpp>

namespace elemental {

/// The IRL baseline's stand-in for a model: it answers every request with the same note, and
/// the builder turns any reply into the raw-observation features. No VLM is asked.
struct raw_features_reflector {
    static constexpr const char* reply = "(no model) IRL baseline: every observation index is a feature (raw_observation_features).";
    prompt_set prompts_ = prompt_set::load();
    std::vector<std::string> draft(const draft_context&, int n) { return std::vector<std::string>(static_cast<std::size_t>(n), reply); }
    std::vector<std::string> reflect(const draft_context&, const reflection_context&, int n) { return draft({}, n); }
    [[nodiscard]] const prompt_set& prompts() const { return prompts_; }
};

struct irl_method {
    static constexpr std::string_view name = "irl";

    template <class W>
    static method_outcome run(run_session<W>& s) {
        using loop_t = elemental_loop<vec_env<W>, raw_observation_features, ppo, raw_features_reflector>;
        loop_config lcfg = s.loop();
        lcfg.iterations = 1;  // one candidate: the raw observation; nothing to reflect on
        lcfg.samples = 1;
        const task_spec spec = s.spec();
        typename loop_t::parts parts{
            .reflector = raw_features_reflector{},
            .build =
                [spec](const std::string&) {
                    feature_build<raw_observation_features> b;
                    b.source = "// raw observation features: phi(s) = s\n";
                    b.features.emplace(spec);
                    return b;
                },
            .make_env = [&s](int n, std::uint64_t seed) { return s.make_env(n, seed); },
            .make_optimizer = [&s](std::uint64_t seed) { return s.make_ppo(seed); },
        };
        draft_context ctx;
        ctx.spec = &s.spec();
        loop_t loop(lcfg, std::move(parts), task_inputs{ctx, s.demo_trajectories()}, s.dir(), s.callbacks());
        const protocol_result r = loop.run();
        method_outcome o{s.summary_head(std::string(name)),
                         "Approximate MaxEnt IRL (the same m, k, alpha and normalisations as ELEMENTAL) on the raw observation: "
                         "every observation index is a feature; no model is asked."};
        o.summary.selection = lcfg.selection;
        o.summary.iterations = r.iterations;
        o.summary.best = r.best;
        o.summary.env_steps = o.summary.candidate_env_steps();
        return o;
    }
};

} // namespace elemental

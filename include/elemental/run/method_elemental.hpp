#pragma once
/// \file
/// `--method elemental` (the default): the paper's loop (loop/elemental_loop.hpp) with features
/// written by the run's VLM (the offline engineer by default), built by the JIT and probed on the
/// demonstrations' and a random policy's states; the no-reflection ablation wraps the reflector.
#include <elemental/loop/elemental_loop.hpp>
#include <elemental/loop/jit_features.hpp>
#include <elemental/loop/reflector.hpp>
#include <elemental/run/method.hpp>

namespace elemental {

struct elemental_method {
    static constexpr std::string_view name = "elemental";

    template <class W>
    static method_outcome run(run_session<W>& s) {
        const vlm_stack stack = s.make_vlm(std::make_unique<vlm::offline_backend>(s.spec(), s.demo_trajectories().trajectories));
        vlm_reflector reflector = s.make_reflector(stack, prompt_set::load(), s.settings().input());
        const auto build = jit_feature_builder(std::make_shared<const jit_compiler>(jit_options::from_json(config_section(s.config(), "jit"))), s.spec(), s.probe_states());
        const protocol_result r = s.loop().reflection ? go(s, std::move(reflector), build)
                                                      : go(s, no_reflection<vlm_reflector>(std::move(reflector)), build);
        std::string note;
        if (!stack.is_language_model) note = "Features written by the offline feature engineer (deterministic, **not a language model**).";
        method_outcome o{s.summary_head(std::string(name)), note};
        o.summary.selection = s.loop().selection;
        o.summary.iterations = r.iterations;
        o.summary.best = r.best;
        o.summary.vlm = stack.summary();
        o.summary.env_steps = o.summary.candidate_env_steps();
        return o;
    }

private:
    template <class W, class R, class Build>
    static protocol_result go(run_session<W>& s, R reflector, const Build& build) {
        using loop_t = elemental_loop<vec_env<W>, feature_module, ppo, R>;
        typename loop_t::parts parts{
            .reflector = std::move(reflector),
            .build = build,
            .make_env = [&s](int n, std::uint64_t seed) { return s.make_env(n, seed); },
            .make_optimizer = [&s](std::uint64_t seed) { return s.make_ppo(seed); },
        };
        loop_t loop(s.loop(), std::move(parts), task_inputs{s.context(), s.demo_trajectories()}, s.dir(), s.callbacks());
        return loop.run();
    }
};

} // namespace elemental

#pragma once
/// \file
/// `--method eureka`: the model writes the reward in C++ (loop/eureka_loop.hpp), PPO trains on
/// it, fitness = ground-truth success. EUREKA's settings: ELEMENTAL's iterations and samples,
/// one candidate's PPO budget per sample (config section `eureka` overrides each).
#include <elemental/features/build.hpp>
#include <elemental/loop/eureka_loop.hpp>
#include <elemental/run/method.hpp>

namespace elemental {

struct eureka_method {
    static constexpr std::string_view name = "eureka";

    template <class W>
    static method_outcome run(run_session<W>& s) {
        using loop_t = eureka_loop<vec_env<W>, reward_module, ppo, vlm_reflector>;
        const loop_config& l = s.loop();
        json ej = {{"iterations", l.iterations}, {"samples", l.samples}, {"max_repairs", l.max_repairs},
                   {"policy_epochs", candidate_epochs(l)}, {"train_envs", l.train_envs},
                   {"eval_envs", l.eval_envs}, {"threads", l.threads}, {"seed", l.seed}};
        if (const json& e = config_section(s.config(), "eureka"); e.is_object()) ej.update(e);
        const eureka_config ecfg = eureka_config::from_json(ej);

        const vlm_stack stack = s.make_vlm(std::make_unique<vlm::offline_backend>(s.spec(), s.demos().states()));
        // EUREKA sees the environment code and the task text, no demonstration.
        vlm_reflector reflector = s.make_reflector(stack, prompt_set::load(data_root() / "prompts" / "eureka"), demo_input::none);
        Eigen::MatrixXf probe_obs, probe_act;
        s.probe_states(probe_obs, probe_act);
        auto jit = std::make_shared<jit_compiler>(jit_options::from_json(config_section(s.config(), "jit")));
        const task_spec* spec = &s.spec();
        typename loop_t::parts parts{
            .reflector = std::move(reflector),
            .build =
                [jit, spec, probe_obs, probe_act](const std::string& reply) {
                    feature_build<reward_module> b;
                    auto c = build_reward(*jit, reply, *spec, probe_obs, probe_act);
                    b.source = c.source;
                    if (c.ok()) b.features = std::move(c.module);
                    else {
                        b.tag = c.diag.tag;
                        b.diagnostic = c.diag.str();
                    }
                    return b;
                },
            .make_env = [&s](int n, std::uint64_t seed) { return s.make_env(n, seed); },
            .make_optimizer = [&s](std::uint64_t seed) { return s.make_ppo(seed); },
        };
        loop_t loop(ecfg, std::move(parts), s.context(false), s.dir(), s.callbacks());
        const protocol_result r = loop.run();
        std::string note = "EUREKA: the model writes the reward in C++; PPO trains on it; fitness = ground-truth success.";
        if (!stack.is_language_model)
            note += " Rewards written by the offline reward engineer (deterministic, **not a language model**) from the task "
                    "text and layout alone: like EUREKA, it never sees the demonstrations.";
        method_outcome o{s.summary_head(std::string(name)), note};
        o.summary.selection = "gt_success";
        o.summary.iterations = r.iterations;
        o.summary.best = r.best;
        o.summary.vlm = stack.summary();
        o.summary.env_steps = o.summary.candidate_env_steps();
        return o;
    }
};

} // namespace elemental

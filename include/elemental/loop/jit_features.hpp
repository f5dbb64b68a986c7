#pragma once
/// \file
/// The loop's feature builder over the JIT path: a model reply -> `feature_build<feature_module>`
/// (usable module, or the diagnostic that goes back to the model). Shared by `elemental run` and
/// any program that specialises the loop with model-written features (examples/custom_task.cpp).
#include <elemental/features/build.hpp>
#include <elemental/loop/elemental_loop.hpp>

#include <functional>
#include <memory>

namespace elemental {

/// Builds replies for `spec` (which must outlive the builder), probing each module on
/// `probe_states` (obs_dim x N real states). A usable module runs where `jit->options().isolation`
/// says: by default in a sandboxed worker process, so a crash on a state the probe never saw
/// raises probe_error (elemental.features.crash, with the signal and the state) from
/// `compute` and fails only that candidate.
inline std::function<feature_build<feature_module>(const std::string&)>
jit_feature_builder(std::shared_ptr<const jit_compiler> jit, const task_spec& spec, Eigen::MatrixXf probe_states) {
    return [jit = std::move(jit), &spec, probe = std::move(probe_states)](const std::string& reply) {
        feature_build<feature_module> b;
        auto c = build_features(*jit, reply, spec, probe);
        b.source = c.source;
        if (c.ok()) b.features = std::move(c.module);
        else {
            b.tag = c.diag.tag;
            b.diagnostic = c.diag.str();
        }
        return b;
    };
}

} // namespace elemental

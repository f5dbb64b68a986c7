#pragma once
/// \file
/// Behaviour cloning, the paper's BC baseline (Table 1): the policy's mean action is regressed
/// on the demonstrations' actions given the observations they were taken in, by mean squared
/// error with Adam. The network is PPO's actor itself (same sizes, same activation, same input
/// normalisation), so BC and every reward-learning method act through the same function class and
/// the result is an ordinary `ppo` policy file that `elemental eval` reads.
///
/// ```cpp
/// elemental::ppo policy(spec.obs_dim, spec.act_dim, ppo_cfg, seed);
/// auto rep = elemental::behaviour_cloning(policy, demo_obs, demo_actions, elemental::bc_config{}, seed);
/// policy.act(obs, actions);   // the cloned policy
/// ```
/// The observation normaliser is set once to the demonstrations' statistics (PPO's running
/// statistics of the same data); the log-std is left as it is (BC fits the mean only).
#include <elemental/rl/adam.hpp>
#include <elemental/rl/ppo.hpp>
#include <elemental/util/config.hpp>
#include <elemental/util/config_fields.hpp>
#include <elemental/util/error.hpp>
#include <elemental/util/rng.hpp>

#include <Eigen/Core>

#include <algorithm>
#include <cstdint>
#include <numeric>
#include <string>
#include <vector>

namespace elemental {

/// Settings of behaviour cloning (the "bc" section of a config).
struct bc_config {
    int epochs = 200;          ///< passes over the demonstration samples
    int minibatch_size = 256;  ///< samples per Adam step (clamped to the data)
    float learning_rate = 1e-3f;

    /// The "bc" section's keys and ranges (one table for reading and writing).
    static const config_fields<bc_config>& fields() {
        using C = bc_config;
        static const config_fields<C> f{
            number_field<C>("epochs", &C::epochs, 1, 100000, "passes over the demonstration samples"),
            number_field<C>("minibatch_size", &C::minibatch_size, 1, 1 << 20, "samples per Adam step"),
            number_field<C>("learning_rate", &C::learning_rate, 1e-7f, 1.0f, "Adam learning rate"),
        };
        return f;
    }
    /// Reads the "bc" section; unknown keys and values out of range throw `config_error`.
    static bc_config from_json(const json& j) { return fields().read(j, "bc"); }
    [[nodiscard]] json to_json() const { return fields().write(*this); }
};

/// What behaviour cloning measured.
struct bc_report {
    std::vector<double> epoch_loss; ///< mean squared error per epoch (per action component)
    int samples = 0;                ///< demonstration (observation, action) pairs
    std::int64_t gradient_steps = 0;
};

/// Fits `policy`'s mean action to `actions` (act_dim x T) at `obs` (obs_dim x T). Deterministic
/// given `seed` (it orders the minibatches).
inline bc_report behaviour_cloning(ppo& policy, const Eigen::MatrixXf& obs, const Eigen::MatrixXf& actions,
                                   const bc_config& cfg, std::uint64_t seed) {
    if (obs.rows() != policy.obs_dim() || actions.rows() != policy.act_dim() || obs.cols() != actions.cols() ||
        obs.cols() == 0)
        throw config_error("elemental.bc.shape", "behaviour cloning needs obs (" + std::to_string(policy.obs_dim()) +
                                                     " x T) and actions (" + std::to_string(policy.act_dim()) +
                                                     " x T) with T > 0; got " + std::to_string(obs.rows()) + " x " +
                                                     std::to_string(obs.cols()) + " and " + std::to_string(actions.rows()) +
                                                     " x " + std::to_string(actions.cols()));
    const int n = static_cast<int>(obs.cols());
    const int m = std::min(cfg.minibatch_size, n);
    Eigen::MatrixXf x(obs.rows(), n);
    if (policy.config().normalize_input) {
        policy.obs_normalizer().update(obs);
        policy.obs_normalizer().normalize(obs, x);
    } else {
        x = obs;
    }
    // The policy acts with its mean clamped to [-1, 1]; demonstration actions are already in it.
    const Eigen::MatrixXf target = actions.cwiseMax(-1.0f).cwiseMin(1.0f);

    mlp& net = policy.actor();
    mlp::workspace ws;
    net.reserve(ws, m);
    adam opt(net.num_params());
    rng g(derive_seed(seed, 0xB0C));
    std::vector<int> perm(static_cast<std::size_t>(n));
    std::iota(perm.begin(), perm.end(), 0);
    Eigen::MatrixXf xb(obs.rows(), m), tb(actions.rows(), m), d_out(actions.rows(), m);

    bc_report rep;
    rep.samples = n;
    const float scale = 2.0f / static_cast<float>(actions.rows());
    for (int e = 0; e < cfg.epochs; ++e) {
        for (int i = n - 1; i > 0; --i) std::swap(perm[static_cast<std::size_t>(i)], perm[g() % static_cast<std::uint64_t>(i + 1)]);
        double loss_sum = 0;
        for (int at = 0; at + m <= n; at += m) {
            for (int k = 0; k < m; ++k) {
                xb.col(k) = x.col(perm[static_cast<std::size_t>(at + k)]);
                tb.col(k) = target.col(perm[static_cast<std::size_t>(at + k)]);
            }
            net.forward(xb, ws);
            d_out = ws.output(m) - tb;
            loss_sum += static_cast<double>(d_out.squaredNorm()) / static_cast<double>(actions.rows());
            d_out *= scale / static_cast<float>(m);  // d/dmu of the mean over samples and components
            net.backward(xb, ws, d_out);
            opt.step(net.params(), net.grads(), cfg.learning_rate);
            ++rep.gradient_steps;
        }
        rep.epoch_loss.push_back(loss_sum / static_cast<double>((n / m) * m));
    }
    return rep;
}

} // namespace elemental

#pragma once
/// \file
/// Proximal policy optimisation (Schulman et al. 2017) on Eigen, float, after rl_games'
/// `a2c_continuous` as IsaacGymEnvs and Eureka configure it (reference/isaacgym_tasks.md,
/// "rl_games PPO settings"), the PolicyOptimizer of the ELEMENTAL loop.
///
/// - Policy: a Gaussian N(mu(s), diag(exp(log_std))^2); mu is an MLP (hidden [32, 32] ReLU by
///   default), log_std a learnable state-independent vector (rl_games' `fixed_sigma`,
///   `sigma_init` 0). The critic is a separate MLP of the same hidden sizes.
/// - Rollout: `horizon` vectorised steps of all worlds, observations normalised with running
///   statistics frozen for the rollout and the update (updated once per epoch, after it); the
///   reward is *given* (`reward_fn`, called once per step, reads `next_obs`), multiplied by
///   `reward_scale`, and on time-limit endings bootstrapped with gamma V(terminal state).
/// - Update: GAE(gamma, lambda) advantages, normalised; value targets normalised with running
///   statistics; `mini_epochs` passes over the batch in minibatches of `minibatch_size`; loss
///   = clipped surrogate + 0.5 critic_coef * clipped value loss - entropy_coef * entropy +
///   bounds_loss_coef * bounds loss; global gradient-norm clipping; Adam; after every minibatch
///   the KL-adaptive learning rate of rl_games' "legacy" schedule.
///
/// Where ours differs from rl_games, and why:
/// - Separate actor and critic networks (rl_games' Cartpole config shares one trunk): the brief
///   of this framework asks for a separate critic, and it keeps the critic's 4x-weighted loss
///   from pulling on the policy's features.
/// - ReLU by default (rl_games: ELU); `"activation": "elu"` restores theirs, and
///   tasks/cartpole/config.json does: on our Bullet Cartpole, ReLU solved every seed tried but
///   on 2 of 6 degraded after ~60 epochs (the cart drifts off the rail), ELU kept 499 on all 7.
/// - Observation statistics are updated once per epoch with the rollout's observations; rl_games
///   updates them on every training forward pass, i.e. mini_epochs times on the same data.
/// - The time-limit bootstrap uses the value of the terminal observation (our environments
///   return it); rl_games uses the value of the observation the action was taken in.
/// - Minibatches are drawn from a fresh permutation every mini-epoch when there is more than one
///   (rl_games slices the batch in order); with one minibatch there is nothing to shuffle.
///
/// Everything random derives from the constructor's seed: same seed and same environment
/// thread count give bit-identical training.
#include <elemental/concepts.hpp>
#include <elemental/rl/adam.hpp>
#include <elemental/rl/gae.hpp>
#include <elemental/rl/mlp.hpp>
#include <elemental/rl/running_mean_std.hpp>
#include <elemental/sim/task_spec.hpp>
#include <elemental/util/config.hpp>
#include <elemental/util/error.hpp>
#include <elemental/util/rng.hpp>

#include <Eigen/Core>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace elemental {

/// PPO hyperparameters: rl_games' names in snake_case, defaults = rl_games' Cartpole values
/// (except the activation, see the file comment).
struct ppo_config {
    std::vector<int> hidden{32, 32};   ///< hidden layer sizes of actor and critic
    activation act = activation::relu; ///< hidden-layer nonlinearity
    int horizon = 16;                  ///< steps per world per epoch (horizon_length)
    int minibatch_size = 8192;         ///< samples per gradient step (clamped to the batch)
    int mini_epochs = 8;               ///< passes over the batch per epoch
    float gamma = 0.99f;               ///< discount
    float gae_lambda = 0.95f;          ///< GAE lambda (rl_games: tau)
    float e_clip = 0.2f;               ///< ratio clip, also the value clip
    float learning_rate = 3e-4f;       ///< initial Adam learning rate
    bool adaptive_lr = true;           ///< rl_games' KL-adaptive learning rate (lr_schedule: adaptive)
    float kl_threshold = 0.008f;       ///< target KL of the adaptive schedule
    /// When the adaptive rate moves (rl_games' schedule_type): "legacy" after every minibatch on
    /// its KL (rl_games' default), "standard" after every mini-epoch on the mean KL of its
    /// minibatches (IsaacGymEnvs' ShadowHand and AllegroHand configs).
    std::string schedule_type = "legacy";
    float entropy_coef = 0.0f;
    float critic_coef = 4.0f; ///< the value loss enters as 0.5 * critic_coef * c_loss
    bool clip_value = true;
    float grad_norm = 1.0f;       ///< max global gradient norm
    bool truncate_grads = true;   ///< clip gradients to grad_norm
    float bounds_loss_coef = 1e-4f; ///< penalty on |mu| beyond 1.1
    bool normalize_input = true;
    bool normalize_value = true;
    bool normalize_advantage = true;
    bool value_bootstrap = true; ///< r += gamma V(terminal state) on time-limit endings
    float reward_scale = 0.1f;   ///< rl_games' reward_shaper.scale_value
    int max_epochs = 100;        ///< default training length of `elemental train`
    float init_log_std = 0.0f;   ///< initial log-std of the policy (sigma_init)

    /// Reads the "ppo" section (every key optional, reference value as default); a value out of
    /// range or an unknown key throws `config_error` naming it, e.g.
    /// `[elemental.config.range] ppo.gamma = 1.5 is outside [0, 1]`.
    static ppo_config from_json(const json& j);
    /// Every setting, as `from_json` reads it back.
    [[nodiscard]] json to_json() const;
};

/// What `ppo::train` reports after every epoch (to the `on_epoch` callback).
struct epoch_stats {
    int epoch = 0;  ///< 1-based, within this `train` call
    int epochs = 0; ///< of the budget
    std::int64_t env_steps = 0;   ///< in this `train` call so far
    double steps_per_second = 0;  ///< this epoch's rollout and update
    double mean_reward = 0;       ///< mean given reward per world and step (before reward_scale)
    double success = 0;           ///< mean of step_success over the epoch's steps (NaN if none)
    double episode_length = 0;    ///< mean length of the episodes ended in the epoch (NaN if none)
    double learning_rate = 0;     ///< after the epoch's adaptation
    double kl = 0;                ///< mean KL(new || rollout policy) over the epoch's minibatches
    double eta_seconds = 0;       ///< estimated time to the end of the budget
};

/// One minibatch of rollout data, as `ppo::update_minibatch` consumes it (M samples).
struct ppo_minibatch {
    Eigen::Ref<const Eigen::MatrixXf> obs;         ///< normalised observations, obs_dim x M
    Eigen::Ref<const Eigen::MatrixXf> actions;     ///< sampled (unclamped) actions, act_dim x M
    Eigen::Ref<const Eigen::MatrixXf> old_mu;      ///< the rollout policy's means, act_dim x M
    Eigen::Ref<const Eigen::VectorXf> old_neglogp; ///< -log pi_old(a|s), M
    Eigen::Ref<const Eigen::VectorXf> advantages;  ///< M (normalised when configured)
    Eigen::Ref<const Eigen::VectorXf> returns;     ///< value targets, M (normalised space)
    Eigen::Ref<const Eigen::VectorXf> old_values;  ///< the rollout's values, M (normalised space)
    Eigen::Ref<const Eigen::VectorXf> old_log_std; ///< the rollout policy's log-std, act_dim
};

/// What one minibatch's loss evaluation measured.
struct ppo_loss {
    double total = 0;       ///< the loss that was differentiated
    double actor = 0;       ///< clipped surrogate, mean
    double critic = 0;      ///< (clipped) squared value error, mean
    double entropy = 0;     ///< per sample
    double bounds = 0;      ///< bounds loss, mean
    double kl = 0;          ///< KL(current || rollout policy), mean
    double grad_norm = 0;   ///< global gradient norm before clipping
    double clip_fraction = 0; ///< share of samples whose ratio left [1 - e_clip, 1 + e_clip]
    bool finite = true;     ///< false: a non-finite loss or gradient (no step was taken)
};

class ppo {
public:
    /// A fresh policy for obs_dim -> act_dim; networks initialised from `seed`.
    ppo(int obs_dim, int act_dim, ppo_config cfg, std::uint64_t seed);

    /// Trains for `budget.epochs` epochs of `horizon` steps of all of env's worlds on the given
    /// reward. Resets env first; may be called again (warm start: weights, normalisers, Adam
    /// state and learning rate carry over). Numerical trouble stops training and is reported in
    /// the result (`diverged`), not thrown.
    template <Environment E>
    train_report train(E& env, const reward_fn& reward, train_budget budget);

    /// Deterministic action: the policy mean, clamped to [-1, 1]. obs is obs_dim x N; actions
    /// becomes act_dim x N.
    void act(const Eigen::MatrixXf& obs, Eigen::MatrixXf& actions);
    /// Stochastic action: mean + exp(log_std) * N(0, 1) from g, clamped to [-1, 1].
    void sample(const Eigen::MatrixXf& obs, Eigen::MatrixXf& actions, rng& g);
    /// The critic's value estimates (in reward units x reward_scale), one per column of obs.
    void values(const Eigen::MatrixXf& obs, Eigen::VectorXf& out);

    /// Called after every training epoch (progress lines, metrics files).
    void on_epoch(std::function<void(const epoch_stats&)> cb) { on_epoch_ = std::move(cb); }

    /// Config, normalisers, weights and learning rate, as JSON (format "elemental.ppo", v1).
    [[nodiscard]] json to_json() const;
    /// The inverse of `to_json`; a malformed or inconsistent file throws `io_error`
    /// `[elemental.io.policy]` naming what is wrong.
    static ppo from_json(const json& j);

    [[nodiscard]] const ppo_config& config() const noexcept { return cfg_; }
    /// Trains on with another config's hyperparameters (a continued run's: `elemental train
    /// --init`): weights, normalisers, log-std and the current learning rate stay. The network
    /// must be the same (hidden sizes and activation), else `[elemental.config.init]`.
    void set_training_config(const ppo_config& c);
    [[nodiscard]] int obs_dim() const noexcept { return obs_dim_; }
    [[nodiscard]] int act_dim() const noexcept { return act_dim_; }
    [[nodiscard]] float learning_rate() const noexcept { return lr_; }

    // ---- the pieces, for tests, benchmarks and custom loops ------------------------------
    [[nodiscard]] mlp& actor() noexcept { return actor_; }
    [[nodiscard]] const mlp& actor() const noexcept { return actor_; }
    [[nodiscard]] mlp& critic() noexcept { return critic_; }
    [[nodiscard]] const mlp& critic() const noexcept { return critic_; }
    [[nodiscard]] Eigen::VectorXf& log_std() noexcept { return log_std_; }
    [[nodiscard]] const Eigen::VectorXf& log_std() const noexcept { return log_std_; }
    [[nodiscard]] const Eigen::VectorXf& log_std_grad() const noexcept { return log_std_grad_; }
    [[nodiscard]] running_mean_std& obs_normalizer() noexcept { return obs_rms_; }
    [[nodiscard]] const running_mean_std& obs_normalizer() const noexcept { return obs_rms_; }
    [[nodiscard]] running_mean_std& value_normalizer() noexcept { return value_rms_; }

    /// Evaluates the PPO loss on a minibatch and fills the gradients of actor, critic and
    /// log-std (no step).
    ppo_loss loss_and_gradients(const ppo_minibatch& mb);
    /// One gradient step: loss and gradients, global-norm clipping, Adam, then (schedule_type
    /// "legacy") the KL-adaptive learning rate. No step is taken when the loss is not finite.
    ppo_loss update_minibatch(const ppo_minibatch& mb);

private:
    struct epoch_accumulator;
    void reserve_minibatch(int m);
    void reserve_rollout(int n);
    void normalize_obs(const Eigen::MatrixXf& obs, Eigen::MatrixXf& out);
    template <Environment E>
    void rollout(E& env, const reward_fn& reward, const Eigen::MatrixXf*& obs, epoch_accumulator& acc);
    void prepare_batch();
    void update_epoch(epoch_accumulator& acc);
    void adapt_learning_rate(double kl);
    [[nodiscard]] bool parameters_finite() const;

    ppo_config cfg_;
    int obs_dim_ = 0, act_dim_ = 0;
    std::uint64_t seed_ = 0;
    mlp actor_, critic_;
    Eigen::VectorXf log_std_, log_std_grad_;
    adam actor_opt_, critic_opt_, log_std_opt_;
    float lr_ = 3e-4f;
    running_mean_std obs_rms_, value_rms_;
    rng rng_;
    std::function<void(const epoch_stats&)> on_epoch_;

    // Rollout buffers (N worlds x T steps; sample index t * N + i).
    int n_ = 0;
    Eigen::MatrixXf carry_obs_;         // the last observation of the last train call (continue_episodes)
    const void* carry_env_ = nullptr;   // ... and the environment it came from
    success_signal success_;            // the training steps' success value (carried, episode_success)
    Eigen::MatrixXf obs_buf_, act_buf_, mu_buf_;          // obs_dim / act_dim x T N
    Eigen::VectorXf nlp_buf_;                              // T N
    Eigen::MatrixXf val_buf_, rew_buf_, done_buf_, adv_buf_, ret_buf_; // N x T
    Eigen::VectorXf last_val_, step_reward_, boot_val_;   // N
    Eigen::MatrixXf step_act_, boot_obs_, norm_obs_;       // per step
    Eigen::VectorXf old_log_std_;
    std::vector<int> boot_idx_, perm_;
    moments obs_moments_;
    mlp::workspace roll_actor_ws_, roll_critic_ws_;

    // Minibatch buffers (M samples).
    int m_ = 0;
    Eigen::MatrixXf mb_obs_, mb_act_, mb_mu_, z_, d_mu_, d_v_;
    Eigen::VectorXf mb_nlp_, mb_adv_, mb_ret_, mb_val_, ratio_, coef_;
    Eigen::ArrayXf sigma_, inv_sigma_, inv_2var_old_;
    mlp::workspace actor_ws_, critic_ws_;

    // Inference scratch (act / sample / values).
    Eigen::MatrixXf act_obs_;
    mlp::workspace act_ws_;
};

} // namespace elemental

#include <elemental/rl/ppo_impl.hpp>

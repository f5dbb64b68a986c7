#pragma once
/// \file
/// Definitions of `ppo` (included at the bottom of ppo.hpp; not a header to include alone).
#include <elemental/rl/ppo.hpp>

#include <algorithm>
#include <array>
#include <charconv>
#include <chrono>
#include <cmath>
#include <limits>
#include <numeric>
#include <sstream>

namespace elemental {

// ---------------------------------------------------------------------------------------------
// ppo_config
// ---------------------------------------------------------------------------------------------

inline ppo_config ppo_config::from_json(const json& j) {
    ppo_config c;
    config_reader r(j, "ppo");
    c.hidden = r.int_list("hidden", c.hidden, 1, 4096);
    if (c.hidden.empty() || c.hidden.size() > 16)
        throw config_error("elemental.config.range",
                           "ppo.hidden has " + std::to_string(c.hidden.size()) + " layers, expected 1 to 16");
    c.act = activation_from_string(r.string("activation", to_string(c.act), {"relu", "elu", "tanh"}));
    c.horizon = r.number("horizon", c.horizon, 1, 100000);
    c.minibatch_size = r.number("minibatch_size", c.minibatch_size, 1, 1 << 24);
    c.mini_epochs = r.number("mini_epochs", c.mini_epochs, 1, 1000);
    c.gamma = r.number("gamma", c.gamma, 0.0f, 1.0f);
    c.gae_lambda = r.number("gae_lambda", c.gae_lambda, 0.0f, 1.0f);
    c.e_clip = r.number("e_clip", c.e_clip, 1e-6f, 10.0f);
    c.learning_rate = r.number("learning_rate", c.learning_rate, 1e-8f, 1.0f);
    c.adaptive_lr = r.boolean("adaptive_lr", c.adaptive_lr);
    c.kl_threshold = r.number("kl_threshold", c.kl_threshold, 1e-8f, 10.0f);
    c.schedule_type = r.string("schedule_type", c.schedule_type, {"legacy", "standard"});
    c.entropy_coef = r.number("entropy_coef", c.entropy_coef, 0.0f, 10.0f);
    c.critic_coef = r.number("critic_coef", c.critic_coef, 0.0f, 1000.0f);
    c.clip_value = r.boolean("clip_value", c.clip_value);
    c.grad_norm = r.number("grad_norm", c.grad_norm, 1e-8f, 1e6f);
    c.truncate_grads = r.boolean("truncate_grads", c.truncate_grads);
    c.bounds_loss_coef = r.number("bounds_loss_coef", c.bounds_loss_coef, 0.0f, 1000.0f);
    c.normalize_input = r.boolean("normalize_input", c.normalize_input);
    c.normalize_value = r.boolean("normalize_value", c.normalize_value);
    c.normalize_advantage = r.boolean("normalize_advantage", c.normalize_advantage);
    c.value_bootstrap = r.boolean("value_bootstrap", c.value_bootstrap);
    c.reward_scale = r.number("reward_scale", c.reward_scale, 1e-8f, 1e6f);
    c.max_epochs = r.number("max_epochs", c.max_epochs, 1, 10000000);
    c.init_log_std = r.number("init_log_std", c.init_log_std, -10.0f, 5.0f);
    r.finish();
    return c;
}

inline json ppo_config::to_json() const {
    return json{{"hidden", hidden},
                {"activation", to_string(act)},
                {"horizon", horizon},
                {"minibatch_size", minibatch_size},
                {"mini_epochs", mini_epochs},
                {"gamma", gamma},
                {"gae_lambda", gae_lambda},
                {"e_clip", e_clip},
                {"learning_rate", learning_rate},
                {"adaptive_lr", adaptive_lr},
                {"kl_threshold", kl_threshold},
                {"schedule_type", schedule_type},
                {"entropy_coef", entropy_coef},
                {"critic_coef", critic_coef},
                {"clip_value", clip_value},
                {"grad_norm", grad_norm},
                {"truncate_grads", truncate_grads},
                {"bounds_loss_coef", bounds_loss_coef},
                {"normalize_input", normalize_input},
                {"normalize_value", normalize_value},
                {"normalize_advantage", normalize_advantage},
                {"value_bootstrap", value_bootstrap},
                {"reward_scale", reward_scale},
                {"max_epochs", max_epochs},
                {"init_log_std", init_log_std}};
}

// ---------------------------------------------------------------------------------------------
// construction, inference
// ---------------------------------------------------------------------------------------------

namespace rl_detail {
inline constexpr float log_2pi = 1.8378770664093453f;
/// Stream indices of the generators derived from the seed.
inline constexpr std::uint64_t ppo_init_stream = 0x9970'0001;
inline constexpr std::uint64_t ppo_sample_stream = 0x9970'0002;
} // namespace rl_detail

inline ppo::ppo(int obs_dim, int act_dim, ppo_config cfg, std::uint64_t seed)
    : cfg_(std::move(cfg)), obs_dim_(obs_dim), act_dim_(act_dim), seed_(seed),
      actor_(obs_dim, cfg_.hidden, act_dim, cfg_.act), critic_(obs_dim, cfg_.hidden, 1, cfg_.act),
      lr_(cfg_.learning_rate), obs_rms_(obs_dim), value_rms_(1),
      rng_(derive_seed(seed, rl_detail::ppo_sample_stream)) {
    rng init(derive_seed(seed, rl_detail::ppo_init_stream));
    actor_.init(init);
    critic_.init(init);
    log_std_ = Eigen::VectorXf::Constant(act_dim, cfg_.init_log_std);
    log_std_grad_.setZero(act_dim);
    actor_opt_.reset(actor_.num_params());
    critic_opt_.reset(critic_.num_params());
    log_std_opt_.reset(act_dim);
}

inline void ppo::normalize_obs(const Eigen::MatrixXf& obs, Eigen::MatrixXf& out) {
    if (obs.rows() != obs_dim_)
        throw config_error("elemental.ppo.obs_shape", "observations have " + std::to_string(obs.rows()) +
                                                          " rows, the policy expects " + std::to_string(obs_dim_));
    if (out.rows() != obs.rows() || out.cols() != obs.cols()) out.resize(obs.rows(), obs.cols());
    if (cfg_.normalize_input) obs_rms_.normalize(obs, out);
    else out = obs;
}

inline void ppo::act(const Eigen::MatrixXf& obs, Eigen::MatrixXf& actions) {
    normalize_obs(obs, act_obs_);
    const auto n = static_cast<int>(obs.cols());
    actor_.reserve(act_ws_, n);
    actor_.forward(act_obs_, act_ws_);
    if (actions.rows() != act_dim_ || actions.cols() != n) actions.resize(act_dim_, n);
    actions = act_ws_.output(n).cwiseMax(-1.0f).cwiseMin(1.0f);
}

inline void ppo::sample(const Eigen::MatrixXf& obs, Eigen::MatrixXf& actions, rng& g) {
    normalize_obs(obs, act_obs_);
    const auto n = static_cast<int>(obs.cols());
    actor_.reserve(act_ws_, n);
    actor_.forward(act_obs_, act_ws_);
    if (actions.rows() != act_dim_ || actions.cols() != n) actions.resize(act_dim_, n);
    const auto mu = act_ws_.output(n);
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < act_dim_; ++j)
            actions(j, i) = std::clamp(mu(j, i) + std::exp(log_std_[j]) * normal(g), -1.0f, 1.0f);
}

inline void ppo::values(const Eigen::MatrixXf& obs, Eigen::VectorXf& out) {
    normalize_obs(obs, act_obs_);
    const auto n = static_cast<int>(obs.cols());
    mlp::workspace ws;
    critic_.reserve(ws, n);
    critic_.forward(act_obs_, ws);
    out.resize(n);
    if (cfg_.normalize_value) value_rms_.denormalize(ws.output(n), out.transpose());
    else out = ws.output(n).transpose();
}

inline bool ppo::parameters_finite() const {
    return actor_.params().allFinite() && critic_.params().allFinite() && log_std_.allFinite();
}

// ---------------------------------------------------------------------------------------------
// the minibatch update
// ---------------------------------------------------------------------------------------------

inline void ppo::reserve_minibatch(int m) {
    if (m_ == m) return;
    z_.setZero(act_dim_, m);
    d_mu_.setZero(act_dim_, m);
    d_v_.setZero(1, m);
    ratio_.setZero(m);
    coef_.setZero(m);
    actor_.reserve(actor_ws_, m);
    critic_.reserve(critic_ws_, m);
    sigma_.setZero(act_dim_);
    inv_sigma_.setZero(act_dim_);
    inv_2var_old_.setZero(act_dim_);
    m_ = m;
}

inline ppo_loss ppo::loss_and_gradients(const ppo_minibatch& mb) {
    const int M = static_cast<int>(mb.obs.cols());
    reserve_minibatch(M);
    ppo_loss out;
    actor_.forward(mb.obs, actor_ws_);
    critic_.forward(mb.obs, critic_ws_);
    const auto mu = actor_ws_.output(M);
    const auto v = critic_ws_.output(M);
    const float inv_m = 1.0f / static_cast<float>(M);
    const float e = cfg_.e_clip;

    sigma_ = log_std_.array().exp();
    inv_sigma_ = sigma_.inverse();
    inv_2var_old_ = 0.5f * (-2.0f * mb.old_log_std.array()).exp();
    auto z = z_.leftCols(M);
    // Broadcasts as diagonal products: Eigen 3.4 vectorises those, not colwise() (mlp.hpp).
    z.noalias() = inv_sigma_.matrix().asDiagonal() * (mb.actions - mu);
    // -log pi(a|s) = 0.5 |z|^2 + sum log_std + 0.5 k log(2 pi); ratio = pi / pi_old.
    const float log_norm = log_std_.sum() + 0.5f * static_cast<float>(act_dim_) * rl_detail::log_2pi;
    ratio_.head(M) =
        (mb.old_neglogp.array() - 0.5f * z.colwise().squaredNorm().transpose().array() - log_norm).exp();

    // Clipped surrogate and clipped value loss, per sample (one pass; the branches decide which
    // side of each max() carries the gradient). coef_ = dLoss/d(-log pi) / -1, scaled by 1/M.
    double a_sum = 0, c_sum = 0;
    int clipped = 0;
    const float v_scale = cfg_.critic_coef * inv_m; // d(0.5 c (v - R)^2) / dv = c (v - R)
    for (int i = 0; i < M; ++i) {
        const float adv = mb.advantages[i], r = ratio_[i];
        const float l1 = -adv * r, l2 = -adv * std::clamp(r, 1.0f - e, 1.0f + e);
        clipped += (r < 1.0f - e) | (r > 1.0f + e);
        if (l1 >= l2) {
            a_sum += l1;
            coef_[i] = l1 * inv_m; // = -A r / M
        } else {
            a_sum += l2;
            coef_[i] = 0.0f; // the clip is active: no gradient
        }
        const float vi = v(0, i), ret = mb.returns[i];
        const float e1 = (vi - ret) * (vi - ret);
        float g = (vi - ret) * v_scale;
        if (cfg_.clip_value) {
            const float vo = mb.old_values[i];
            const float vc = vo + std::clamp(vi - vo, -e, e);
            const float e2 = (vc - ret) * (vc - ret);
            if (e2 > e1) {
                c_sum += e2;
                g = 0.0f; // the clipped branch wins only where the clamp saturates
            } else {
                c_sum += e1;
            }
        } else {
            c_sum += e1;
        }
        d_v_(0, i) = g;
    }

    // d(actor loss)/d mu = coef * z / sigma; bounds loss sum(max(mu - 1.1, 0)^2 + min(mu + 1.1, 0)^2).
    auto d_mu = d_mu_.leftCols(M);
    const float b_scale = 2.0f * cfg_.bounds_loss_coef * inv_m;
    d_mu = inv_sigma_.matrix().asDiagonal() * z * coef_.head(M).matrix().asDiagonal() +
           b_scale * ((mu.array() - 1.1f).cwiseMax(0.0f) + (mu.array() + 1.1f).cwiseMin(0.0f)).matrix();
    const double bounds =
        ((mu.array() - 1.1f).cwiseMax(0.0f).square() + (mu.array() + 1.1f).cwiseMin(0.0f).square()).sum() * inv_m;
    // KL(current || rollout policy) = sum log(s_old / s) + (s^2 + (mu - mu_old)^2) / (2 s_old^2) - 1/2,
    // as rl_games' policy_kl.
    const double kl = (inv_2var_old_.matrix().asDiagonal() * (mb.old_mu - mu).cwiseAbs2()).sum() * inv_m +
                      (mb.old_log_std.array() - log_std_.array() + sigma_.square() * inv_2var_old_ - 0.5f).sum();
    // d/d log_std_j = sum_i A_i r_i / M (1 - z_ij^2) - entropy_coef; z is squared in place (last use).
    z = z.cwiseAbs2();
    log_std_grad_.noalias() = z * coef_.head(M);
    log_std_grad_.array() -= coef_.head(M).sum() + cfg_.entropy_coef;

    const double entropy = (0.5 + 0.5 * rl_detail::log_2pi) * act_dim_ + log_std_.sum();
    out.actor = a_sum * inv_m;
    out.critic = c_sum * inv_m;
    out.bounds = bounds;
    out.entropy = entropy;
    out.kl = kl;
    out.clip_fraction = clipped * static_cast<double>(inv_m);
    out.total = out.actor + 0.5 * cfg_.critic_coef * out.critic - cfg_.entropy_coef * entropy +
                cfg_.bounds_loss_coef * bounds;
    if (!std::isfinite(out.total)) {
        out.finite = false;
        return out;
    }
    actor_.backward(mb.obs, actor_ws_, d_mu);
    critic_.backward(mb.obs, critic_ws_, d_v_.leftCols(M));
    out.grad_norm = std::sqrt(static_cast<double>(actor_.grads().squaredNorm()) + critic_.grads().squaredNorm() +
                              log_std_grad_.squaredNorm());
    out.finite = std::isfinite(out.grad_norm);
    return out;
}

inline ppo_loss ppo::update_minibatch(const ppo_minibatch& mb) {
    ppo_loss l = loss_and_gradients(mb);
    if (!l.finite) return l;
    if (cfg_.truncate_grads && l.grad_norm > cfg_.grad_norm) {
        // torch.nn.utils.clip_grad_norm_: scale by max_norm / (norm + 1e-6).
        const auto s = static_cast<float>(cfg_.grad_norm / (l.grad_norm + 1e-6));
        actor_.grads() *= s;
        critic_.grads() *= s;
        log_std_grad_ *= s;
    }
    actor_opt_.step(actor_.params(), actor_.grads(), lr_);
    critic_opt_.step(critic_.params(), critic_.grads(), lr_);
    log_std_opt_.step(log_std_, log_std_grad_, lr_);
    // rl_games' AdaptiveScheduler, "legacy" schedule: after every minibatch ("standard": after
    // every mini-epoch, update_epoch).
    if (cfg_.adaptive_lr && cfg_.schedule_type != "standard") adapt_learning_rate(l.kl);
    return l;
}

inline void ppo::adapt_learning_rate(double kl) {
    if (kl > 2.0 * cfg_.kl_threshold) lr_ = std::max(lr_ / 1.5f, 1e-6f);
    else if (kl < 0.5 * cfg_.kl_threshold) lr_ = std::min(lr_ * 1.5f, 1e-2f);
}

// ---------------------------------------------------------------------------------------------
// training
// ---------------------------------------------------------------------------------------------

/// Per-epoch sums and the window of the final 100 steps (train_report's final_* fields).
struct ppo::epoch_accumulator {
    static constexpr int window = success_window_steps;
    // this epoch
    double reward_sum = 0;
    std::int64_t reward_n = 0;
    double success_sum = 0;
    int success_n = 0;
    double length_sum = 0;
    std::int64_t length_n = 0;
    double kl_sum = 0;
    int kl_n = 0;
    // the last `window` steps
    std::array<double, window> w_success{}, w_reward{}, w_length_sum{};
    std::array<std::int64_t, window> w_length_n{};
    int w_head = 0, w_filled = 0;
    // the last `window` episode lengths: the fallback when no episode ended in the final steps
    // (a policy that always reaches the time limit may not reset a world for 100 steps)
    std::array<double, window> e_length{};
    int e_head = 0, e_filled = 0;
    bool diverged = false;
    std::string note;

    void begin_epoch() {
        reward_sum = success_sum = length_sum = kl_sum = 0;
        reward_n = length_n = 0;
        success_n = kl_n = 0;
    }
    void add_step(double mean_reward, double success, double len_sum, std::int64_t len_n, int n_worlds) {
        reward_sum += mean_reward * n_worlds;
        reward_n += n_worlds;
        if (!std::isnan(success)) {
            success_sum += success;
            ++success_n;
        }
        length_sum += len_sum;
        length_n += len_n;
        w_success[static_cast<std::size_t>(w_head)] = success;
        w_reward[static_cast<std::size_t>(w_head)] = mean_reward;
        w_length_sum[static_cast<std::size_t>(w_head)] = len_sum;
        w_length_n[static_cast<std::size_t>(w_head)] = len_n;
        w_head = (w_head + 1) % window;
        w_filled = std::min(w_filled + 1, window);
    }
    void add_episode(double length) {
        e_length[static_cast<std::size_t>(e_head)] = length;
        e_head = (e_head + 1) % window;
        e_filled = std::min(e_filled + 1, window);
    }
    void finish(train_report& rep) const {
        double s = 0, r = 0, ls = 0;
        std::int64_t ln = 0;
        int sn = 0;
        for (int k = 0; k < w_filled; ++k) {
            const auto i = static_cast<std::size_t>(k);
            if (!std::isnan(w_success[i])) {
                s += w_success[i];
                ++sn;
            }
            r += w_reward[i];
            ls += w_length_sum[i];
            ln += w_length_n[i];
        }
        constexpr double nan = std::numeric_limits<double>::quiet_NaN();
        rep.final_success = sn ? s / sn : nan;
        rep.final_reward = w_filled ? r / w_filled : nan;
        rep.final_episode_length = ln ? ls / static_cast<double>(ln) : nan;
        if (ln == 0 && e_filled > 0) {
            double e = 0;
            for (int k = 0; k < e_filled; ++k) e += e_length[static_cast<std::size_t>(k)];
            rep.final_episode_length = e / e_filled;
            // final_success keeps the reference's definition (a step where no episode ends counts 0).
            rep.note = "no episode ended in the final " + std::to_string(window) + " steps; the final episode length " +
                       "is the mean of the last " + std::to_string(e_filled) + " episodes";
        }
    }
};

inline void ppo::reserve_rollout(int n) {
    const int T = cfg_.horizon;
    const Eigen::Index B = static_cast<Eigen::Index>(T) * n;
    if (n_ == n && obs_buf_.cols() == B) return;
    obs_buf_.setZero(obs_dim_, B);
    act_buf_.setZero(act_dim_, B);
    mu_buf_.setZero(act_dim_, B);
    nlp_buf_.setZero(B);
    val_buf_.setZero(n, T);
    rew_buf_.setZero(n, T);
    done_buf_.setZero(n, T);
    adv_buf_.setZero(n, T);
    ret_buf_.setZero(n, T);
    last_val_.setZero(n);
    step_reward_.setZero(n);
    boot_val_.setZero(n);
    step_act_.setZero(act_dim_, n);
    boot_obs_.setZero(obs_dim_, n);
    norm_obs_.setZero(obs_dim_, n);
    boot_idx_.assign(static_cast<std::size_t>(n), 0);
    perm_.resize(static_cast<std::size_t>(B));
    obs_moments_.reset(obs_dim_);
    actor_.reserve(roll_actor_ws_, n);
    critic_.reserve(roll_critic_ws_, n);
    n_ = n;
}

template <Environment E>
void ppo::rollout(E& env, const reward_fn& reward, const Eigen::MatrixXf*& obs, epoch_accumulator& acc) {
    const int N = n_, T = cfg_.horizon;
    const auto& spec = env.spec();
    old_log_std_ = log_std_;
    const Eigen::VectorXf sigma = log_std_.array().exp().matrix();
    const float log_norm = log_std_.sum() + 0.5f * static_cast<float>(act_dim_) * rl_detail::log_2pi;
    for (int t = 0; t < T; ++t) {
        const Eigen::Index c0 = static_cast<Eigen::Index>(t) * N;
        auto o = obs_buf_.middleCols(c0, N);
        if (cfg_.normalize_input) {
            obs_moments_.add(*obs);
            obs_rms_.normalize(*obs, o);
        } else {
            o = *obs;
        }
        actor_.forward(o, roll_actor_ws_);
        critic_.forward(o, roll_critic_ws_);
        auto mu = mu_buf_.middleCols(c0, N);
        mu = roll_actor_ws_.output(N);
        auto a = act_buf_.middleCols(c0, N);
        for (int i = 0; i < N; ++i) {
            float sq = 0;
            for (int j = 0; j < act_dim_; ++j) {
                const float eps = normal(rng_);
                a(j, i) = mu(j, i) + sigma[j] * eps;
                sq += eps * eps;
            }
            nlp_buf_[c0 + i] = 0.5f * sq + log_norm;
        }
        if (cfg_.normalize_value) value_rms_.denormalize(roll_critic_ws_.output(N), val_buf_.col(t).transpose());
        else val_buf_.col(t) = roll_critic_ws_.output(N).transpose();
        // The environment clamps too; the buffer keeps the unclamped sample its log-prob is of.
        step_act_ = a.cwiseMax(-1.0f).cwiseMin(1.0f);
        const step_batch& b = env.step(step_act_);

        reward(b, step_reward_);
        if (step_reward_.size() != N)
            throw config_error("elemental.ppo.reward_shape", "the reward function filled " +
                                                                 std::to_string(step_reward_.size()) +
                                                                 " rewards for " + std::to_string(N) + " worlds");
        if (!step_reward_.allFinite()) {
            acc.diverged = true;
            acc.note = "non-finite reward from the reward function";
            return;
        }
        double len_sum = 0;
        std::int64_t len_n = 0;
        for (int i = 0; i < N; ++i)
            if (b.done[static_cast<std::size_t>(i)]) {
                len_sum += b.episode_length[static_cast<std::size_t>(i)];
                ++len_n;
                acc.add_episode(b.episode_length[static_cast<std::size_t>(i)]);
            }
        acc.add_step(static_cast<double>(step_reward_.mean()), success_.step(spec, b), len_sum, len_n, N);

        rew_buf_.col(t) = step_reward_ * cfg_.reward_scale;
        if (cfg_.value_bootstrap) {
            int k = 0;
            for (int i = 0; i < N; ++i)
                if (b.timeout[static_cast<std::size_t>(i)]) {
                    boot_idx_[static_cast<std::size_t>(k)] = i;
                    boot_obs_.col(k++) = b.next_obs.col(i);
                }
            if (k > 0) {
                auto bo = boot_obs_.leftCols(k);
                if (cfg_.normalize_input) obs_rms_.normalize(bo, bo);
                critic_.forward(bo, roll_critic_ws_);
                auto bv = boot_val_.head(k);
                if (cfg_.normalize_value) value_rms_.denormalize(roll_critic_ws_.output(k), bv.transpose());
                else bv = roll_critic_ws_.output(k).transpose();
                for (int c = 0; c < k; ++c)
                    rew_buf_(boot_idx_[static_cast<std::size_t>(c)], t) += cfg_.gamma * bv[c];
            }
        }
        for (int i = 0; i < N; ++i) done_buf_(i, t) = b.done[static_cast<std::size_t>(i)] ? 1.0f : 0.0f;
        obs = &b.obs;
    }
    // Values after the last step, for GAE's bootstrap.
    if (cfg_.normalize_input) obs_rms_.normalize(*obs, norm_obs_);
    else norm_obs_ = *obs;
    critic_.forward(norm_obs_, roll_critic_ws_);
    if (cfg_.normalize_value) value_rms_.denormalize(roll_critic_ws_.output(N), last_val_.transpose());
    else last_val_ = roll_critic_ws_.output(N).transpose();
}

inline void ppo::prepare_batch() {
    const Eigen::Index B = obs_buf_.cols();
    compute_gae(rew_buf_, val_buf_, last_val_, done_buf_, cfg_.gamma, cfg_.gae_lambda, adv_buf_, ret_buf_);
    // The observation statistics absorb this rollout only now: the rollout and the update
    // below both see the statistics it was collected with.
    if (cfg_.normalize_input) {
        obs_rms_.update(obs_moments_);
        obs_moments_.reset(obs_dim_);
    }
    if (cfg_.normalize_value) {
        Eigen::Map<Eigen::MatrixXf> vals(val_buf_.data(), 1, B), rets(ret_buf_.data(), 1, B);
        value_rms_.update(vals);
        value_rms_.update(rets);
        value_rms_.normalize(vals, vals);
        value_rms_.normalize(rets, rets);
    }
    if (cfg_.normalize_advantage) {
        Eigen::Map<Eigen::VectorXf> adv(adv_buf_.data(), B);
        const float mean = adv.mean();
        const float var = B > 1 ? (adv.array() - mean).square().sum() / static_cast<float>(B - 1) : 0.0f;
        adv = ((adv.array() - mean) / (std::sqrt(var) + 1e-8f)).matrix();
    }
}

inline void ppo::update_epoch(epoch_accumulator& acc) {
    const Eigen::Index B = obs_buf_.cols();
    // (Re)sized here, not only in reserve_rollout: a direct update_minibatch call in between
    // may have sized the minibatch scratch for another batch.
    const int M = static_cast<int>(std::min<Eigen::Index>(cfg_.minibatch_size, B));
    reserve_minibatch(M);
    if (mb_obs_.cols() != M) {
        mb_obs_.setZero(obs_dim_, M);
        mb_act_.setZero(act_dim_, M);
        mb_mu_.setZero(act_dim_, M);
        mb_nlp_.setZero(M);
        mb_adv_.setZero(M);
        mb_ret_.setZero(M);
        mb_val_.setZero(M);
    }
    const int num_mb = static_cast<int>(B / M);
    const Eigen::Map<const Eigen::VectorXf> adv(adv_buf_.data(), B), ret(ret_buf_.data(), B), val(val_buf_.data(), B);
    for (int ep = 0; ep < cfg_.mini_epochs; ++ep) {
        double epoch_kl = 0;
        if (num_mb > 1 || M < B) {
            std::iota(perm_.begin(), perm_.end(), 0);
            for (Eigen::Index i = B - 1; i > 0; --i)
                std::swap(perm_[static_cast<std::size_t>(i)],
                          perm_[static_cast<std::size_t>(rng_() % static_cast<std::uint64_t>(i + 1))]);
        }
        for (int k = 0; k < num_mb; ++k) {
            ppo_loss l;
            if (M == B) {
                l = update_minibatch({obs_buf_, act_buf_, mu_buf_, nlp_buf_, adv, ret, val, old_log_std_});
            } else {
                for (int c = 0; c < M; ++c) {
                    const auto s = static_cast<Eigen::Index>(perm_[static_cast<std::size_t>(k) * M + c]);
                    mb_obs_.col(c) = obs_buf_.col(s);
                    mb_act_.col(c) = act_buf_.col(s);
                    mb_mu_.col(c) = mu_buf_.col(s);
                    mb_nlp_[c] = nlp_buf_[s];
                    mb_adv_[c] = adv[s];
                    mb_ret_[c] = ret[s];
                    mb_val_[c] = val[s];
                }
                l = update_minibatch({mb_obs_, mb_act_, mb_mu_, mb_nlp_, mb_adv_, mb_ret_, mb_val_, old_log_std_});
            }
            if (!l.finite) {
                acc.diverged = true;
                acc.note = "non-finite loss or gradient in mini-epoch " + std::to_string(ep + 1);
                return;
            }
            acc.kl_sum += l.kl;
            ++acc.kl_n;
            epoch_kl += l.kl;
        }
        // rl_games' "standard" schedule: the mean KL of this mini-epoch's minibatches.
        if (cfg_.adaptive_lr && cfg_.schedule_type == "standard") adapt_learning_rate(epoch_kl / num_mb);
    }
}

template <Environment E>
train_report ppo::train(E& env, const reward_fn& reward, train_budget budget) {
    using clock = std::chrono::steady_clock;
    const auto& spec = env.spec();
    if (spec.obs_dim != obs_dim_ || spec.act_dim != act_dim_)
        throw config_error("elemental.ppo.shape", "task " + spec.name + " has obs " + std::to_string(spec.obs_dim) +
                                                      ", act " + std::to_string(spec.act_dim) + "; the policy has obs " +
                                                      std::to_string(obs_dim_) + ", act " + std::to_string(act_dim_));
    if (!reward) throw config_error("elemental.ppo.reward", "no reward function given");
    if (budget.epochs < 0)
        throw config_error("elemental.config.range", "epochs = " + std::to_string(budget.epochs) + " must be >= 0");
    const auto t0 = clock::now();
    reserve_rollout(env.num_envs());
    const std::int64_t steps_per_epoch = static_cast<std::int64_t>(cfg_.horizon) * n_;
    train_report rep;
    epoch_accumulator acc;
    // Continue the episodes of the previous call on this environment, or start from a reset.
    const bool carry = budget.continue_episodes && carry_env_ == static_cast<const void*>(&env) &&
                       carry_obs_.rows() == obs_dim_ && carry_obs_.cols() == env.num_envs();
    const Eigen::MatrixXf* obs = carry ? &carry_obs_ : &env.reset();
    if (!carry) success_.reset();
    constexpr double nan = std::numeric_limits<double>::quiet_NaN();
    for (int epoch = 1; epoch <= budget.epochs; ++epoch) {
        const auto te = clock::now();
        acc.begin_epoch();
        rollout(env, reward, obs, acc);
        rep.env_steps += steps_per_epoch;
        if (!acc.diverged) {
            prepare_batch();
            update_epoch(acc);
            if (!acc.diverged && !parameters_finite()) {
                acc.diverged = true;
                acc.note = "non-finite network parameters";
            }
        }
        if (acc.diverged) acc.note += " (epoch " + std::to_string(epoch) + ")";
        const auto now = clock::now();
        const double dt = std::chrono::duration<double>(now - te).count();
        const double elapsed = std::chrono::duration<double>(now - t0).count();
        epoch_stats s;
        s.epoch = epoch;
        s.epochs = budget.epochs;
        s.env_steps = rep.env_steps;
        s.steps_per_second = dt > 0 ? static_cast<double>(steps_per_epoch) / dt : 0;
        s.mean_reward = acc.reward_n ? acc.reward_sum / static_cast<double>(acc.reward_n) : nan;
        s.success = acc.success_n ? acc.success_sum / acc.success_n : nan;
        s.episode_length = acc.length_n ? acc.length_sum / static_cast<double>(acc.length_n) : nan;
        s.learning_rate = lr_;
        s.kl = acc.kl_n ? acc.kl_sum / acc.kl_n : nan;
        s.eta_seconds = elapsed / epoch * (budget.epochs - epoch);
        rep.epoch_success.push_back(s.success);
        rep.epoch_reward.push_back(s.mean_reward);
        rep.epoch_episode_length.push_back(s.episode_length);
        if (on_epoch_) on_epoch_(s);
        if (acc.diverged) break;
    }
    acc.finish(rep);
    if (obs != &carry_obs_) carry_obs_ = *obs;
    carry_env_ = &env;
    rep.diverged = acc.diverged;
    if (!acc.note.empty()) rep.note = acc.note + (rep.note.empty() ? "" : "; " + rep.note);
    rep.wall_seconds = std::chrono::duration<double>(clock::now() - t0).count();
    return rep;
}

// ---------------------------------------------------------------------------------------------
// serialisation
// ---------------------------------------------------------------------------------------------

namespace rl_detail {

/// `f` as the double its shortest decimal form names, so that the JSON writer prints that
/// decimal (at most 9 significant digits) instead of the 17 of f's exact double value, which
/// halves a policy file; the writer's Grisu2 is not always shortest and prints about 0.2% of
/// such doubles with 17 digits. The float read back is f, bit for bit (checked: when the
/// decimal would round elsewhere, f's exact value is kept).
inline double shortest_float(float f) {
    if (!std::isfinite(f)) return static_cast<double>(f);
    char buf[32];
    const auto end = std::to_chars(buf, buf + sizeof buf, f).ptr;
    double d = 0.0;
    std::from_chars(buf, end, d);
    return static_cast<float>(d) == f ? d : static_cast<double>(f);
}

/// A float list as JSON numbers in their shortest form (shortest_float).
inline json float_array(const float* data, std::size_t n) {
    json out = json::array();
    for (std::size_t i = 0; i < n; ++i) out.push_back(shortest_float(data[i]));
    return out;
}

inline json mlp_to_json(const mlp& net) {
    json layers = json::array();
    for (int l = 0; l < net.num_layers(); ++l) {
        const auto w = net.weight(l);
        json rows = json::array();
        for (Eigen::Index i = 0; i < w.rows(); ++i) {
            std::vector<float> row(static_cast<std::size_t>(w.cols()));
            for (Eigen::Index j = 0; j < w.cols(); ++j) row[static_cast<std::size_t>(j)] = w(i, j);
            rows.push_back(float_array(row.data(), row.size()));
        }
        const auto b = net.bias(l);
        layers.push_back({{"weight", rows}, {"bias", float_array(b.data(), static_cast<std::size_t>(b.size()))}});
    }
    return layers;
}

[[noreturn]] inline void bad_policy(const std::string& what) { throw io_error("elemental.io.policy", what); }

inline std::vector<float> float_list(const json& j, const std::string& what, std::size_t n) {
    if (!j.is_array() || j.size() != n)
        bad_policy(what + " must be a list of " + std::to_string(n) + " numbers");
    std::vector<float> out;
    out.reserve(n);
    for (const auto& e : j) {
        if (!e.is_number()) bad_policy(what + " holds " + e.dump() + ", not a number");
        out.push_back(e.get<float>());
        if (!std::isfinite(out.back())) bad_policy(what + " holds a non-finite number");
    }
    return out;
}

inline void mlp_from_json(mlp& net, const json& j, const std::string& what) {
    if (!j.is_array() || static_cast<int>(j.size()) != net.num_layers())
        bad_policy(what + " must be a list of " + std::to_string(net.num_layers()) + " layers");
    for (int l = 0; l < net.num_layers(); ++l) {
        const json& layer = j[static_cast<std::size_t>(l)];
        const std::string lw = what + "[" + std::to_string(l) + "]";
        if (!layer.is_object() || !layer.contains("weight") || !layer.contains("bias"))
            bad_policy(lw + " must hold \"weight\" and \"bias\"");
        auto w = net.weight(l);
        const json& rows = layer.at("weight");
        if (!rows.is_array() || static_cast<Eigen::Index>(rows.size()) != w.rows())
            bad_policy(lw + ".weight must have " + std::to_string(w.rows()) + " rows");
        for (Eigen::Index i = 0; i < w.rows(); ++i) {
            const auto row = float_list(rows[static_cast<std::size_t>(i)], lw + ".weight row " + std::to_string(i),
                                        static_cast<std::size_t>(w.cols()));
            for (Eigen::Index c = 0; c < w.cols(); ++c) w(i, c) = row[static_cast<std::size_t>(c)];
        }
        const auto b = float_list(layer.at("bias"), lw + ".bias", static_cast<std::size_t>(w.rows()));
        net.bias(l) = Eigen::Map<const Eigen::VectorXf>(b.data(), static_cast<Eigen::Index>(b.size()));
    }
}

inline json rms_to_json(const running_mean_std& r) {
    return {{"mean", std::vector<double>(r.mean().data(), r.mean().data() + r.mean().size())},
            {"var", std::vector<double>(r.var().data(), r.var().data() + r.var().size())},
            {"count", r.count()}};
}

inline void rms_from_json(running_mean_std& r, const json& j, const std::string& what) {
    if (!j.is_object() || !j.contains("mean") || !j.contains("var") || !j.contains("count") ||
        !j.at("count").is_number())
        bad_policy(what + " must hold \"mean\", \"var\" and \"count\"");
    const auto n = static_cast<std::size_t>(r.dim());
    const auto m = float_list(j.at("mean"), what + ".mean", n);
    const auto v = float_list(j.at("var"), what + ".var", n);
    Eigen::VectorXd mean(r.dim()), var(r.dim());
    // Read as double (the statistics are kept in double); float_list checked shape and type.
    for (std::size_t i = 0; i < n; ++i) {
        mean[static_cast<Eigen::Index>(i)] = j.at("mean")[i].get<double>();
        var[static_cast<Eigen::Index>(i)] = j.at("var")[i].get<double>();
        if (var[static_cast<Eigen::Index>(i)] < 0) bad_policy(what + ".var holds a negative variance");
    }
    r.restore(mean, var, j.at("count").get<double>());
}

} // namespace rl_detail

inline json ppo::to_json() const {
    return {{"format", "elemental.ppo"},
            {"version", 1},
            {"obs_dim", obs_dim_},
            {"act_dim", act_dim_},
            {"seed", seed_},
            {"config", cfg_.to_json()},
            {"learning_rate", lr_},
            {"obs_normalizer", rl_detail::rms_to_json(obs_rms_)},
            {"value_normalizer", rl_detail::rms_to_json(value_rms_)},
            {"log_std", rl_detail::float_array(log_std_.data(), static_cast<std::size_t>(log_std_.size()))},
            {"actor", rl_detail::mlp_to_json(actor_)},
            {"critic", rl_detail::mlp_to_json(critic_)}};
}

inline void ppo::set_training_config(const ppo_config& c) {
    if (c.hidden != cfg_.hidden || c.act != cfg_.act) {
        auto net = [](const ppo_config& x) {
            std::string s = "[";
            for (std::size_t i = 0; i < x.hidden.size(); ++i) s += (i ? ", " : "") + std::to_string(x.hidden[i]);
            return s + "] " + to_string(x.act);
        };
        throw config_error("elemental.config.init", "the policy's network is " + net(cfg_) + ", the config's " + net(c) +
                                                        ": a continued run keeps its network");
    }
    cfg_ = c;
}

inline ppo ppo::from_json(const json& j) {
    using rl_detail::bad_policy;
    if (!j.is_object() || j.value("format", std::string()) != "elemental.ppo")
        bad_policy("not a PPO policy file (\"format\" is not \"elemental.ppo\")");
    if (!j.contains("version") || !j.at("version").is_number_integer() || j.at("version").get<int>() != 1)
        bad_policy("unsupported policy file version " + (j.contains("version") ? j.at("version").dump() : "(none)") +
                   " (this build reads version 1)");
    for (const char* k : {"obs_dim", "act_dim"})
        if (!j.contains(k) || !j.at(k).is_number_integer() || j.at(k).get<int>() < 1)
            bad_policy(std::string("\"") + k + "\" must be a positive integer");
    for (const char* k : {"config", "obs_normalizer", "value_normalizer", "log_std", "actor", "critic"})
        if (!j.contains(k)) bad_policy(std::string("the policy file has no \"") + k + "\"");
    const int od = j.at("obs_dim").get<int>(), ad = j.at("act_dim").get<int>();
    const std::uint64_t seed = j.contains("seed") && j.at("seed").is_number_unsigned() ? j.at("seed").get<std::uint64_t>() : 0;
    ppo p(od, ad, ppo_config::from_json(j.at("config")), seed);
    rl_detail::mlp_from_json(p.actor_, j.at("actor"), "actor");
    rl_detail::mlp_from_json(p.critic_, j.at("critic"), "critic");
    const auto ls = rl_detail::float_list(j.at("log_std"), "log_std", static_cast<std::size_t>(ad));
    p.log_std_ = Eigen::Map<const Eigen::VectorXf>(ls.data(), ad);
    rl_detail::rms_from_json(p.obs_rms_, j.at("obs_normalizer"), "obs_normalizer");
    rl_detail::rms_from_json(p.value_rms_, j.at("value_normalizer"), "value_normalizer");
    if (j.contains("learning_rate") && j.at("learning_rate").is_number()) p.lr_ = j.at("learning_rate").get<float>();
    return p;
}

} // namespace elemental

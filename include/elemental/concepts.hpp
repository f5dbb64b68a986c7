#pragma once
/// \file
/// The four compile-time policies of `ElementalLoop<Environment, FeatureFn, PolicyOptimizer,
/// Reflector>` (DESIGN.md, "The shape"). Each concept is built from small named pieces so that
/// a failed `static_assert` names the piece that is missing. Toy types that satisfy and fail
/// each concept live in tests/concepts_test.cpp; tests/fail/ holds compile-must-fail cases.
#include <elemental/sim/task_spec.hpp>

#include <Eigen/Core>

#include <concepts>
#include <cstdint>
#include <functional>
#include <string>
#include <string_view>
#include <vector>

namespace elemental {

struct prompt_set; // loop/prompts.hpp: the prompt text a Reflector owns

// ---------------------------------------------------------------------------------------------
// Environment
//
// A batched task over N simulated worlds. `spec()` describes it (dimensions, observation layout,
// success metric); `reset()` returns the obs_dim x N observations of fresh episodes; `step(a)`
// applies an act_dim x N action block, resets the worlds whose episodes end and returns a
// `step_batch` holding both the post-reset observation and the terminal one, the ground-truth
// reward, done and timeout flags. `observation_source()` is the task's own observation code,
// shown verbatim to the VLM. Terminations always come from the task, never from a learned reward.
// ---------------------------------------------------------------------------------------------
template <class E>
concept HasTaskSpec = requires(const E& e) {
    { e.spec() } -> std::convertible_to<const task_spec&>;
    { e.num_envs() } -> std::convertible_to<int>;
};
template <class E>
concept Resettable = requires(E& e) {
    { e.reset() } -> std::convertible_to<const Eigen::MatrixXf&>;
};
template <class E>
concept BatchSteppable = requires(E& e, const Eigen::MatrixXf& actions) {
    { e.step(actions) } -> std::convertible_to<const step_batch&>;
};
template <class E>
concept ShowsObservationSource = requires(const E& e) {
    { e.observation_source() } -> std::convertible_to<std::string_view>;
};
template <class E>
concept Environment = HasTaskSpec<E> && Resettable<E> && BatchSteppable<E> && ShowsObservationSource<E>;

// ---------------------------------------------------------------------------------------------
// FeatureFn
//
// Maps a batch of observations (obs_dim x N) to a batch of named features (num_features x N).
// The names are fixed for the lifetime of the object and come in the same order as the rows.
// Implementations: the JIT-loaded module the VLM wrote, hand-written sets, raw observations.
// ---------------------------------------------------------------------------------------------
template <class F>
concept NamesFeatures = requires(const F& f) {
    { f.num_features() } -> std::convertible_to<int>;
    { f.names() } -> std::convertible_to<const std::vector<std::string>&>;
};
template <class F>
concept ComputesFeatureBatch = requires(F& f, const Eigen::MatrixXf& obs, Eigen::MatrixXf& out) {
    f.compute(obs, out);
};
template <class F>
concept FeatureFn = NamesFeatures<F> && ComputesFeatureBatch<F>;

// ---------------------------------------------------------------------------------------------
// PolicyOptimizer
//
// Trains a policy for an environment on a reward it is *given* (so the learned reward
// theta . phi(s) plugs in without the optimiser knowing), for a budget, then acts. The reward
// function is called once per vectorised step with the step's batch and fills one reward per
// world. `act` is the deterministic (mean) action of the current policy.
// ---------------------------------------------------------------------------------------------

/// Reward given to an optimiser: fills `out` (size N) from the step's batch (read `next_obs`).
using reward_fn = std::function<void(const step_batch&, Eigen::VectorXf& out)>;

/// How long to train: PPO epochs (one epoch = horizon x N steps, then the update).
struct train_budget {
    int epochs = 100;
    /// Keep the worlds' episodes running from the previous `train` call on the same environment
    /// instead of resetting them: one candidate's m calls of k epochs are then one training run,
    /// as the paper's "final-100 steps during training" reads (an optimizer may ignore it).
    bool continue_episodes = false;
};

/// What training reports; numerical trouble is reported here, not thrown.
struct train_report {
    std::int64_t env_steps = 0;
    double wall_seconds = 0;
    double final_success = 0;        ///< step_success averaged over the final 100 steps (Table 1's number)
    double final_episode_length = 0; ///< mean length of the episodes ended in the final 100 steps
    double final_reward = 0;         ///< mean given reward per step over the final 100 steps
    std::vector<double> epoch_success;
    std::vector<double> epoch_reward;
    std::vector<double> epoch_episode_length;
    bool diverged = false; ///< a non-finite loss or parameter was met (training stopped)
    std::string note;
};

template <class P, class E>
concept TrainsOn = requires(P& p, E& env, const reward_fn& r, train_budget b) {
    { p.train(env, r, b) } -> std::convertible_to<train_report>;
};
template <class P>
concept Acts = requires(P& p, const Eigen::MatrixXf& obs, Eigen::MatrixXf& actions) {
    p.act(obs, actions);
};
template <class P, class E>
concept PolicyOptimizer = Environment<E> && TrainsOn<P, E> && Acts<P>;

// ---------------------------------------------------------------------------------------------
// Reflector
//
// Turns the task context (phase 1) or a feedback report on the best candidate so far (phase 3)
// into n candidate replies, each expected to hold a feature-function source. It owns its prompt
// text (`prompts()`), with which the loops format Box 2 feedback and repair requests. The VLM
// reflector wraps any backend; the no-reflection ablation re-drafts from the context alone.
// ---------------------------------------------------------------------------------------------

/// What the model is shown to draft features (paper, Appendix: initial user prompt).
struct draft_context {
    const task_spec* spec = nullptr;
    std::string observation_source; ///< the task's observation code
    std::string description;        ///< task text
    std::string demo_image_png;     ///< visual demonstration (PNG bytes); empty = no visual input
    std::string text_demo;          ///< the text-demo ablation's observation listing
    Eigen::MatrixXf demo_obs;       ///< demonstration states (obs_dim x T), for statistics
    bool show_layout = false;       ///< run.prompt_layout: add the layout block (an addition of ours)
};

/// What the model is shown after an IRL run (paper, Box 2).
struct reflection_context {
    std::string best_reply;    ///< the reply whose features were evaluated (or failed the check)
    std::string feedback_text; ///< Box 2 laid out, or the repair request with the diagnostic
    bool repair = false;       ///< true: a re-prompt after a failed check (the paper's "traceback")
};

template <class R>
concept Drafts = requires(R& r, const draft_context& c, int n) {
    { r.draft(c, n) } -> std::convertible_to<std::vector<std::string>>;
};
template <class R>
concept Reflects = requires(R& r, const draft_context& c, const reflection_context& f, int n) {
    { r.reflect(c, f, n) } -> std::convertible_to<std::vector<std::string>>;
};
template <class R>
concept OwnsPrompts = requires(const R& r) {
    { r.prompts() } -> std::same_as<const prompt_set&>;
};
template <class R>
concept Reflector = Drafts<R> && Reflects<R> && OwnsPrompts<R>;

// ---------------------------------------------------------------------------------------------
// Entry checks: one static_assert per named piece, so the compiler's message says in a sentence
// what a type is missing (Eigen's StaticAssert idea). Components call these at their entry.
// ---------------------------------------------------------------------------------------------
template <class E>
constexpr bool check_environment() {
    static_assert(HasTaskSpec<E>, "elemental: the Environment needs spec() -> const task_spec& and num_envs() -> int (see concepts.hpp)");
    static_assert(Resettable<E>, "elemental: the Environment needs reset() -> const Eigen::MatrixXf& (obs_dim x N)");
    static_assert(BatchSteppable<E>, "elemental: the Environment needs step(const Eigen::MatrixXf& actions) -> const step_batch&");
    static_assert(ShowsObservationSource<E>, "elemental: the Environment needs observation_source() -> std::string_view (the code shown to the VLM)");
    return true;
}
template <class F>
constexpr bool check_feature_fn() {
    static_assert(NamesFeatures<F>, "elemental: the FeatureFn needs num_features() -> int and names() -> const std::vector<std::string>&");
    static_assert(ComputesFeatureBatch<F>, "elemental: the FeatureFn needs compute(const Eigen::MatrixXf& obs, Eigen::MatrixXf& out)");
    return true;
}
template <class P, class E>
constexpr bool check_policy_optimizer() {
    static_assert(TrainsOn<P, E>, "elemental: the PolicyOptimizer needs train(env, const reward_fn&, train_budget) -> train_report");
    static_assert(Acts<P>, "elemental: the PolicyOptimizer needs act(const Eigen::MatrixXf& obs, Eigen::MatrixXf& actions)");
    return true;
}
template <class R>
constexpr bool check_reflector() {
    static_assert(Drafts<R>, "elemental: the Reflector needs draft(const draft_context&, int n) -> std::vector<std::string>");
    static_assert(Reflects<R>, "elemental: the Reflector needs reflect(const draft_context&, const reflection_context&, int n) -> std::vector<std::string>");
    static_assert(OwnsPrompts<R>, "elemental: the Reflector needs prompts() const -> const prompt_set& (the prompt text it formats feedback and repairs with)");
    return true;
}

} // namespace elemental

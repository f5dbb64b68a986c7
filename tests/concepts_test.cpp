// The four policy concepts, both ways: toy types that satisfy each one, and toy types that miss
// exactly one named piece. The compile-must-fail case is tests/fail/loop_rejects_bad_env.cpp.
#include <elemental/concepts.hpp>
#include <elemental/sim/vec_env.hpp>
#include <tasks/cartpole/cartpole.hpp>

#include <doctest/doctest.h>

using namespace elemental;

namespace {

struct toy_env {
    task_spec spec_;
    step_batch b_;
    Eigen::MatrixXf obs_;
    const task_spec& spec() const { return spec_; }
    int num_envs() const { return 1; }
    const Eigen::MatrixXf& reset() { return obs_; }
    const step_batch& step(const Eigen::MatrixXf&) { return b_; }
    std::string_view observation_source() const { return "obs[0] = x;"; }
};
struct env_without_source {
    task_spec spec_;
    step_batch b_;
    Eigen::MatrixXf obs_;
    const task_spec& spec() const { return spec_; }
    int num_envs() const { return 1; }
    const Eigen::MatrixXf& reset() { return obs_; }
    const step_batch& step(const Eigen::MatrixXf&) { return b_; }
};
struct env_with_scalar_step {
    task_spec spec_;
    Eigen::MatrixXf obs_;
    const task_spec& spec() const { return spec_; }
    int num_envs() const { return 1; }
    const Eigen::MatrixXf& reset() { return obs_; }
    float step(float a) { return a; }
    std::string_view observation_source() const { return ""; }
};

struct toy_features {
    std::vector<std::string> names_{"a"};
    int num_features() const { return 1; }
    const std::vector<std::string>& names() const { return names_; }
    void compute(const Eigen::MatrixXf& obs, Eigen::MatrixXf& out) { out = obs.topRows(1); }
};
struct features_without_names {
    int num_features() const { return 1; }
    void compute(const Eigen::MatrixXf& obs, Eigen::MatrixXf& out) { out = obs; }
};

struct toy_optimizer {
    template <class E>
    train_report train(E&, const reward_fn&, train_budget) { return {}; }
    void act(const Eigen::MatrixXf& obs, Eigen::MatrixXf& a) { a = obs; }
};
struct optimizer_that_cannot_act {
    template <class E>
    train_report train(E&, const reward_fn&, train_budget) { return {}; }
};

struct toy_reflector {
    std::vector<std::string> draft(const draft_context&, int n) { return std::vector<std::string>(n); }
    std::vector<std::string> reflect(const draft_context&, const reflection_context&, int n) {
        return std::vector<std::string>(n);
    }
};
struct reflector_without_reflection {
    std::vector<std::string> draft(const draft_context&, int n) { return std::vector<std::string>(n); }
};

} // namespace

// Satisfied.
static_assert(Environment<toy_env>);
static_assert(Environment<vec_env<tasks::cartpole>>);
static_assert(FeatureFn<toy_features>);
static_assert(PolicyOptimizer<toy_optimizer, toy_env>);
static_assert(Reflector<toy_reflector>);
// Each fails on the piece it lacks, and only that piece.
static_assert(!Environment<env_without_source> && !ShowsObservationSource<env_without_source> &&
              HasTaskSpec<env_without_source> && BatchSteppable<env_without_source>);
static_assert(!Environment<env_with_scalar_step> && !BatchSteppable<env_with_scalar_step>);
static_assert(!FeatureFn<features_without_names> && ComputesFeatureBatch<features_without_names>);
static_assert(!PolicyOptimizer<optimizer_that_cannot_act, toy_env> && TrainsOn<optimizer_that_cannot_act, toy_env>);
static_assert(!PolicyOptimizer<toy_optimizer, env_without_source>);
static_assert(!Reflector<reflector_without_reflection> && Drafts<reflector_without_reflection>);
static_assert(!Environment<int> && !FeatureFn<int> && !Reflector<int>);

TEST_CASE("concepts are checked at compile time (this file compiling is the test)") {
    toy_features f;
    Eigen::MatrixXf obs = Eigen::MatrixXf::Ones(3, 2), out;
    f.compute(obs, out);
    CHECK(out.rows() == 1);
    CHECK(out.cols() == 2);
}

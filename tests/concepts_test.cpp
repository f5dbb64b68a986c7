// The four policy concepts, both ways: toy types that satisfy each one, and toy types that miss
// exactly one named piece. The compile-must-fail case is tests/fail/loop_rejects_bad_env.cpp.
#include <elemental/concepts.hpp>
#include <elemental/loop/prompts.hpp>
#include <elemental/sim/vec_env.hpp>
#include <elemental/sim/task_list.hpp>
#include <tasks/all.hpp>
#include <tasks/cartpole/cartpole.hpp>

#include <doctest/doctest.h>

#include <set>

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
    prompt_set prompts_;
    const prompt_set& prompts() const { return prompts_; }
    std::vector<std::string> draft(const draft_context&, int n) { return std::vector<std::string>(n); }
    std::vector<std::string> reflect(const draft_context&, const reflection_context&, int n) {
        return std::vector<std::string>(n);
    }
};
struct reflector_without_reflection {
    prompt_set prompts_;
    const prompt_set& prompts() const { return prompts_; }
    std::vector<std::string> draft(const draft_context&, int n) { return std::vector<std::string>(n); }
};
struct reflector_without_prompts {
    std::vector<std::string> draft(const draft_context&, int n) { return std::vector<std::string>(n); }
    std::vector<std::string> reflect(const draft_context&, const reflection_context&, int n) {
        return std::vector<std::string>(n);
    }
};

struct toy_world {
    struct config {};
    static task_spec make_spec(const config&) {
        task_spec s;
        s.name = "toy_world";
        return s;
    }
    static std::string_view observation_source() { return "obs[0] = x;"; }
    toy_world(const config&, const task_spec&) {}
    void reset(rng&) {}
    void step(const float*) {}
    void observe(float*) const {}
    bool evaluate(const float*, const float*, float&, float&) const { return false; }
};
struct world_without_observe {
    struct config {};
    static task_spec make_spec(const config&) { return {}; }
    static std::string_view observation_source() { return ""; }
    world_without_observe(const config&, const task_spec&) {}
    void reset(rng&) {}
    void step(const float*) {}
    bool evaluate(const float*, const float*, float&, float&) const { return false; }
};

} // namespace

// Worlds: the project's tasks and a toy one satisfy the concept; a World missing one member
// fails on that member alone (tests/fail/vec_env_rejects_* check the compiler's sentence).
static_assert(World<toy_world> && !RenderableWorld<toy_world>);
static_assert(World<tasks::cartpole> && RenderableWorld<tasks::cartpole>);
static_assert(World<tasks::ant> && RenderableWorld<tasks::ant>);
static_assert(!World<world_without_observe> && !WorldObserves<world_without_observe> &&
              WorldEvaluates<world_without_observe> && WorldShowsObservationSource<world_without_observe>);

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
static_assert(!Reflector<reflector_without_prompts> && Reflects<reflector_without_prompts> && !OwnsPrompts<reflector_without_prompts>);
static_assert(!Environment<int> && !FeatureFn<int> && !Reflector<int>);

TEST_CASE("concepts are checked at compile time (this file compiling is the test)") {
    toy_features f;
    Eigen::MatrixXf obs = Eigen::MatrixXf::Ones(3, 2), out;
    f.compute(obs, out);
    CHECK(out.rows() == 1);
    CHECK(out.cols() == 2);
}

TEST_CASE("the task list names its tasks in order and visits each by name") {
    using list = task_list<tasks::cartpole, toy_world>;
    CHECK(list::names() == std::vector<std::string>{"cartpole", "toy_world"});
    CHECK(list::contains("toy_world"));
    CHECK_FALSE(list::contains("pendulum"));
    const int obs = list::visit("cartpole", []<class W>(std::type_identity<W>) { return W::make_spec({}).obs_dim; });
    CHECK(obs == 4);
    CHECK_THROWS_WITH(list::visit("pendulum", []<class W>(std::type_identity<W>) { return 0; }),
                      doctest::Contains("unknown task \"pendulum\" (known: cartpole, toy_world)"));
    // The project's list holds the shipped tasks, each once.
    const auto all = tasks::all::names();
    CHECK(std::set<std::string>(all.begin(), all.end()).size() == all.size());
    CHECK(tasks::all::contains("cartpole"));
    CHECK(tasks::all::contains("ant"));
    // A user's list on top of the project's (README, "Add your own task"): the project's tasks
    // first, in order, then the user's.
    using mine = tasks::all::with<toy_world>;
    std::vector<std::string> expect = all;
    expect.push_back("toy_world");
    CHECK(mine::names() == expect);
    CHECK(mine::size == tasks::all::size + 1);
}

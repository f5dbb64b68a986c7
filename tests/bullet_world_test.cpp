#include <elemental/sim/vec_env.hpp>
#include <tasks/cartpole/cartpole.hpp>

#include <doctest/doctest.h>

using namespace elemental;

TEST_CASE("the contact-free step computes what stepSimulation computes") {
    tasks::cartpole_config fast, full;
    full.contact_free_step = false;
    vec_env<tasks::cartpole> a(fast, {.num_envs = 16, .threads = 1, .seed = 9});
    vec_env<tasks::cartpole> b(full, {.num_envs = 16, .threads = 1, .seed = 9});
    a.reset();
    b.reset();
    rng g(4);
    Eigen::MatrixXf act(1, 16);
    double worst = 0;
    for (int t = 0; t < 400; ++t) {
        for (int i = 0; i < 16; ++i) act(0, i) = uniform(g, -0.2f, 0.2f);
        const auto& sa = a.step(act);
        const auto& sb = b.step(act);
        worst = std::max(worst, static_cast<double>((sa.next_obs - sb.next_obs).cwiseAbs().maxCoeff()));
        for (int i = 0; i < 16; ++i) CHECK(sa.done[i] == sb.done[i]);
    }
    MESSAGE("largest difference over 400 steps: " << worst);
    CHECK(worst < 1e-5);
}

TEST_CASE("collider transforms follow the links (the renderer reads them)") {
    vec_env<tasks::cartpole> env({}, {.num_envs = 1, .threads = 1, .seed = 1});
    env.reset();
    Eigen::MatrixXf act = Eigen::MatrixXf::Constant(1, 1, 0.5f);
    for (int t = 0; t < 10; ++t) env.step(act);
    const auto& mb = env.world(0).body();
    const double cart_x = mb.getLink(0).m_collider->getWorldTransform().getOrigin().x();
    CHECK(cart_x == doctest::Approx(env.last().next_obs(0, 0)).epsilon(1e-4));
}

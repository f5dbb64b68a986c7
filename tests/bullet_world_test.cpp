#include <elemental/sim/vec_env.hpp>
#include <elemental/sim/bullet_world.hpp>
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

namespace {
/// Two free spheres above a ground plane; `mask` is the spheres' broadphase mask (1: the ground
/// only, -1: everything, so the spheres can also meet each other).
struct two_spheres {
    bullet_world w;
    btMultiBody* s[2]{};
    explicit two_spheres(int mask) {
        auto* shape = w.own(std::make_unique<btSphereShape>(0.1));
        for (int i = 0; i < 2; ++i) {
            s[i] = w.add(std::make_unique<btMultiBody>(0, 1.0, btVector3(0.004, 0.004, 0.004), false, false));
            s[i]->finalizeMultiDof();
            s[i]->setBasePos(btVector3(0.15 * i, 0, 0.3 + 0.1 * i));
            s[i]->setBaseVel(btVector3(i ? -0.5 : 0.5, 0, 0));
            s[i]->setCanSleep(false);
            w.add_collider(s[i], -1, shape, 2, mask)->setWorldTransform(s[i]->getBaseWorldTransform());
        }
        auto* plane = w.own(std::make_unique<btStaticPlaneShape>(btVector3(0, 0, 1), 0.0));
        btTransform at;
        at.setIdentity();
        w.add_static(plane, at, 1, -1);
    }
};
} // namespace

TEST_CASE("lean collision: refused where two colliders can meet without the ground; the same numbers where not") {
    two_spheres meeting(-1);
    CHECK_THROWS_WITH_AS(meeting.w.set_lean_collision(true), doctest::Contains("can meet without a ground plane"),
                         std::logic_error);
    CHECK_FALSE(meeting.w.lean_collision());

    two_spheres lean(1), full(1);
    lean.w.set_lean_collision(true);
    CHECK(lean.w.lean_collision());
    int contacts = 0;
    for (int t = 0; t < 300; ++t) {
        lean.w.step(1.0 / 120);
        full.w.step(1.0 / 120);
        for (int i = 0; i < 2; ++i) {
            CHECK(lean.s[i]->getBasePos() == full.s[i]->getBasePos());
            CHECK(lean.s[i]->getBaseVel() == full.s[i]->getBaseVel());
        }
        auto* d = lean.w.dynamics().getDispatcher();
        for (int m = 0; m < d->getNumManifolds(); ++m) contacts += d->getManifoldByIndexInternal(m)->getNumContacts();
    }
    CHECK(contacts > 0);                                    // the spheres landed and rolled
    CHECK(lean.s[0]->getBasePos().z() == doctest::Approx(0.1).epsilon(0.01));

    // A collider added later that can meet a sphere: the next step checks the pairs again.
    auto* box = lean.w.own(std::make_unique<btBoxShape>(btVector3(0.05, 0.05, 0.05)));
    auto* extra = lean.w.add(std::make_unique<btMultiBody>(0, 1.0, btVector3(0.002, 0.002, 0.002), false, false));
    extra->finalizeMultiDof();
    lean.w.add_collider(extra, -1, box, 1, -1); // meets the spheres (their mask is 1)
    CHECK_THROWS_AS(lean.w.step(1.0 / 120), std::logic_error);
}

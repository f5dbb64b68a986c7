#include <elemental/sim/vec_env.hpp>
#include <elemental/sim/bullet_world.hpp>
#include <tasks/cartpole/cartpole.hpp>

#include <doctest/doctest.h>

#include <cmath>
#include <memory>
#include <vector>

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

TEST_CASE("lean collision: refused where two colliders can meet without the ground, the same numbers where not") {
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

TEST_CASE("lean drive and limit rows: Bullet's numbers to the bit on a branched, fixed-base and a floating-base body") {
    // A base with two 2-link branches, hinges about alternating axes; each joint has a limit and a
    // saturating implicit PD drive whose target jumps every 20 steps.
    auto run = [](bool lean, bool fixed_base) {
        bullet_world w;
        auto mb = std::make_unique<btMultiBody>(4, 1.0, btVector3(0.01, 0.01, 0.01), fixed_base, false);
        const int parent[4] = {-1, 0, -1, 2};
        for (int l = 0; l < 4; ++l)
            mb->setupRevolute(l, 0.3 + 0.1 * l, btVector3(0.002, 0.003, 0.001), parent[l], btQuaternion::getIdentity(),
                              l % 2 ? btVector3(0, 1, 0) : btVector3(1, 0, 0),
                              btVector3(parent[l] < 0 ? (l ? -0.1 : 0.1) : 0.1, 0, 0), btVector3(0.05, 0, 0), true);
        mb->finalizeMultiDof();
        mb->setCanSleep(false);
        mb->setBasePos(btVector3(0, 0, 1));
        btMultiBody* b = w.add(std::move(mb));
        // Colliders that meet nothing: without one a link has no simulation island, and Bullet
        // never solves the rows of its constraints.
        auto* ball = w.own(std::make_unique<btSphereShape>(0.02));
        for (int l = -1; l < 4; ++l) w.add_collider(b, l, ball, 2, 0);
        std::vector<implicit_pd_drive*> drives;
        for (int l = 0; l < 4; ++l) {
            w.add_constraint(std::make_unique<speculative_joint_limit>(b, l, -0.5, 0.4, lean));
            auto d = std::make_unique<implicit_pd_drive>(b, l, 20.0, 0.5, 0.3, lean);
            drives.push_back(d.get());
            w.add_constraint(std::move(d));
        }
        rng g(21);
        std::vector<double> trace;
        for (int t = 0; t < 300; ++t) {
            if (t % 20 == 0)
                for (auto* d : drives) d->set_target(uniform(g, -1.0f, 1.0f));
            w.step(1.0 / 120);
            for (int l = 0; l < 4; ++l) {
                trace.push_back(b->getJointPos(l));
                trace.push_back(b->getJointVel(l));
            }
            trace.push_back(b->getBasePos().z());
        }
        return trace;
    };
    for (bool fixed : {true, false}) {
        CAPTURE(fixed);
        const auto lean = run(true, fixed), bullet = run(false, fixed);
        REQUIRE(lean.size() == bullet.size());
        int differing = 0;
        for (std::size_t i = 0; i < lean.size(); ++i) differing += lean[i] == bullet[i] ? 0 : 1;
        CHECK(differing == 0);
        double travel = 0;
        for (std::size_t i = 9; i < lean.size(); ++i) travel += std::abs(lean[i] - lean[i - 9]);
        CHECK(travel > 1.0); // the joints moved
        // The rows acted: each joint stayed inside its limits (within the speculative rows' slack)
        // and the drives changed the motion (without rows the branches swing through them).
        double lowest = 0, highest = 0;
        for (std::size_t t = 0; t + 9 <= lean.size(); t += 9)
            for (int l = 0; l < 4; ++l) {
                lowest = std::min(lowest, lean[t + 2 * static_cast<std::size_t>(l)]);
                highest = std::max(highest, lean[t + 2 * static_cast<std::size_t>(l)]);
            }
        CHECK(lowest > -0.55);
        CHECK(highest < 0.45);
        CHECK(lowest < -0.3);
        CHECK(highest > 0.25);
    }
}

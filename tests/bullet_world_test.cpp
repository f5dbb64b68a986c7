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

namespace {
/// What `touching_scene` saw besides its trace.
struct scene_stats {
    sparse_row_solver::counts visited;
    int contacts = 0;    ///< contact points summed over the steps
    int self_contacts = 0; ///< of which between two links of the body
};

/// A body with two 2-link fingers (capsules, limits, saturating drives whose targets jump), base
/// fixed above the ground or free to fall on it, and a free box (a rigid body, not a multibody)
/// dropped onto it: contacts body-ground, body-box, box-ground and finger-finger (self-collision
/// on), three friction modes (`friction` 0: the multibody world's default, two directions clamped
/// to a cone; 1: two directions clamped each to its own bound; 2: one direction) and, with
/// `torsional`, rolling and spinning friction rows. Returns joint and box states at every step.
std::vector<double> touching_scene(bool sparse, bool fixed_base, int friction, bool torsional, scene_stats& stats) {
    bullet_world w;
    w.set_sparse_solve(sparse);
    btContactSolverInfo& info = w.dynamics().getSolverInfo();
    REQUIRE((info.m_solverMode & SOLVER_USE_2_FRICTION_DIRECTIONS) != 0);
    if (friction == 1) info.m_solverMode |= SOLVER_DISABLE_IMPLICIT_CONE_FRICTION;
    if (friction == 2) info.m_solverMode &= ~SOLVER_USE_2_FRICTION_DIRECTIONS;
    info.m_solverMode |= SOLVER_USE_ARTICULATED_WARMSTARTING;
    auto mb = std::make_unique<btMultiBody>(4, 1.0, btVector3(0.004, 0.004, 0.004), fixed_base, false);
    const int parent[4] = {-1, 0, -1, 2};
    for (int l = 0; l < 4; ++l) {
        const bool root = parent[l] < 0;
        mb->setupRevolute(l, 0.2, btVector3(0.0005, 0.0005, 0.0002), parent[l], btQuaternion::getIdentity(),
                          l < 2 ? btVector3(0, 1, 0) : btVector3(1, 0, 0),
                          root ? btVector3(l ? -0.06 : 0.06, 0, -0.05) : btVector3(0, 0, -0.05), btVector3(0, 0, -0.05), true);
    }
    mb->finalizeMultiDof();
    mb->setCanSleep(false);
    mb->setHasSelfCollision(true);
    mb->setBasePos(btVector3(0, 0, 0.22));
    btMultiBody* b = w.add(std::move(mb));
    auto* palm = w.own(std::make_unique<btBoxShape>(btVector3(0.08, 0.05, 0.04)));
    auto* bone = w.own(std::make_unique<btCapsuleShapeZ>(0.02, 0.06));
    for (int l = -1; l < 4; ++l) {
        auto* c = w.add_collider(b, l, l < 0 ? static_cast<btCollisionShape*>(palm) : bone, 2, -1);
        c->setFriction(0.8);
        if (torsional) {
            c->setRollingFriction(0.02);
            c->setSpinningFriction(0.02);
        }
    }
    std::vector<implicit_pd_drive*> drives;
    for (int l = 0; l < 4; ++l) {
        w.add_constraint(std::make_unique<speculative_joint_limit>(b, l, -1.2, 1.2));
        auto d = std::make_unique<implicit_pd_drive>(b, l, 3.0, 0.1, 0.5);
        drives.push_back(d.get());
        w.add_constraint(std::move(d));
    }
    auto* ground = w.own(std::make_unique<btStaticPlaneShape>(btVector3(0, 0, 1), 0.0));
    btTransform at;
    at.setIdentity();
    w.add_static(ground, at, 1, -1)->setFriction(0.8);
    auto* cube = w.own(std::make_unique<btBoxShape>(btVector3(0.03, 0.03, 0.03)));
    btVector3 inertia;
    cube->calculateLocalInertia(0.05, inertia);
    btDefaultMotionState* none = nullptr;
    btRigidBody::btRigidBodyConstructionInfo ci(0.05, none, cube, inertia);
    ci.m_startWorldTransform.setIdentity();
    ci.m_startWorldTransform.setOrigin(btVector3(0.01, 0.005, 0.4));
    ci.m_friction = 0.8;
    auto box = std::make_unique<btRigidBody>(ci);
    box->setActivationState(DISABLE_DEACTIVATION);
    if (torsional) {
        box->setRollingFriction(0.02);
        box->setSpinningFriction(0.02);
    }
    w.dynamics().addRigidBody(box.get(), 4, -1);
    rng g(17);
    std::vector<double> trace;
    for (int t = 0; t < 360; ++t) {
        if (t % 30 == 0)
            for (auto* d : drives) d->set_target(uniform(g, -1.3f, 1.3f));
        w.step(1.0 / 120);
        for (int l = 0; l < 4; ++l) {
            trace.push_back(b->getJointPos(l));
            trace.push_back(b->getJointVel(l));
        }
        for (int k = 0; k < 3; ++k) {
            trace.push_back(b->getBasePos()[k]);
            trace.push_back(box->getWorldTransform().getOrigin()[k]);
            trace.push_back(box->getLinearVelocity()[k]);
            trace.push_back(box->getAngularVelocity()[k]);
        }
        auto* disp = w.dynamics().getDispatcher();
        for (int m = 0; m < disp->getNumManifolds(); ++m) {
            const btPersistentManifold* pm = disp->getManifoldByIndexInternal(m);
            stats.contacts += pm->getNumContacts();
            const auto* ca = btMultiBodyLinkCollider::upcast(pm->getBody0());
            const auto* cb = btMultiBodyLinkCollider::upcast(pm->getBody1());
            if (ca && cb) stats.self_contacts += pm->getNumContacts();
        }
    }
    stats.visited = w.solver().visited();
    w.dynamics().removeRigidBody(box.get());
    return trace;
}
} // namespace

TEST_CASE("sparse solver iterations: Bullet's numbers to the bit with contacts, three friction modes, torsional friction and self-collision") {
    for (bool fixed : {true, false})
        for (int friction : {0, 1, 2})
            for (bool torsional : {false, true}) {
                CAPTURE(fixed);
                CAPTURE(friction);
                CAPTURE(torsional);
                scene_stats s_sparse, s_dense;
                const auto sparse = touching_scene(true, fixed, friction, torsional, s_sparse);
                const auto dense = touching_scene(false, fixed, friction, torsional, s_dense);
                REQUIRE(sparse.size() == dense.size());
                int differing = 0;
                for (std::size_t i = 0; i < sparse.size(); ++i) differing += sparse[i] == dense[i] ? 0 : 1;
                CHECK(differing == 0);
                CHECK(s_sparse.contacts == s_dense.contacts);
                CHECK(s_sparse.contacts > 300);  // the fingers and the box touched the ground and each other
                CHECK(s_sparse.self_contacts > 0); // multibody on multibody: finger on finger or palm
                CHECK(s_dense.visited.total == 0); // Bullet's own iterations index nothing
                // The iterations skipped entries: a limit or drive row has one jacobian nonzero and an
                // empty second side; on the fixed base no row moves the base's six slots.
                REQUIRE(s_sparse.visited.total > 0);
                const double share = static_cast<double>(s_sparse.visited.kept) / static_cast<double>(s_sparse.visited.total);
                MESSAGE("entries visited: " << share);
                CHECK(share < (fixed ? 0.35 : 0.6));
                double travel = 0;
                for (std::size_t i = 20; i < sparse.size(); ++i) travel += std::abs(sparse[i] - sparse[i - 20]);
                CHECK(travel > 1.0);
            }
}

#pragma once
/// \file
/// The Bullet base under every task's World: one btMultiBodyDynamicsWorld with small collision
/// pools (Bullet's defaults cost ~4 MB and 10+ ms per world), a configurable solver, and helpers
/// to build articulated bodies. Includes Bullet; only task headers and the renderer include it.
/// We link Bullet's double-precision build (pkg-config bullet-float64 defines
/// BT_USE_DOUBLE_PRECISION); the check below catches a translation unit built without it.
#include <btBulletDynamicsCommon.h>
#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraintSolver.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <BulletDynamics/Featherstone/btMultiBodyLinkCollider.h>

#include <memory>
#include <vector>

#ifndef BT_USE_DOUBLE_PRECISION
#error "elemental links Bullet's double-precision build: compile with the flags of pkg-config bullet-float64 (target elemental::physics)"
#endif

namespace elemental {

/// Physics settings shared by all Bullet tasks.
struct bullet_settings {
    double gravity_z = -9.81;
    int solver_iterations = 10;
    int pool_size = 64; ///< persistent-manifold and collision-algorithm pool entries
};

/// Owns the Bullet objects of one world, in the order they must be destroyed.
class bullet_world {
public:
    explicit bullet_world(const bullet_settings& s = {}) {
        btDefaultCollisionConstructionInfo info;
        info.m_defaultMaxPersistentManifoldPoolSize = s.pool_size;
        info.m_defaultMaxCollisionAlgorithmPoolSize = s.pool_size;
        collision_config_ = std::make_unique<btDefaultCollisionConfiguration>(info);
        dispatcher_ = std::make_unique<btCollisionDispatcher>(collision_config_.get());
        broadphase_ = std::make_unique<btDbvtBroadphase>();
        solver_ = std::make_unique<btMultiBodyConstraintSolver>();
        world_ = std::make_unique<btMultiBodyDynamicsWorld>(dispatcher_.get(), broadphase_.get(), solver_.get(),
                                                             collision_config_.get());
        world_->setGravity(btVector3(0, 0, s.gravity_z));
        world_->getSolverInfo().m_numIterations = s.solver_iterations;
    }
    bullet_world(const bullet_world&) = delete;
    bullet_world& operator=(const bullet_world&) = delete;

    ~bullet_world() {
        for (auto& c : constraints_) world_->removeMultiBodyConstraint(c.get());
        for (auto& mb : bodies_) world_->removeMultiBody(mb.get());
        for (auto& c : colliders_) world_->removeCollisionObject(c.get());
        for (auto& rb : rigid_) world_->removeRigidBody(rb.get());
    }

    [[nodiscard]] btMultiBodyDynamicsWorld& dynamics() noexcept { return *world_; }
    [[nodiscard]] const btMultiBodyDynamicsWorld& dynamics() const noexcept { return *world_; }

    /// Takes ownership of a shape (shapes outlive the bodies that use them).
    template <class Shape>
    Shape* own(std::unique_ptr<Shape> s) {
        Shape* raw = s.get();
        shapes_.emplace_back(std::move(s));
        return raw;
    }
    btMultiBody* add(std::unique_ptr<btMultiBody> mb) {
        btMultiBody* raw = mb.get();
        world_->addMultiBody(raw);
        bodies_.emplace_back(std::move(mb));
        return raw;
    }
    /// A collider for `link` (-1 = base) of `mb`; group/mask as Bullet's broadphase filter.
    btMultiBodyLinkCollider* add_collider(btMultiBody* mb, int link, btCollisionShape* shape, int group, int mask) {
        auto c = std::make_unique<btMultiBodyLinkCollider>(mb, link);
        c->setCollisionShape(shape);
        btMultiBodyLinkCollider* raw = c.get();
        world_->addCollisionObject(raw, group, mask);
        if (link < 0) mb->setBaseCollider(raw);
        else mb->getLink(link).m_collider = raw;
        colliders_.emplace_back(std::move(c));
        return raw;
    }
    /// Takes ownership of a multibody constraint (joint limit, motor) and adds it to the world.
    btMultiBodyConstraint* add_constraint(std::unique_ptr<btMultiBodyConstraint> c) {
        btMultiBodyConstraint* raw = c.get();
        world_->addMultiBodyConstraint(raw);
        constraints_.emplace_back(std::move(c));
        return raw;
    }
    btRigidBody* add_static(btCollisionShape* shape, const btTransform& at, int group, int mask) {
        btRigidBody::btRigidBodyConstructionInfo ci(0.0, nullptr, shape);
        ci.m_startWorldTransform = at;
        auto rb = std::make_unique<btRigidBody>(ci);
        btRigidBody* raw = rb.get();
        world_->addRigidBody(raw, group, mask);
        rigid_.emplace_back(std::move(rb));
        return raw;
    }

    /// One physics step of dt seconds (no Bullet sub-stepping: the task substeps itself).
    void step(double dt) { world_->stepSimulation(dt, 0, dt); }

    /// Contact-free step for worlds whose bodies never touch anything (Cartpole): Bullet's own
    /// Featherstone articulated-body algorithm on every multibody, gravity included, then the
    /// position update and the collider transforms, without the collision pipeline, islands and
    /// constraint solver that `stepSimulation` runs around it. With no contacts and no
    /// constraints it computes the same numbers (tests/bullet_world_test.cpp checks trajectories
    /// for equality) at ~1/3 of the cost. Forces added before the call are consumed by it.
    void step_articulated(double dt) {
        const btVector3 g = world_->getGravity();
        for (auto& mb : bodies_) {
            btMultiBody& b = *mb;
            if (!b.hasFixedBase()) b.addBaseForce(g * b.getBaseMass());
            for (int l = 0; l < b.getNumLinks(); ++l) b.addLinkForce(l, g * b.getLinkMass(l));
            b.computeAccelerationsArticulatedBodyAlgorithmMultiDof(dt, scratch_r_, scratch_v_, scratch_m_, false,
                                                                   false, false);
            b.stepPositionsMultiDof(dt);
            b.clearForcesAndTorques();
            b.updateCollisionObjectWorldTransforms(scratch_q_, scratch_w_);
        }
    }

private:
    std::unique_ptr<btDefaultCollisionConfiguration> collision_config_;
    std::unique_ptr<btCollisionDispatcher> dispatcher_;
    std::unique_ptr<btBroadphaseInterface> broadphase_;
    std::unique_ptr<btMultiBodyConstraintSolver> solver_;
    std::unique_ptr<btMultiBodyDynamicsWorld> world_;
    std::vector<std::unique_ptr<btCollisionShape>> shapes_;
    std::vector<std::unique_ptr<btMultiBody>> bodies_;
    std::vector<std::unique_ptr<btMultiBodyLinkCollider>> colliders_;
    std::vector<std::unique_ptr<btRigidBody>> rigid_;
    std::vector<std::unique_ptr<btMultiBodyConstraint>> constraints_; ///< destroyed before the bodies they bind
    btAlignedObjectArray<btScalar> scratch_r_;
    btAlignedObjectArray<btVector3> scratch_v_;
    btAlignedObjectArray<btMatrix3x3> scratch_m_;
    btAlignedObjectArray<btQuaternion> scratch_q_;
    btAlignedObjectArray<btVector3> scratch_w_;
};

} // namespace elemental

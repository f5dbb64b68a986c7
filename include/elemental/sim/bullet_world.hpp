#pragma once
/// \file
/// The Bullet base under every task's World: one btMultiBodyDynamicsWorld with small collision
/// pools (Bullet's defaults cost ~4 MB and 10+ ms per world), a configurable solver, and helpers
/// to build articulated bodies. Includes Bullet; only task headers and the renderer include it.
/// We link Bullet's double-precision build (pkg-config bullet-float64 defines
/// BT_USE_DOUBLE_PRECISION); the check below catches a translation unit built without it. A build
/// with ELEMENTAL_BULLET_DOUBLE=OFF (CMake) links the single-precision one and defines
/// ELEMENTAL_BULLET_SINGLE instead.
#include <btBulletDynamicsCommon.h>
#include <BulletDynamics/Featherstone/btMultiBody.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyConstraintSolver.h>
#include <BulletDynamics/Featherstone/btMultiBodyDynamicsWorld.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointLimitConstraint.h>
#include <BulletDynamics/Featherstone/btMultiBodyJointMotor.h>
#include <BulletDynamics/Featherstone/btMultiBodyLinkCollider.h>

#include <array>
#include <cmath>
#include <cstddef>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#if defined(ELEMENTAL_BULLET_SINGLE)
#ifdef BT_USE_DOUBLE_PRECISION
#error "this elemental build links Bullet's single-precision build (ELEMENTAL_BULLET_DOUBLE=OFF), but BT_USE_DOUBLE_PRECISION is defined"
#endif
#elif !defined(BT_USE_DOUBLE_PRECISION)
#error "elemental links Bullet's double-precision build: compile with the flags of pkg-config bullet-float64 (target elemental::physics)"
#endif

namespace elemental {

/// Physics settings shared by all Bullet tasks.
struct bullet_settings {
    double gravity_z = -9.81;
    int solver_iterations = 10;
    /// Bullet's m_leastSquaresResidualThreshold: the solver stops before `solver_iterations` once
    /// the largest squared impulse change of an iteration is at most this. 0 (Bullet's default):
    /// every iteration runs.
    double residual_threshold = 0.0;
    int pool_size = 64; ///< persistent-manifold and collision-algorithm pool entries
    /// The solver's iterations over each row's nonzeros only (`sparse_row_solver`): the same
    /// numbers as Bullet's loops over every degree of freedom. false: Bullet's own iterations.
    bool sparse_solve = true;
};

/// Bullet's multibody constraint solver whose Gauss-Seidel iterations visit only the nonzeros of
/// each row. An iteration's row reads J . dv over the body's 6 + n velocity slots and adds
/// impulse x M^-1 J^T to two copies of them (the solver's dv and the body's own delta); Bullet
/// loops over all 6 + n. Most of those entries are zero and stay so for the whole solve: a joint
/// limit or a drive has one nonzero in its jacobian and an empty second side; on a fixed-base
/// tree (the hands, the Franka arm) a row on one finger moves no other finger, and no row moves
/// the fixed base. After Bullet's own set-up of the rows, `index_rows` records each row's nonzero
/// positions; the iterations then run Bullet's `solveSingleIteration` (the order of the rows and
/// of the friction pairs, the cone clamp, the residual) with the products, sums and updates
/// over those positions, in increasing order (or, where a side is mostly nonzero, over all of
/// them as Bullet does). Skipping a term is exact: a skipped product is +-0, a running sum that
/// starts at +0 never becomes -0 (in round-to-nearest x + y is -0 only when both are), and adding
/// +-0 to anything else leaves it unchanged; the same holds for the two velocity copies, which
/// start at +0. So while every number is finite the steps are Bullet's to the bit
/// (tests/bullet_world_test.cpp and every contact task's test compare whole rollouts); once a
/// world has blown up (an infinite or NaN impulse) the slots that turn NaN can differ from
/// Bullet's (vec_env ends an episode whose observation is not finite either way).
class sparse_row_solver final : public btMultiBodyConstraintSolver {
public:
    void set_sparse(bool on) noexcept { sparse_ = on; }
    [[nodiscard]] bool sparse() const noexcept { return sparse_; }

    /// Entries of the rows' jacobians and velocity responses the iterations visit (`kept`) and
    /// Bullet's loops visit (`total`), summed over every solve since the last `reset_counts`.
    struct counts {
        std::size_t kept = 0, total = 0;
    };
    [[nodiscard]] const counts& visited() const noexcept { return counts_; }
    void reset_counts() noexcept { counts_ = {}; }

protected:
    btScalar solveGroupCacheFriendlySetup(btCollisionObject** bodies, int num_bodies, btPersistentManifold** manifolds,
                                          int num_manifolds, btTypedConstraint** constraints, int num_constraints,
                                          const btContactSolverInfo& info, btIDebugDraw* draw) override {
        const btScalar r = btMultiBodyConstraintSolver::solveGroupCacheFriendlySetup(bodies, num_bodies, manifolds, num_manifolds,
                                                                                     constraints, num_constraints, info, draw);
        if (sparse_) index_rows();
        return r;
    }

    btScalar solveSingleIteration(int iteration, btCollisionObject** bodies, int num_bodies, btPersistentManifold** manifolds,
                                  int num_manifolds, btTypedConstraint** constraints, int num_constraints,
                                  const btContactSolverInfo& info, btIDebugDraw* draw) override {
        if (!sparse_)
            return btMultiBodyConstraintSolver::solveSingleIteration(iteration, bodies, num_bodies, manifolds, num_manifolds,
                                                                     constraints, num_constraints, info, draw);
        // The rigid bodies' rows first, as Bullet's multibody solver does.
        btScalar residual = btSequentialImpulseConstraintSolver::solveSingleIteration(
            iteration, bodies, num_bodies, manifolds, num_manifolds, constraints, num_constraints, info, draw);
        btMultiBodyConstraintArray& joint_rows = m_multiBodyNonContactConstraints;
        btScalar joint_residual = 0;
        for (int inner = 0; inner < info.m_numNonContactInnerIterations; ++inner) {
            joint_residual = 0;
            const int n = joint_rows.size();
            for (int j = 0; j < n; ++j) {
                const int at = iteration & 1 ? j : n - 1 - j; // Bullet alternates the direction
                const btScalar r = resolve(joint_rows[at], patterns_[0][at]);
                joint_residual = btMax(joint_residual, r * r);
                touched(joint_rows[at]);
            }
        }
        residual = btMax(residual, joint_residual);
        const bool iterate = iteration < info.m_numIterations;
        btMultiBodyConstraintArray& normal = m_multiBodyNormalContactConstraints;
        for (int j = 0; j < normal.size(); ++j) {
            btScalar r = 0;
            if (iterate) r = resolve(normal[j], patterns_[1][j]);
            residual = btMax(residual, r * r);
            touched(normal[j]);
        }
        if (!iterate) return residual;
        if ((info.m_solverMode & SOLVER_USE_2_FRICTION_DIRECTIONS) && (info.m_solverMode & SOLVER_DISABLE_IMPLICIT_CONE_FRICTION) == 0) {
            single_friction_rows(4, residual);
            friction_pairs(3, true, residual);
            friction_pairs(2, false, residual);
        } else {
            single_friction_rows(2, residual);
        }
        return residual;
    }

private:
    /// Rows of kind k (2: friction, 4: spinning) bounded by +-friction x their contact's normal
    /// impulse, each solved alone, skipped while that impulse is not positive (Bullet's order; the
    /// residual is folded in row by row, as Bullet does).
    void single_friction_rows(int k, btScalar& residual) {
        btMultiBodyConstraintArray& r = rows(k);
        for (int j = 0; j < r.size(); ++j) {
            btMultiBodySolverConstraint& c = r[j];
            const btScalar total = m_multiBodyNormalContactConstraints[c.m_frictionIndex].m_appliedImpulse;
            if (total > btScalar(0)) {
                c.m_lowerLimit = -(c.m_friction * total);
                c.m_upperLimit = c.m_friction * total;
                const btScalar res = resolve(c, patterns_[static_cast<std::size_t>(k)][static_cast<std::size_t>(j)]);
                residual = btMax(residual, res * res);
                touched(c);
            }
        }
    }
    /// Rows of kind k (2: friction, 3: torsional) in pairs, a contact's two directions, clamped to
    /// the cone of their contact's normal impulse; torsional pairs only while that is positive.
    void friction_pairs(int k, bool positive_only, btScalar& residual) {
        btMultiBodyConstraintArray& r = rows(k);
        const auto& pattern = patterns_[static_cast<std::size_t>(k)];
        for (int j = 0; j + 1 < r.size(); j += 2) {
            btMultiBodySolverConstraint& c = r[j];
            btMultiBodySolverConstraint& d = r[j + 1];
            const btScalar total = m_multiBodyNormalContactConstraints[c.m_frictionIndex].m_appliedImpulse;
            if ((!positive_only || total > btScalar(0)) && c.m_frictionIndex == d.m_frictionIndex) {
                c.m_lowerLimit = -(c.m_friction * total);
                c.m_upperLimit = c.m_friction * total;
                d.m_lowerLimit = -(d.m_friction * total);
                d.m_upperLimit = d.m_friction * total;
                const btScalar res = resolve_cone(c, pattern[static_cast<std::size_t>(j)], d, pattern[static_cast<std::size_t>(j) + 1]);
                residual = btMax(residual, res * res);
                touched(c);
                touched(d);
            }
        }
    }

    struct span {
        int begin = 0, end = 0; ///< positions idx_[begin..end)
        int dense = 0;          ///< > 0: loop over all `dense` entries instead (Bullet's own loop)
    };
    struct side {
        span jac, response; ///< nonzeros of the jacobian and of the velocity response M^-1 J^T
    };
    struct pattern {
        side a, b;
    };

    btMultiBodyConstraintArray& rows(int k) {
        switch (k) {
        case 0: return m_multiBodyNonContactConstraints;
        case 1: return m_multiBodyNormalContactConstraints;
        case 2: return m_multiBodyFrictionContactConstraints;
        case 3: return m_multiBodyTorsionalFrictionContactConstraints;
        default: return m_multiBodySpinningFrictionContactConstraints;
        }
    }

    /// The nonzero positions of v[0..n), or, where more than two thirds are nonzero (a floating
    /// base's responses), the whole range: an indexed loop over nearly every entry costs more
    /// than Bullet's contiguous one, and both give the same numbers.
    span nonzeros(const btScalar* v, int n) {
        span s;
        s.begin = static_cast<int>(idx_.size());
        for (int i = 0; i < n; ++i)
            if (v[i] != 0) idx_.push_back(i); // a NaN counts as nonzero: it propagates as in Bullet
        s.end = static_cast<int>(idx_.size());
        if (3 * (s.end - s.begin) > 2 * n) {
            idx_.resize(static_cast<std::size_t>(s.begin));
            s.end = s.begin;
            s.dense = n;
        }
        return s;
    }
    [[nodiscard]] static int visits(const span& s) noexcept { return s.dense > 0 ? s.dense : s.end - s.begin; }
    side pattern_of(const btMultiBody* body, int at) {
        if (!body) return {};
        const int n = body->getNumDofs() + 6;
        side s;
        s.jac = nonzeros(&m_data.m_jacobians[at], n);
        // A free-floating body's response to any nonzero jacobian reaches every slot through the
        // base: Bullet's loop, without looking.
        if (!body->hasFixedBase() && visits(s.jac) > 0) s.response.dense = n;
        else s.response = nonzeros(&m_data.m_deltaVelocitiesUnitImpulse[at], n);
        counts_.kept += static_cast<std::size_t>(visits(s.jac) + visits(s.response));
        counts_.total += 2 * static_cast<std::size_t>(n);
        return s;
    }
    void index_rows() {
        idx_.clear();
        for (int k = 0; k < 5; ++k) {
            btMultiBodyConstraintArray& r = rows(k);
            patterns_[static_cast<std::size_t>(k)].resize(static_cast<std::size_t>(r.size()));
            for (int j = 0; j < r.size(); ++j)
                patterns_[static_cast<std::size_t>(k)][static_cast<std::size_t>(j)] = {pattern_of(r[j].m_multiBodyA, r[j].m_jacAindex),
                                                             pattern_of(r[j].m_multiBodyB, r[j].m_jacBindex)};
        }
    }

    static void touched(const btMultiBodySolverConstraint& c) {
        if (c.m_multiBodyA) c.m_multiBodyA->setPosUpdated(false);
        if (c.m_multiBodyB) c.m_multiBodyB->setPosUpdated(false);
    }

    /// J . dv on one side of a row: the multibody's nonzeros, or a rigid body's solver deltas.
    btScalar side_velocity(const btMultiBodySolverConstraint& c, bool b, const side& s) {
        const btMultiBody* body = b ? c.m_multiBodyB : c.m_multiBodyA;
        btScalar v = 0;
        if (body) {
            const btScalar* jac = &m_data.m_jacobians[b ? c.m_jacBindex : c.m_jacAindex];
            const btScalar* dv = &m_data.m_deltaVelocities[b ? c.m_deltaVelBindex : c.m_deltaVelAindex];
            if (s.jac.dense > 0)
                for (int i = 0; i < s.jac.dense; ++i) v += jac[i] * dv[i];
            else
                for (int k = s.jac.begin; k < s.jac.end; ++k) {
                    const int i = idx_[static_cast<std::size_t>(k)];
                    v += jac[i] * dv[i];
                }
            return v;
        }
        const int id = b ? c.m_solverBodyIdB : c.m_solverBodyIdA;
        if (id >= 0) {
            btSolverBody& sb = m_tmpSolverBodyPool[id];
            if (b)
                v += c.m_contactNormal2.dot(sb.internalGetDeltaLinearVelocity()) + c.m_relpos2CrossNormal.dot(sb.internalGetDeltaAngularVelocity());
            else
                v += c.m_contactNormal1.dot(sb.internalGetDeltaLinearVelocity()) + c.m_relpos1CrossNormal.dot(sb.internalGetDeltaAngularVelocity());
        }
        return v;
    }
    /// Adds `impulse` x the row's velocity response on one side: to the solver's dv and the body's
    /// own delta (Bullet's applyDeltaVee and applyDeltaVeeMultiDof2), or to a rigid body.
    void side_apply(const btMultiBodySolverConstraint& c, bool b, const side& s, btScalar impulse) {
        btMultiBody* body = b ? c.m_multiBodyB : c.m_multiBodyA;
        if (body) {
            const btScalar* response = &m_data.m_deltaVelocitiesUnitImpulse[b ? c.m_jacBindex : c.m_jacAindex];
            btScalar* dv = &m_data.m_deltaVelocities[b ? c.m_deltaVelBindex : c.m_deltaVelAindex];
            // The body's delta has no mutable accessor; the body itself is not const.
            btScalar* own = const_cast<btScalar*>(body->getDeltaVelocityVector());
            if (s.response.dense > 0)
                for (int i = 0; i < s.response.dense; ++i) {
                    dv[i] += response[i] * impulse;
                    own[i] += response[i] * impulse;
                }
            else
                for (int k = s.response.begin; k < s.response.end; ++k) {
                    const int i = idx_[static_cast<std::size_t>(k)];
                    dv[i] += response[i] * impulse;
                    own[i] += response[i] * impulse;
                }
            return;
        }
        const int id = b ? c.m_solverBodyIdB : c.m_solverBodyIdA;
        if (id >= 0) {
            btSolverBody& sb = m_tmpSolverBodyPool[id];
            if (b) sb.internalApplyImpulse(c.m_contactNormal2 * sb.internalGetInvMass(), c.m_angularComponentB, impulse);
            else sb.internalApplyImpulse(c.m_contactNormal1 * sb.internalGetInvMass(), c.m_angularComponentA, impulse);
        }
    }

    /// The row's impulse change before clamping: rhs - impulse x cfm - (J . dv) x D on each side.
    btScalar unclamped_delta(const btMultiBodySolverConstraint& c, const pattern& p) {
        btScalar delta = c.m_rhs - btScalar(c.m_appliedImpulse) * c.m_cfm;
        const btScalar va = side_velocity(c, false, p.a);
        const btScalar vb = side_velocity(c, true, p.b);
        delta -= va * c.m_jacDiagABInv;
        delta -= vb * c.m_jacDiagABInv;
        return delta;
    }
    /// Sets the row's impulse to `sum` clamped to [lower, upper]; returns the change applied.
    static btScalar clamp_impulse(btMultiBodySolverConstraint& c, btScalar sum, btScalar lower, btScalar upper, btScalar delta) {
        if (sum < lower) {
            delta = lower - c.m_appliedImpulse;
            c.m_appliedImpulse = lower;
        } else if (sum > upper) {
            delta = upper - c.m_appliedImpulse;
            c.m_appliedImpulse = upper;
        } else {
            c.m_appliedImpulse = sum;
        }
        return delta;
    }
    void apply_both_sides(const btMultiBodySolverConstraint& c, const pattern& p, btScalar delta) {
        side_apply(c, false, p.a, delta);
        side_apply(c, true, p.b, delta);
    }

    /// Bullet's resolveSingleConstraintRowGeneric over the row's nonzeros.
    btScalar resolve(btMultiBodySolverConstraint& c, const pattern& p) {
        btScalar delta = unclamped_delta(c, p);
        const btScalar sum = btScalar(c.m_appliedImpulse) + delta;
        delta = clamp_impulse(c, sum, c.m_lowerLimit, c.m_upperLimit, delta);
        apply_both_sides(c, p, delta);
        return delta / c.m_jacDiagABInv;
    }

    /// Bullet's resolveConeFrictionConstraintRows (two friction directions clamped to the friction
    /// circle) over the rows' nonzeros; the second direction is computed first, as there.
    btScalar resolve_cone(btMultiBodySolverConstraint& c, const pattern& pc, btMultiBodySolverConstraint& d, const pattern& pd) {
        btScalar delta_d = unclamped_delta(d, pd);
        const btScalar sum_d = btScalar(d.m_appliedImpulse) + delta_d;
        btScalar delta_c = unclamped_delta(c, pc);
        const btScalar sum_c = btScalar(c.m_appliedImpulse) + delta_c;
        if (sum_c * sum_c + sum_d * sum_d >= c.m_lowerLimit * d.m_lowerLimit) {
            const btScalar angle = btAtan2(sum_c, sum_d);
            const btScalar clip_c = btFabs(c.m_lowerLimit * btSin(angle));
            const btScalar clip_d = btFabs(d.m_lowerLimit * btCos(angle));
            delta_c = clamp_impulse(c, sum_c, -clip_c, clip_c, delta_c);
            delta_d = clamp_impulse(d, sum_d, -clip_d, clip_d, delta_d);
        } else {
            c.m_appliedImpulse = sum_c;
            d.m_appliedImpulse = sum_d;
        }
        apply_both_sides(c, pc, delta_c);
        apply_both_sides(d, pd, delta_d);
        return delta_c / c.m_jacDiagABInv + delta_d / d.m_jacDiagABInv;
    }

    bool sparse_ = true;
    counts counts_;
    std::vector<int> idx_;                ///< every row's nonzero positions, by span
    std::array<std::vector<pattern>, 5> patterns_;    ///< per row of: joint rows, normal, friction, torsional, spinning
};

/// Bullet's multibody world with one shortcut, off unless a task turns it on
/// (`bullet_world::set_lean_collision`). When every pair of colliders that the broadphase's
/// filter lets meet includes a static plane, the broadphase can neither add nor drop a pair (a
/// btStaticPlaneShape's bounding box is all of space, and Bullet drops a pair only when the
/// boxes part), so after one full collision detection the pairs, their narrowphase algorithms
/// and their manifolds are fixed. The lean step then runs the narrowphase on those pairs, in the
/// pair cache's order, as `stepSimulation` does, and skips what only the broadphase and
/// continuous collision detection read: the colliders' bounding boxes, the overlap search and
/// the multibodies' predicted ("interpolation") transforms. So the step computes the same
/// numbers to the bit (tests/ant_test.cpp, tests/anymal_test.cpp, tests/bullet_world_test.cpp)
/// for less work: on Ant the bounding boxes and the search were ~12% of the step and the
/// predicted transforms ~4%.
/// A collider added later (the count changes) makes the next step a full one, and the pairs are
/// checked again.
class lean_collision_world final : public btMultiBodyDynamicsWorld {
public:
    using btMultiBodyDynamicsWorld::btMultiBodyDynamicsWorld;

    /// Turns the shortcut on or off; on, throws std::logic_error naming the first pair of
    /// colliders that could meet without a plane between them.
    void set_lean(bool on) {
        if (on) check_plane_pairs();
        lean_ = on;
        primed_objects_ = -1;
    }
    [[nodiscard]] bool lean() const noexcept { return lean_; }

    void predictUnconstraintMotion(btScalar dt) override {
        if (primed()) btDiscreteDynamicsWorld::predictUnconstraintMotion(dt); // rigid bodies only
        else btMultiBodyDynamicsWorld::predictUnconstraintMotion(dt);
    }

    void performDiscreteCollisionDetection() override {
        if (primed()) {
            getDispatcher()->dispatchAllCollisionPairs(getPairCache(), getDispatchInfo(), getDispatcher());
            return;
        }
        if (lean_ && getNumCollisionObjects() != checked_objects_) check_plane_pairs();
        btMultiBodyDynamicsWorld::performDiscreteCollisionDetection();
        if (lean_) primed_objects_ = getNumCollisionObjects();
    }

private:
    [[nodiscard]] bool primed() const { return lean_ && primed_objects_ == getNumCollisionObjects(); }

    static bool is_plane(const btCollisionObject* o) {
        return o->getCollisionShape() && o->getCollisionShape()->getShapeType() == STATIC_PLANE_PROXYTYPE;
    }

    void check_plane_pairs() {
        btCollisionObjectArray& objs = getCollisionObjectArray();
        btOverlappingPairCache* pairs = getPairCache();
        for (int i = 0; i < objs.size(); ++i)
            for (int j = i + 1; j < objs.size(); ++j) {
                btCollisionObject* a = objs[i];
                btCollisionObject* b = objs[j];
                if (!a->getBroadphaseHandle() || !b->getBroadphaseHandle()) continue;
                if (a->isStaticOrKinematicObject() && b->isStaticOrKinematicObject()) continue;
                if (!pairs->needsBroadphaseCollision(a->getBroadphaseHandle(), b->getBroadphaseHandle())) continue;
                if (is_plane(a) || is_plane(b)) continue;
                throw std::logic_error("lean collision: colliders " + std::to_string(i) + " and " + std::to_string(j) +
                                       " (shape types " + std::to_string(a->getCollisionShape()->getShapeType()) + ", " +
                                       std::to_string(b->getCollisionShape()->getShapeType()) +
                                       ") can meet without a ground plane; the broadphase must run");
            }
        checked_objects_ = objs.size();
    }

    bool lean_ = false;
    int primed_objects_ = -1;  ///< colliders at the last full collision detection (-1: none since set_lean)
    int checked_objects_ = -1; ///< colliders at the last check_plane_pairs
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
        solver_ = std::make_unique<sparse_row_solver>();
        solver_->set_sparse(s.sparse_solve);
        world_ = std::make_unique<lean_collision_world>(dispatcher_.get(), broadphase_.get(), solver_.get(),
                                                        collision_config_.get());
        world_->setGravity(btVector3(0, 0, s.gravity_z));
        world_->getSolverInfo().m_numIterations = s.solver_iterations;
        world_->getSolverInfo().m_leastSquaresResidualThreshold = static_cast<btScalar>(s.residual_threshold);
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

    /// `stepSimulation` without the broadphase after its first step, where every pair of colliders
    /// that can meet includes a ground plane (`lean_collision_world`): the same numbers, less
    /// work. Throws std::logic_error when some pair can meet without a plane.
    void set_lean_collision(bool on) { world_->set_lean(on); }
    [[nodiscard]] bool lean_collision() const noexcept { return world_->lean(); }

    /// The solver's iterations over each row's nonzeros (`sparse_row_solver`, the default) or over
    /// every degree of freedom, as Bullet's: the same numbers either way.
    void set_sparse_solve(bool on) noexcept { solver_->set_sparse(on); }
    [[nodiscard]] bool sparse_solve() const noexcept { return solver_->sparse(); }
    [[nodiscard]] sparse_row_solver& solver() noexcept { return *solver_; }

    /// One physics step of dt seconds (no Bullet sub-stepping: the task substeps itself).
    void step(double dt) { world_->stepSimulation(dt, 0, dt); }

    /// Empties every contact manifold: a task's new episode (its set_state) must not inherit
    /// contact points or their warm-start impulses from the last one.
    void clear_contacts() {
        auto* disp = world_->getDispatcher();
        for (int m = 0; m < disp->getNumManifolds(); ++m) disp->getManifoldByIndexInternal(m)->clearManifold();
    }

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
    std::unique_ptr<sparse_row_solver> solver_;
    std::unique_ptr<lean_collision_world> world_;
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

/// A PD position drive solved implicitly, as PhysX's: one soft row in Bullet's multibody
/// solver. With K = kp dt + kd and v* = kp (target - q) / K, the backward-Euler PD torque
/// kp (target - (q + dt qdot')) - kd qdot' equals K (v* - qdot'), a damper towards v* acting on
/// the end-of-step velocity qdot'. A constraint row whose impulse obeys lambda = K dt (v* - J v')
/// is a soft velocity constraint: the usual row with effective mass D = 1 / (J M^-1 J^T) replaced
/// by D' = 1 / (1 / D + 1 / (K dt)) and constraint-force mixing cfm = D' / (K dt) (the solver's
/// update subtracts lambda cfm). Alone, one Gauss-Seidel pass lands exactly on the implicit PD;
/// coupled with other rows it converges to it. `max_torque` bounds |torque| (the reference sets no
/// effort limit; the default is effectively unbounded).
/// Used by tasks whose reference drives joints with PhysX position drives (BallBalance, Quadcopter):
/// at their gains an explicit PD torque is unstable at any step these tasks can afford.
class implicit_pd_drive : public btMultiBodyJointMotor {
public:
    /// `lean` (the default): the row set up by `fill_one_sided_limit_row` (defined below) plus the
    /// two-sided bounds and the velocity target, the same numbers as Bullet's
    /// `fillMultiBodyConstraint` at one articulated-body pass instead of two (a motor's jacobian
    /// is nonzero on side A only); false: Bullet's `fillMultiBodyConstraint`.
    implicit_pd_drive(btMultiBody* body, int link, double kp, double kd, double max_torque, bool lean = true)
        : btMultiBodyJointMotor(body, link, 0.0, 1.0), kp_(kp), kd_(kd), max_torque_(max_torque), lean_(lean) {}

    void set_target(double q) noexcept { target_ = q; }
    /// A disabled drive adds no row (the explicit-PD comparison applies torques instead).
    void set_enabled(bool on) noexcept { enabled_ = on; }
    [[nodiscard]] double target() const noexcept { return target_; }

    void createConstraintRows(btMultiBodyConstraintArray& rows, btMultiBodyJacobianData& data,
                              const btContactSolverInfo& info) override {
        if (!enabled_) return;
        if (m_numDofsFinalized != m_jacSizeBoth) finalizeMultiDof();
        const btScalar dt = info.m_timeStep;
        const btScalar K = kp_ * dt + kd_;
        const btScalar q = m_bodyA->getJointPos(m_linkA);
        const btScalar v_star = kp_ * (target_ - q) / K;
        const btVector3 zero(0, 0, 0);
        const btScalar max_impulse = max_torque_ * dt;
        btMultiBodySolverConstraint& c = rows.expandNonInitializing();
        if (lean_) fill_lean(c, data, info, v_star, max_impulse);
        else
            fillMultiBodyConstraint(c, data, jacobianA(0), jacobianB(0), zero, zero, zero, zero, 0, info, -max_impulse,
                                    max_impulse, false, 1, false, v_star);
        c.m_orgConstraint = this;
        c.m_orgDofIndex = 0;
        const btVector3 axis = quatRotate(m_bodyA->getLink(m_linkA).m_cachedWorldTransform.getRotation(),
                                          m_bodyA->getLink(m_linkA).m_axes[0].m_topVec);
        c.m_contactNormal1.setZero();
        c.m_contactNormal2.setZero();
        c.m_relpos1CrossNormal = axis;
        c.m_relpos2CrossNormal = -axis;
        // Make the row soft (see the class comment): D' and cfm from the hard row's D.
        const btScalar D = c.m_jacDiagABInv;
        if (D > 0) {
            const btScalar soft = D / (1 + D / (K * dt));
            c.m_rhs *= soft / D;
            c.m_jacDiagABInv = soft;
            c.m_cfm = soft / (K * dt);
        }
    }

    /// Rows by `fill_one_sided_limit_row` (true) or Bullet's `fillMultiBodyConstraint` (false).
    void set_lean(bool lean) noexcept { lean_ = lean; }

private:
    /// What `fillMultiBodyConstraint(c, data, jacA, jacB, 0, 0, 0, 0, 0, info, -max, max, false, 1,
    /// false, v_star)` computes, in its order: the one-sided row, then the bounds, and the
    /// right-hand side from a zero position error (erp times -0) and the velocity error
    /// (v_star - J v) times damping 1, each scaled by the effective mass.
    void fill_lean(btMultiBodySolverConstraint& c, btMultiBodyJacobianData& data, const btContactSolverInfo& info,
                   btScalar v_star, btScalar max_impulse);

    double kp_, kd_, max_torque_;
    double target_ = 0.0;
    bool enabled_ = true;
    bool lean_;
};

/// Sets up one row of a joint-limit constraint whose two sides are the same body and whose
/// jacobian is nonzero on one side only (`btMultiBodyJointLimitConstraint::finalizeMultiDof`:
/// row 0 +1 on side A, row 1 -1 on side B): the fields Bullet's `fillMultiBodyConstraint` fills
/// for it (jacobians, velocity responses, effective mass, impulse limits; the normals and the
/// right-hand side are the caller's), computed as Bullet computes them and in its order, except
/// that the articulated-body pass giving the velocity response runs only for the nonzero side: a
/// zero jacobian's response is zero, written as such. So the row is Bullet's to the bit, at one
/// `calcAccelerationDeltasMultiDof` instead of two (tests/ant_test.cpp, tests/humanoid_test.cpp).
/// Returns J v.
inline btScalar fill_one_sided_limit_row(btMultiBodySolverConstraint& c, btMultiBodyJacobianData& data, btMultiBody* body,
                                         int link, const btScalar* jac_a, const btScalar* jac_b, btScalar max_impulse) {
    c.m_multiBodyA = body;
    c.m_multiBodyB = body;
    c.m_linkA = link;
    c.m_linkB = link;
    const int n = body->getNumDofs() + 6;
    int slot = body->getCompanionId();
    if (slot < 0) {
        slot = data.m_deltaVelocities.size();
        body->setCompanionId(slot);
        data.m_deltaVelocities.resize(slot + n);
    }
    c.m_deltaVelAindex = slot;
    c.m_deltaVelBindex = slot;
    const btScalar* jac[2] = {jac_a, jac_b};
    int at[2];
    for (int side = 0; side < 2; ++side) {
        at[side] = data.m_jacobians.size();
        data.m_jacobians.resize(at[side] + n);
        bool nonzero = false;
        for (int i = 0; i < n; ++i) {
            data.m_jacobians[at[side] + i] = jac[side][i];
            nonzero = nonzero || jac[side][i] != 0;
        }
        data.m_deltaVelocitiesUnitImpulse.resize(at[side] + n);
        btScalar* delta = &data.m_deltaVelocitiesUnitImpulse[at[side]];
        if (nonzero) body->calcAccelerationDeltasMultiDof(&data.m_jacobians[at[side]], delta, data.scratch_r, data.scratch_v);
        else
            for (int i = 0; i < n; ++i) delta[i] = 0;
    }
    c.m_jacAindex = at[0];
    c.m_jacBindex = at[1];
    btScalar denom[2] = {0, 0};
    for (int side = 0; side < 2; ++side)
        for (int i = 0; i < n; ++i) denom[side] += data.m_jacobians[at[side] + i] * data.m_deltaVelocitiesUnitImpulse[at[side] + i];
    const btScalar d = denom[0] + denom[1];
    c.m_jacDiagABInv = d > SIMD_EPSILON ? btScalar(1) / d : btScalar(0);
    btScalar rel_vel = 0;
    for (int side = 0; side < 2; ++side)
        for (int i = 0; i < n; ++i) rel_vel += body->getVelocityVector()[i] * data.m_jacobians[at[side] + i];
    c.m_friction = 0;
    c.m_appliedImpulse = 0;
    c.m_appliedPushImpulse = 0;
    c.m_cfm = 0;
    c.m_lowerLimit = 0;
    c.m_upperLimit = max_impulse;
    return rel_vel;
}

inline void implicit_pd_drive::fill_lean(btMultiBodySolverConstraint& c, btMultiBodyJacobianData& data,
                                         const btContactSolverInfo& info, btScalar v_star, btScalar max_impulse) {
    const btScalar rel_vel = fill_one_sided_limit_row(c, data, m_bodyA, m_linkA, jacobianA(0), jacobianB(0), max_impulse);
    c.m_linkB = m_linkB; // as Bullet records it (the parent link; no number depends on it)
    const btScalar damping = 1;
    const btScalar velocity_error = (v_star - rel_vel) * damping;
    const btScalar positional_error = -btScalar(0) * info.m_erp / info.m_timeStep;
    c.m_rhs = positional_error * c.m_jacDiagABInv + velocity_error * c.m_jacDiagABInv;
    c.m_rhsPenetration = 0;
    c.m_cfm = 0;
    c.m_lowerLimit = -max_impulse;
    c.m_upperLimit = max_impulse;
}

/// The speculative rule of the unilateral rows below: a row is needed once its gap (> 0: inside
/// the allowed range) could close within the step. Velocities at row set-up are already the step's
/// unconstrained prediction, so a row whose bound cannot be reached would stay at zero impulse;
/// the margin (twice the step's travel plus 0.1 rad) covers what contacts and the other rows do
/// to the speed within the solve (each skipped row saves an articulated-body pass).
inline bool speculative_row_needed(btScalar gap, btScalar speed, btScalar dt) {
    return gap <= 0 || 2 * std::abs(speed) * dt + btScalar(0.1) >= gap;
}

/// Finishes a speculative unilateral row set up with its jacobian (`rel_vel` = J v): the row's
/// axis for Bullet's bookkeeping (`direction` = +-1 times the joint's world axis), and a right-hand
/// side that lets the gap close no faster than within one step (J v >= -gap / dt) and pushes a
/// violation (gap < 0) out with Baumgarte's erp in the same velocity solve.
inline void finish_speculative_row(btMultiBodySolverConstraint& c, btScalar gap, btScalar rel_vel, const btVector3& direction,
                                   const btContactSolverInfo& info) {
    c.m_contactNormal1.setZero();
    c.m_contactNormal2.setZero();
    c.m_relpos1CrossNormal = direction;
    c.m_relpos2CrossNormal = -direction;
    btScalar velocity_error = -rel_vel, positional_error = 0;
    if (gap > 0) velocity_error -= gap / info.m_timeStep;
    else positional_error = -gap * info.m_erp / info.m_timeStep;
    c.m_rhs = (positional_error + velocity_error) * c.m_jacDiagABInv;
    c.m_rhsPenetration = 0;
}

/// A joint limit as two speculative unilateral rows (`speculative_row_needed`,
/// `finish_speculative_row`): a row exists as soon as the joint could reach its limit within the
/// step, lets the joint approach the limit no faster than closes the gap in one step
/// (J v >= -gap / dt), and pushes a violation out with Baumgarte's erp in the same velocity solve.
/// Bullet's own btMultiBodyJointLimitConstraint creates a row only once the joint is past its
/// limit, so a joint moving at omega overshoots by up to omega dt before anything pushes back (0.5
/// rad for the Ant's 0.07 kg shins at 60 rad/s and 1/120 s), and with split impulses on it drops
/// the correction of violations deeper than 0.04 rad: the Ant's joints then drift through their
/// limits and the model explodes, and BallBalance's passive hips, driven through the closed loop,
/// overshoot by 0.2 rad and the solver tears the feet from their anchors fighting back. A skipped
/// row's stored impulse is zeroed, so a warm start never carries an old one into a later activation.
///
/// `lean` (the default): rows set up by `fill_one_sided_limit_row`, the same numbers at one
/// articulated-body pass instead of two; false: Bullet's `fillMultiBodyConstraint`.
class speculative_joint_limit : public btMultiBodyJointLimitConstraint {
public:
    speculative_joint_limit(btMultiBody* body, int link, btScalar lower, btScalar upper, bool lean = true)
        : btMultiBodyJointLimitConstraint(body, link, lower, upper), lean_(lean) {}

    void createConstraintRows(btMultiBodyConstraintArray& rows, btMultiBodyJacobianData& data,
                              const btContactSolverInfo& info) override {
        if (m_numDofsFinalized != m_jacSizeBoth) finalizeMultiDof();
        const btScalar q = m_bodyA->getJointPos(m_linkA), qd = m_bodyA->getJointVel(m_linkA);
        setPosition(0, q - m_lowerBound);
        setPosition(1, m_upperBound - q);
        const btVector3 zero(0, 0, 0);
        const btVector3 axis = quatRotate(m_bodyA->getLink(m_linkA).m_cachedWorldTransform.getRotation(),
                                          m_bodyA->getLink(m_linkA).m_axes[0].m_topVec);
        for (int row = 0; row < 2; ++row) {
            const btScalar gap = getPosition(row); // > 0: inside the range
            // Far from the limit: no row, and nothing for the warm start to carry into a later activation.
            if (!speculative_row_needed(gap, qd, info.m_timeStep)) {
                internalSetAppliedImpulse(row, 0);
                continue;
            }
            btMultiBodySolverConstraint& c = rows.expandNonInitializing();
            c.m_orgConstraint = this;
            c.m_orgDofIndex = row;
            c.m_multiBodyA = m_bodyA;
            c.m_multiBodyB = m_bodyB;
            const btScalar rel_vel =
                lean_ ? fill_one_sided_limit_row(c, data, m_bodyA, m_linkA, jacobianA(row), jacobianB(row), m_maxAppliedImpulse)
                      : fillMultiBodyConstraint(c, data, jacobianA(row), jacobianB(row), zero, zero, zero, zero, 0, info, 0,
                                                m_maxAppliedImpulse);
            finish_speculative_row(c, gap, rel_vel, (row ? -1 : 1) * axis, info);
        }
    }

    /// Rows by `fill_one_sided_limit_row` (true) or Bullet's `fillMultiBodyConstraint` (false).
    void set_lean(bool lean) noexcept { lean_ = lean; }

private:
    bool lean_;
};

/// The simulation island of a multibody constraint on `link`, found through the nearest collider up
/// the chain. Bullet files a multibody constraint under the island of its link's collider, or its
/// parent link's; a joint between links without colliders (Humanoid's hip_z between two massless
/// links, ShadowHand's knuckles) gets -1 for both, and the world then never solves its rows: the
/// joint passes its limits freely and its drive does nothing.
inline int island_of(const btMultiBody* b, int link) {
    if (!b) return -1;
    while (link >= 0 && !b->getLink(link).m_collider) link = b->getParent(link);
    const btCollisionObject* c = link >= 0 ? b->getLink(link).m_collider : b->getBaseCollider();
    return c ? c->getIslandTag() : -1;
}
/// `Constraint` filed under the island `island_of` finds.
template <class Constraint>
class islanded : public Constraint {
public:
    using Constraint::Constraint;
    int getIslandIdA() const override { return island_of(this->m_bodyA, this->m_linkA); }
    int getIslandIdB() const override { return island_of(this->m_bodyB, this->m_linkB); }
};

/// Two revolute joints a and b of one multibody held to lower <= q_a - ratio q_b <= upper: a fixed
/// tendon with slack (ShadowHand's distal couplings), or a gear when lower = upper. Two
/// speculative unilateral rows on the combination, by the rule of `speculative_joint_limit` (a row
/// exists once the gap could close within the step; an approach no faster than closes it, a
/// violation pushed out with erp), set up by `fill_one_sided_limit_row` (the jacobian lives on
/// side A: +1 at a, -ratio at b). The row's impulse is a torque impulse on a, and -ratio times it
/// on b: a tendon's tension.
class speculative_joint_coupling : public btMultiBodyConstraint {
public:
    speculative_joint_coupling(btMultiBody* body, int link_a, int link_b, btScalar ratio, btScalar lower, btScalar upper)
        : btMultiBodyConstraint(body, body, link_a, link_a, 2, true, MULTIBODY_CONSTRAINT_GEAR), link_b_(link_b), ratio_(ratio),
          lower_(lower), upper_(upper) {
        m_maxAppliedImpulse = BT_LARGE_FLOAT;
    }

    void finalizeMultiDof() override {
        allocateJacobiansMultiDof();
        m_numDofsFinalized = m_jacSizeBoth;
        const int a = 6 + m_bodyA->getLink(m_linkA).m_dofOffset, b = 6 + m_bodyA->getLink(link_b_).m_dofOffset;
        for (int row = 0; row < 2; ++row) {
            const btScalar sign = row ? -1 : 1; // row 0: the lower bound (pushes e up), row 1: the upper
            btScalar* ja = jacobianA(row);
            btScalar* jb = jacobianB(row);
            for (int i = 0; i < m_jacSizeA; ++i) ja[i] = 0;
            for (int i = 0; i < m_jacSizeBoth - m_jacSizeA; ++i) jb[i] = 0;
            ja[a] = sign;
            ja[b] = -sign * ratio_;
        }
    }
    int getIslandIdA() const override { return island_of(m_bodyA, m_linkA); }
    int getIslandIdB() const override { return island_of(m_bodyA, m_linkA); }
    void debugDraw(btIDebugDraw*) override {}

    /// q_a - ratio q_b.
    [[nodiscard]] btScalar combination() const { return m_bodyA->getJointPos(m_linkA) - ratio_ * m_bodyA->getJointPos(link_b_); }
    [[nodiscard]] btScalar ratio() const noexcept { return ratio_; }
    [[nodiscard]] btScalar lower() const noexcept { return lower_; }
    [[nodiscard]] btScalar upper() const noexcept { return upper_; }

    void createConstraintRows(btMultiBodyConstraintArray& rows, btMultiBodyJacobianData& data,
                              const btContactSolverInfo& info) override {
        if (m_numDofsFinalized != m_jacSizeBoth) finalizeMultiDof();
        const btScalar e = combination();
        const btScalar ed = m_bodyA->getJointVel(m_linkA) - ratio_ * m_bodyA->getJointVel(link_b_);
        const btVector3 axis = quatRotate(m_bodyA->getLink(m_linkA).m_cachedWorldTransform.getRotation(),
                                          m_bodyA->getLink(m_linkA).m_axes[0].m_topVec);
        for (int row = 0; row < 2; ++row) {
            const btScalar gap = row ? upper_ - e : e - lower_; // > 0: inside the window
            if (!speculative_row_needed(gap, ed, info.m_timeStep)) {
                internalSetAppliedImpulse(row, 0);
                continue;
            }
            btMultiBodySolverConstraint& c = rows.expandNonInitializing();
            c.m_orgConstraint = this;
            c.m_orgDofIndex = row;
            const btScalar rel_vel = fill_one_sided_limit_row(c, data, m_bodyA, m_linkA, jacobianA(row), jacobianB(row), m_maxAppliedImpulse);
            finish_speculative_row(c, gap, rel_vel, (row ? -1 : 1) * axis, info);
        }
    }

private:
    int link_b_;
    btScalar ratio_, lower_, upper_;
};

} // namespace elemental

#pragma once
/// \file
/// What the renderer draws: a `scene_snapshot` of a Bullet collision world, taken between steps.
/// A snapshot copies each collision object's world transform (multibody links included: Bullet
/// updates their colliders' transforms at the end of every `stepSimulation`, and tasks call
/// `updateCollisionObjectWorldTransforms` after setting joints directly in a reset) and keeps a
/// pointer to its shape. Shapes belong to the world, so a snapshot may only be drawn while the
/// world that produced it is alive. Taking one costs a few hundred nanoseconds per object, so a
/// rollout can snapshot every step and render only the frames a picture needs.
///
/// Colours: an object's Bullet custom debug colour (`btCollisionObject::setCustomDebugColor`)
/// when the task set one; else multibody links take a fixed palette by kinematic depth (the
/// cartpole's cart and pole, the ant's torso, thighs and shins differ), other moving bodies the
/// next palette colours, static scenery grey.
/// Compound shapes are flattened into their children. Infinite planes become `plane`s, drawn
/// as the checker ground.
#include <elemental/render/camera.hpp>
#include <elemental/sim/bullet_world.hpp>

#include <BulletCollision/CollisionShapes/btStaticPlaneShape.h>

#include <algorithm>
#include <array>
#include <vector>

namespace elemental::render {

/// One convex piece to draw: a shape (not compound, not a plane) at a world pose.
struct drawable {
    const btCollisionShape* shape = nullptr;
    btTransform pose;
    std::array<float, 3> color{0.5f, 0.5f, 0.5f};
};

/// An infinite plane, drawn as the checker ground: points p with normal . p = offset.
struct plane {
    Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
    double offset = 0.0;
};

/// Everything needed to draw one moment of a world.
struct scene_snapshot {
    std::vector<drawable> objects;
    std::vector<plane> planes;
    aabb robot_bounds; ///< bounds of the non-static objects (all objects if every one is static)
};

namespace detail {

/// A palette that reads well on a light-grey ground and background: saturated, mid-dark.
inline std::array<float, 3> palette(int i) {
    static constexpr std::array<std::array<float, 3>, 8> colors{{{0.16f, 0.38f, 0.80f},
                                                                 {0.93f, 0.47f, 0.10f},
                                                                 {0.18f, 0.62f, 0.30f},
                                                                 {0.80f, 0.18f, 0.22f},
                                                                 {0.55f, 0.30f, 0.72f},
                                                                 {0.10f, 0.60f, 0.65f},
                                                                 {0.75f, 0.60f, 0.10f},
                                                                 {0.85f, 0.35f, 0.60f}}};
    return colors[static_cast<std::size_t>(i) % colors.size()];
}

inline Eigen::Vector3d to_eigen(const btVector3& v) { return {v.x(), v.y(), v.z()}; }

inline void add_shape(scene_snapshot& s, const btCollisionShape* shape, const btTransform& pose,
                      const std::array<float, 3>& color, bool counts_for_bounds, aabb& dynamic_box, aabb& all_box) {
    if (shape->getShapeType() == COMPOUND_SHAPE_PROXYTYPE) {
        const auto* c = static_cast<const btCompoundShape*>(shape);
        for (int i = 0; i < c->getNumChildShapes(); ++i)
            add_shape(s, c->getChildShape(i), pose * c->getChildTransform(i), color, counts_for_bounds, dynamic_box,
                      all_box);
        return;
    }
    if (shape->getShapeType() == STATIC_PLANE_PROXYTYPE) {
        const auto* p = static_cast<const btStaticPlaneShape*>(shape);
        const btVector3 n = pose.getBasis() * p->getPlaneNormal();
        const btVector3 point = pose * (p->getPlaneNormal() * p->getPlaneConstant());
        s.planes.push_back({to_eigen(n).normalized(), n.normalized().dot(point)});
        return;
    }
    s.objects.push_back({shape, pose, color});
    btVector3 lo, hi;
    shape->getAabb(pose, lo, hi);
    aabb b;
    b.extend(to_eigen(lo));
    b.extend(to_eigen(hi));
    all_box.extend(b);
    if (counts_for_bounds) dynamic_box.extend(b);
}

} // namespace detail

namespace detail {
/// Links of a multibody are coloured by kinematic depth (torso, thighs, shins; cart, pole), so
/// the robot reads as one structured thing rather than confetti. Each multibody starts its
/// colours after the previous one's.
inline int link_depth(const btMultiBody* mb, int link) {
    int d = 0;
    for (int l = link; l >= 0; l = mb->getParent(l)) ++d;
    return d;
}
} // namespace detail

/// A snapshot of every collision object of `world`, with the world transforms it has now.
inline scene_snapshot snapshot(const btCollisionWorld& world) {
    scene_snapshot s;
    const auto& objs = world.getCollisionObjectArray();
    s.objects.reserve(static_cast<std::size_t>(objs.size()));
    aabb dynamic_box, all_box;
    // Colour index per multibody: first pass finds each body's smallest collider depth.
    std::vector<std::pair<const btMultiBody*, int>> bodies; // body, palette offset - min depth
    int next_color = 0;
    for (int i = 0; i < objs.size(); ++i) {
        const auto* lc = btMultiBodyLinkCollider::upcast(objs[i]);
        if (!lc || !lc->m_multiBody) continue;
        auto it = std::find_if(bodies.begin(), bodies.end(), [&](const auto& b) { return b.first == lc->m_multiBody; });
        if (it != bodies.end()) continue;
        int lo = 1 << 20, hi = 0;
        for (int j = 0; j < objs.size(); ++j) {
            const auto* other = btMultiBodyLinkCollider::upcast(objs[j]);
            if (!other || other->m_multiBody != lc->m_multiBody) continue;
            const int d = detail::link_depth(other->m_multiBody, other->m_link);
            lo = std::min(lo, d);
            hi = std::max(hi, d);
        }
        bodies.emplace_back(lc->m_multiBody, next_color - lo);
        next_color += hi - lo + 1;
    }
    for (int i = 0; i < objs.size(); ++i) {
        const btCollisionObject* o = objs[i];
        if (o->getCollisionShape() == nullptr) continue;
        const auto* lc = btMultiBodyLinkCollider::upcast(o);
        btVector3 custom;
        std::array<float, 3> color;
        const bool is_plane = o->getCollisionShape()->getShapeType() == STATIC_PLANE_PROXYTYPE;
        if (o->getCustomDebugColor(custom)) {
            color = {static_cast<float>(custom.x()), static_cast<float>(custom.y()), static_cast<float>(custom.z())};
        } else if (lc && lc->m_multiBody) {
            const auto it = std::find_if(bodies.begin(), bodies.end(), [&](const auto& b) { return b.first == lc->m_multiBody; });
            color = detail::palette(it->second + detail::link_depth(lc->m_multiBody, lc->m_link));
        } else if (o->isStaticObject()) {
            color = {0.62f, 0.62f, 0.60f}; // scenery: tables, walls, obstacles
        } else {
            color = detail::palette(next_color++);
        }
        // Robot = multibody links and moving bodies; scenery does not widen the framing.
        const bool robot = !is_plane && (lc != nullptr || !o->isStaticObject());
        detail::add_shape(s, o->getCollisionShape(), o->getWorldTransform(), color, robot, dynamic_box, all_box);
    }
    s.robot_bounds = dynamic_box.valid() ? dynamic_box : all_box;
    return s;
}

/// A snapshot of a task World that exposes `physics()` (its `bullet_world`).
template <class World>
    requires requires(const World& w) { w.physics().dynamics(); }
scene_snapshot snapshot_of(const World& w) {
    return snapshot(w.physics().dynamics());
}

/// The union of the robot's bounds over several snapshots (what one picture has to frame).
inline aabb robot_bounds(const std::vector<scene_snapshot>& frames) {
    aabb b;
    for (const auto& f : frames) b.extend(f.robot_bounds);
    return b;
}

/// The World's `camera_hint()` when it has one, else the defaults.
template <class World>
camera_hint camera_hint_of(const World& w) {
    if constexpr (requires { { w.camera_hint() } -> std::convertible_to<camera_hint>; })
        return w.camera_hint();
    else
        return {};
}

} // namespace elemental::render

#pragma once
/// \file
/// The camera of the offscreen renderer and how it frames a robot. Eigen only (no OSMesa, no
/// Bullet), so a task header can include it to offer a `camera_hint()`:
///
///   struct my_world {
///       elemental::render::camera_hint camera_hint() const { return {.azimuth_deg = 30, .elevation_deg = 25}; }
///   };
///
/// World coordinates are z-up (gravity along -z, as every task's Bullet world). Without a hint the
/// camera looks at the robot from the -y side, slightly from above, and sits just far enough
/// back that the robot's bounding box (over every frame of the picture) fits with a margin.
#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>

namespace elemental::render {

/// An axis-aligned box; `valid()` is false until something is added.
struct aabb {
    Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
    Eigen::Vector3d hi = Eigen::Vector3d::Constant(-std::numeric_limits<double>::infinity());

    [[nodiscard]] bool valid() const noexcept { return (lo.array() <= hi.array()).all(); }
    void extend(const Eigen::Vector3d& p) {
        lo = lo.cwiseMin(p);
        hi = hi.cwiseMax(p);
    }
    void extend(const aabb& b) {
        if (!b.valid()) return;
        extend(b.lo);
        extend(b.hi);
    }
    [[nodiscard]] Eigen::Vector3d center() const { return 0.5 * (lo + hi); }
    [[nodiscard]] Eigen::Vector3d size() const { return hi - lo; }
};

/// What a task may say about its camera; every field has a default that suits a robot on the
/// ground seen from the side.
struct camera_hint {
    /// Rotation of the camera about the vertical through the target; 0 = camera on the -y side
    /// looking along +y, 90 = camera on the +x side looking along -x.
    double azimuth_deg = 0.0;
    double elevation_deg = 15.0; ///< above the horizontal, looking down at the target
    double fov_y_deg = 35.0;     ///< vertical field of view
    double margin = 0.12;        ///< fraction of the image left free around the framed box
    std::optional<Eigen::Vector3d> target; ///< look here instead of at the framed box's centre
    std::optional<double> distance;        ///< fixed distance instead of fitting the box
    /// Height of the checker ground drawn when the world has no plane of its own; default: z = 0
    /// when the robot is above it, else just below the robot.
    std::optional<double> ground_z;
};

/// A pinhole camera (z-up world).
struct camera {
    Eigen::Vector3d eye = Eigen::Vector3d(0, -5, 1);
    Eigen::Vector3d target = Eigen::Vector3d::Zero();
    Eigen::Vector3d up = Eigen::Vector3d::UnitZ();
    double fov_y_deg = 35.0;
    double z_near = 0.05;
    double z_far = 200.0;

    [[nodiscard]] Eigen::Vector3d forward() const { return (target - eye).normalized(); }
};

namespace detail {
inline constexpr double deg = 3.14159265358979323846 / 180.0;
}

/// The camera that frames `box` as `hint` asks, for an image of the given aspect (width/height).
/// For each corner of the box the distance at which it just fits the (margin-shrunk) frustum is
/// solved exactly; the camera takes the largest.
inline camera frame_box(const aabb& box, const camera_hint& hint, double aspect) {
    camera cam;
    cam.fov_y_deg = hint.fov_y_deg;
    const aabb b = box.valid() ? box : aabb{Eigen::Vector3d::Constant(-0.5), Eigen::Vector3d::Constant(0.5)};
    const Eigen::Vector3d target = hint.target.value_or(b.center());
    const double az = hint.azimuth_deg * detail::deg, el = hint.elevation_deg * detail::deg;
    // `back` points from the target to the eye.
    const Eigen::Vector3d back(std::sin(az) * std::cos(el), -std::cos(az) * std::cos(el), std::sin(el));
    const Eigen::Vector3d fwd = -back;
    Eigen::Vector3d right = fwd.cross(Eigen::Vector3d::UnitZ());
    if (right.norm() < 1e-9) right = Eigen::Vector3d::UnitX(); // looking straight down
    right.normalize();
    const Eigen::Vector3d up = right.cross(fwd).normalized();
    const double shrink = 1.0 / (1.0 + 2.0 * std::max(0.0, hint.margin));
    const double ty = std::tan(0.5 * hint.fov_y_deg * detail::deg) * shrink;
    const double tx = ty * aspect;
    double dist = 0.0, radius = 0.0;
    for (int c = 0; c < 8; ++c) {
        const Eigen::Vector3d p((c & 1) ? b.hi.x() : b.lo.x(), (c & 2) ? b.hi.y() : b.lo.y(),
                                (c & 4) ? b.hi.z() : b.lo.z());
        const Eigen::Vector3d o = p - target;
        radius = std::max(radius, o.norm());
        // The corner sits at depth (dist - o.back) in front of the eye; it fits when
        // |o.right| <= tx * depth and |o.up| <= ty * depth.
        const double toward = o.dot(back);
        dist = std::max(dist, std::abs(o.dot(right)) / tx + toward);
        dist = std::max(dist, std::abs(o.dot(up)) / ty + toward);
    }
    dist = std::max(dist, 0.2);
    if (hint.distance) dist = *hint.distance;
    cam.target = target;
    cam.eye = target + dist * back;
    cam.up = up;
    cam.z_near = std::max(0.01, 0.25 * (dist - radius));
    cam.z_far = dist + radius + 100.0;
    return cam;
}

/// Column-major 4x4 view matrix (world -> eye), as glLoadMatrixd wants it.
inline Eigen::Matrix4d view_matrix(const camera& c) {
    const Eigen::Vector3d f = c.forward();
    const Eigen::Vector3d s = f.cross(c.up).normalized();
    const Eigen::Vector3d u = s.cross(f);
    Eigen::Matrix4d m = Eigen::Matrix4d::Identity();
    m.block<1, 3>(0, 0) = s.transpose();
    m.block<1, 3>(1, 0) = u.transpose();
    m.block<1, 3>(2, 0) = -f.transpose();
    m(0, 3) = -s.dot(c.eye);
    m(1, 3) = -u.dot(c.eye);
    m(2, 3) = f.dot(c.eye);
    return m;
}

/// Column-major 4x4 perspective projection (OpenGL clip space).
inline Eigen::Matrix4d projection_matrix(const camera& c, double aspect) {
    const double f = 1.0 / std::tan(0.5 * c.fov_y_deg * detail::deg);
    Eigen::Matrix4d m = Eigen::Matrix4d::Zero();
    m(0, 0) = f / aspect;
    m(1, 1) = f;
    m(2, 2) = (c.z_far + c.z_near) / (c.z_near - c.z_far);
    m(2, 3) = 2.0 * c.z_far * c.z_near / (c.z_near - c.z_far);
    m(3, 2) = -1.0;
    return m;
}

/// Where a world point lands in an image of `width` x `height` pixels (x right, y down), or
/// nothing when it is behind the camera. Tests use it to check that the robot is in frame.
inline std::optional<Eigen::Vector2d> project(const camera& c, int width, int height, const Eigen::Vector3d& p) {
    const double aspect = static_cast<double>(width) / height;
    const Eigen::Vector4d clip = projection_matrix(c, aspect) * view_matrix(c) * p.homogeneous();
    if (clip.w() <= 0) return std::nullopt;
    const double x = clip.x() / clip.w(), y = clip.y() / clip.w();
    return Eigen::Vector2d((x + 1) * 0.5 * width, (1 - y) * 0.5 * height);
}

} // namespace elemental::render

// The offscreen renderer: camera framing, snapshots of Bullet worlds (multibody links follow the
// physics), every supported shape drawn where it is, thin parts surviving supersampling, PNG
// output that decodes back to the same pixels, identical frames for identical input.
#include <elemental/sim/vec_env.hpp>
#include <elemental/util/atomic_file.hpp>
#include <elemental/render/renderer.hpp>
#include <tasks/cartpole/cartpole.hpp>

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#include <stb/stb_image.h>
#pragma GCC diagnostic pop

#include <doctest/doctest.h>

#include <BulletCollision/CollisionShapes/btCompoundShape.h>

using namespace elemental;
using namespace elemental::render;

namespace {

/// Pixels whose coverage (alpha) is at least `min_alpha`.
int covered(const image& img, int min_alpha = 128) {
    int n = 0;
    for (std::size_t i = 3; i < img.rgba.size(); i += 4) n += img.rgba[i] >= min_alpha;
    return n;
}

/// Rotation angle about +y of a transform (the cartpole's pole angle).
double angle_about_y(const btTransform& t) {
    const btMatrix3x3& R = t.getBasis();
    return std::atan2(R[0][2], R[2][2]);
}

} // namespace

TEST_CASE("frame_box keeps every corner of the box inside the image, with the margin") {
    aabb box;
    box.extend(Eigen::Vector3d(-0.3, -0.15, 1.9));
    box.extend(Eigen::Vector3d(0.2, 0.15, 3.1));
    for (double az : {0.0, 35.0, 120.0})
        for (double aspect : {1.0, 2.0, 0.5}) {
            camera_hint h;
            h.azimuth_deg = az;
            h.elevation_deg = 25;
            const int W = static_cast<int>(400 * aspect), H = 400;
            const camera cam = frame_box(box, h, aspect);
            double min_x = 1e9, max_x = -1e9, min_y = 1e9, max_y = -1e9;
            for (int c = 0; c < 8; ++c) {
                const Eigen::Vector3d p((c & 1) ? box.hi.x() : box.lo.x(), (c & 2) ? box.hi.y() : box.lo.y(),
                                        (c & 4) ? box.hi.z() : box.lo.z());
                const auto q = project(cam, W, H, p);
                REQUIRE(q.has_value());
                min_x = std::min(min_x, q->x());
                max_x = std::max(max_x, q->x());
                min_y = std::min(min_y, q->y());
                max_y = std::max(max_y, q->y());
            }
            CHECK(min_x >= 0.05 * W);
            CHECK(max_x <= 0.95 * W);
            CHECK(min_y >= 0.05 * H);
            CHECK(max_y <= 0.95 * H);
            // Tight: the box touches the margin on at least one side.
            CHECK((min_x < 0.15 * W || max_x > 0.85 * W || min_y < 0.15 * H || max_y > 0.85 * H));
        }
}

TEST_CASE("snapshots follow the cartpole's links after reset and after steps") {
    vec_env<tasks::cartpole> env({}, {.num_envs = 1, .threads = 1, .seed = 4});
    env.reset();
    auto check = [&](const Eigen::VectorXf& obs) {
        const scene_snapshot s = snapshot_of(env.world(0));
        REQUIRE(s.objects.size() == 2);
        CHECK(s.planes.empty());
        // Object 0 is the cart (moves along x), object 1 the pole (rotates about y).
        CHECK(s.objects[0].pose.getOrigin().x() == doctest::Approx(obs[0]).epsilon(1e-4));
        CHECK(angle_about_y(s.objects[1].pose) == doctest::Approx(obs[2]).epsilon(1e-4));
        CHECK(s.robot_bounds.valid());
        CHECK(s.robot_bounds.hi.z() > 2.5); // the pole stands above the cart (rail at z = 2)
    };
    check(env.last().obs.col(0));
    Eigen::MatrixXf a = Eigen::MatrixXf::Constant(1, 1, 0.3f);
    for (int t = 0; t < 20; ++t) env.step(a);
    REQUIRE_FALSE(env.last().done[0]);
    // Bullet's stepSimulation updates multibody colliders itself: no sync call between steps.
    check(env.last().obs.col(0));
    CHECK(std::abs(env.last().obs(0, 0)) > 0.05f);
}

TEST_CASE("a cartpole frame shows cart and pole inside the image, distinct from the background") {
    vec_env<tasks::cartpole> env({}, {.num_envs = 1, .threads = 1, .seed = 1});
    env.reset();
    const scene_snapshot s = snapshot_of(env.world(0));
    renderer r(256, 256, 2);
    view v;
    v.camera = frame_box(s.robot_bounds, {}, 1.0);
    v.ground_z = default_ground_z(s.robot_bounds, {});
    const image img = r.draw(s, v);
    REQUIRE(img.width == 256);
    REQUIRE(img.height == 256);
    const int robot = covered(img);
    MESSAGE("robot pixels: " << robot);
    CHECK(robot > 256 * 256 / 20);
    // Not clipped: no robot pixel on the border.
    for (int i = 0; i < 256; ++i) {
        CHECK(img.at(i, 0)[3] == 0);
        CHECK(img.at(i, 255)[3] == 0);
        CHECK(img.at(0, i)[3] == 0);
        CHECK(img.at(255, i)[3] == 0);
    }
    // The cart (palette blue) and the pole (palette orange) each cover a visible area, and robot
    // pixels differ clearly from the background's mean colour.
    int blue = 0, orange = 0;
    double bg[3] = {0, 0, 0}, fg[3] = {0, 0, 0};
    int nbg = 0, nfg = 0;
    for (std::size_t i = 0; i < img.rgba.size(); i += 4) {
        const int R = img.rgba[i], B = img.rgba[i + 2];
        if (img.rgba[i + 3] == 255) {
            blue += B > R + 60;
            orange += R > B + 60;
            for (int k = 0; k < 3; ++k) fg[k] += img.rgba[i + k];
            ++nfg;
        } else if (img.rgba[i + 3] == 0) {
            for (int k = 0; k < 3; ++k) bg[k] += img.rgba[i + k];
            ++nbg;
        }
    }
    MESSAGE("cart pixels " << blue << ", pole pixels " << orange);
    CHECK(blue > 1500);
    CHECK(orange > 300);
    double dist = 0;
    for (int k = 0; k < 3; ++k) dist += std::pow(fg[k] / nfg - bg[k] / nbg, 2);
    CHECK(std::sqrt(dist) > 60);
    // Same input, same pixels.
    CHECK(r.draw(s, v).rgba == img.rgba);
    // The cached background follows the view: after drawing another view, a frame equals the
    // one a fresh renderer draws.
    view other = v;
    camera_hint side;
    side.azimuth_deg = 40;
    other.camera = frame_box(s.robot_bounds, side, 1.0);
    const image moved = r.draw(s, other);
    CHECK(moved.rgba != img.rgba);
    renderer fresh(256, 256, 2);
    CHECK(fresh.draw(s, other).rgba == moved.rgba);
    CHECK(r.draw(s, v).rgba == img.rgba);
    // A background is background only: no coverage left over from earlier frames.
    other.draw_robot = false;
    const image background = r.draw(s, other);
    CHECK(covered(background, 1) == 0);
}

TEST_CASE("supersampling keeps a 4 cm pole visible when the camera is far away") {
    vec_env<tasks::cartpole> env({}, {.num_envs = 1, .threads = 1, .seed = 1});
    env.reset();
    const scene_snapshot s = snapshot_of(env.world(0));
    camera_hint far;
    far.distance = 25.0; // the pole is about 0.6 output pixels wide
    view v;
    v.camera = frame_box(s.robot_bounds, far, 1.0);
    v.ground_z = default_ground_z(s.robot_bounds, far);
    // The pole's top and the cart's top in image space.
    const auto& pole = s.objects[1].pose;
    const btVector3 top = pole * btVector3(0, 0, 0.45), base = pole * btVector3(0, 0, -0.4);
    auto row_hits = [&](const image& img) {
        const auto a = project(v.camera, img.width, img.height, {top.x(), top.y(), top.z()});
        const auto b = project(v.camera, img.width, img.height, {base.x(), base.y(), base.z()});
        REQUIRE(a);
        REQUIRE(b);
        int rows = 0, hits = 0;
        for (int y = static_cast<int>(a->y()) + 1; y < static_cast<int>(b->y()); ++y) {
            ++rows;
            const double f = (y - a->y()) / (b->y() - a->y());
            const int x = static_cast<int>(std::lround(a->x() + f * (b->x() - a->x())));
            int best = 0;
            for (int dx = -1; dx <= 1; ++dx) best = std::max<int>(best, img.at(x + dx, y)[3]);
            hits += best > 0;
        }
        return std::pair{rows, hits};
    };
    // Without supersampling half of these rows miss the pole (checked by hand: 6 of 12).
    renderer r(256, 256, 3);
    const auto [rows, hits] = row_hits(r.draw(s, v));
    MESSAGE("pole rows " << rows << ", covered " << hits);
    REQUIRE(rows >= 3);
    CHECK(hits == rows);
}

TEST_CASE("every supported shape is drawn where it is, in its colour, planes become the checker ground") {
    std::vector<std::unique_ptr<btRigidBody>> keep; // outlives the world that references them
    bullet_world w;
    auto* plane = w.own(std::make_unique<btStaticPlaneShape>(btVector3(0, 0, 1), 0.0));
    w.add_static(plane, btTransform::getIdentity(), 1, 0);
    struct item {
        btCollisionShape* shape;
        btVector3 at;
        btVector3 color;
    };
    auto* compound = w.own(std::make_unique<btCompoundShape>());
    auto* child_box = w.own(std::make_unique<btBoxShape>(btVector3(0.15, 0.15, 0.15)));
    compound->addChildShape(btTransform(btQuaternion::getIdentity(), btVector3(0, 0, 0.2)), child_box);
    std::vector<item> items = {
        {w.own(std::make_unique<btBoxShape>(btVector3(0.2, 0.2, 0.2))), {-1.2, 0, 0.2}, {0.9, 0.1, 0.1}},
        {w.own(std::make_unique<btSphereShape>(0.2)), {-0.6, 0, 0.2}, {0.1, 0.8, 0.1}},
        {w.own(std::make_unique<btCapsuleShapeZ>(0.12, 0.3)), {0.0, 0, 0.3}, {0.1, 0.1, 0.9}},
        {w.own(std::make_unique<btCylinderShapeZ>(btVector3(0.15, 0.15, 0.2))), {0.6, 0, 0.2}, {0.9, 0.8, 0.1}},
        {compound, {1.2, 0, 0.0}, {0.8, 0.1, 0.8}},
    };
    std::vector<btRigidBody*> bodies;
    for (const auto& it : items) {
        // Moving (mass > 0) bodies: the robot for framing.
        btVector3 inertia(0, 0, 0);
        it.shape->calculateLocalInertia(1.0, inertia);
        btRigidBody::btRigidBodyConstructionInfo ci(1.0, nullptr, it.shape, inertia);
        ci.m_startWorldTransform = btTransform(btQuaternion::getIdentity(), it.at);
        keep.push_back(std::make_unique<btRigidBody>(ci));
        keep.back()->setCustomDebugColor(it.color);
        w.dynamics().addRigidBody(keep.back().get(), 2, 0);
        bodies.push_back(keep.back().get());
    }
    const scene_snapshot s = snapshot(w.dynamics());
    CHECK(s.planes.size() == 1);
    CHECK(s.objects.size() == items.size());
    CHECK(s.robot_bounds.lo.x() == doctest::Approx(-1.4));
    CHECK(s.robot_bounds.hi.x() == doctest::Approx(1.35));
    renderer r(320, 200, 2);
    view v;
    camera_hint h;
    h.elevation_deg = 10;
    v.camera = frame_box(s.robot_bounds, h, 320.0 / 200.0);
    const image img = r.draw(s, v);
    for (std::size_t i = 0; i < items.size(); ++i) {
        const btVector3 c = items[i].at + btVector3(0, 0, i == 4 ? 0.2 : 0.0);
        const auto p = project(v.camera, img.width, img.height, {c.x(), c.y(), c.z()});
        REQUIRE(p);
        const auto* px = img.at(static_cast<int>(p->x()), static_cast<int>(p->y()));
        CAPTURE(i);
        CHECK(px[3] == 255);
        // The lit colour keeps the hue: the dominant channels of the debug colour stay dominant.
        const btVector3 col = items[i].color;
        for (int a = 0; a < 3; ++a)
            for (int b = 0; b < 3; ++b)
                if (col[a] > col[b] + 0.5) CHECK(px[a] > px[b] + 40);
    }
    // Below the objects: ground (no coverage) with both checker shades present.
    int light = 0, dark = 0;
    for (int x = 0; x < img.width; ++x) {
        const auto* px = img.at(x, img.height - 3);
        CHECK(px[3] == 0);
        light += px[0] > 175;
        dark += px[0] < 165;
    }
    CHECK(light > 20);
    CHECK(dark > 20);
    for (auto* b : bodies) w.dynamics().removeRigidBody(b);
}

TEST_CASE("PNG encoding decodes back to the same pixels") {
    image img(37, 21);
    for (int y = 0; y < img.height; ++y)
        for (int x = 0; x < img.width; ++x) {
            auto* p = img.at(x, y);
            p[0] = static_cast<std::uint8_t>(x * 7);
            p[1] = static_cast<std::uint8_t>(y * 11);
            p[2] = static_cast<std::uint8_t>((x * y) & 0xff);
            p[3] = 255;
        }
    const std::string png = encode_png(img);
    REQUIRE(png.size() > 8);
    CHECK(png.compare(0, 8, "\x89PNG\r\n\x1a\n") == 0);
    int w = 0, h = 0, comp = 0;
    unsigned char* back = stbi_load_from_memory(reinterpret_cast<const unsigned char*>(png.data()),
                                                static_cast<int>(png.size()), &w, &h, &comp, 4);
    REQUIRE(back != nullptr);
    CHECK(w == 37);
    CHECK(h == 21);
    CHECK(comp == 3);
    CHECK(std::equal(img.rgba.begin(), img.rgba.end(), back));
    stbi_image_free(back);
    CHECK_THROWS_AS(encode_png(image{}), io_error);
}

TEST_CASE("bad renderer sizes are config errors") {
    CHECK_THROWS_WITH_AS(renderer(64, 64, 5), "[elemental.config.range] render.supersample = 5 is outside [1, 4]",
                         config_error);
    CHECK_THROWS_AS(renderer(0, 64, 1), config_error);
}

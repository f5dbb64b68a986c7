#pragma once
/// \file
/// The offscreen renderer: draws a `scene_snapshot` with legacy fixed-function OpenGL into an
/// OSMesa buffer `supersample` times larger than the output in each direction, then box-filters
/// it down. Supersampling (simple, exact, and independent of the driver's multisample support)
/// is what keeps thin parts visible: the cartpole's 4 cm pole covers a few output
/// pixels when the whole rail is in frame, and its coverage survives as a blended edge instead
/// of vanishing between samples.
///
/// Sky and ground are drawn once per view at the output resolution (they need no supersampling);
/// the robot is drawn supersampled over them, within its own footprint only.
///
/// Look: a vertical sky gradient, a checker ground (the world's planes, or one horizontal ground
/// at `view::ground_z` when the world has none) fading into the sky with distance (GL fog), one
/// directional light from above and behind the camera plus ambient. The output's alpha channel
/// is the robot's coverage, which the composer uses to superimpose frames.
///
/// One renderer owns one OSMesa context: use it from one thread at a time.
#include <elemental/render/camera.hpp>
#include <elemental/render/image.hpp>
#include <elemental/render/osmesa_context.hpp>
#include <elemental/render/scene.hpp>

#include <BulletCollision/CollisionShapes/btBoxShape.h>
#include <BulletCollision/CollisionShapes/btCapsuleShape.h>
#include <BulletCollision/CollisionShapes/btCylinderShape.h>
#include <BulletCollision/CollisionShapes/btSphereShape.h>

#include <GL/gl.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <optional>
#include <type_traits>

namespace elemental::render {

/// Colours and sizes of everything that is not the robot.
struct render_style {
    std::array<float, 3> sky_top{0.97f, 0.975f, 0.98f};
    std::array<float, 3> sky_horizon{0.84f, 0.86f, 0.88f};
    std::array<float, 3> checker_light{0.80f, 0.80f, 0.78f};
    std::array<float, 3> checker_dark{0.62f, 0.62f, 0.61f};
    double tile_size = 0.5;      ///< metres per checker square
    double ground_extent = 150.0; ///< half-size of the drawn ground (m)
    int slices = 16;             ///< tessellation of round shapes (a sphere: slices x slices/2 quads)
};

/// What to draw from where.
struct view {
    render::camera camera;
    /// Height of the horizontal ground drawn when the snapshot has no plane.
    double ground_z = 0.0;
    bool draw_robot = true; ///< false: only sky and ground (the composer's background)
};

/// The ground height a picture of `bounds` uses when the world has no plane (see camera_hint).
inline double default_ground_z(const aabb& bounds, const camera_hint& hint) {
    if (hint.ground_z) return *hint.ground_z;
    if (!bounds.valid() || bounds.lo.z() >= 0.0) return 0.0;
    return bounds.lo.z() - 0.01;
}

class renderer {
public:
    /// Output images of width x height; the GL buffer is `supersample` times larger per axis.
    renderer(int width, int height, int supersample = 2, render_style style = {})
        : width_(width), height_(height), ss_(check_supersample(supersample)), style_(style),
          ctx_(width * ss_, height * ss_) {
        init_gl();
    }

    [[nodiscard]] int width() const noexcept { return width_; }
    [[nodiscard]] int height() const noexcept { return height_; }
    [[nodiscard]] int supersample() const noexcept { return ss_; }
    [[nodiscard]] const render_style& style() const noexcept { return style_; }

    /// One frame of `s` seen as `v` says. Alpha = robot coverage.
    ///
    /// Two passes: the background (sky and ground) and the robot alone over transparent black,
    /// whose box-filtered result is the robot's premultiplied colour and coverage; the frame is
    /// robot over background. The background depends only on the view and the planes, so it is
    /// rendered once and reused while they stay the same: the frames of one picture share a
    /// camera, and each costs only its robot. (The ground therefore never hides the robot; a
    /// robot is above its ground, up to contact penetration of millimetres.)
    image draw(const scene_snapshot& s, const view& v) {
        ctx_.make_current();
        if (!background_valid_ || !same_background(s, v)) {
            render_background(s, v);
            bg_view_ = v;
            bg_planes_ = s.planes;
            background_valid_ = true;
        }
        if (!v.draw_robot) return background_;
        // The robot pass touches only the robot's footprint: clearing, rasterising, filtering
        // and compositing the rest of the frame would be work on background pixels.
        image out = background_;
        const region r = footprint(s, v);
        if (r.empty()) return out;
        setup_view(v);
        glEnable(GL_SCISSOR_TEST);
        glScissor(r.x0 * ss_, (height_ - r.y1) * ss_, (r.x1 - r.x0) * ss_, (r.y1 - r.y0) * ss_);
        glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE); // before the clear: the mask applies to it
        glClearColor(0, 0, 0, 0);
        glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
        glEnable(GL_DEPTH_TEST);
        glEnable(GL_LIGHTING);
        glEnable(GL_FOG);
        for (const auto& d : s.objects) draw_object(d);
        glDisable(GL_FOG);
        glDisable(GL_SCISSOR_TEST);
        glFinish();
        downsample_into(out, r);
        // Robot (premultiplied by its coverage) over the background.
        for (int y = r.y0; y < r.y1; ++y) {
            std::uint8_t* o = out.at(r.x0, y);
            const std::uint8_t* b = background_.at(r.x0, y);
            for (int x = r.x0; x < r.x1; ++x, o += 4, b += 4) {
                const unsigned a = o[3];
                if (a == 255) continue;
                for (int c = 0; c < 3; ++c)
                    o[c] = static_cast<std::uint8_t>(std::min(255u, o[c] + (b[c] * (255u - a) + 127u) / 255u));
            }
        }
        return out;
    }

    /// Forgets the cached background (it is also replaced whenever the view or the planes change).
    void invalidate_background() noexcept { background_valid_ = false; }

private:
    static int check_supersample(int s) {
        if (s < 1 || s > 4)
            throw config_error("elemental.config.range", "render.supersample = " + std::to_string(s) +
                                                             " is outside [1, 4]");
        return s;
    }

    /// Projection, view and light for `v`.
    void setup_view(const view& v) {
        glViewport(0, 0, ctx_.width(), ctx_.height());
        const double aspect = static_cast<double>(width_) / height_;
        glMatrixMode(GL_PROJECTION);
        const Eigen::Matrix4d P = projection_matrix(v.camera, aspect);
        glLoadMatrixd(P.data());
        glMatrixMode(GL_MODELVIEW);
        const Eigen::Matrix4d V = view_matrix(v.camera);
        glLoadMatrixd(V.data());
        // Light from above, behind and to the left of the camera (position in world coordinates,
        // w = 0: directional; set after the view matrix so it stays fixed in the world).
        const Eigen::Vector3d back = -v.camera.forward();
        const Eigen::Vector3d right = v.camera.forward().cross(v.camera.up).normalized();
        const Eigen::Vector3d l = (back * 0.8 - right * 0.5 + Eigen::Vector3d::UnitZ() * 1.5).normalized();
        const GLfloat light_pos[4] = {static_cast<GLfloat>(l.x()), static_cast<GLfloat>(l.y()),
                                      static_cast<GLfloat>(l.z()), 0.0f};
        glLightfv(GL_LIGHT0, GL_POSITION, light_pos);
        const double dist = (v.camera.target - v.camera.eye).norm();
        glFogf(GL_FOG_START, static_cast<GLfloat>(dist * 2.0));
        glFogf(GL_FOG_END, static_cast<GLfloat>(dist * 2.0 + 100.0 * style_.tile_size));
    }

    /// Sky and ground into `background_` (alpha 0 everywhere), at the output resolution: they
    /// need no supersampling (the checker is a mipmapped, linearly filtered texture, and fog fades
    /// the ground into the sky's horizon colour), and skipping it makes a new view ~3x cheaper.
    void render_background(const scene_snapshot& s, const view& v) {
        setup_view(v);
        glViewport(0, 0, width_, height_);
        glClearColor(style_.sky_horizon[0], style_.sky_horizon[1], style_.sky_horizon[2], 0.0f);
        glEnable(GL_SCISSOR_TEST);
        glScissor(0, 0, width_, height_);
        glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_TRUE); // clear alpha too: background coverage is 0
        glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
        glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_FALSE);
        glEnable(GL_DEPTH_TEST);
        glEnable(GL_LIGHTING);
        glEnable(GL_FOG);
        if (s.planes.empty()) draw_ground({Eigen::Vector3d::UnitZ(), v.ground_z}, v.camera.target);
        for (const auto& p : s.planes) draw_ground(p, v.camera.target);
        glDisable(GL_FOG);
        draw_sky();
        glDisable(GL_SCISSOR_TEST);
        glFinish();
        background_ = image(width_, height_);
        box_filter<1>(ctx_.pixels(), ctx_.width(), background_, {0, 0, width_, height_});
    }

    [[nodiscard]] bool same_background(const scene_snapshot& s, const view& v) const {
        const auto& a = bg_view_.camera;
        const auto& b = v.camera;
        if (a.eye != b.eye || a.target != b.target || a.up != b.up || a.fov_y_deg != b.fov_y_deg ||
            a.z_near != b.z_near || a.z_far != b.z_far || bg_view_.ground_z != v.ground_z ||
            bg_planes_.size() != s.planes.size())
            return false;
        for (std::size_t i = 0; i < s.planes.size(); ++i)
            if (bg_planes_[i].normal != s.planes[i].normal || bg_planes_[i].offset != s.planes[i].offset) return false;
        return true;
    }

    void init_gl() {
        glShadeModel(GL_SMOOTH);
        glEnable(GL_NORMALIZE);
        glEnable(GL_COLOR_MATERIAL);
        glColorMaterial(GL_FRONT_AND_BACK, GL_AMBIENT_AND_DIFFUSE);
        glEnable(GL_LIGHT0);
        const GLfloat ambient[4] = {0.38f, 0.38f, 0.40f, 1.0f}, diffuse[4] = {0.72f, 0.72f, 0.70f, 1.0f},
                      specular[4] = {0.25f, 0.25f, 0.25f, 1.0f}, none[4] = {0, 0, 0, 1};
        glLightModelfv(GL_LIGHT_MODEL_AMBIENT, none);
        glLightfv(GL_LIGHT0, GL_AMBIENT, ambient);
        glLightfv(GL_LIGHT0, GL_DIFFUSE, diffuse);
        glLightfv(GL_LIGHT0, GL_SPECULAR, specular);
        const GLfloat mat_spec[4] = {0.3f, 0.3f, 0.3f, 1.0f};
        glMaterialfv(GL_FRONT_AND_BACK, GL_SPECULAR, mat_spec);
        glMaterialf(GL_FRONT_AND_BACK, GL_SHININESS, 24.0f);
        const GLfloat fog[4] = {style_.sky_horizon[0], style_.sky_horizon[1], style_.sky_horizon[2], 0.0f};
        glFogi(GL_FOG_MODE, GL_LINEAR);
        glFogfv(GL_FOG_COLOR, fog);
        glHint(GL_FOG_HINT, GL_NICEST);
        make_checker_texture();
    }

    /// A 2x2-square checker with every mip level box-filtered by hand (far squares average to
    /// grey instead of shimmering).
    void make_checker_texture() {
        glGenTextures(1, &checker_);
        glBindTexture(GL_TEXTURE_2D, checker_);
        int n = 64;
        std::vector<std::uint8_t> level(static_cast<std::size_t>(n * n * 3));
        for (int y = 0; y < n; ++y)
            for (int x = 0; x < n; ++x) {
                const bool light = ((x < n / 2) != (y < n / 2));
                const auto& c = light ? style_.checker_light : style_.checker_dark;
                for (int k = 0; k < 3; ++k)
                    level[static_cast<std::size_t>((y * n + x) * 3 + k)] = static_cast<std::uint8_t>(c[static_cast<std::size_t>(k)] * 255.0f + 0.5f);
            }
        glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
        for (int lv = 0;; ++lv) {
            glTexImage2D(GL_TEXTURE_2D, lv, GL_RGB8, n, n, 0, GL_RGB, GL_UNSIGNED_BYTE, level.data());
            if (n == 1) break;
            const int m = n / 2;
            std::vector<std::uint8_t> next(static_cast<std::size_t>(m * m * 3));
            for (int y = 0; y < m; ++y)
                for (int x = 0; x < m; ++x)
                    for (int k = 0; k < 3; ++k) {
                        int sum = 0;
                        for (int dy = 0; dy < 2; ++dy)
                            for (int dx = 0; dx < 2; ++dx)
                                sum += level[static_cast<std::size_t>(((2 * y + dy) * n + 2 * x + dx) * 3 + k)];
                        next[static_cast<std::size_t>((y * m + x) * 3 + k)] = static_cast<std::uint8_t>((sum + 2) / 4);
                    }
            level.swap(next);
            n = m;
        }
        glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_REPEAT);
        glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_REPEAT);
        glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
        glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, GL_LINEAR_MIPMAP_LINEAR);
        glTexEnvi(GL_TEXTURE_ENV, GL_TEXTURE_ENV_MODE, GL_MODULATE);
        glBindTexture(GL_TEXTURE_2D, 0);
    }

    /// The sky gradient, last and at the far plane, so it shades only the pixels nothing else
    /// covered (a full-screen pass first cost ~1 ms at 1024 x 1024).
    void draw_sky() {
        glDisable(GL_LIGHTING);
        glColorMask(GL_TRUE, GL_TRUE, GL_TRUE, GL_FALSE);
        glDepthFunc(GL_LEQUAL);
        glDepthMask(GL_FALSE);
        glMatrixMode(GL_PROJECTION);
        glLoadIdentity();
        glMatrixMode(GL_MODELVIEW);
        glLoadIdentity();
        glBegin(GL_QUADS);
        glColor3f(style_.sky_horizon[0], style_.sky_horizon[1], style_.sky_horizon[2]);
        glVertex3f(-1, -1, 1);
        glVertex3f(1, -1, 1);
        glColor3f(style_.sky_top[0], style_.sky_top[1], style_.sky_top[2]);
        glVertex3f(1, 1, 1);
        glVertex3f(-1, 1, 1);
        glEnd();
        glDepthMask(GL_TRUE);
        glDepthFunc(GL_LESS);
    }

    /// The checker plane around the point of it nearest the camera's target.
    void draw_ground(const plane& p, const Eigen::Vector3d& near) {
        const Eigen::Vector3d n = p.normal.normalized();
        Eigen::Vector3d u = std::abs(n.z()) > 0.9 ? Eigen::Vector3d::UnitX() : Eigen::Vector3d::UnitZ();
        u = (u - n * n.dot(u)).normalized();
        const Eigen::Vector3d w = n.cross(u);
        const Eigen::Vector3d origin = n * p.offset; // texture origin: squares stay put as the camera moves
        const Eigen::Vector3d c = near - n * (n.dot(near) - p.offset);
        const double e = style_.ground_extent, period = 2.0 * style_.tile_size;
        glEnable(GL_TEXTURE_2D);
        glBindTexture(GL_TEXTURE_2D, checker_);
        glColor4f(1, 1, 1, 0);
        glNormal3d(n.x(), n.y(), n.z());
        // A grid of quads rather than one: per-vertex fog and lighting stay smooth.
        const int cells = 16;
        glBegin(GL_QUADS);
        for (int i = 0; i < cells; ++i)
            for (int j = 0; j < cells; ++j) {
                const double a0 = -e + 2 * e * i / cells, a1 = -e + 2 * e * (i + 1) / cells;
                const double b0 = -e + 2 * e * j / cells, b1 = -e + 2 * e * (j + 1) / cells;
                const double corners[4][2] = {{a0, b0}, {a1, b0}, {a1, b1}, {a0, b1}};
                for (const auto& k : corners) {
                    const Eigen::Vector3d q = c + u * k[0] + w * k[1];
                    const Eigen::Vector3d rel = q - origin;
                    glTexCoord2d(rel.dot(u) / period, rel.dot(w) / period);
                    glVertex3d(q.x(), q.y(), q.z());
                }
            }
        glEnd();
        glBindTexture(GL_TEXTURE_2D, 0);
        glDisable(GL_TEXTURE_2D);
    }

    void draw_object(const drawable& d) {
        glPushMatrix();
        btScalar m[16];
        d.pose.getOpenGLMatrix(m);
        if constexpr (std::is_same_v<btScalar, double>)
            glMultMatrixd(reinterpret_cast<const GLdouble*>(m));
        else
            glMultMatrixf(reinterpret_cast<const GLfloat*>(m)); // Bullet's single-precision build
        glColor4f(d.color[0], d.color[1], d.color[2], 1.0f);
        const btCollisionShape* s = d.shape;
        switch (s->getShapeType()) {
        case BOX_SHAPE_PROXYTYPE: {
            const btVector3 h = static_cast<const btBoxShape*>(s)->getHalfExtentsWithMargin();
            draw_box(h.x(), h.y(), h.z());
            break;
        }
        case SPHERE_SHAPE_PROXYTYPE:
            draw_sphere(static_cast<const btSphereShape*>(s)->getRadius(), 0.0, 2);
            break;
        case CAPSULE_SHAPE_PROXYTYPE: {
            const auto* c = static_cast<const btCapsuleShape*>(s);
            draw_capsule(c->getRadius(), c->getHalfHeight(), c->getUpAxis());
            break;
        }
        case CYLINDER_SHAPE_PROXYTYPE: {
            const auto* c = static_cast<const btCylinderShape*>(s);
            const int up = c->getUpAxis();
            const btVector3 h = c->getHalfExtentsWithMargin();
            draw_cylinder(h[up == 0 ? 1 : 0], h[up], up);
            break;
        }
        default: {
            // Any other shape: its local bounding box, so it is at least seen where it is.
            btVector3 lo, hi;
            s->getAabb(btTransform::getIdentity(), lo, hi);
            const btVector3 c = 0.5 * (lo + hi), h = 0.5 * (hi - lo);
            glTranslated(c.x(), c.y(), c.z());
            draw_box(h.x(), h.y(), h.z());
        }
        }
        glPopMatrix();
    }

    static void draw_box(double hx, double hy, double hz) {
        glBegin(GL_QUADS);
        const double n[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
        for (const auto& f : n) {
            glNormal3d(f[0], f[1], f[2]);
            // Two axes spanning the face, ordered so the quad winds counter-clockwise outside.
            const int a = f[0] != 0 ? 0 : (f[1] != 0 ? 1 : 2);
            const int b = (a + 1) % 3, c = (a + 2) % 3;
            const double sgn = f[a];
            const double h[3] = {hx, hy, hz};
            const double corners[4][2] = {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}};
            for (int k = 0; k < 4; ++k) {
                const int kk = sgn > 0 ? k : 3 - k;
                double p[3];
                p[a] = sgn * h[a];
                p[b] = corners[kk][0] * h[b];
                p[c] = corners[kk][1] * h[c];
                glVertex3dv(p);
            }
        }
        glEnd();
    }

    /// Maps (x, y, z) with z along the shape's axis to the shape's frame with axis `up`.
    static void vertex_axis(double x, double y, double z, int up, bool normal) {
        double p[3];
        p[up] = z;
        p[(up + 1) % 3] = x;
        p[(up + 2) % 3] = y;
        if (normal) glNormal3dv(p);
        else glVertex3dv(p);
    }

    void draw_cylinder(double r, double half, int up) const {
        const int n = style_.slices;
        glBegin(GL_QUAD_STRIP);
        for (int i = 0; i <= n; ++i) {
            const double a = 2 * M_PI * i / n, x = std::cos(a), y = std::sin(a);
            vertex_axis(x, y, 0, up, true);
            vertex_axis(r * x, r * y, half, up, false);
            vertex_axis(r * x, r * y, -half, up, false);
        }
        glEnd();
        for (int side = -1; side <= 1; side += 2) {
            glBegin(GL_TRIANGLE_FAN);
            vertex_axis(0, 0, side, up, true);
            vertex_axis(0, 0, side * half, up, false);
            for (int i = 0; i <= n; ++i) {
                const double a = 2 * M_PI * i / n * side;
                vertex_axis(r * std::cos(a), r * std::sin(a), side * half, up, false);
            }
            glEnd();
        }
    }

    /// A sphere of radius r centred at `shift` along axis `up`; `part` = 0 whole, 1 upper half,
    /// -1 lower half (capsule ends).
    void draw_sphere(double r, double shift, int up, int part = 0) const {
        const int slices = style_.slices, stacks = style_.slices / 2;
        const int s0 = part == 1 ? stacks / 2 : 0, s1 = part == -1 ? stacks / 2 : stacks;
        for (int i = s0; i < s1; ++i) {
            const double t0 = M_PI * i / stacks - M_PI / 2, t1 = M_PI * (i + 1) / stacks - M_PI / 2;
            glBegin(GL_QUAD_STRIP);
            for (int j = 0; j <= slices; ++j) {
                const double a = 2 * M_PI * j / slices;
                for (double t : {t1, t0}) {
                    const double x = std::cos(t) * std::cos(a), y = std::cos(t) * std::sin(a), z = std::sin(t);
                    vertex_axis(x, y, z, up, true);
                    vertex_axis(r * x, r * y, r * z + shift, up, false);
                }
            }
            glEnd();
        }
    }

    void draw_capsule(double r, double half, int up) const {
        const int n = style_.slices;
        glBegin(GL_QUAD_STRIP);
        for (int i = 0; i <= n; ++i) {
            const double a = 2 * M_PI * i / n, x = std::cos(a), y = std::sin(a);
            vertex_axis(x, y, 0, up, true);
            vertex_axis(r * x, r * y, half, up, false);
            vertex_axis(r * x, r * y, -half, up, false);
        }
        glEnd();
        draw_sphere(r, half, up, 1);
        draw_sphere(r, -half, up, -1);
    }

    /// Box-filters the supersampled buffer to the output size and flips it top row first.
    /// Output pixels [x0, x1) x [y0, y1) (y down), the part of a frame a pass touched.
    struct region {
        int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
        [[nodiscard]] bool empty() const noexcept { return x1 <= x0 || y1 <= y0; }
    };

    void downsample_into(image& out, const region& r) const {
        switch (ss_) {
        case 1: box_filter<1>(ctx_.pixels(), ctx_.width(), out, r); break;
        case 2: box_filter<2>(ctx_.pixels(), ctx_.width(), out, r); break;
        case 3: box_filter<3>(ctx_.pixels(), ctx_.width(), out, r); break;
        default: box_filter<4>(ctx_.pixels(), ctx_.width(), out, r); break;
        }
    }

    /// S is a template parameter so the S x S loops unroll and the division becomes a multiply
    /// (a runtime S made this 4x slower: 2.7 ms instead of 0.7 ms at 1024 -> 512).
    template <int S>
    static void box_filter(const std::uint8_t* src, int src_width, image& out, const region& r) {
        constexpr unsigned area = S * S;
        const std::size_t stride = static_cast<std::size_t>(src_width) * 4;
        for (int y = r.y0; y < r.y1; ++y) {
            const std::size_t sy = static_cast<std::size_t>(out.height - 1 - y) * S; // GL rows run bottom to top
            const std::uint8_t* rows[S];
            for (int dy = 0; dy < S; ++dy) rows[dy] = src + (sy + static_cast<std::size_t>(dy)) * stride;
            std::uint8_t* d = out.at(0, y);
            for (int x = r.x0; x < r.x1; ++x)
                for (int c = 0; c < 4; ++c) {
                    unsigned acc = 0;
                    for (int dy = 0; dy < S; ++dy)
                        for (int dx = 0; dx < S; ++dx) acc += rows[dy][(x * S + dx) * 4 + c];
                    d[x * 4 + c] = static_cast<std::uint8_t>((acc + area / 2) / area);
                }
        }
    }

    /// Where the objects of `s` can land in the output (their bounds projected, plus a pixel);
    /// the whole frame when a bound reaches behind the camera.
    [[nodiscard]] region footprint(const scene_snapshot& s, const view& v) const {
        aabb all;
        for (const auto& d : s.objects) {
            btVector3 lo, hi;
            d.shape->getAabb(d.pose, lo, hi);
            all.extend(detail::to_eigen(lo));
            all.extend(detail::to_eigen(hi));
        }
        if (!all.valid()) return {};
        double x0 = 1e30, y0 = 1e30, x1 = -1e30, y1 = -1e30;
        for (int c = 0; c < 8; ++c) {
            const Eigen::Vector3d p((c & 1) ? all.hi.x() : all.lo.x(), (c & 2) ? all.hi.y() : all.lo.y(),
                                    (c & 4) ? all.hi.z() : all.lo.z());
            const Eigen::Vector3d rel = p - v.camera.eye;
            if (rel.dot(v.camera.forward()) <= v.camera.z_near) return {0, 0, width_, height_};
            const auto q = project(v.camera, width_, height_, p);
            if (!q) return {0, 0, width_, height_};
            x0 = std::min(x0, q->x());
            y0 = std::min(y0, q->y());
            x1 = std::max(x1, q->x());
            y1 = std::max(y1, q->y());
        }
        region r;
        r.x0 = std::clamp(static_cast<int>(std::floor(x0)) - 2, 0, width_);
        r.y0 = std::clamp(static_cast<int>(std::floor(y0)) - 2, 0, height_);
        r.x1 = std::clamp(static_cast<int>(std::ceil(x1)) + 2, 0, width_);
        r.y1 = std::clamp(static_cast<int>(std::ceil(y1)) + 2, 0, height_);
        return r;
    }

    int width_, height_, ss_;
    render_style style_;
    osmesa_context ctx_;
    GLuint checker_ = 0;
    image background_;
    view bg_view_;
    std::vector<plane> bg_planes_;
    bool background_valid_ = false;
};

} // namespace elemental::render

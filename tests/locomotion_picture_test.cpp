// The superimposed pictures of the locomotion tasks, as `elemental demos` writes them: the robot
// fills at least a quarter of the picture's height (measured on the PNG the command writes: the
// rows that hold robot pixels, i.e. saturated or dark pixels, which the grey checker ground and
// the pale sky never are), and the window still shows several poses along the direction of travel
// (the robot pixels span clearly more width than one pose's height).
#include <elemental/util/atomic_file.hpp>

#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wunused-function"
#pragma GCC diagnostic ignored "-Wsign-compare"
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#include <stb/stb_image.h>
#pragma GCC diagnostic pop

#include <doctest/doctest.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <unistd.h>
#include <vector>

namespace fs = std::filesystem;

namespace {

const std::string cli = ELEMENTAL_CLI_PATH;

struct robot_extent {
    int width = 0, height = 0, rows = 0, pixels = 0;
};

/// Rows and columns of `png` that hold at least 3 robot pixels: saturated (max - min channel >
/// 40; the checker ground and the sky are grey, within 10) or dark (max channel < 80). The
/// faintest, earliest poses (opacity 1/4) fall below the threshold and are not counted.
robot_extent measure(const fs::path& png) {
    int w = 0, h = 0, comp = 0;
    unsigned char* px = stbi_load(png.c_str(), &w, &h, &comp, 3);
    REQUIRE(px != nullptr);
    std::vector<int> per_row(static_cast<std::size_t>(h)), per_col(static_cast<std::size_t>(w));
    robot_extent e;
    e.rows = h;
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            const unsigned char* p = px + 3 * (y * w + x);
            const int hi = std::max({p[0], p[1], p[2]}), lo = std::min({p[0], p[1], p[2]});
            if (hi - lo > 40 || hi < 80) {
                ++per_row[static_cast<std::size_t>(y)];
                ++per_col[static_cast<std::size_t>(x)];
                ++e.pixels;
            }
        }
    stbi_image_free(px);
    auto extent = [](const std::vector<int>& v) {
        int first = -1, last = -1;
        for (int i = 0; i < static_cast<int>(v.size()); ++i)
            if (v[static_cast<std::size_t>(i)] >= 3) {
                if (first < 0) first = i;
                last = i;
            }
        return first < 0 ? 0 : last - first + 1;
    };
    e.height = extent(per_row);
    e.width = extent(per_col);
    return e;
}

/// The picture `elemental demos --task T ARGS` writes (seed 1, the committed expert).
robot_extent picture_of(const std::string& task, const std::string& args) {
    const fs::path out = fs::temp_directory_path() / ("elemental_locomotion_picture_" + std::to_string(::getpid()) + "_" + task);
    fs::remove_all(out);
    fs::create_directories(out);
    const std::string cmd = cli + " demos --task " + task + " --out " + out.string() + " " + args + " --no-random-demo > " +
                            (out / "log.txt").string() + " 2>&1";
    INFO(cmd);
    const int rc = std::system(cmd.c_str());
    INFO(elemental::read_file(out / "log.txt"));
    REQUIRE(rc == 0);
    REQUIRE(fs::exists(out / "visual_demo.png"));
    const robot_extent e = measure(out / "visual_demo.png");
    fs::remove_all(out);
    return e;
}

} // namespace

TEST_CASE("Ant's superimposed expert picture: the ant fills at least a quarter of the height, several poses wide") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    // The command that made tasks/ant/visual_demo.png.
    const robot_extent e = picture_of("ant", "");
    MESSAGE("ant picture: robot pixels span " << e.height << " of " << e.rows << " rows, " << e.width << " columns");
    CHECK(e.height >= e.rows / 4);
    CHECK(e.width > e.height); // poses side by side along the path, not one pose alone
}

TEST_CASE("Anymal's superimposed expert picture: the robot fills at least a quarter of the height") {
    REQUIRE_MESSAGE(!cli.empty(), "the elemental command is built with the tests");
    // The command that made tasks/anymal/visual_demo.png (its demonstration 2 runs the full
    // 2500 steps; demonstrations 0 and 1 are the same with -n 3 as with the default 5).
    const robot_extent e = picture_of("anymal", "-n 3 --picture-of 2");
    MESSAGE("anymal picture: robot pixels span " << e.height << " of " << e.rows << " rows, " << e.width << " columns");
    CHECK(e.height >= e.rows / 4);
}

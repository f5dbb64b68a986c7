// The report of a (toy) run renders in a real headless Chromium: the screenshot is not blank.
#include "toy_problem.hpp"

#include <elemental/report/html.hpp>

#include <doctest/doctest.h>

#include <stb/stb_image.h>

#include <cstdlib>
#include <sys/wait.h>

using namespace elemental;
using namespace elemental::toy;

namespace {
/// The toy loop's run, with its summary written by the library's one writer.
void run_and_summarise(toy_loop& loop, const std::filesystem::path& dir) {
    const protocol_result r = loop.run();
    run_summary s;
    s.task = "point";
    s.method = "elemental";
    s.success_name = "mean episode length";
    s.selection = "demo_match";
    s.iterations = r.iterations;
    s.best = r.best;
    s.env_steps = s.candidate_env_steps();
    write_summary(run_dir(dir), s, "toy run");
}

std::string chromium() {
    for (const char* p : {"/usr/bin/chromium", "/usr/bin/chromium-browser", "/usr/bin/google-chrome"})
        if (std::filesystem::exists(p)) return p;
    return {};
}
} // namespace

TEST_CASE("report: self-contained HTML with the run's parts") {
    const auto dir = temp_dir("report_html");
    loop_config cfg;
    cfg.iterations = 1;
    cfg.samples = 3;
    cfg.train_envs = 2;
    cfg.eval_envs = 2;
    cfg.irl.iterations = 2;
    auto loop = make_loop(dir, cfg);
    run_and_summarise(loop, dir);
    const std::string html = render_report(dir);
    CHECK(html.find("<svg") != std::string::npos);
    CHECK(html.find("Code execution rate") != std::string::npos);
    CHECK(html.find("reward weights theta") != std::string::npos);
    CHECK(html.find("near_plus") != std::string::npos);
    CHECK(html.find("'bad' was not declared") != std::string::npos);  // the failed attempt's diagnostic
    // Nothing to fetch: no external URL in src or href.
    CHECK(html.find("src='http") == std::string::npos);
    CHECK(html.find("href='http") == std::string::npos);
    CHECK_THROWS_WITH(render_report(dir / "nope"), doctest::Contains("[elemental.report.no_summary]"));
    std::filesystem::remove_all(dir);
}

TEST_CASE("report: renders in headless Chromium (screenshot not blank)") {
    const std::string browser = chromium();
    REQUIRE_MESSAGE(!browser.empty(), "chromium is installed by scripts/install-deps.sh");
    const auto dir = temp_dir("report_browser");
    loop_config cfg;
    cfg.iterations = 1;
    cfg.samples = 2;
    cfg.train_envs = 2;
    cfg.eval_envs = 2;
    cfg.irl.iterations = 3;
    auto loop = make_loop(dir, cfg);
    run_and_summarise(loop, dir);
    write_file_atomic(dir / "report.html", render_report(dir));
    const auto shot = dir / "shot.png";
    const std::string cmd = browser +
                            " --headless --no-sandbox --disable-gpu --disable-quic --no-first-run"
                            " --disable-background-networking --disable-component-update --disable-sync"
                            " --user-data-dir=" + (dir / "profile").string() +
                            " --window-size=1200,1600 --screenshot=" + shot.string() + " file://" +
                            (dir / "report.html").string() + " > " + (dir / "chromium.log").string() + " 2>&1";
    const int rc = std::system(cmd.c_str());
    CHECK(WIFEXITED(rc));
    REQUIRE(std::filesystem::exists(shot));
    int w = 0, h = 0, c = 0;
    unsigned char* px = stbi_load(shot.c_str(), &w, &h, &c, 3);
    REQUIRE(px != nullptr);
    CHECK(w == 1200);
    long dark = 0, coloured = 0;
    for (long i = 0; i < static_cast<long>(w) * h; ++i) {
        const int r = px[3 * i], g = px[3 * i + 1], b = px[3 * i + 2];
        if (r + g + b < 200) ++dark;                                   // text
        if (std::abs(r - g) > 60 || std::abs(g - b) > 60) ++coloured;   // chart lines
    }
    stbi_image_free(px);
    MESSAGE("dark pixels " << dark << ", coloured pixels " << coloured << " of " << w * h);
    CHECK(dark > 2000);
    CHECK(coloured > 500);
    std::filesystem::remove_all(dir);
}

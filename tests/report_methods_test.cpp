// `elemental report` on the run directories the real command makes, for every method of
// `elemental run --method` (smoke budget on Cartpole): the report is written, names the method
// and what wrote the features, and shows the result the summary holds. This is the test the
// report lacked when it read a summary shape the main job never wrote.
#include <elemental/run/summary.hpp>
#include <elemental/util/atomic_file.hpp>

#include <doctest/doctest.h>

#include <cstdlib>
#include <filesystem>
#include <string>
#include <unistd.h>

namespace fs = std::filesystem;
using namespace elemental;

namespace {

/// The command under test: the build's, or ELEMENTAL_TEST_CLI (e.g. an older build, to see
/// this test fail on it).
const std::string cli = [] {
    const char* p = std::getenv("ELEMENTAL_TEST_CLI");
    return std::string(p != nullptr && *p != 0 ? p : ELEMENTAL_CLI_PATH);
}();

fs::path scratch(const std::string& name) {
    auto p = fs::temp_directory_path() / ("elemental_report_methods_" + std::to_string(::getpid()) + "_" + name);
    fs::remove_all(p);
    fs::create_directories(p);
    return p;
}

int sh(const std::string& cmd, const fs::path& log) {
    return std::system((cmd + " > '" + log.string() + "' 2>&1").c_str());
}

} // namespace

TEST_CASE("elemental report works on the output of every method") {
    REQUIRE_FALSE(cli.empty());
    const fs::path root = scratch("all");
    const std::string jit = "XDG_CACHE_HOME='" + (root / "cache").string() + "' ";
    for (const char* method : {"random", "bc", "irl", "eureka", "gt", "elemental"}) {
        CAPTURE(method);
        const fs::path dir = root / method;
        const fs::path log = root / (std::string(method) + ".log");
        const std::string run = jit + cli + " run --task cartpole --method " + method +
                                " --iterations 1 --samples 2 --irl-iterations 1 --policy-epochs 2 --seed 3 --out '" +
                                dir.string() + "'";
        const int rc = sh(run, log);
        CAPTURE(read_file(log));
        REQUIRE(rc == 0);
        const run_summary s = run_summary::load(run_dir(dir));
        CHECK(s.method == method);
        CHECK(s.task == "cartpole");
        REQUIRE(s.best.has_value());
        REQUIRE(s.best->eval.has_value());

        const fs::path rlog = root / (std::string(method) + "_report.log");
        const int rrc = sh(cli + " report '" + dir.string() + "'", rlog);
        CAPTURE(read_file(rlog));
        REQUIRE(rrc == 0);
        const std::string html = read_file(dir / "report.html");
        CHECK(html.find("Method <b>" + std::string(method) + "</b>") != std::string::npos);
        CHECK(html.find("written by:") != std::string::npos);
        CHECK(html.find("VLM usage") != std::string::npos);
        CHECK(html.find("data:image/png;base64,") != std::string::npos);  // the demonstration picture
        const std::string m = method;
        // What wrote the features or the reward, in the report and in summary.md (printed by
        // `elemental run`) alike; "not a language model" only where that is so.
        const std::string md = read_file(dir / "summary.md");
        CAPTURE(md);
        const std::string origin = m == "irl"                  ? "Features written by: raw observations"
                                   : m == "gt"                 ? "Reward written by: the task's own reward"
                                   : m == "random" || m == "bc" ? "Reward written by: nothing: this method learns no reward"
                                   : m == "eureka"             ? "Rewards written by: offline, the offline engineer"
                                                               : "Features written by: offline, the offline engineer";
        CHECK(html.find(origin) != std::string::npos);
        CHECK(md.find(origin) != std::string::npos);
        if (m == "elemental" || m == "eureka") {
            CHECK(html.find("not a language model") != std::string::npos);  // the offline engineer says so
            CHECK(md.find("not a language model") != std::string::npos);
            CHECK(html.find("Code execution rate") != std::string::npos);
            CHECK(s.vlm.calls() > 0);
        } else {
            CHECK(html.find("not a language model") == std::string::npos);  // only where that is so
            CHECK(md.find("not a language model") == std::string::npos);
        }
    }
    fs::remove_all(root);
}

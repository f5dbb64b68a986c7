// A task added by following only README's "Add your own task": tests/tasks/pendulum/ (a folder),
// one line in a task list (tests/tasks/all.hpp), its own demonstrations (a linear controller via
// `elemental demos --policy linear:...`) given with `--demos`, no committed expert. The command
// built with that list (elemental_test_tasks) runs `elemental run` and `elemental report` on it.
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
const std::string cli = ELEMENTAL_TEST_TASKS_CLI_PATH;

int sh(const std::string& cmd, const fs::path& log) { return std::system((cmd + " > '" + log.string() + "' 2>&1").c_str()); }
} // namespace

TEST_CASE("a task added as the README says runs elemental run and elemental report on its own demonstrations") {
    REQUIRE_FALSE(cli.empty());
    const fs::path root = fs::temp_directory_path() / ("elemental_custom_task_" + std::to_string(::getpid()));
    fs::remove_all(root);
    fs::create_directories(root);
    const std::string env = "XDG_CACHE_HOME='" + (root / "cache").string() + "' ";
    const fs::path log = root / "log.txt";

    REQUIRE(sh(cli + " tasks -v", log) == 0);
    CHECK(read_file(log).find("pendulum  obs 2  act 1") != std::string::npos);

    // Without demonstrations and without an expert: one clear line that says how to give them.
    CHECK(sh(env + cli + " run --task pendulum --out '" + (root / "no_demos").string() + "'", log) != 0);
    CHECK(read_file(log).find("give your own with --demos DIR") != std::string::npos);

    // The user's demonstrations: a hand-written controller, a = clamp(-2 angle - 0.5 velocity).
    const fs::path demos = root / "my_demos";
    REQUIRE(sh(cli + " demos --task pendulum --policy linear:-2,-0.5 --num 5 --out '" + demos.string() + "'", log) == 0);
    CAPTURE(read_file(log));
    REQUIRE(fs::exists(demos / "visual_demo.png"));

    const fs::path run = root / "run";
    const int rc = sh(env + cli + " run --task pendulum --demos '" + demos.string() + "' --demo-picture '" +
                          (demos / "visual_demo.png").string() +
                          "' --iterations 1 --samples 2 --irl-iterations 2 --policy-epochs 5 --out '" + run.string() + "'",
                      log);
    CAPTURE(read_file(log));
    REQUIRE(rc == 0);
    const run_summary s = run_summary::load(run_dir(run));
    CHECK(s.task == "pendulum");
    CHECK(s.demo_success == doctest::Approx(199.0));  // the controller holds the pole for the whole episode
    REQUIRE(s.best.has_value());
    CHECK(s.best->eval->episode_length > 0);
    const json cfg = read_json_file(run / "config.json");
    CHECK(cfg["run"]["demos"] == demos.string());  // recorded: a resume or a replay finds them
    CHECK(read_file(run / "demo.png") == read_file(demos / "visual_demo.png"));

    REQUIRE(sh(cli + " report '" + run.string() + "'", log) == 0);
    const std::string html = read_file(run / "report.html");
    CHECK(html.find("elemental run: pendulum") != std::string::npos);
    CHECK(html.find("data:image/png;base64,") != std::string::npos);

    // A picture that is not a PNG is refused with one line.
    write_file_atomic(root / "not.png", "hello");
    CHECK(sh(env + cli + " run --task pendulum --demos '" + demos.string() + "' --demo-picture '" + (root / "not.png").string() +
                 "' --out '" + (root / "bad_picture").string() + "'",
             log) != 0);
    CHECK(read_file(log).find("[elemental.io.demo_picture]") != std::string::npos);
    fs::remove_all(root);
}

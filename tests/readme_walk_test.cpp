// The README walked: its own commands, in order, in a fresh directory, so that a README step that
// breaks fails CI. The rules (README.md, "This README is a test"):
//   - every line of a ```sh block is split at `&&`; each piece that starts with `./build/elemental`
//     is a step (the rest: installing, configuring and building, is what ctest already did);
//   - a step that asks a real model (`--vlm openai...`) is skipped: CI has none;
//   - `run` steps get the smoke budget --iterations 1 --samples 1 --irl-iterations 1
//     --policy-epochs 2 and `train` steps --epochs 2 (a value the README gives is replaced);
//   - a ```cpp block right under `<!-- readme-walk: save as NAME -->` is saved as NAME first;
//   - the directory holds `build/elemental` (the built command) and `tasks/` (the source tree's),
//     so paths read as written;
//   - every step must exit 0; after each one, `elemental report` must work on every run
//     directory (one with a summary.json) it wrote; the page of a README `report` step is
//     screenshotted in headless Chromium and must not be blank.
#include <elemental/util/atomic_file.hpp>

#include <doctest/doctest.h>

#include <stb/stb_image.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <sys/wait.h>
#include <unistd.h>
#include <vector>

namespace fs = std::filesystem;

namespace {

/// The command under test: the build's, or ELEMENTAL_TEST_CLI (to walk the README with another
/// binary, e.g. an older build).
std::string cli() {
    if (const char* p = std::getenv("ELEMENTAL_TEST_CLI"); p != nullptr && *p != 0) return p;
    return ELEMENTAL_CLI_PATH;
}

/// The README walked: this tree's, or ELEMENTAL_TEST_README (to walk an edited copy).
std::string readme() {
    if (const char* p = std::getenv("ELEMENTAL_TEST_README"); p != nullptr && *p != 0) return p;
    return std::string(ELEMENTAL_SOURCE_DIR) + "/README.md";
}

std::string trim(std::string s) {
    const auto b = s.find_first_not_of(" \t\r");
    if (b == std::string::npos) return {};
    const auto e = s.find_last_not_of(" \t\r");
    return s.substr(b, e - b + 1);
}

std::vector<std::string> words(const std::string& s) {
    std::istringstream in(s);
    std::vector<std::string> w;
    for (std::string x; in >> x;) w.push_back(x);
    return w;
}

/// One thing the walk does: save a file, or run a step (`line`: where the README has it).
struct action {
    enum class kind { save, step } what = kind::step;
    std::string text;  ///< the step's command, or the file's content
    std::string name;  ///< the file's name
    int line = 0;
};

/// The README's actions in order, by the rules above; `skipped` gets the steps left out.
std::vector<action> read_actions(const fs::path& readme, std::vector<std::string>& skipped) {
    std::ifstream in(readme);
    REQUIRE_MESSAGE(in.good(), "cannot read " << readme.string());
    std::vector<action> out;
    std::string line, info, block, save_as, last_text;
    bool in_block = false;
    int n = 0, block_line = 0;
    while (std::getline(in, line)) {
        ++n;
        const std::string t = trim(line);
        if (!in_block && t.rfind("```", 0) == 0) {
            in_block = true;
            info = trim(t.substr(3));
            block.clear();
            block_line = n + 1;
            const std::string marker = "<!-- readme-walk: save as ";
            save_as.clear();
            if (last_text.rfind(marker, 0) == 0) {
                save_as = last_text.substr(marker.size());
                save_as = trim(save_as.substr(0, save_as.find("-->")));
            }
            continue;
        }
        if (in_block && t == "```") {
            in_block = false;
            if (info == "cpp" && !save_as.empty()) out.push_back({action::kind::save, block, save_as, block_line});
            last_text.clear();
            continue;
        }
        if (in_block) {
            block += line + "\n";
            if (info != "sh") continue;
            std::string cmd = t;
            if (cmd.rfind("#", 0) == 0) continue;
            if (const auto c = cmd.find(" #"); c != std::string::npos) cmd = cmd.substr(0, c);
            for (std::size_t b = 0; b <= cmd.size();) {
                auto e = cmd.find("&&", b);
                if (e == std::string::npos) e = cmd.size();
                const std::string piece = trim(cmd.substr(b, e - b));
                b = e + 2;
                if (piece.rfind("./build/elemental ", 0) != 0) continue;
                if (piece.find("--vlm openai") != std::string::npos) {
                    skipped.push_back(piece);
                    continue;
                }
                out.push_back({action::kind::step, piece, {}, n});
            }
            continue;
        }
        if (!t.empty()) last_text = t;
    }
    return out;
}

/// The step with the smoke budget: each flag set to its value, replacing one the README gives.
std::string with_budget(const std::string& step) {
    std::vector<std::string> w = words(step);
    std::vector<std::pair<std::string, std::string>> budget;
    if (w.size() > 1 && w[1] == "run")
        budget = {{"--iterations", "1"}, {"--samples", "1"}, {"--irl-iterations", "1"}, {"--policy-epochs", "2"}};
    if (w.size() > 1 && w[1] == "train") budget = {{"--epochs", "2"}};
    for (const auto& [flag, value] : budget) {
        bool found = false;
        for (std::size_t i = 0; i + 1 < w.size(); ++i)
            if (w[i] == flag) {
                w[i + 1] = value;
                found = true;
            }
        if (!found) {
            w.push_back(flag);
            w.push_back(value);
        }
    }
    std::string s;
    for (const auto& x : w) s += (s.empty() ? "" : " ") + x;
    return s;
}

int sh(const std::string& cmd) {
    const int rc = std::system(cmd.c_str());
    return WIFEXITED(rc) ? WEXITSTATUS(rc) : 128 + WTERMSIG(rc);
}

/// Run directories (holding a summary.json) under `root`, at most three levels down.
std::set<fs::path> run_dirs(const fs::path& root) {
    std::set<fs::path> out;
    for (auto it = fs::recursive_directory_iterator(root, fs::directory_options::skip_permission_denied);
         it != fs::recursive_directory_iterator(); ++it) {
        if (it->is_symlink()) {
            it.disable_recursion_pending();
            continue;
        }
        if (it.depth() > 2) it.disable_recursion_pending();
        if (it->is_directory() && fs::exists(it->path() / "summary.json")) {
            out.insert(it->path());
            it.disable_recursion_pending();  // iter_<i>/summary.json is an iteration's, not a run's
        }
    }
    return out;
}

std::string chromium() {
    for (const char* p : {"/usr/bin/chromium", "/usr/bin/chromium-browser", "/usr/bin/google-chrome"})
        if (fs::exists(p)) return p;
    return {};
}

/// Non-white pixels of a headless Chromium screenshot of `page`.
long non_white_pixels(const fs::path& page, const fs::path& work) {
    const std::string browser = chromium();
    REQUIRE_MESSAGE(!browser.empty(), "chromium is installed by scripts/install-deps.sh");
    const fs::path shot = work / "screenshot.png";
    fs::remove(shot);
    const std::string cmd = browser +
                            " --headless --no-sandbox --disable-gpu --disable-quic --no-first-run"
                            " --disable-background-networking --disable-component-update --disable-sync"
                            " --user-data-dir='" + (work / "chromium_profile").string() +
                            "' --window-size=1200,1600 --screenshot='" + shot.string() + "' 'file://" + fs::absolute(page).string() +
                            "' > '" + (work / "chromium.log").string() + "' 2>&1";
    sh(cmd);
    REQUIRE_MESSAGE(fs::exists(shot), elemental::read_file(work / "chromium.log"));
    int w = 0, h = 0, c = 0;
    unsigned char* px = stbi_load(shot.c_str(), &w, &h, &c, 3);
    REQUIRE(px != nullptr);
    long non_white = 0;
    for (long i = 0; i < static_cast<long>(w) * h; ++i)
        if (px[3 * i] + px[3 * i + 1] + px[3 * i + 2] < 3 * 235) ++non_white;
    stbi_image_free(px);
    return non_white;
}

} // namespace

TEST_CASE("the README's commands, in order, in a fresh directory, at a smoke budget") {
    const std::string bin = cli();
    REQUIRE_MESSAGE(!bin.empty(), "the elemental command is built with the tests");
    std::vector<std::string> skipped;
    const std::vector<action> actions = read_actions(readme(), skipped);
    for (const auto& s : skipped) MESSAGE("skipped (needs a real model): " << s);

    // The walk covers what a reader is told to do; a README that lost one of these fails here.
    std::set<std::string> kinds;
    for (const auto& a : actions)
        if (a.what == action::kind::step) {
            const auto w = words(a.text);
            kinds.insert(w.size() > 1 ? w[1] : "");
        }
    for (const std::string k : {"run", "report", "train", "eval", "demos", "features"}) {
        CAPTURE(k);
        CHECK(kinds.count(k) == 1);
    }

    const fs::path work = fs::temp_directory_path() / ("elemental_readme_walk_" + std::to_string(::getpid()));
    fs::remove_all(work);
    fs::create_directories(work / "build");
    fs::create_symlink(fs::absolute(bin), work / "build" / "elemental");
    fs::create_directory_symlink(fs::path(ELEMENTAL_SOURCE_DIR) / "tasks", work / "tasks");
    const std::string env = "cd '" + work.string() + "' && XDG_CACHE_HOME='" + (work / "cache").string() + "' ";
    std::set<fs::path> reported;
    int steps = 0;
    for (const auto& a : actions) {
        if (a.what == action::kind::save) {
            elemental::write_file_atomic(work / a.name, a.text);
            continue;
        }
        const std::string cmd = with_budget(a.text);
        CAPTURE(a.line);
        CAPTURE(cmd);
        const fs::path log = work / ("step_" + std::to_string(++steps) + ".log");
        const int rc = sh(env + cmd + " > '" + log.string() + "' 2>&1");
        CAPTURE(elemental::read_file(log));
        REQUIRE_MESSAGE(rc == 0, "README.md:" << a.line << " failed");
        const auto w = words(cmd);
        if (w.size() > 2 && w[1] == "report") {
            const fs::path page = work / w[2] / "report.html";
            REQUIRE(fs::exists(page));
            const long px = non_white_pixels(page, work);
            MESSAGE("README.md:" << a.line << ": the report's screenshot has " << px << " non-white pixels");
            CHECK(px > 20000);
        }
        // `elemental report` works on the output of every step that writes a run directory.
        for (const auto& d : run_dirs(work)) {
            if (!reported.insert(d).second) continue;
            const fs::path rlog = work / ("report_" + std::to_string(reported.size()) + ".log");
            const int rrc = sh(env + "./build/elemental report '" + d.string() + "' > '" + rlog.string() + "' 2>&1");
            CAPTURE(d.string());
            CAPTURE(elemental::read_file(rlog));
            CHECK(rrc == 0);
            REQUIRE(fs::exists(d / "report.html"));
            // The page shows the directory's result and what wrote its features or reward.
            const std::string html = elemental::read_file(d / "report.html");
            CHECK(html.find("no usable candidate") == std::string::npos);
            CHECK(html.find("written by: no model") == std::string::npos);
        }
    }
    CHECK(steps >= 6);
    CHECK(reported.size() >= 3);  // the main job, its replay and the trained policy's directory
    fs::remove_all(work);
}

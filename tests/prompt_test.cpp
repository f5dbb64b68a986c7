// The initial prompt as a run builds it (run_session::context and vlm_reflector::opening, the
// code path of `elemental run`), against golden files: by default the paper's inputs only
// (observation code, task text, the demonstration's sentence; the picture rides beside it) and
// no layout block; `--prompt-layout` adds the block; under Ant's reversed_obs the observation
// code shows the reversal and no prompt names the reversed indices, with or without the block.
// ELEMENTAL_UPDATE_GOLDEN=1 rewrites the golden files (then read the diff).
#include <elemental/run/session.hpp>
#include <elemental/util/atomic_file.hpp>
#include <tasks/ant/ant.hpp>
#include <tasks/cartpole/cartpole.hpp>

#include <doctest/doctest.h>

#include <cstdlib>
#include <filesystem>
#include <string>

using namespace elemental;
namespace fs = std::filesystem;

namespace {

struct prompt_case {
    std::string text;          ///< the initial user message's text
    bool has_image = false;    ///< the picture is attached
    std::string layout_note;   ///< the summary's note when a requested block was withheld
};

template <class W>
prompt_case initial_prompt(const std::string& task, const std::string& variant, bool layout, bool eureka = false) {
    run_request q;
    q.run.task = task;
    q.run.prompt_layout = layout;
    q.variant = variant;
    q.seed = 42;
    const json cfg = resolve_run_config(q);
    const fs::path dir = fs::path(ELEMENTAL_TEST_BINARY_DIR) / "prompt_runs" /
                         (task + "_" + (variant.empty() ? "original" : variant) + (layout ? "_layout" : "") + (eureka ? "_eureka" : ""));
    fs::remove_all(dir);
    run_session<W> s(dir, cfg);
    // As method_elemental / method_eureka make theirs (the backend is not asked here).
    const vlm_reflector r(nullptr, eureka ? prompt_set::load(data_root() / "prompts" / "eureka") : prompt_set::load(),
                          eureka ? demo_input::none : demo_input::visual);
    const vlm::conversation conv = r.opening(s.context(!eureka));
    REQUIRE(conv.size() == 2);
    prompt_case c;
    c.text = vlm::joined_text(conv[1]);
    for (const auto& part : conv[1].content) c.has_image = c.has_image || part.type == vlm::content_part::kind::image;
    c.layout_note = s.summary_head("elemental").prompt_layout_note;
    fs::remove_all(dir);
    return c;
}

void check_golden(const std::string& name, const std::string& got) {
    const auto golden = fs::path(ELEMENTAL_SOURCE_DIR) / "tests/golden" / name;
    if (std::getenv("ELEMENTAL_UPDATE_GOLDEN")) write_file_atomic(golden, got);
    REQUIRE_MESSAGE(fs::exists(golden), golden.string());
    CHECK(got == read_file(golden));
}

} // namespace

TEST_CASE("the default prompt is the paper's: observation code, task text, the picture, no layout block") {
    const prompt_case c = initial_prompt<tasks::cartpole>("cartpole", "", false);
    check_golden("prompt_cartpole.txt", c.text);
    CHECK(c.has_image);
    CHECK(c.text.find("Observation layout") == std::string::npos);
    CHECK(c.text.find("cart velocity") != std::string::npos);  // the observation code names it
    CHECK(c.text.find("balance a pole on a cart") != std::string::npos);
    // EUREKA's prompt: the same inputs without a demonstration.
    const prompt_case e = initial_prompt<tasks::cartpole>("cartpole", "", false, true);
    CHECK_FALSE(e.has_image);
    CHECK(e.text.find("Observation layout") == std::string::npos);
    CHECK(e.text.find("reward function") != std::string::npos);
}

TEST_CASE("--prompt-layout adds the layout block, an opt-in") {
    const prompt_case c = initial_prompt<tasks::cartpole>("cartpole", "", true);
    CHECK(c.text.find("Observation layout (index ranges and meaning):\nobs_buf[0] cart_position") != std::string::npos);
    CHECK(c.layout_note.empty());
}

TEST_CASE("Ant reversed_obs: the code shows the reversal, no prompt names the reversed indices") {
    const prompt_case c = initial_prompt<tasks::ant>("ant", "reversed_obs", false);
    check_golden("prompt_ant_reversed_obs.txt", c.text);
    CHECK(c.text.find("obs_buf[i] = o[59 - i];") != std::string::npos);
    CHECK(c.text.find("reverse_observations") == std::string::npos);
    CHECK(c.text.find("reverse order") == std::string::npos);
    CHECK(c.text.find("Observation layout") == std::string::npos);
    // Asked for, the block is withheld under this variant, and the summary says so.
    const prompt_case l = initial_prompt<tasks::ant>("ant", "reversed_obs", true);
    CHECK(l.text == c.text);
    CHECK(l.layout_note.find("reversed_obs") != std::string::npos);
    // The original variant shows the code as it runs there.
    const prompt_case o = initial_prompt<tasks::ant>("ant", "", false);
    CHECK(o.text.find("obs_buf[i] = o[i];") != std::string::npos);
}

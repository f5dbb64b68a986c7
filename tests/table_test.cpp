// `elemental table`: budgets, the grid plan (offline aliases, Ant variants), reading cells,
// the rendered tables' honesty rules (backend labels, "= ELEMENTAL" instead of a meaningless
// difference, failed and missing cells), and, end to end through the command, a tiny grid that
// writes every file and skips its finished cells when run again.
#include <elemental/experiment/grid.hpp>
#include <elemental/experiment/jobs.hpp>
#include <elemental/report/tables.hpp>

#include <doctest/doctest.h>

#include <cstdlib>
#include <filesystem>
#include <sys/wait.h>
#include <unistd.h>

using namespace elemental;
namespace fs = std::filesystem;

namespace {

fs::path temp_dir(const std::string& name) {
    auto p = fs::temp_directory_path() / ("elemental_table_test_" + std::to_string(::getpid()) + "_" + name);
    fs::remove_all(p);
    return p;
}

/// A one-cell Cartpole grid (ELEMENTAL at a tiny budget) under its own scratch root: `sh`
/// runs `elemental table` on it with extra arguments, its output in root/LOG.out and .err.
struct tiny_cartpole_grid {
    std::string cli = ELEMENTAL_CLI_PATH;
    fs::path root;
    std::string budget =
        R"('{"name": "tiny", "loop": {"iterations": 1, "samples": 1, "irl_iterations": 1, "policy_epochs": 2, "train_envs": 32, "eval_envs": 4}}')";
    explicit tiny_cartpole_grid(const std::string& name) : root(temp_dir(name)) {
        REQUIRE_FALSE(cli.empty());
        fs::create_directories(root);
    }
    int sh(const std::string& args, const std::string& log) const {
        const std::string base = cli + " table --tasks cartpole --methods elemental --seeds 1 --budget " + budget + " --out " + root.string();
        return std::system((base + " " + args + " > " + (root / (log + ".out")).string() + " 2> " + (root / (log + ".err")).string()).c_str());
    }
};

cell_result done(const std::string& task, const std::string& row, std::uint64_t seed, double success, double corr = NAN,
                 const std::string& variant = "original") {
    cell_result c;
    c.task = task;
    c.variant = variant;
    c.row = row;
    c.seed = seed;
    c.status = cell_result::state::done;
    c.success = success;
    c.eval_success = 2 * success;  // distinct, so each table shows it reads its own metric
    c.reward_correlation = corr;
    c.wall_seconds = 60;
    c.demo_success = task == "cartpole" ? 499 : 2;
    c.env_steps = 1000000;
    return c;
}

table_data sample_data(bool language_model) {
    table_data d;
    d.tasks = {"cartpole"};
    for (const auto& r : table_rows()) d.rows.push_back(r.id);
    d.seeds = {1, 2};
    d.budget_name = "small";
    d.budget_text = "  - cartpole: iterations 3\n";
    d.vlm = language_model ? "openai:gpt-4o" : "offline";
    d.language_model = language_model;
    d.cells = {done("cartpole", "random", 1, 15), done("cartpole", "random", 2, 17), done("cartpole", "gt", 1, 499),
               done("cartpole", "elemental", 1, 300, 0.9), done("cartpole", "elemental", 2, 400, 0.8),
               done("cartpole", "eureka", 1, 250, 0.5)};
    d.cells.back().exec_rate = {1.0, 1.0};
    d.cells.back().exec_rate_first_try = {0.5, 1.0};
    cell_result failed;
    failed.task = "cartpole";
    failed.row = "bc";
    failed.seed = 1;
    failed.status = cell_result::state::failed;
    d.cells.push_back(failed);
    cell_result alias = done("cartpole", "no_visual", 1, 300, 0.9);
    alias.status = cell_result::state::alias;
    d.cells.push_back(alias);
    return d;
}

/// The table row of `label` in a Markdown document.
std::string md_row(const std::string& md, const std::string& label) {
    const auto at = md.find("| " + label + " |");
    REQUIRE(at != std::string::npos);
    return md.substr(at, md.find('\n', at) - at);
}

} // namespace

TEST_CASE("budgets: presets, inline JSON, files, per-task overrides, bad keys") {
    const auto small = table_budget::parse("small");
    CHECK(small.name == "small");
    const json c = small.sections_for("cartpole"), a = small.sections_for("ant");
    CHECK(c["loop"]["iterations"] == 3);
    CHECK(a["loop"]["train_envs"] == 128);  // ant's override
    CHECK(a["bc"]["epochs"] == 200);        // the defaults still apply
    CHECK(table_budget::parse("paper").sections_for("cartpole")["loop"]["policy_epochs"] == 500);
    // The paper's network for every task, Ant included.
    CHECK(table_budget::parse("paper").sections_for("ant")["ppo"]["hidden"] == json::array({32, 32}));
    CHECK(table_budget::parse("paper").sections_for("ant")["ppo"]["activation"] == "relu");
    // The paper's hyperparameter table: one code sample per iteration for ShadowHand, 3 for the others.
    for (const char* b : {"small", "paper"}) {
        CHECK(table_budget::parse(b).sections_for("shadow_hand")["loop"]["samples"] == 1);
        CHECK(table_budget::parse(b).sections_for("allegro_hand")["loop"]["samples"] == 3);
    }
    CHECK(read_json_file(data_root() / "tasks/shadow_hand/config.json")["loop"]["samples"] == 1);
    const auto inl = table_budget::parse(R"({"name": "tiny", "loop": {"policy_epochs": 2}})");
    CHECK(inl.name == "tiny");
    CHECK(inl.describe({"cartpole"}).find("policy_epochs 2") != std::string::npos);
    const fs::path f = temp_dir("budget.json");
    write_file_atomic(f, R"({"gt": {"epochs": 7}})");
    CHECK(table_budget::parse(f.string()).sections_for("ant")["gt"]["epochs"] == 7);
    fs::remove(f);
    CHECK_THROWS_WITH(table_budget::parse("huge"), doctest::Contains("[elemental.config.budget] --budget \"huge\""));
    CHECK_THROWS_WITH(table_budget::parse(R"({"lop": {}})"), doctest::Contains("\"lop\""));
    CHECK_THROWS_WITH(table_budget::parse("{nope"), doctest::Contains("not valid JSON"));
}

TEST_CASE("the grid: offline aliases with their ELEMENTAL dependency, Table 3 cells only for ant") {
    const std::vector<std::uint64_t> seeds = {42};
    const auto offline = plan_grid({"cartpole"}, {"no_visual", "gt"}, seeds, false);
    REQUIRE(offline.size() == 3);
    CHECK(offline[0].row == "elemental");  // added: the alias reads it
    CHECK_FALSE(offline[0].alias);
    CHECK(offline.back().row == "no_visual");
    CHECK(offline.back().alias);
    const auto lm = plan_grid({"cartpole"}, {"no_visual", "gt"}, seeds, true);
    CHECK(lm.size() == 2);
    for (const auto& c : lm) CHECK_FALSE(c.alias);
    const auto ant = plan_grid({"ant"}, {"bc", "eureka"}, seeds, true);
    int variants = 0;
    for (const auto& c : ant)
        if (c.variant != "original") {
            ++variants;
            CHECK(c.row == "eureka");
        }
    CHECK(variants == 3);
    CHECK_THROWS_WITH(find_row("dagger"), doctest::Contains("\"dagger\" is not one of: all, random"));
}

TEST_CASE("a cell is read from its run directory, unfinished and failed cells say so") {
    const fs::path root = temp_dir("cells");
    const fs::path d = cell_dir(root, "ant", "backward", "eureka", 3);
    CHECK(d == root / "ant" / "backward" / "eureka" / "seed3");
    CHECK(cell_dir(root, "cartpole", "original", "gt", 1) == root / "cartpole" / "gt" / "seed1");
    cell_result base;
    base.task = "ant";
    CHECK(read_cell(d, base).status == cell_result::state::missing);
    write_file_atomic(d / "summary.json", json{{"best", {{"eval", {{"success", 1.5}}}}}}.dump());
    CHECK_FALSE(cell_finished(d));  // not stamped by `elemental run` yet: it will be resumed
    write_file_atomic(d / "summary.json",
                      json{{"best", {{"train_final_success", 1.25}, {"eval", {{"success", 1.5}, {"reward_correlation", 0.25}}}}},
                           {"wall_seconds", 30.0},
                           {"env_steps", 1234},
                           {"vlm", {{"backend", "offline"}, {"is_language_model", false}}},
                           {"iterations", json::array({json{{"code_execution_rate", 1.0}, {"code_execution_rate_first_try", 0.5}}})}}
                          .dump());
    const cell_result c = read_cell(d, base);
    CHECK(c.status == cell_result::state::done);
    CHECK(c.success == 1.25);      // the paper's metric: the final 100 training steps
    CHECK(c.eval_success == 1.5);  // evaluation rollouts
    CHECK(c.reward_correlation == 0.25);
    CHECK(c.env_steps == 1234);
    CHECK(c.backend == "offline");
    CHECK(c.exec_rate_first_try == std::vector<double>{0.5});
    const fs::path f = cell_dir(root, "ant", "original", "bc", 1);
    write_file_atomic(f / "failed.json", R"({"error": "[elemental.io.missing] no expert"})");
    const cell_result e = read_cell(f, base);
    CHECK(e.status == cell_result::state::failed);
    CHECK(e.error.find("no expert") != std::string::npos);
    fs::remove_all(root);
}

TEST_CASE("a task's column reads as the paper spells it") {
    using elemental::tables_detail::pretty_task;
    CHECK(pretty_task("cartpole") == "Cartpole");
    CHECK(pretty_task("shadow_hand") == "ShadowHand");
    CHECK(pretty_task("allegro_hand") == "AllegroHand");
    CHECK(pretty_task("franka_cabinet") == "FrankaCabinet");
    CHECK(pretty_task("ballbalance") == "BallBalance");
    CHECK(pretty_task("quadcopter") == "Quadcopter");
    CHECK(pretty_task("my_own_task") == "MyOwnTask"); // a user's task
}

TEST_CASE("Table 1 and 2: best over seeds with mean +- sd, offline labels, aliases, failed and missing cells") {
    const table_data d = sample_data(false);
    const std::string md = tables_markdown(d);
    CHECK(md.find("Budget: **small**") != std::string::npos);
    CHECK(md.find("Seeds: 1, 2 (2 seeds)") != std::string::npos);
    CHECK(md.find("VLM backend: **offline**") != std::string::npos);
    CHECK(md.find("NOT a language model") != std::string::npos);
    const std::string t1 = table1(d).markdown();
    CHECK(md_row(t1, "Random (LB)") == "| Random (LB) | 17.0 (16.0 ± 1.4) |");
    CHECK(md_row(t1, "ELEMENTAL (Ours) [offline]").find("400.0 (350.0 ± 70.7)") != std::string::npos);
    CHECK(md_row(t1, "GT Reward (UB)") == "| GT Reward (UB) | 499.0 |");  // one seed: no spread; no [offline]
    CHECK(md_row(t1, "BC") == "| BC | failed |");
    CHECK(md_row(t1, "IRL") == "| IRL | - |");
    CHECK(md_row(t1, "w/o Visual Input [offline]") == "| w/o Visual Input [offline] | = ELEMENTAL: 300.0 † |");
    CHECK(t1.find("| Demonstrations (expert)") == std::string::npos);  // in the evaluation table
    CHECK(t1.find("† The offline engineer does not read") != std::string::npos);
    CHECK(t1.find("final 100 training steps") != std::string::npos);
    // The evaluation table: the same cells' evaluation success, and the demonstrations.
    const std::string t1e = table1_eval(d).markdown();
    CHECK(md_row(t1e, "ELEMENTAL (Ours) [offline]").find("800.0 (700.0 ± 141.4)") != std::string::npos);
    CHECK(md_row(t1e, "Demonstrations (expert)") == "| Demonstrations (expert) | 499.0 |");
    CHECK(md.find("Table 1 (evaluation)") != std::string::npos);
    CHECK(md.find("IRL update: the paper's Eq. 5-6 in every row") != std::string::npos);
    CHECK(md.find("no layout block") != std::string::npos);
    CHECK(metric_csv(d, 4).find("cartpole,original,elemental,ELEMENTAL (Ours),2,800.0000") != std::string::npos);
    const std::string t2 = table2(d).markdown();
    CHECK(t2.find("| Random") == std::string::npos);
    CHECK(t2.find("| GT Reward") == std::string::npos);
    CHECK(t2.find("| BC") == std::string::npos);
    CHECK(md_row(t2, "EUREKA [offline]") == "| EUREKA [offline] | 0.50 |");
    CHECK_FALSE(table3(d).has_value());  // no ant in the grid
    const std::string ex = execution_table(d).markdown();
    CHECK(md_row(ex, "EUREKA [offline]") == "| EUREKA [offline] | 50% (100%) | 100% (100%) |");
    const std::string csv = metric_csv(d, 0);
    CHECK(csv.rfind("task,variant,row,label,seeds,best,mean,sd,failed,same_as_elemental,vlm_backend,language_model,budget\n", 0) == 0);
    CHECK(csv.find("cartpole,original,elemental,ELEMENTAL (Ours),2,400.0000,350.0000,70.7107,0,no,offline,no (offline engineer),small") !=
          std::string::npos);
    CHECK(csv.find("cartpole,original,random,Random (LB),2,17.0000,16.0000,1.4142,0,no,none,n/a,small") != std::string::npos);
    CHECK(tables_html(d).find("[offline]") != std::string::npos);

    // With a language model: no [offline] marks and no "not a language model" statement.
    const table_data lm = sample_data(true);
    const std::string md2 = tables_markdown(lm);
    CHECK(md2.find("[offline]") == std::string::npos);
    CHECK(md2.find("NOT a language model") == std::string::npos);
}

TEST_CASE("Table 3 compares the Ant variants for EUREKA, ELEMENTAL and ELEMENTAL without visual input") {
    table_data d;
    d.tasks = {"cartpole", "ant"};
    d.rows = {"eureka", "elemental", "no_visual", "gt"};
    d.seeds = {1};
    d.vlm = "openai:gpt-4o";
    d.cells = {done("ant", "eureka", 1, 2.5, NAN, "original"), done("ant", "eureka", 1, 1.25, NAN, "backward"),
               done("ant", "elemental", 1, 3.0, NAN, "low_gravity")};
    const auto t3 = table3(d);
    REQUIRE(t3.has_value());
    const std::string md = t3->markdown();
    CHECK(md.find("| Method | Ant Original | w/ Reversed Obs | w/ Lighter Gravity | Ant Running Backward |") != std::string::npos);
    CHECK(md_row(md, "EUREKA") == "| EUREKA | 2.50 | - | - | 1.25 |");
    CHECK(md_row(md, "ELEMENTAL (Ours)") == "| ELEMENTAL (Ours) | - | - | 3.00 | - |");
    CHECK(md_row(md, "Demonstrations (expert)") == "| Demonstrations (expert) | 2.00 | - | 2.00 | 2.00 |");
    CHECK(md.find("GT Reward") == std::string::npos);
    CHECK(metric_csv(d, 0, true).find("ant,backward,eureka,EUREKA,1,1.2500") != std::string::npos);
}

#ifdef ELEMENTAL_CLI_PATH
TEST_CASE("elemental table: a tiny grid writes every table, and a second run skips its finished cells") {
    const std::string cli = ELEMENTAL_CLI_PATH;
    REQUIRE_FALSE(cli.empty());
    const fs::path root = temp_dir("grid");
    const std::string budget = R"('{"name": "tiny", "loop": {"irl_iterations": 1, "policy_epochs": 3, "train_envs": 64, "eval_envs": 8}}')";
    const std::string cmd = cli + " table --tasks cartpole --methods random,gt --seeds 1 --budget " + budget + " --out " + root.string();
    auto run = [&](const std::string& log) {
        const int rc = std::system((cmd + " > " + (root / (log + ".out")).string() + " 2> " + (root / (log + ".err")).string()).c_str());
        CAPTURE(read_file(root / (log + ".err")));
        REQUIRE(rc == 0);
    };
    fs::create_directories(root);
    run("first");
    for (const char* f : {"tables.md", "table1.md", "table1.csv", "table1_eval.md", "table1_eval.csv", "table2.md", "table2.csv",
                          "cost.md", "tables.html", "grid.json"}) {
        CAPTURE(f);
        CHECK(fs::exists(root / f));
    }
    CHECK_FALSE(fs::exists(root / "table3.md"));  // no ant
    const std::string md = read_file(root / "table1.md");
    CHECK(md.find("Budget: **tiny**") != std::string::npos);
    CHECK(md.find("VLM backend: **offline**") != std::string::npos);
    const std::string random_row = md_row(md, "Random (LB)");
    CHECK(random_row.find(" - ") == std::string::npos);  // a number: random reports the training-window metric too
    CHECK(md_row(read_file(root / "table1_eval.md"), "Random (LB)").find(" - ") == std::string::npos);
    const json rnd = read_json_file(root / "cartpole/random/seed42/summary.json");
    CHECK(rnd["best"]["train_final_success"].get<double>() > 0);
    const json gt = read_json_file(root / "cartpole/gt/seed42/summary.json");
    CHECK(gt["method"] == "gt");
    CHECK(gt["best"]["epochs"] == 3);  // the budget's m x k
    CHECK(gt.contains("wall_seconds"));
    CHECK(gt["env_steps"].get<std::int64_t>() == 3 * 64 * 16);  // training steps: 3 epochs of 64 worlds x 16

    run("second");
    const std::string err = read_file(root / "second.err");
    CHECK(err.find("cartpole gt seed 42: done before, skipped") != std::string::npos);
    CHECK(err.find("cartpole random seed 42: done before, skipped") != std::string::npos);
    CHECK(read_json_file(root / "cartpole/gt/seed42/summary.json") == gt);
    fs::remove_all(root);
}

TEST_CASE("elemental table --demo-picture-of: every cell's run and summary record it, the tables and the job manifest state it") {
    const tiny_cartpole_grid g("picture_of");
    const std::string &cli = g.cli, &budget = g.budget;
    const fs::path& root = g.root;
    auto sh = [&](const std::string& args, const std::string& log) { return g.sh(args, log); };
    {
        const int rc = sh("--demo-picture-of longest", "run");
        CAPTURE(read_file(root / "run.err"));
        REQUIRE(rc == 0);
    }
    const fs::path cell = root / "cartpole/elemental/seed42";
    CHECK(read_json_file(cell / "config.json")["run"]["demo_picture_of"] == "longest");
    CHECK(read_json_file(cell / "summary.json")["demo_picture_of"] == "longest");
    CHECK(read_json_file(root / "grid.json")["demo_picture_of"] == "longest");
    const std::string md = read_file(root / "tables.md");
    CHECK(md.find("- Picture of the demonstrations: the longest demonstration (--demo-picture-of longest, an addition of ours") !=
          std::string::npos);
    // The job manifest carries it to every job (job_manifest::options is what the jobs run).
    REQUIRE(sh("--demo-picture-of best --plan-jobs " + (root / "jobs.json").string(), "plan") == 0);
    CHECK(job_manifest::load(root / "jobs.json").options().demo_picture_of == "best");
    // The default is the paper's first demonstration, stated as such; a bad value is one line and exit 2.
    const fs::path plain = root / "plain";
    CHECK(std::system((cli + " table --tasks cartpole --methods random --seeds 1 --budget " + budget + " --out " + plain.string() +
                       " > /dev/null 2>&1").c_str()) == 0);
    CHECK(read_file(plain / "tables.md").find("- Picture of the demonstrations: the first demonstration (trajectory 0: the default).") != std::string::npos);
    CHECK_FALSE(read_json_file(plain / "cartpole/random/seed42/summary.json").contains("demo_picture_of"));
    const int bad = sh("--demo-picture-of tallest", "bad");
    CHECK(WEXITSTATUS(bad) == 2);
    CHECK(read_file(root / "bad.err") ==
          "elemental: [elemental.config.choice] --demo-picture-of = \"tallest\" is not one of: best, first, longest\n");
    fs::remove_all(root);
}

TEST_CASE("elemental table --demo-best-of: every cell learns from the selected episodes, its run and summary record it, the tables and the job manifest state it") {
    const tiny_cartpole_grid g("best_of");
    const std::string &cli = g.cli, &budget = g.budget;
    const fs::path& root = g.root;
    auto sh = [&](const std::string& args, const std::string& log) { return g.sh(args, log); };
    {
        const int rc = sh("--demo-best-of 7", "run");
        CAPTURE(read_file(root / "run.err"));
        REQUIRE(rc == 0);
    }
    const fs::path cell = root / "cartpole/elemental/seed42";
    CHECK(read_json_file(cell / "config.json")["run"]["demo_best_of"] == 7);
    const json demos = read_json_file(cell / "demos/demos.json");
    CHECK(demos["selection"]["rolled_out"] == 7);
    CHECK(demos["selection"]["kept"] == "most successful");
    CHECK(demos["num_trajectories"] == 5);
    CHECK(read_json_file(cell / "summary.json")["demo_best_of"] == 7);
    CHECK(read_file(cell / "summary.md").find("- demonstrations: the most successful of 7 episodes") != std::string::npos);
    CHECK(read_json_file(root / "grid.json")["demo_best_of"] == 7);
    const std::string md = read_file(root / "tables.md");
    CHECK(md.find("- Demonstrations: the most successful of 7 episodes of the expert (--demo-best-of 7, an addition of ours") !=
          std::string::npos);
    CHECK(md.find("learns from (the most successful of 7 episodes of the task's shipped expert, --demo-best-of; mean over seeds)") !=
          std::string::npos);
    REQUIRE(sh("--demo-best-of 9 --plan-jobs " + (root / "jobs.json").string(), "plan") == 0);
    CHECK(job_manifest::load(root / "jobs.json").options().demo_best_of == 9);
    // The default is the paper's: the expert's episodes as they come, stated; nothing recorded.
    const fs::path plain = root / "plain";
    CHECK(std::system((cli + " table --tasks cartpole --methods random --seeds 1 --budget " + budget + " --out " + plain.string() +
                       " > /dev/null 2>&1").c_str()) == 0);
    CHECK(read_file(plain / "tables.md").find("- Demonstrations: the expert's episodes as rolled out (the paper's way).") != std::string::npos);
    CHECK_FALSE(read_json_file(plain / "cartpole/random/seed42/summary.json").contains("demo_best_of"));
    CHECK_FALSE(read_json_file(plain / "cartpole/random/seed42/demos/demos.json").contains("selection"));
    // Fewer episodes than a run keeps: one line, exit 2, from the table and from a run.
    CHECK(WEXITSTATUS(sh("--demo-best-of 3", "bad")) == 2);
    CHECK(read_file(root / "bad.err") ==
          "elemental: [elemental.config.range] --demo-best-of 3 must be 0 (off) or between the 5 demonstrations a run keeps and 100000\n");
    const std::string run_bad = cli + " run --task cartpole --demo-best-of 4 -o " + (root / "r").string() + " > /dev/null 2> " + (root / "r.err").string();
    CHECK(WEXITSTATUS(std::system(run_bad.c_str())) == 2);
    CHECK(read_file(root / "r.err") ==
          "elemental: [elemental.config.range] run.demo_best_of = 4 must be 0 (off) or at least the 5 demonstrations a run keeps\n");
    // Nothing to select from in the user's own demonstrations.
    const std::string own = cli + " run --task cartpole --demos " + (cell / "demos").string() + " --demo-best-of 8 -o " + (root / "o").string() +
                            " > /dev/null 2> " + (root / "o.err").string();
    CHECK(WEXITSTATUS(std::system(own.c_str())) == 2);
    CHECK(read_file(root / "o.err").find("[elemental.config.choice] run.demo_best_of = 8 selects among the expert's episodes") !=
          std::string::npos);
    fs::remove_all(root);
}
#endif

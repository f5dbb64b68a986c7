// The `elemental` command: one subcommand per file under cli/, each registering itself here.
// The tasks' code is not here: it is in the units of cli_tasks.cpp, linked beside this one
// (examples/CMakeLists.txt), which add the tasks to the registry (cli/registry.hpp), or in the
// task module the command loads first (cli/task_module.hpp).
#include "cli/common.hpp"
#include "cli/tasks.hpp"
#include "cli/train.hpp"
#include "cli/eval.hpp"
#include "cli/demos.hpp"
#include "cli/run.hpp"
#include "cli/report.hpp"
#include "cli/features.hpp"
#include "cli/table.hpp"
#include "cli/jobs.hpp"
#include "cli/task_module.hpp"

#include <iostream>

int main(int argc, char** argv) {
    if (const int rc = elemental::cli::load_task_module(); rc != 0) return rc;
    CLI::App app{"elemental: reward functions and policies from demonstrations, a sentence and a VLM"};
    app.require_subcommand(1);
    elemental::cli::register_tasks(app);
    elemental::cli::register_train(app);
    elemental::cli::register_eval(app);
    elemental::cli::register_demos(app);
    elemental::cli::register_run(app);
    elemental::cli::register_report(app);
    elemental::cli::register_features(app);
    elemental::cli::register_table(app);
    elemental::cli::register_job(app);
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return app.exit(e);
    } catch (const elemental::error& e) {
        std::cerr << "elemental: " << e.what() << "\n";
        return 2;
    } catch (const std::exception& e) {
        std::cerr << "elemental: [elemental.internal] " << e.what() << "\n";
        return 3;
    }
    return 0;
}

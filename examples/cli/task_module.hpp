#pragma once
// The task module: the `elemental` command holds the main job's task (Cartpole) and loads the
// other tasks' code from elemental_tasks.so beside it when it starts (examples/CMakeLists.txt).
// So the README's first command builds two units side by side (the command's own code and
// Cartpole's) and the eight other tasks are built by the full build. The module's units add
// their tasks to the command's registry while it is loaded: the command exports its symbols
// (ENABLE_EXPORTS), so the module's registry is the command's.
#include "registry.hpp"

#include <dlfcn.h>

#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <string>
#include <system_error>

namespace elemental::cli {

/// Loads the task module if this build has one (cli_task_module_name() set) and it is built:
/// ELEMENTAL_TASK_MODULE names its path, else it is the named file beside the command. An
/// absent module is not an error (the built-in tasks run; an unknown task's message says how to
/// build it); one that does not load, or adds no task, is: one line, and 2 returned.
inline int load_task_module() {
    const std::string& name = cli_task_module_name();
    if (name.empty()) return 0;
    std::filesystem::path path;
    const char* env = std::getenv("ELEMENTAL_TASK_MODULE");
    const bool named = env != nullptr && *env != '\0';
    if (named) {
        path = env;
    } else {
        std::error_code ec;
        const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
        if (ec) {
            std::cerr << "elemental: [elemental.io.task_module] cannot find the command's own path (/proc/self/exe: "
                      << ec.message() << ")\n";
            return 2;
        }
        path = exe.parent_path() / name;
    }
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) {
        cli_task_module_missing() = {path.string(), !named};
        return 0;
    }
    const std::size_t before = cli_task_registry().size();
    if (::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL) == nullptr) {
        const char* why = ::dlerror();
        std::cerr << "elemental: [elemental.io.task_module] cannot load the task module " << path.string() << ": "
                  << (why != nullptr ? why : "unknown reason") << "\n";
        return 2;
    }
    if (cli_task_registry().size() == before) {
        std::cerr << "elemental: [elemental.io.task_module] the task module " << path.string()
                  << " added no task (was it built with this command?)\n";
        return 2;
    }
    return 0;
}

} // namespace elemental::cli

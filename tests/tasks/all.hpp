#pragma once
// The task list of the test build of `elemental` (tests/CMakeLists.txt: elemental_test_tasks):
// one line for the task under tests/tasks/, as README's "Add your own task" says a user adds
// theirs to tasks/all.hpp. It holds that task alone: the project's tasks are the main command's,
// and each task in a list adds its run loop to the command's task unit (examples/cli_tasks.cpp;
// ~35 CPU-s of the build per task above the ~200 every task unit costs). A user's list would
// extend the project's: `elemental::tasks::all::with<my_task>`.
#include <elemental/sim/task_list.hpp>
#include <tests/tasks/pendulum/pendulum.hpp>

namespace elemental::tasks_with_tests {

using all = task_list<user_tasks::pendulum>;

} // namespace elemental::tasks_with_tests

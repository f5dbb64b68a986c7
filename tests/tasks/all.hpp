#pragma once
// The task list of the test build of `elemental` (tests/CMakeLists.txt: elemental_test_tasks):
// the project's list and one line for the task under tests/tasks/, as README's "Add your own
// task" says a user adds theirs.
#include <tasks/all.hpp>
#include <tests/tasks/pendulum/pendulum.hpp>

namespace elemental::tasks_with_tests {

using all = elemental::tasks::all::with<user_tasks::pendulum>;

} // namespace elemental::tasks_with_tests

#pragma once
/// \file
/// The tasks this build knows: one entry per task, in the order `elemental tasks` lists them.
/// Adding a task: its folder under tasks/, its include here, its type in the list.
#include <elemental/sim/task_list.hpp>

#include <tasks/allegro_hand/allegro_hand.hpp>
#include <tasks/ant/ant.hpp>
#include <tasks/anymal/anymal.hpp>
#include <tasks/ballbalance/ballbalance.hpp>
#include <tasks/cartpole/cartpole.hpp>
#include <tasks/franka_cabinet/franka_cabinet.hpp>
#include <tasks/humanoid/humanoid.hpp>
#include <tasks/quadcopter/quadcopter.hpp>
#include <tasks/shadow_hand/shadow_hand.hpp>

namespace elemental::tasks {

using all = task_list<cartpole, ant, ballbalance, quadcopter, anymal, franka_cabinet, humanoid, allegro_hand, shadow_hand>;

} // namespace elemental::tasks

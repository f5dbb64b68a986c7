#pragma once
/// \file
/// The umbrella header: everything that does not pull in a heavy third-party library.
/// Physics (Bullet), rendering (OSMesa) and the HTTP client (curl) have their own headers, which
/// a translation unit includes only when it uses them: see README.md, "Headers".
#include <elemental/fwd.hpp>
#include <elemental/concepts.hpp>
#include <elemental/sim/task_list.hpp>
#include <elemental/sim/task_spec.hpp>
#include <elemental/sim/vec_env.hpp>
#include <elemental/sim/world.hpp>
#include <elemental/util/atomic_file.hpp>
#include <elemental/util/config.hpp>
#include <elemental/util/config_fields.hpp>
#include <elemental/util/error.hpp>
#include <elemental/util/paths.hpp>
#include <elemental/util/rng.hpp>
#include <elemental/util/run_dir.hpp>
#include <elemental/util/thread_team.hpp>

#include <elemental/demo/dataset.hpp>
#include <elemental/demo/rollout.hpp>
#include <elemental/demo/text_demo.hpp>
#include <elemental/eval/reward_probe.hpp>
#include <elemental/eval/rollout.hpp>
#include <elemental/features/all.hpp>
#include <elemental/irl/algorithm1.hpp>
#include <elemental/irl/maxent.hpp>
#include <elemental/loop/elemental_loop.hpp>
#include <elemental/loop/feedback.hpp>
#include <elemental/loop/prompts.hpp>
#include <elemental/loop/protocol.hpp>
#include <elemental/loop/reflector.hpp>
#include <elemental/loop/results.hpp>
#include <elemental/report/html.hpp>
#include <elemental/rl/ppo.hpp>
#include <elemental/vlm/accounting.hpp>
#include <elemental/vlm/backend.hpp>
#include <elemental/vlm/cache.hpp>
#include <elemental/vlm/message.hpp>
#include <elemental/vlm/offline/features.hpp>

#pragma once
/// \file
/// Forward declarations of elemental's main types, for headers that only name them.
namespace elemental {
struct task_spec;
struct step_batch;
struct obs_field;
struct train_budget;
struct train_report;
struct draft_context;
struct reflection_context;
class error;
class config_error;
template <class World>
class vec_env;
} // namespace elemental

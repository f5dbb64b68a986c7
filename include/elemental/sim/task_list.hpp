#pragma once
/// \file
/// `task_list<Worlds...>`: the compile-time list of tasks that the command line, the tables and
/// the tests iterate (tasks/all.hpp holds the project's). A task's name is its spec's name under
/// the default config, so adding a task is one entry in the list.
#include <elemental/sim/world.hpp>
#include <elemental/util/error.hpp>

#include <string>
#include <tuple>
#include <type_traits>
#include <vector>

namespace elemental {

/// The name a World goes by on the command line: `make_spec(config{}).name`.
template <class W>
std::string task_name_of() {
    static_assert(check_world<W>());
    return W::make_spec(typename W::config{}).name;
}

/// `[elemental.config.unknown_task]`: `name` is not one of `known` (listed in the message), as
/// every lookup of a task by name reports it.
inline config_error unknown_task_error(const std::string& name, const std::vector<std::string>& known,
                                       const std::string& hint = "") {
    std::string list;
    for (const auto& n : known) list += (list.empty() ? "" : ", ") + n;
    return config_error("elemental.config.unknown_task",
                        "unknown task \"" + name + "\" (known: " + list + ")" + (hint.empty() ? "" : "; " + hint));
}

template <class... Worlds>
struct task_list {
    static constexpr std::size_t size = sizeof...(Worlds);

    /// This list with more tasks after it (a user's own list on top of the project's).
    template <class... More>
    using with = task_list<Worlds..., More...>;

    /// The I-th task of the list.
    template <std::size_t I>
    using at = std::tuple_element_t<I, std::tuple<Worlds...>>;

    /// Names in list order.
    static std::vector<std::string> names() { return {task_name_of<Worlds>()...}; }

    static bool contains(const std::string& name) {
        return ((task_name_of<Worlds>() == name) || ...);
    }

    /// Calls f(std::type_identity<W>{}) for every task, in list order.
    template <class F>
    static void for_each(F&& f) {
        (f(std::type_identity<Worlds>{}), ...);
    }

    /// Calls f(std::type_identity<W>{}) for the task called `name`; an unknown name throws
    /// `[elemental.config.unknown_task]` with the known names.
    template <class F>
    static decltype(auto) visit(const std::string& name, F&& f) {
        return visit_impl<F, Worlds...>(name, f);
    }

private:
    template <class F, class W, class... Rest>
    static decltype(auto) visit_impl(const std::string& name, F& f) {
        if (task_name_of<W>() == name) return f(std::type_identity<W>{});
        if constexpr (sizeof...(Rest) > 0) return visit_impl<F, Rest...>(name, f);
        else throw unknown_task_error(name, names());
    }
};

} // namespace elemental

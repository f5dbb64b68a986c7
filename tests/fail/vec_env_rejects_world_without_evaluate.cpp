// expect: the World needs `bool evaluate
// Must NOT compile: a World without evaluate() vectorised by vec_env. The message must name the
// missing member in a sentence, not fail deep inside step_world. Registered with ctest as WILL_FAIL.
#include <elemental/sim/vec_env.hpp>

struct world_without_evaluate {
    struct config {};
    static elemental::task_spec make_spec(const config&) { return {}; }
    static std::string_view observation_source() { return "void observe(float*) const {}"; }
    world_without_evaluate(const config&, const elemental::task_spec&) {}
    void reset(elemental::rng&) {}
    void step(const float*) {}
    void observe(float*) const {}
};

int main() {
    elemental::vec_env<world_without_evaluate> env(world_without_evaluate::config{}, {});
    return env.num_envs();
}

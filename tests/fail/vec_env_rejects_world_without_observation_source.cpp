// expect: the World needs `static std::string_view observation_source
// Must NOT compile: a World that does not show its observation code to the VLM. Registered with
// ctest as WILL_FAIL; the message must name the missing member.
#include <elemental/sim/vec_env.hpp>

struct world_without_source {
    struct config {};
    static elemental::task_spec make_spec(const config&) { return {}; }
    world_without_source(const config&, const elemental::task_spec&) {}
    void reset(elemental::rng&) {}
    void step(const float*) {}
    void observe(float*) const {}
    bool evaluate(const float*, const float*, float&, float&) const { return false; }
};

int main() {
    elemental::vec_env<world_without_source> env(world_without_source::config{}, {});
    return env.num_envs();
}

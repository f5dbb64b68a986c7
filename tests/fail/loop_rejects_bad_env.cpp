// expect: the Environment needs observation_source
// Must NOT compile: an environment without observation_source() handed to a component that
// checks the Environment concept at its entry. The message must name the missing piece. Registered with ctest as WILL_FAIL (tests/CMakeLists.txt).
#include <elemental/concepts.hpp>

struct env_without_source {
    elemental::task_spec spec_;
    elemental::step_batch b_;
    Eigen::MatrixXf obs_;
    const elemental::task_spec& spec() const { return spec_; }
    int num_envs() const { return 1; }
    const Eigen::MatrixXf& reset() { return obs_; }
    const elemental::step_batch& step(const Eigen::MatrixXf&) { return b_; }
};

template <class E>
int needs_environment(E&) {
    static_assert(elemental::check_environment<E>());
    return 0;
}

int main() {
    env_without_source e;
    return needs_environment(e);
}

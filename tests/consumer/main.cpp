#include <elemental/elemental.hpp>
#include <tasks/cartpole/cartpole.hpp>

#include <iostream>

int main() {
    elemental::vec_env<elemental::tasks::cartpole> env({}, {.num_envs = 4, .threads = 1, .seed = 1});
    env.reset();
    Eigen::MatrixXf a = Eigen::MatrixXf::Zero(1, 4);
    env.step(a);
    std::cout << env.spec().name << " obs_dim=" << env.spec().obs_dim << "\n";
    return 0;
}

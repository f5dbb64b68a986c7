#include <elemental/elemental.hpp>
#include <tasks/cartpole/cartpole.hpp>

#include <iostream>

int main() {
    elemental::vec_env<elemental::tasks::cartpole> env({}, {.num_envs = 4, .threads = 1, .seed = 1});
    env.reset();
    Eigen::MatrixXf a = Eigen::MatrixXf::Zero(1, 4);
    env.step(a);
    std::cout << env.spec().name << " obs_dim=" << env.spec().obs_dim << "\n";
    // The installed package finds its own data (prompts, task configs) under its prefix.
    const auto prompts = elemental::prompt_set::load();
    std::cout << "data " << elemental::data_root().string() << " system prompt " << prompts.system.size() << " bytes\n";
    std::cout << "cartpole config " << (std::filesystem::exists(elemental::data_root() / "tasks/cartpole/config.json") ? "found" : "missing")
              << "\n";
    return prompts.system.empty() ? 1 : 0;
}

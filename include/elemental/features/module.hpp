#pragma once
/// \file
/// Host-side handles on a compiled module. `loaded_module` owns the `dlopen` handle (shared, so
/// copies are cheap and the library is closed with the last one) and checks the descriptor;
/// `isolated_module` (worker.hpp) runs the module in a sandboxed worker process instead;
/// `feature_module` is the FeatureFn the loop uses (concepts.hpp): `num_features()`, `names()`,
/// `compute(obs, out)` with out num_features x N, and the run-time non-finite guard;
/// `reward_module` is the EUREKA baseline's model-written reward (row 0 the reward, then its
/// terms). `dlerror()` text and status codes become exceptions with stable tags.
///
/// A module should be loaded only after `probe_module` accepted it (build.hpp does both). By
/// default (`module_isolation::process`) its code then runs in a worker process, where a crash
/// on a state the probe never saw raises `probe_error` (elemental.features.crash) in the host
/// instead of ending it; `module_isolation::in_process` runs it in the host unsandboxed. Calls
/// on one object are not thread-safe (the guard counts; the worker serves one batch at a time).
#include <elemental/feature_api.hpp>
#include <elemental/features/contract.hpp>
#include <elemental/features/runtime_check.hpp>
#include <elemental/features/text.hpp>
#include <elemental/features/worker.hpp>
#include <elemental/util/error.hpp>

#include <Eigen/Core>

#include <dlfcn.h>

#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

namespace elemental {

class loaded_module {
public:
    /// Loads `so` and checks that it is a module of contract `c` for `obs_dim` observations.
    loaded_module(const std::filesystem::path& so, const contract& c, int obs_dim, std::vector<std::string> names)
        : path_(so), names_(std::move(names)) {
        ::dlerror();
        void* h = ::dlopen(so.c_str(), RTLD_NOW | RTLD_LOCAL);
        if (h == nullptr) {
            const char* e = ::dlerror();
            throw load_error("elemental.load.dlopen", "cannot load module " + so.filename().string() + ": " +
                                                          detail::strip_paths(e != nullptr ? e : "unknown error"));
        }
        handle_ = std::shared_ptr<void>(h, [](void* p) { ::dlclose(p); });
        auto entry = reinterpret_cast<elemental_module_entry_fn>(::dlsym(h, ELEMENTAL_MODULE_ENTRY));
        if (entry == nullptr)
            throw load_error("elemental.load.entry", so.filename().string() + " exports no " ELEMENTAL_MODULE_ENTRY "()");
        desc_ = entry();
        if (desc_ == nullptr || desc_->abi_version != ELEMENTAL_MODULE_ABI_VERSION ||
            desc_->struct_size < sizeof(elemental_module_desc))
            throw load_error("elemental.load.abi", so.filename().string() + " has module ABI " +
                                                       std::to_string(desc_ == nullptr ? 0 : desc_->abi_version) + ", this host needs " +
                                                       std::to_string(ELEMENTAL_MODULE_ABI_VERSION) + "; rebuild it");
        if (desc_->contract != static_cast<int>(c.kind) || desc_->obs_dim != obs_dim)
            throw load_error("elemental.load.contract", so.filename().string() + " is a contract-" +
                                                            std::to_string(desc_->contract) + " module for obs_dim " +
                                                            std::to_string(desc_->obs_dim) + ", expected contract-" +
                                                            std::to_string(static_cast<int>(c.kind)) + " for obs_dim " +
                                                            std::to_string(obs_dim));
        if (names_.empty() || static_cast<int>(names_.size()) > desc_->max_outputs)
            throw load_error("elemental.load.names", "a module needs 1.." + std::to_string(desc_->max_outputs) + " output names, got " +
                                                         std::to_string(names_.size()));
        for (const auto& n : names_) {
            packed_ += n;
            packed_.push_back('\0');
        }
    }

    [[nodiscard]] const elemental_module_desc& descriptor() const noexcept { return *desc_; }
    [[nodiscard]] const std::vector<std::string>& names() const noexcept { return names_; }
    [[nodiscard]] const std::filesystem::path& path() const noexcept { return path_; }
    [[nodiscard]] int num_outputs() const noexcept { return static_cast<int>(names_.size()); }

    /// out (num_outputs x N) from obs (obs_dim x N) and, for the reward contract, act (act_dim x N).
    void run(const Eigen::MatrixXf& obs, const Eigen::MatrixXf* act, Eigen::MatrixXf& out) const {
        if (obs.rows() != desc_->obs_dim)
            throw config_error("elemental.features.obs_shape", "observations have " + std::to_string(obs.rows()) +
                                                                   " rows, the module expects " + std::to_string(desc_->obs_dim));
        if (desc_->act_dim > 0 && (act == nullptr || act->rows() != desc_->act_dim || act->cols() != obs.cols()))
            throw config_error("elemental.features.act_shape", "the reward module needs an act_dim x N action block");
        if (out.rows() != num_outputs() || out.cols() != obs.cols()) out.resize(num_outputs(), obs.cols());
        std::int64_t where = -1;
        std::int32_t slot = -1;
        char msg[256] = {};
        const int32_t s = desc_->compute(obs.data(), act != nullptr ? act->data() : nullptr, obs.cols(), packed_.data(),
                                         num_outputs(), out.data(), &where, &slot, msg, sizeof msg);
        if (s == ELEMENTAL_STATUS_OK) return;
        detail::throw_module_status(s, slot, msg, names_, " on observation " + std::to_string(where) + " of the batch");
    }

private:
    std::filesystem::path path_;
    std::shared_ptr<void> handle_;
    const elemental_module_desc* desc_ = nullptr;
    std::vector<std::string> names_;
    std::string packed_;
};

namespace detail {

/// A module run either in the host (`loaded_module`) or in its worker (`isolated_module`); copies
/// share the one library handle or the one worker.
class module_runner {
public:
    module_runner(const std::filesystem::path& so, const contract& c, int obs_dim, int act_dim, std::vector<std::string> names,
                  module_isolation isolation, const sandbox_limits& limits)
        : obs_dim_(obs_dim) {
        if (isolation == module_isolation::process)
            remote_ = std::make_shared<isolated_module>(so, c, obs_dim, act_dim, std::move(names), limits);
        else
            local_.emplace(so, c, obs_dim, std::move(names));
    }
    [[nodiscard]] int num_outputs() const noexcept { return remote_ ? remote_->num_outputs() : local_->num_outputs(); }
    [[nodiscard]] const std::vector<std::string>& names() const noexcept { return remote_ ? remote_->names() : local_->names(); }
    [[nodiscard]] const std::filesystem::path& path() const noexcept { return remote_ ? remote_->path() : local_->path(); }
    [[nodiscard]] int obs_dim() const noexcept { return obs_dim_; }
    [[nodiscard]] module_isolation isolation() const noexcept {
        return remote_ ? module_isolation::process : module_isolation::in_process;
    }
    /// The worker's process id, 0 in process or after the module failed.
    [[nodiscard]] pid_t worker_pid() const noexcept { return remote_ ? remote_->worker_pid() : 0; }
    void run(const Eigen::MatrixXf& obs, const Eigen::MatrixXf* act, Eigen::MatrixXf& out) {
        if (remote_) remote_->run(obs, act, out);
        else local_->run(obs, act, out);
    }

private:
    int obs_dim_;
    std::optional<loaded_module> local_;
    std::shared_ptr<isolated_module> remote_;
};

} // namespace detail

/// A model-written feature function, loaded: the FeatureFn of ELEMENTAL's loop.
class feature_module {
public:
    /// Loads the module at `so` with the names the probe reported, in a worker process (the
    /// default) or in this one.
    feature_module(const std::filesystem::path& so, int obs_dim, std::vector<std::string> names,
                   module_isolation isolation = module_isolation::process, const sandbox_limits& limits = {})
        : m_(so, feature_contract(), obs_dim, 0, std::move(names), isolation, limits), guard_(m_.num_outputs()) {}

    [[nodiscard]] int num_features() const noexcept { return m_.num_outputs(); }
    [[nodiscard]] const std::vector<std::string>& names() const noexcept { return m_.names(); }
    [[nodiscard]] int obs_dim() const noexcept { return m_.obs_dim(); }
    [[nodiscard]] const std::filesystem::path& path() const noexcept { return m_.path(); }
    [[nodiscard]] module_isolation isolation() const noexcept { return m_.isolation(); }
    [[nodiscard]] pid_t worker_pid() const noexcept { return m_.worker_pid(); }

    /// out = phi(obs): num_features x N. Non-finite values become 0 and are counted per feature;
    /// a module that changes its names, throws, crashes or hangs on a batch raises probe_error
    /// (elemental.features.*; a crash names the signal and the observation), which the loop
    /// treats as a failed candidate.
    void compute(const Eigen::MatrixXf& obs, Eigen::MatrixXf& out) {
        m_.run(obs, nullptr, out);
        guard_.apply(out);
    }

    /// Non-finite values replaced so far, per feature (fed back to the model).
    [[nodiscard]] const std::vector<std::int64_t>& non_finite_counts() const noexcept { return guard_.counts(); }
    [[nodiscard]] std::int64_t non_finite_total() const noexcept { return guard_.total(); }
    void reset_non_finite_counts() { guard_.reset(); }

private:
    detail::module_runner m_;
    non_finite_counter guard_;
};

/// A model-written reward (EUREKA baseline), loaded: row 0 is the reward, rows 1.. its terms.
class reward_module {
public:
    /// Loads the reward module at `so` for obs_dim x N observations and act_dim x N actions.
    reward_module(const std::filesystem::path& so, int obs_dim, int act_dim, std::vector<std::string> names,
                  module_isolation isolation = module_isolation::process, const sandbox_limits& limits = {})
        : m_(so, reward_contract(), obs_dim, act_dim, std::move(names), isolation, limits), guard_(m_.num_outputs()) {}

    [[nodiscard]] int num_outputs() const noexcept { return m_.num_outputs(); }
    /// "reward", then the term names.
    [[nodiscard]] const std::vector<std::string>& names() const noexcept { return m_.names(); }
    /// out ((1 + terms) x N) from obs (obs_dim x N) and actions (act_dim x N).
    void compute(const Eigen::MatrixXf& obs, const Eigen::MatrixXf& actions, Eigen::MatrixXf& out) {
        m_.run(obs, &actions, out);
        guard_.apply(out);
    }
    [[nodiscard]] const std::vector<std::int64_t>& non_finite_counts() const noexcept { return guard_.counts(); }

private:
    detail::module_runner m_;
    non_finite_counter guard_;
};

} // namespace elemental

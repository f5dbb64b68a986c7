#pragma once
/// \file
/// Placing a crash of model code: a signal handler for the sandboxed child (probe.hpp,
/// worker.hpp) that records the signal and the faulting address in memory the parent can read,
/// and a guarded window that an observation is copied into so that a read past either end of it
/// faults at an address that maps back to the index the code used.
///
/// The handler only records: it is installed with SA_RESETHAND, so when it returns the faulting
/// instruction runs again under the default action and the child dies of the same signal,
/// exactly as without the handler (the parent reads the signal from waitpid as before).
#include <elemental/util/error.hpp>

#include <signal.h>
#include <sys/mman.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <optional>
#include <string>

namespace elemental::detail {

/// What the handler saw. Lives in a MAP_SHARED page, so the parent reads it after the child died.
struct fault_record {
    std::atomic<std::uintptr_t> address{0};
    std::atomic<int> signal{0};
    std::atomic<int> code{0}; ///< si_code: SEGV_MAPERR / SEGV_ACCERR for a real page fault
    /// A fault at a real address near 0 (not a general-protection fault, whose address reads 0).
    [[nodiscard]] bool null_page(int sig) const noexcept {
        const int c = code.load(std::memory_order_relaxed);
        return signal.load(std::memory_order_acquire) == sig && (sig == SIGSEGV || sig == SIGBUS) &&
               (c == SEGV_MAPERR || c == SEGV_ACCERR) && address.load(std::memory_order_relaxed) < 65536;
    }
};

inline std::atomic<fault_record*> fault_sink{nullptr};

inline void record_fault(int sig, siginfo_t* info, void*) {
    if (fault_record* r = fault_sink.load(std::memory_order_relaxed); r != nullptr) {
        r->address.store(reinterpret_cast<std::uintptr_t>(info->si_addr), std::memory_order_relaxed);
        r->code.store(info->si_code, std::memory_order_relaxed);
        r->signal.store(sig, std::memory_order_release);
    }
    // A signal sent rather than raised by an instruction (si_code <= 0) would not come back on
    // return: send it again, now under the default action.
    if (info->si_code <= 0) ::raise(sig);
}

/// Records the next SIGSEGV, SIGBUS, SIGILL or SIGFPE into `r` (only in a forked child).
inline void catch_faults(fault_record* r) {
    fault_sink.store(r, std::memory_order_relaxed);
    struct sigaction sa {};
    sa.sa_sigaction = &record_fault;
    sa.sa_flags = SA_SIGINFO | SA_RESETHAND | SA_NODEFER;
    sigemptyset(&sa.sa_mask);
    for (int s : {SIGSEGV, SIGBUS, SIGILL, SIGFPE}) ::sigaction(s, &sa, nullptr);
}

/// An inaccessible region, a few read-write pages, an inaccessible region: an observation of
/// `n` floats copied to the end of the pages (`at_end`) faults on any index in
/// [n, n + guard/4); copied to their start (`at_start`), on any index in [-guard/4, 0).
/// Reserving the guards costs address space, not memory.
class guarded_window {
public:
    static constexpr std::size_t guard_bytes = std::size_t{4} << 20; ///< 1 Mi floats on each side

    explicit guarded_window(int n) : n_(n) {
        const auto page = static_cast<std::size_t>(::sysconf(_SC_PAGESIZE));
        body_ = (static_cast<std::size_t>(n) * sizeof(float) + page - 1) / page * page;
        size_ = 2 * guard_bytes + body_;
        void* p = ::mmap(nullptr, size_, PROT_NONE, MAP_PRIVATE | MAP_ANONYMOUS | MAP_NORESERVE, -1, 0);
        if (p == MAP_FAILED) throw io_error("elemental.io.mmap", std::string("cannot map the probe's guard pages: ") + std::strerror(errno));
        base_ = static_cast<char*>(p);
        if (::mprotect(base_ + guard_bytes, body_, PROT_READ | PROT_WRITE) != 0) {
            ::munmap(base_, size_);
            throw io_error("elemental.io.mmap", std::string("cannot map the probe's guard pages: ") + std::strerror(errno));
        }
    }
    guarded_window(const guarded_window&) = delete;
    guarded_window& operator=(const guarded_window&) = delete;
    ~guarded_window() { ::munmap(base_, size_); }

    /// Where an observation copied against the upper guard starts.
    [[nodiscard]] float* at_end() const noexcept {
        return reinterpret_cast<float*>(base_ + guard_bytes + body_ - static_cast<std::size_t>(n_) * sizeof(float));
    }
    /// Where an observation copied against the lower guard starts.
    [[nodiscard]] float* at_start() const noexcept { return reinterpret_cast<float*>(base_ + guard_bytes); }

    /// The index a fault at `address` corresponds to, for an observation at `start`, when the
    /// address lies in a guard (else nothing: the fault is not a read past the observation).
    [[nodiscard]] std::optional<long long> index_of(std::uintptr_t address, const float* start) const noexcept {
        const auto lo = reinterpret_cast<std::uintptr_t>(base_);
        const auto body_lo = lo + guard_bytes, body_hi = body_lo + body_;
        if (address < lo || address >= lo + size_ || (address >= body_lo && address < body_hi)) return std::nullopt;
        const auto s = reinterpret_cast<std::uintptr_t>(start);
        const long long d = address >= s ? static_cast<long long>(address - s) : -static_cast<long long>(s - address);
        // floor division: a fault 1..4 bytes before the start is index -1
        return d >= 0 ? d / static_cast<long long>(sizeof(float))
                      : -((-d + static_cast<long long>(sizeof(float)) - 1) / static_cast<long long>(sizeof(float)));
    }

private:
    int n_;
    std::size_t body_ = 0, size_ = 0;
    char* base_ = nullptr;
};

} // namespace elemental::detail

/// \file
/// The one header a model-written feature function includes (DESIGN.md, "Feature functions:
/// the contract the VLM sees"). The model writes
///
/// ```cpp
/// #include <elemental/feature_api.hpp>
/// // obs_buf: one observation, obs_buf[0] .. obs_buf[NUM_OBS-1]
/// void compute_feature(const float* obs_buf, elemental::Features& f) {
///     f("pole_angle_sq") = obs_buf[2] * obs_buf[2];
///     f("cart_speed")    = std::abs(obs_buf[1]);
/// }
/// ```
///
/// Rules: the same names in the same order on every call, each feature one float, at most
/// `elemental::max_features` of them; only `<cmath>`, `<algorithm>`, `<array>`, `<limits>` and this
/// header; no I/O, no threads, no globals with state.
///
/// The EUREKA baseline's reward contract uses the same machinery:
///
/// ```cpp
/// float compute_reward(const float* obs_buf, const float* action, elemental::RewardTerms& terms) {
///     terms("upright") = std::cos(obs_buf[2]);
///     return terms("upright");
/// }
/// ```
///
/// This header is deliberately free of Eigen and of anything heavy: it is all a module's
/// translation unit parses (precompiled once per compiler and flags), so a module compiles in a
/// fraction of a second. The bottom half (`elemental::detail` and the `extern "C"` descriptor) is
/// the binary boundary between a module and the host; model code never names it.
///
/// Classic include guards rather than `#pragma once`: GCC does not honour `#pragma once` for a
/// header that is also used as a precompiled header, and model code includes this header a
/// second time after the generated prelude.
#ifndef ELEMENTAL_FEATURE_API_HPP
#define ELEMENTAL_FEATURE_API_HPP

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <exception>
#include <limits>

namespace elemental {

/// The most features (or reward terms) one function may define.
inline constexpr int max_features = 64;
/// The longest feature name, in bytes.
inline constexpr int max_feature_name_length = 64;

namespace detail {

/// The storage behind `Features` and `RewardTerms`: one call of the model's function writes
/// its k-th named value into `values[k]`. In *recording* mode (the first observation of a
/// batch) the names are remembered; in *checking* mode every name must match the remembered
/// one at the same position, which costs one pointer comparison when the model uses string
/// literals (the usual case) and a string comparison otherwise.
class named_outputs {
public:
    named_outputs(const char** names, float* values, int capacity, bool recording,
                  std::uint32_t* hashes = nullptr) noexcept
        : names_(names), values_(values), hashes_(hashes), capacity_(capacity), recording_(recording) {}

    /// The value called `name` (zero before the model writes it).
    float& operator()(const char* name) noexcept {
        const int k = count_++;
        if (k < capacity_) [[likely]] {
            if (name != names_[k]) [[unlikely]]
                on_other_pointer(k, name);
            values_[k] = 0.0f;
            return values_[k];
        }
        scratch_ = 0.0f;
        return scratch_;
    }

    [[nodiscard]] int count() const noexcept { return count_; }
    [[nodiscard]] bool overflowed() const noexcept { return count_ > capacity_; }
    /// First position whose name differed from the recorded one, or -1.
    [[nodiscard]] int mismatch() const noexcept { return mismatch_; }
    void restart(float* values) noexcept {
        values_ = values;
        count_ = 0;
        recording_ = false;
    }

    named_outputs(const named_outputs&) = delete;
    named_outputs& operator=(const named_outputs&) = delete;

    /// FNV-1a of a name's text (recorded with the pointer, to tell a rewritten buffer from a literal).
    static std::uint32_t text_hash(const char* s) noexcept {
        std::uint32_t h = 2166136261u;
        if (s != nullptr)
            for (; *s != 0; ++s) h = (h ^ static_cast<unsigned char>(*s)) * 16777619u;
        return h;
    }

private:
    static bool same_text(const char* a, const char* b) noexcept {
        if (a == nullptr || b == nullptr) return a == b;
        while (*a != 0 && *a == *b) {
            ++a;
            ++b;
        }
        return *a == *b;
    }
    void on_other_pointer(int k, const char* name) noexcept {
        if (recording_) {
            names_[k] = name;
            if (hashes_ != nullptr) hashes_[k] = text_hash(name);
        } else if (same_text(name, names_[k])) {
            names_[k] = name; // same text at a new address: compare by pointer from now on
        } else if (mismatch_ < 0) {
            mismatch_ = k;
        }
    }

    const char** names_;
    float* values_;
    std::uint32_t* hashes_;
    int capacity_;
    int count_ = 0;
    int mismatch_ = -1;
    bool recording_;
    float scratch_ = 0.0f;
};

} // namespace detail

/// The named features of one observation: `f("name") = value;`. Call it once per feature, with
/// the same names in the same order for every observation.
class Features final : public detail::named_outputs {
public:
    using detail::named_outputs::named_outputs;
};

/// The named components of a reward (the EUREKA baseline's contract): `terms("name") = value;`,
/// and the function returns the reward itself.
class RewardTerms final : public detail::named_outputs {
public:
    using detail::named_outputs::named_outputs;
};

// ---- helpers for our tasks' observations (quaternions are x, y, z, w as in IsaacGym) ----------

/// x squared.
constexpr float square(float x) noexcept { return x * x; }
/// Euclidean length of (x, y).
inline float norm2(float x, float y) noexcept { return std::sqrt(x * x + y * y); }
/// Euclidean length of (x, y, z).
inline float norm3(float x, float y, float z) noexcept { return std::sqrt(x * x + y * y + z * z); }
/// Euclidean length of the 3-vector at v.
inline float norm3(const float* v) noexcept { return norm3(v[0], v[1], v[2]); }
/// Dot product of the 3-vectors at a and b.
constexpr float dot3(const float* a, const float* b) noexcept { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
/// Angle wrapped into [-pi, pi).
inline float wrap_angle(float a) noexcept {
    constexpr float two_pi = 6.28318530717958647692f;
    return a - two_pi * std::floor((a + 3.14159265358979323846f) / two_pi);
}
/// Rotates v by the unit quaternion q = (x, y, z, w); writes the result to out.
inline void quat_rotate(const float* q, const float* v, float* out) noexcept {
    const float x = q[0], y = q[1], z = q[2], w = q[3];
    // v' = v + 2w (u x v) + 2 u x (u x v), u = (x, y, z)
    const float tx = 2.0f * (y * v[2] - z * v[1]);
    const float ty = 2.0f * (z * v[0] - x * v[2]);
    const float tz = 2.0f * (x * v[1] - y * v[0]);
    out[0] = v[0] + w * tx + (y * tz - z * ty);
    out[1] = v[1] + w * ty + (z * tx - x * tz);
    out[2] = v[2] + w * tz + (x * ty - y * tx);
}
/// exp(-x / temperature): the smooth "closeness" kernel reward code often uses.
inline float exp_kernel(float x, float temperature) noexcept { return std::exp(-x / temperature); }

} // namespace elemental

// =============================================================================================
// The binary boundary (not for model code). A module exports one function,
// `elemental_module_v1()`, returning a pointer to a static descriptor: plain C types only, no
// C++ type or exception crosses it (after MuJoCo's versioned plugin descriptor, mjplugin.h).
// Batches are column-major: observation i is obs[i*obs_dim .. i*obs_dim+obs_dim), its outputs
// out[i*num_outputs .. ). Names travel as consecutive NUL-terminated strings.
// =============================================================================================
extern "C" {

#define ELEMENTAL_MODULE_ABI_VERSION 1
#define ELEMENTAL_MODULE_ENTRY "elemental_module_v1"

/// Which contract the model's function follows.
#define ELEMENTAL_CONTRACT_FEATURES 1 /* void compute_feature(const float*, Features&) */
#define ELEMENTAL_CONTRACT_REWARD 2   /* float compute_reward(const float*, const float*, RewardTerms&) */

/// Status codes of `discover` and `compute`.
#define ELEMENTAL_STATUS_OK 0
#define ELEMENTAL_STATUS_BAD_ARGUMENTS 1 /* null pointer, wrong count or capacity */
#define ELEMENTAL_STATUS_TOO_MANY 2      /* more than max_features outputs */
#define ELEMENTAL_STATUS_NAMES_CHANGED 3 /* a name or the number of names differs between calls */
#define ELEMENTAL_STATUS_EXCEPTION 4     /* the model's code threw; message holds what() */
#define ELEMENTAL_STATUS_NAME_BUFFER 5   /* names do not fit the caller's buffer */
#define ELEMENTAL_STATUS_DYNAMIC_NAMES 6 /* one buffer passed for several names (names must be literals) */

typedef struct elemental_module_desc {
    uint32_t abi_version; /* ELEMENTAL_MODULE_ABI_VERSION */
    uint32_t struct_size; /* sizeof(elemental_module_desc) of the module's build */
    int32_t contract;     /* ELEMENTAL_CONTRACT_* */
    int32_t obs_dim;      /* the observation size the module was generated for */
    int32_t act_dim;      /* the action size (reward contract), else 0 */
    int32_t max_outputs;  /* max_features (+1 for the reward row of the reward contract) */
    /* Runs the function on one observation (and action) and writes its output names into
       names[0, names_capacity) as consecutive NUL-terminated strings; *count = their number.
       The reward contract's first output is the reward itself, named "reward". */
    int32_t (*discover)(const float* obs, const float* act, char* names, int32_t names_capacity, int32_t* count,
                        char* message, int32_t message_capacity);
    /* Evaluates n observations (obs_dim x n) and actions (act_dim x n, or null) into
       out (num_outputs x n). `names` are the expected names as `discover` wrote them; on
       NAMES_CHANGED or EXCEPTION, *where is the offending observation and *slot the output. */
    int32_t (*compute)(const float* obs, const float* act, int64_t n, const char* names, int32_t num_outputs,
                       float* out, int64_t* where, int32_t* slot, char* message, int32_t message_capacity);
} elemental_module_desc;

typedef const elemental_module_desc* (*elemental_module_entry_fn)(void);

} // extern "C"

namespace elemental::detail {

inline void copy_message(char* dst, int32_t cap, const char* src) noexcept {
    if (dst == nullptr || cap <= 0) return;
    int32_t i = 0;
    if (src != nullptr)
        for (; i + 1 < cap && src[i] != 0; ++i) dst[i] = src[i];
    dst[i] = 0;
}

/// The model's function adapted to one call shape: outputs of observation `obs` (and `act`).
/// Features write every output; the reward contract writes the reward into output 0.
template <auto Fn>
struct contract_call;

template <void (*Fn)(const float*, Features&)>
struct contract_call<Fn> {
    static constexpr int32_t contract = ELEMENTAL_CONTRACT_FEATURES;
    static constexpr int first = 0; // outputs before the named ones
    static void call(const float* obs, const float*, const char** names, float* values, int cap, int& count,
                     bool recording, int& mismatch, bool& overflow, std::uint32_t* hashes = nullptr) {
        Features f(names, values, cap, recording, hashes);
        Fn(obs, f);
        count = f.count();
        mismatch = f.mismatch();
        overflow = f.overflowed();
    }
};

template <float (*Fn)(const float*, const float*, RewardTerms&)>
struct contract_call<Fn> {
    static constexpr int32_t contract = ELEMENTAL_CONTRACT_REWARD;
    static constexpr int first = 1;
    static void call(const float* obs, const float* act, const char** names, float* values, int cap, int& count,
                     bool recording, int& mismatch, bool& overflow, std::uint32_t* hashes = nullptr) {
        RewardTerms t(names + 1, values + 1, cap - 1, recording, hashes != nullptr ? hashes + 1 : nullptr);
        values[0] = Fn(obs, act, t);
        count = t.count() + 1;
        mismatch = t.mismatch() < 0 ? -1 : t.mismatch() + 1;
        overflow = t.overflowed();
    }
};

inline int32_t append_name(char* names, int32_t cap, int32_t& used, const char* name) noexcept {
    if (name == nullptr) name = "";
    int32_t len = 0;
    while (name[len] != 0) ++len;
    if (used + len + 1 > cap) return ELEMENTAL_STATUS_NAME_BUFFER;
    for (int32_t i = 0; i < len; ++i) names[used + i] = name[i];
    names[used + len] = 0;
    used += len + 1;
    return ELEMENTAL_STATUS_OK;
}

template <auto Fn>
int32_t discover(const float* obs, const float* act, char* names, int32_t names_capacity, int32_t* count,
                 char* message, int32_t message_capacity) noexcept {
    using C = contract_call<Fn>;
    copy_message(message, message_capacity, "");
    if (obs == nullptr || names == nullptr || count == nullptr) return ELEMENTAL_STATUS_BAD_ARGUMENTS;
    constexpr int cap = max_features + C::first;
    const char* ptrs[cap] = {};
    if constexpr (C::first == 1) ptrs[0] = "reward";
    float values[cap] = {};
    std::uint32_t hashes[cap] = {};
    int n = 0, mismatch = -1;
    bool overflow = false;
    try {
        C::call(obs, act, ptrs, values, cap, n, true, mismatch, overflow, hashes);
    } catch (const std::exception& e) {
        copy_message(message, message_capacity, e.what());
        return ELEMENTAL_STATUS_EXCEPTION;
    } catch (...) {
        copy_message(message, message_capacity, "an exception that is not a std::exception");
        return ELEMENTAL_STATUS_EXCEPTION;
    }
    *count = n;
    if (overflow) return ELEMENTAL_STATUS_TOO_MANY;
    // Names are compared by address first, so a name must not live in a buffer that is
    // rewritten for the next one (a char array filled in a loop): its text now must be the
    // text it had when it was passed.
    for (int k = C::first; k < n; ++k)
        if (ptrs[k] != nullptr && named_outputs::text_hash(ptrs[k]) != hashes[k]) return ELEMENTAL_STATUS_DYNAMIC_NAMES;
    int32_t used = 0;
    for (int k = 0; k < n; ++k)
        if (const int32_t s = append_name(names, names_capacity, used, ptrs[k]); s != ELEMENTAL_STATUS_OK) return s;
    return ELEMENTAL_STATUS_OK;
}

// `flatten` inlines the model's function (and its helpers) into the batch loop, so the
// `Features` object dissolves into registers and `f("name") = v` costs what a direct store
// costs: the model's function has external linkage and is not declared inline, so -O2 alone
// would call it per observation with the named_outputs state in memory.
template <auto Fn, int ObsDim, int ActDim>
[[gnu::flatten]] int32_t compute(const float* obs, const float* act, int64_t n, const char* names, int32_t num_outputs, float* out,
                int64_t* where, int32_t* slot, char* message, int32_t message_capacity) noexcept {
    using C = contract_call<Fn>;
    copy_message(message, message_capacity, "");
    if (where != nullptr) *where = -1;
    if (slot != nullptr) *slot = -1;
    constexpr int cap = max_features + C::first;
    if (obs == nullptr || out == nullptr || names == nullptr || n < 0 || num_outputs <= C::first ||
        num_outputs > cap || (ActDim > 0 && act == nullptr))
        return ELEMENTAL_STATUS_BAD_ARGUMENTS;
    // The expected names become the reference of the first observation's check; afterwards
    // each observation is compared against the pointers the model actually passed.
    const char* ptrs[cap] = {};
    for (int k = 0; k < num_outputs; ++k) {
        ptrs[k] = names;
        while (*names != 0) ++names;
        ++names;
    }
    int64_t i = 0;
    try {
        for (; i < n; ++i) {
            int count = 0, mismatch = -1;
            bool overflow = false;
            C::call(obs + i * ObsDim, ActDim > 0 ? act + i * ActDim : nullptr, ptrs, out + i * num_outputs,
                    num_outputs, count, false, mismatch, overflow);
            if (mismatch >= 0 || count != num_outputs) [[unlikely]] {
                if (where != nullptr) *where = i;
                if (slot != nullptr) *slot = mismatch >= 0 ? mismatch : std::min(count, num_outputs);
                return ELEMENTAL_STATUS_NAMES_CHANGED;
            }
        }
    } catch (const std::exception& e) {
        if (where != nullptr) *where = i;
        copy_message(message, message_capacity, e.what());
        return ELEMENTAL_STATUS_EXCEPTION;
    } catch (...) {
        if (where != nullptr) *where = i;
        copy_message(message, message_capacity, "an exception that is not a std::exception");
        return ELEMENTAL_STATUS_EXCEPTION;
    }
    return ELEMENTAL_STATUS_OK;
}

/// The descriptor of a module whose model function is `Fn` (the generated wrapper defines
/// `elemental_module_v1()` returning `&descriptor<...>::value`).
template <auto Fn, int ObsDim, int ActDim>
struct descriptor {
    static constexpr elemental_module_desc value = {
        ELEMENTAL_MODULE_ABI_VERSION,
        static_cast<uint32_t>(sizeof(elemental_module_desc)),
        contract_call<Fn>::contract,
        ObsDim,
        ActDim,
        max_features + contract_call<Fn>::first,
        &discover<Fn>,
        &compute<Fn, ObsDim, ActDim>,
    };
};

} // namespace elemental::detail

#endif // ELEMENTAL_FEATURE_API_HPP

#pragma once
/// \file
/// The contracts a model-written function can follow, and the translation unit generated around
/// its source. The JIT path (extract, check, compile, cache, probe, load) is generic over a
/// `contract`; the feature contract is ELEMENTAL's, the reward contract is the EUREKA baseline's
/// (the model writes the reward itself, returning it and its named terms).
#include <elemental/feature_api.hpp>

#include <string>
#include <string_view>

namespace elemental {

enum class contract_kind { features = ELEMENTAL_CONTRACT_FEATURES, reward = ELEMENTAL_CONTRACT_REWARD };

/// What the model must write, as the extractor, the checks and the diagnostics see it.
struct contract {
    contract_kind kind;
    std::string_view function_name; ///< e.g. "compute_feature"
    std::string_view signature;     ///< as shown to the model
    std::string_view pointer_type;  ///< the C++ type the generated wrapper binds the function to
    std::string_view output_noun;   ///< "feature" / "reward term" in diagnostics
    bool takes_action;              ///< the function reads an action (reward contract)
};

/// ELEMENTAL's feature function: `void compute_feature(const float* obs_buf, elemental::Features& f)`.
inline const contract& feature_contract() {
    static const contract c{contract_kind::features, "compute_feature",
                            "void compute_feature(const float* obs_buf, elemental::Features& f)",
                            "void (*)(const float*, ::elemental::Features&)", "feature", false};
    return c;
}

/// The EUREKA baseline's reward function:
/// `float compute_reward(const float* obs_buf, const float* action, elemental::RewardTerms& terms)`.
/// Its module's first output row is the reward (named "reward"), then the terms.
inline const contract& reward_contract() {
    static const contract c{contract_kind::reward, "compute_reward",
                            "float compute_reward(const float* obs_buf, const float* action, elemental::RewardTerms& terms)",
                            "float (*)(const float*, const float*, ::elemental::RewardTerms&)", "reward term", true};
    return c;
}

/// File names the compiler reports for the model's code and for the generated wrapper; an error
/// located in the wrapper means the model's function is missing or has the wrong signature.
inline constexpr std::string_view model_file_name = "feature.cpp";
inline constexpr std::string_view wrapper_file_name = "elemental_wrapper.cpp";

/// The translation unit compiled for `source`: the API header first (so its precompiled form
/// is used), the model's code with its own line numbers, then the descriptor export. Line
/// numbers in diagnostics are those of `source` as extracted.
inline std::string generate_translation_unit(const contract& c, std::string_view source, int obs_dim, int act_dim) {
    std::string tu;
    tu.reserve(source.size() + 1024);
    tu += "#include <elemental/feature_api.hpp>\n#line 1 \"";
    tu += model_file_name;
    tu += "\"\n";
    tu += source;
    if (!source.empty() && source.back() != '\n') tu += '\n';
    tu += "#line 1 \"";
    tu += wrapper_file_name;
    tu += "\"\nnamespace elemental_generated {\nusing entry_type = ";
    tu += c.pointer_type;
    tu += ";\nconstexpr entry_type entry = &";
    tu += c.function_name;
    tu += ";\n}\nextern \"C\" __attribute__((visibility(\"default\"))) const elemental_module_desc* "
          "elemental_module_v1() {\n    return &::elemental::detail::descriptor<elemental_generated::entry, ";
    tu += std::to_string(obs_dim);
    tu += ", ";
    tu += std::to_string(c.takes_action ? act_dim : 0);
    tu += ">::value;\n}\n";
    return tu;
}

} // namespace elemental

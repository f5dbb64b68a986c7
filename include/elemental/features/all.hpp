#pragma once
/// \file
/// Everything of the feature-function component: the contract and its module ABI
/// (feature_api.hpp), extraction, source checks, the compiler and its cache, the sandboxed probe,
/// the loaded modules (FeatureFn) and the worker process that evaluates them, the
/// raw-observation baseline and the one-call `build_features`.
#include <elemental/feature_api.hpp>
#include <elemental/features/build.hpp>
#include <elemental/features/cache.hpp>
#include <elemental/features/compiler.hpp>
#include <elemental/features/contract.hpp>
#include <elemental/features/diagnostic.hpp>
#include <elemental/features/extract.hpp>
#include <elemental/features/fault.hpp>
#include <elemental/features/module.hpp>
#include <elemental/features/probe.hpp>
#include <elemental/features/raw_observation.hpp>
#include <elemental/features/runtime_check.hpp>
#include <elemental/features/sandbox.hpp>
#include <elemental/util/sha256.hpp>
#include <elemental/features/source_scan.hpp>
#include <elemental/features/worker.hpp>

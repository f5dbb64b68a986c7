#pragma once
/// \file
/// The matrix products of `mlp` on its own shapes: a layer's weight matrix has few rows (the
/// layer's width: 1 to a few hundred) and the batch many columns (thousands). Eigen's general
/// product packs both operands into blocks before its kernel runs and zeroes the destination
/// first; on PPO's 60 -> [32, 32] -> 8 update that packing and zeroing were a quarter of the time
/// (perf, 2026-12-21: the GEMM kernel 54%, packing the right-hand side 18.6%, the memset 4.8%,
/// packing the left 2.9%). Here neither operand is packed: a column-major weight matrix's column
/// is already a run of whole SIMD packets, and a batch column's entries are read one at a time
/// and broadcast. Each kernel keeps a block of the result in registers (`R` packets of rows by
/// `C` columns) for the whole inner dimension, so every partial sum is added in the same order,
/// whatever the batch size or the block the column falls in.
///
/// Rows are taken in panels of up to four packets; a row count that is not a whole number of
/// packets (or, below one packet, of half packets) goes to Eigen's product. Everything is single
/// precision, column-major, unit inner stride.
#include <Eigen/Core>

#include <algorithm>
#include <cstddef>

// Eigen's packets are vector types (__m512, ...); GCC warns that a template argument drops their
// attributes, as Eigen itself does inside its own headers, where it silences the warning too.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wignored-attributes"
#endif

// The register blocks are arrays indexed by loops of fixed trip count (R, C); they stay in
// registers only when those loops are unrolled completely, which GCC does by itself at -O3 but not
// at -O2 (there the 60 -> [32, 32] -> 8 update ran at half the speed: bench_ppo, 2026-12-21).
#define ELEMENTAL_GEMM_UNROLL _Pragma("GCC unroll 64")

namespace elemental::rl_detail {

namespace gemm_detail {

using Eigen::Index;
using full_packet = Eigen::internal::packet_traits<float>::type;
using half_packet = Eigen::internal::unpacket_traits<full_packet>::half;
template <class P>
inline constexpr int lanes = Eigen::internal::unpacket_traits<P>::size;

/// SIMD registers of the target: 32 with AVX-512 (and on AArch64), 16 with SSE/AVX.
#if defined(EIGEN_VECTORIZE_AVX512) || defined(__aarch64__)
inline constexpr int registers = 32;
#else
inline constexpr int registers = 16;
#endif

/// Columns of a register block of R packets of rows: as many as the registers hold beside the
/// R packets of the other operand and one broadcast, at most 12.
template <int R>
inline constexpr int block_cols = std::max(1, std::min(12, (registers - R - 2) / R));

/// No activation: the value as it is.
struct identity_op {
    template <class P>
    EIGEN_STRONG_INLINE P packetOp(const P& z) const { return z; }
};

/// Y[:, j0..j0+C) = act(b + A X[:, j0..j0+C)), A being m x K with m = R packets of P.
template <class P, int R, int C, class Act>
EIGEN_STRONG_INLINE void nn_block(const float* A, Index lda, const float* bias, const float* X, Index ldx, float* Y,
                                  Index ldy, Index K, Index j0, const Act& act) {
    using namespace Eigen::internal;
    constexpr int L = lanes<P>;
    P acc[R][C];
    ELEMENTAL_GEMM_UNROLL
    for (int r = 0; r < R; ++r) {
        const P b = bias ? ploadu<P>(bias + r * L) : pzero(P{});
        ELEMENTAL_GEMM_UNROLL
        for (int c = 0; c < C; ++c) acc[r][c] = b;
    }
    const float* x = X + j0 * ldx;
    for (Index k = 0; k < K; ++k) {
        P a[R];
        ELEMENTAL_GEMM_UNROLL
        for (int r = 0; r < R; ++r) a[r] = ploadu<P>(A + k * lda + r * L);
        ELEMENTAL_GEMM_UNROLL
        for (int c = 0; c < C; ++c) {
            const P s = pset1<P>(x[c * ldx + k]);
            ELEMENTAL_GEMM_UNROLL
            for (int r = 0; r < R; ++r) acc[r][c] = pmadd(a[r], s, acc[r][c]);
        }
    }
    ELEMENTAL_GEMM_UNROLL
    for (int c = 0; c < C; ++c)
        ELEMENTAL_GEMM_UNROLL
        for (int r = 0; r < R; ++r) pstoreu(Y + (j0 + c) * ldy + r * L, act.packetOp(acc[r][c]));
}

template <class P, int R, class Act>
void nn_rows(const float* A, Index lda, const float* bias, const float* X, Index ldx, float* Y, Index ldy, Index K,
             Index N, const Act& act) {
    constexpr int C = block_cols<R>;
    Index j = 0;
    for (; j + C <= N; j += C) nn_block<P, R, C>(A, lda, bias, X, ldx, Y, ldy, K, j, act);
    for (; j < N; ++j) nn_block<P, R, 1>(A, lda, bias, X, ldx, Y, ldy, K, j, act);
}

/// G[:, k0..k0+C) (+)= D X[k0..k0+C, :]^T, D being m x N with m = R packets of P.
template <class P, int R, int C, bool Accumulate>
EIGEN_STRONG_INLINE void nt_block(const float* D, Index ldd, const float* X, Index ldx, float* G, Index ldg, Index N,
                                  Index k0) {
    using namespace Eigen::internal;
    constexpr int L = lanes<P>;
    P acc[R][C];
    ELEMENTAL_GEMM_UNROLL
    for (int r = 0; r < R; ++r)
        ELEMENTAL_GEMM_UNROLL
        for (int c = 0; c < C; ++c) acc[r][c] = pzero(P{});
    for (Index j = 0; j < N; ++j) {
        P d[R];
        ELEMENTAL_GEMM_UNROLL
        for (int r = 0; r < R; ++r) d[r] = ploadu<P>(D + j * ldd + r * L);
        const float* x = X + j * ldx + k0;
        ELEMENTAL_GEMM_UNROLL
        for (int c = 0; c < C; ++c) {
            const P s = pset1<P>(x[c]);
            ELEMENTAL_GEMM_UNROLL
            for (int r = 0; r < R; ++r) acc[r][c] = pmadd(d[r], s, acc[r][c]);
        }
    }
    ELEMENTAL_GEMM_UNROLL
    for (int c = 0; c < C; ++c)
        ELEMENTAL_GEMM_UNROLL
        for (int r = 0; r < R; ++r) {
            float* g = G + (k0 + c) * ldg + r * L;
            pstoreu(g, Accumulate ? padd(ploadu<P>(g), acc[r][c]) : acc[r][c]);
        }
}

template <class P, int R, bool Accumulate>
void nt_rows(const float* D, Index ldd, const float* X, Index ldx, float* G, Index ldg, Index N, Index K) {
    constexpr int C = block_cols<R>;
    Index k = 0;
    for (; k + C <= K; k += C) nt_block<P, R, C, Accumulate>(D, ldd, X, ldx, G, ldg, N, k);
    for (; k < K; ++k) nt_block<P, R, 1, Accumulate>(D, ldd, X, ldx, G, ldg, N, k);
}

/// Calls f.operator()<P, R>(row0) for row panels of R <= 4 packets of P that tile m rows exactly
/// (whole packets, or half packets for fewer rows than a packet holds); false, calling nothing,
/// for a row count they do not tile.
template <class F>
bool with_row_panels(Index m, F&& f) {
    auto by = [&](auto packet) {
        using P = decltype(packet);
        constexpr int L = lanes<P>;
        if (m % L != 0) return false;
        for (Index row0 = 0; row0 < m; row0 += 4 * L) {
            switch (std::min<Index>(4, (m - row0) / L)) {
            case 1: f.template operator()<P, 1>(row0); break;
            case 2: f.template operator()<P, 2>(row0); break;
            case 3: f.template operator()<P, 3>(row0); break;
            default: f.template operator()<P, 4>(row0); break;
            }
        }
        return true;
    };
    if (by(full_packet{})) return true;
    if constexpr (lanes<half_packet> < lanes<full_packet>) {
        if (m < lanes<full_packet> && by(half_packet{})) return true;
    }
    return false;
}

} // namespace gemm_detail

/// Y = act(W X + b) (`bias` may be null: no b), W m x k, X k x n, Y m x n. Returns false, and
/// writes nothing, for a row count the kernels do not tile (the caller then uses Eigen). Y must
/// not overlap W, b or X.
template <class Act = gemm_detail::identity_op, class MW, class MX, class MY>
bool small_gemm_nn(const MW& W, const float* bias, const MX& X, MY&& Y, const Act& act = {}) {
    const auto m = W.rows(), k = W.cols(), n = X.cols();
    eigen_assert(X.rows() == k && Y.rows() == m && Y.cols() == n);
    eigen_assert(W.innerStride() == 1 && X.innerStride() == 1 && Y.innerStride() == 1); // column-major, contiguous columns
    return gemm_detail::with_row_panels(m, [&]<class P, int R>(Eigen::Index row0) {
        gemm_detail::nn_rows<P, R>(W.data() + row0, W.outerStride(), bias ? bias + row0 : nullptr, X.data(),
                                   X.outerStride(), Y.data() + row0, Y.outerStride(), k, n, act);
    });
}

/// G = D X^T, or G += D X^T when `accumulate`: D m x n, X k x n, G m x k. False (nothing
/// written) for a row count the kernels do not tile.
template <class MD, class MX, class MG>
bool small_gemm_nt(const MD& D, const MX& X, MG&& G, bool accumulate) {
    const auto m = D.rows(), n = D.cols(), k = X.rows();
    eigen_assert(X.cols() == n && G.rows() == m && G.cols() == k);
    eigen_assert(D.innerStride() == 1 && X.innerStride() == 1 && G.innerStride() == 1);
    return gemm_detail::with_row_panels(m, [&]<class P, int R>(Eigen::Index row0) {
        if (accumulate)
            gemm_detail::nt_rows<P, R, true>(D.data() + row0, D.outerStride(), X.data(), X.outerStride(), G.data() + row0,
                                             G.outerStride(), n, k);
        else
            gemm_detail::nt_rows<P, R, false>(D.data() + row0, D.outerStride(), X.data(), X.outerStride(),
                                              G.data() + row0, G.outerStride(), n, k);
    });
}

} // namespace elemental::rl_detail

#undef ELEMENTAL_GEMM_UNROLL

#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

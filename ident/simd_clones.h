#pragma once
// RAPID_SIMD_CLONES: compile a hot numerical function twice, for baseline x86-64 and for AVX2, and
// let the loader pick the one this CPU runs (GCC function multi-versioning, resolved once via an
// ifunc). The binary stays portable to any x86-64; on this project's machines the AVX2 clone is
// faster (docs/benchmarks.md, "Identification"). The build keeps -ffp-contract off (ISO C++20),
// so both clones perform the same IEEE operations in the same order: results are bit-identical.
// Elsewhere (other compilers or architectures) the macro is empty.

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define RAPID_SIMD_CLONES __attribute__((target_clones("avx2", "default")))
#else
#define RAPID_SIMD_CLONES
#endif

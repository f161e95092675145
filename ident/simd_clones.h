#pragma once
// RAPID_SIMD_CLONES: compile a hot numerical function three times, for baseline x86-64, for AVX2
// and for x86-64-v4 (AVX-512 F/BW/CD/DQ/VL), and let the loader pick the one this CPU runs (GCC
// function multi-versioning, resolved once via an ifunc). The binary stays portable to any
// x86-64; on this project's machines the newer clones are faster (docs/benchmarks.md,
// "Identification" and "Issue 15, twelfth session: identification"). rapid_ident is built with
// -ffp-contract=off (ident/CMakeLists.txt: GCC would otherwise fuse a·b + c into an FMA in the
// x86-64-v4 clone, the only one with FMA), so every clone performs the same IEEE operations in
// the same order: results are bit-identical between them. valgrind has no AVX-512, so under it
// the AVX2 clone runs. Elsewhere (other compilers or architectures) the macro is empty.

#if defined(__x86_64__) && defined(__GNUC__) && !defined(__clang__)
#define RAPID_SIMD_CLONES __attribute__((target_clones("arch=x86-64-v4", "avx2", "default")))
#else
#define RAPID_SIMD_CLONES
#endif

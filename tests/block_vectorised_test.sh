#!/bin/sh
# CTest: every AVX2 and AVX-512 build of the pair block (pair_block.hpp, instantiated in
# src/force_loop.cpp) is vectorised: its disassembly holds a packed square root (every law
# takes R = sqrt(|d|^2)) on ymm (AVX2) or zmm (AVX-512) registers; and so is every build of
# the wall lanes (ForceLoop::wall_math): a packed multiplication (every law forms its
# normal force times the normal; a law without friction has no square root there). The compiler's if-conversion
# decides this, not the source: in sessions 11-13 one law (no friction, no dashpot, 3D) ran
# scalar, its results bit for bit the same, unnoticed (bench/README.md, features, session 14).
# Usage: block_vectorised_test.sh GRANULA_EXE BUILD_TYPE SANITIZE
# Exit 77 (skipped) without nm / objdump, or for a build that is not optimised.
exe=$1
case "$2" in
  Release|RelWithDebInfo|MinSizeRel|"") ;;
  *) echo "SKIPPED: build type $2 is not optimised"; exit 77 ;;
esac
case "$3" in
  ON|on|1|TRUE|true) echo "SKIPPED: sanitizer build"; exit 77 ;;
esac
if ! command -v nm >/dev/null || ! command -v objdump >/dev/null; then
  echo "SKIPPED: nm / objdump not found (binutils)"
  exit 77
fi
# check KIND PATTERN INSTRUCTION: every symbol matching PATTERN holds INSTRUCTION on ymm (AVX2)
# or zmm (AVX-512) registers; prints the count, sets bad.
bad=0
check() {
  syms=$(nm "$exe" | awk '{print $3}' | grep -E "$2")
  if [ -z "$syms" ]; then
    echo "FAILED: no $1 symbols in $exe"
    exit 1
  fi
  total=0
  missing=0
  for s in $syms; do
    total=$((total + 1))
    case "$s" in
      *avx512*) reg=zmm ;;
      *) reg=ymm ;;
    esac
    if ! objdump -d --no-show-raw-insn "$exe" --disassemble="$s" | grep -q "$3.*%$reg"; then
      missing=$((missing + 1))
      echo "NOT VECTORISED: $(echo "$s" | c++filt)"
    fi
  done
  echo "$total $1 builds (AVX2: ymm, AVX-512: zmm), $missing without a packed $3"
  bad=$((bad + missing))
}
check pair-block 'ForceLoop.*(block_round_avx2|block_round_avx512|block_avx2|block_avx512)I' vsqrtpd
check wall-lane 'ForceLoop.*(wall_avx2|wall_avx512)I' vmulpd
[ "$bad" -eq 0 ]

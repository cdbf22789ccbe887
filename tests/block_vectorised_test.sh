#!/bin/sh
# CTest: every AVX2 and AVX-512 build of the pair block (pair_block.hpp, built by simd::pick's
# clones in src/contact/pair_loop.hpp) is vectorised: its disassembly holds a packed square root (every law
# takes R = sqrt(|d|^2)) on ymm (AVX2) or zmm (AVX-512) registers; and so is every build of
# the wall lanes (WallLoop::wall_math): a packed multiplication (every law forms its
# normal force times the normal; a law without friction has no square root there), and of the
# tangential spring's stage share (SpringRecordKernel, pair_block.hpp: a packed multiplication,
# its weight times the slip). The compiler's if-conversion
# decides this, not the source: from 2026-12-21 to 2026-12-22 (ab1b89b to 094e2a8) one law
# (no friction, no dashpot, 3D) ran scalar, its results bit for bit the same, unnoticed.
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
      *Avx512Clone*) reg=zmm ;;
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
check pair-block '(Avx2Clone|Avx512Clone)3run.*PairLoop.*(BlockKernel|BlockRoundKernel)' vsqrtpd
check wall-lane '(Avx2Clone|Avx512Clone)3run.*WallLoop.*WallLaneKernel' vmulpd
check spring-record '(Avx2Clone|Avx512Clone)3run.*SpringRecordKernel' vmulpd
[ "$bad" -eq 0 ]

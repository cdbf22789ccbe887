#!/bin/sh
# Fuzz the case parser with libFuzzer: builds tests/fuzz/fuzz_case into build-fuzz/ with clang
# (GRANULA_FUZZ=ON: -fsanitize=fuzzer,address,undefined) and runs it for SECONDS (default 600)
# with cases/ and tests/bad_cases/ as the seed corpus and a dictionary of the schema's keys.
# New inputs go to build-fuzz/fuzz/corpus, crashes to build-fuzz/fuzz/artifacts (crash-*,
# reproduce with: build-fuzz/tests/fuzz/fuzz_case FILE). The log is build-fuzz/fuzz/fuzz.log.
# Usage: bench/fuzz.sh [SECONDS] [JOBS]   (needs clang and libclang-rt-14-dev on Debian 12)
# Exit status: the fuzzer's (non-zero on a crash, a leak or a timeout it found).
set -eu
case ${1:-} in
  -h|--help) sed -n '2,/^# Exit status/p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
esac
secs=${1:-600}
jobs=${2:-1}
for v in "$secs" "$jobs"; do
  case $v in
    ''|*[!0-9]*) echo "fuzz.sh: '$v' is not a whole number (usage: bench/fuzz.sh [SECONDS] [JOBS]; --help)" >&2; exit 2 ;;
  esac
done
root=$(cd "$(dirname "$0")/.." && pwd)
build=${GRANULA_FUZZ_BUILD:-$root/build-fuzz}
cc=${CC:-clang}
cxx=${CXX:-clang++}
command -v "$cxx" >/dev/null || { echo "fuzz.sh: $cxx not found (apt-get install clang libclang-rt-14-dev)" >&2; exit 1; }
# The libFuzzer runtime: a one-line fuzz target must link.
probe=$(mktemp -d)
printf 'extern "C" int LLVMFuzzerTestOneInput(const unsigned char*, unsigned long) { return 0; }\n' > "$probe/t.cpp"
if ! "$cxx" -fsanitize=fuzzer "$probe/t.cpp" -o "$probe/t" 2> "$probe/log"; then
  echo "fuzz.sh: $cxx cannot link -fsanitize=fuzzer (no libFuzzer runtime: apt-get install libclang-rt-14-dev):" >&2
  cat "$probe/log" >&2
  rm -rf "$probe"
  exit 1
fi
rm -rf "$probe"
cmake -S "$root" -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_COMPILER="$cc" -DCMAKE_CXX_COMPILER="$cxx" \
  -DGRANULA_FUZZ=ON -DGRANULA_BUILD_TESTS=OFF -DGRANULA_BUILD_BENCH=OFF >/dev/null
cmake --build "$build" --target fuzz_case -j2
work=$build/fuzz
mkdir -p "$work/corpus" "$work/artifacts"
# Dictionary: section headers and keys of the schema, and TOML punctuation.
dict=$work/case.dict
{
  cat "$root"/cases/*.toml | sed -n 's/^[[:space:]]*\[\{1,2\}\([A-Za-z_.]*\)\]\{1,2\}.*/\1/p'
  cat "$root"/cases/*.toml "$root"/tests/bad_cases/*.toml | sed -n 's/^[[:space:]#]*\([A-Za-z_][A-Za-z_0-9]*\)[[:space:]]*=.*/\1/p'
} | sort -u | sed 's/.*/"&"/' > "$dict"
printf '%s\n' '"[["' '"]]"' '"= ["' '"= {"' '"\"\"\""' '"1e300"' '"-0.0"' '"nan"' '"inf"' '"true"' >> "$dict"
echo "fuzz.sh: $secs s, $jobs job(s), corpus $work/corpus" >&2
cd "$work"
par=""
[ "$jobs" -gt 1 ] && par="-jobs=$jobs -workers=$jobs"
# (sh has no pipefail: the fuzzer's exit status goes through a file)
status=$work/fuzz.status
rm -f "$status"
# shellcheck disable=SC2086
{
  rc=0
  "$build/tests/fuzz/fuzz_case" -max_total_time="$secs" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1 \
    $par -dict="$dict" -artifact_prefix="$work/artifacts/" \
    "$work/corpus" "$root/cases" "$root/tests/bad_cases" 2>&1 || rc=$?
  echo "$rc" > "$status"
} | tee "$work/fuzz.log"
rc=$(cat "$status" 2>/dev/null || echo 1)
if [ "$rc" != 0 ]; then
  echo "fuzz.sh: the fuzzer exited $rc (a finding: see $work/artifacts and $work/fuzz.log)" >&2
  exit "$rc"
fi
echo "fuzz.sh: no finding in $secs s" >&2

#!/usr/bin/env bash
# Strict compiles (issue 27, item 3): every program the engine can build, with every set of -D
# options it can pass (bake/program_variants.hpp, written out by the kernel_variants tool as the
# exact composed source text), compiled by clang as OpenCL C 1.2 and 3.0 with every optional
# extension and feature switched off (-cl-ext=-all: no cl_khr_fp64, so a double or an unsuffixed
# double constant is an error; in 3.0 no generic address space, no program-scope globals, no
# images), all warnings as errors. What a GPU driver's compiler sees, without a GPU.
# Usage: scripts/strict-kernels.sh KERNEL_VARIANTS_BIN
# Exit: 0 all clean; 1 some compile failed (its diagnostics printed); 77 clang absent (skip).
set -euo pipefail
tool=${1:?usage: strict-kernels.sh KERNEL_VARIANTS_BIN}
clang=${HBAKE_CLANG:-clang-14}
if ! command -v "$clang" >/dev/null; then
  echo "strict-kernels: SKIP: $clang not found (deploy/install-deps.sh installs clang)"
  exit 77
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$tool" "$work/src" >"$work/variants.tsv"
standards=(CL1.2 CL3.0)
# One job per (program, options, standard): "index<TAB>standard".
n=0
: >"$work/jobs"
while IFS=$'\t' read -r file entries options; do
  for std in "${standards[@]}"; do printf '%s\t%s\n' "$n" "$std" >>"$work/jobs"; done
  n=$((n + 1))
done <"$work/variants.tsv"
export clang work
compile_one() {
  local i=$1 std=$2 line file entries options
  line=$(sed -n "$((i + 1))p" "$work/variants.tsv")
  IFS=$'\t' read -r file entries options <<<"$line"
  # shellcheck disable=SC2086  # options are separate -D words
  if ! "$clang" -x cl -cl-std="$std" -target spir64-unknown-unknown \
      -Xclang -finclude-default-header -Xclang -cl-ext=-all \
      -Werror -Wall -Wextra -fsyntax-only $options "$file" >"$work/log.$i.$std" 2>&1 ||
      [ -s "$work/log.$i.$std" ]; then
    { echo "FAIL $std $(basename "$file") [$entries] $options"; cat "$work/log.$i.$std"; } \
      >"$work/fail.$i.$std"
  fi
}
export -f compile_one
start=$(date +%s)
tr '\t' ' ' <"$work/jobs" | xargs -P "$(nproc)" -n 2 bash -c 'compile_one "$@"' _
compiles=$(wc -l <"$work/jobs")
programs=$(cut -f1 "$work/variants.tsv" | sort -u | wc -l)
failed=$(find "$work" -name 'fail.*' | wc -l)
echo "strict-kernels: $n (program, options) pairs from $programs programs x ${#standards[@]}" \
  "standards (${standards[*]}) = $compiles clang compiles, $failed failed," \
  "$(($(date +%s) - start)) s ($("$clang" --version | head -1))"
if [ "$failed" -ne 0 ]; then
  find "$work" -name 'fail.*' -print0 | sort -z | xargs -0 cat
  exit 1
fi

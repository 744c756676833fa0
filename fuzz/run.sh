#!/usr/bin/env bash
# Runs every fuzz target (or the ones named) for TIME seconds each, one after the other, with
# AddressSanitizer, debug assertions and overflow checks, at low priority (nice 15; the
# machines are shared), and prints executions and coverage per target.
#
#   fuzz/run.sh TIME [TARGET...]
#
# Needs `cargo +nightly` and cargo-fuzz (`cargo +nightly install cargo-fuzz --locked`).
# Corpus: fuzz/corpus/TARGET (kept between runs, git-ignored), started from the committed
# fuzz/seeds/TARGET. Logs: fuzz/logs/TARGET.log. A crash, leak, timeout (> 10 s for one
# input) or an over-allocation (one malloc > 64 MB, or RSS > 2 GB, on inputs of at most
# 4 kB; see malloc_mb_for for the targets through faer) stops that target, leaves the
# input in fuzz/artifacts/TARGET/ and makes the script exit 1 after the other targets
# ran (exit 3: the build failed). Minimise one with
#   cargo +nightly fuzz tmin -O -a -s address TARGET fuzz/artifacts/TARGET/crash-...
# and add the minimised input to fuzz/regressions/TARGET/ (run on stable by
# tests/fuzz_regressions.rs).
#
# Environment: FUZZ_JOBS=N runs N workers per target (default 1), FUZZ_NICE (default 15).
# FUZZ_MESH_ONLY=1 builds only the mesh targets (readers and clean: no faer, a much
# cheaper ASan build; what CI runs) and runs them by default. FUZZ_SANITIZER=none builds
# without ASan, into fuzz/target-none (its own build: the ASan one stays), for a
# throughput-only phase: the readers are safe Rust, so ASan finds little there, but
# without it -malloc_limit_mb has no effect (the RSS limit still does; the readers'
# allocation bound is tested on stable by crates/mesh/tests/alloc_bound.rs).
# FUZZ_TRACE_COMPARES=0 builds without comparison tracing (cargo fuzz --no-trace-compares),
# into its own target dir: faster, less guided; for the numeric pipeline_small target.
set -uo pipefail
cd "$(dirname "$0")/.."

usage() { echo "usage: fuzz/run.sh TIME_SECONDS [TARGET...]" >&2; exit 2; }
[ $# -ge 1 ] || usage
time_s="$1"; shift
[[ "$time_s" =~ ^[0-9]+$ ]] || usage

mesh_targets=(read_obj read_off read_ply_ascii read_ply_binary read_stl_ascii read_stl_binary read_xyz clean)
index_targets=(index_file descriptor_cache pipeline pipeline_small)
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  targets=("${mesh_targets[@]}")
  [ "${FUZZ_MESH_ONLY:-0}" = 1 ] || targets+=("${index_targets[@]}")
fi

dict_for() {
  case "$1" in
    read_obj) echo fuzz/dict/obj.dict ;;
    read_off) echo fuzz/dict/off.dict ;;
    read_ply_*) echo fuzz/dict/ply.dict ;;
    read_stl_ascii) echo fuzz/dict/stl.dict ;;
    *) echo "" ;;
  esac
}

# The largest single malloc allowed. 64 MB for the mesh targets (inputs are at most 4 kB);
# the targets through faer get 2 x L3 more: faer's matrix product (private-gemm-x86) takes
# one scratch buffer of twice the L3 cache per thread on first use, whatever the input
# (75 MB on a 36 MB-L3 Xeon: the pipeline "OOM" of the first CI smoke run).
l3_mb=$(( $(getconf LEVEL3_CACHE_SIZE 2>/dev/null || echo 0) >> 20 ))
[ "$l3_mb" -gt 0 ] || l3_mb=128 # unknown: assume a big one
malloc_mb_for() {
  case "$1" in
    index_file|descriptor_cache|pipeline*) echo $((64 + 2 * l3_mb + 16)) ;;
    *) echo 64 ;;
  esac
}

# The longest input libFuzzer makes. 4 kB for most targets; 8 kB for the descriptor cache
# (an entry's header and one small shape's rows); 1 kB for binary STL: 84 bytes of header
# and 50 per triangle, so 1 kB is 18 triangles, which reach every branch of the reader and
# of the cleaning after it, while 4 kB inputs (80 triangles, four cleans each) ran at only
# 150-300 executions per second under ASan.
max_len_for() {
  case "$1" in
    descriptor_cache) echo 8192 ;;
    pipeline_small) echo 512 ;;
    read_stl_binary) echo 1024 ;;
    *) echo 4096 ;;
  esac
}

sanitizer="${FUZZ_SANITIZER:-address}"
flags=(-O -a -s "$sanitizer")
[ "$sanitizer" = address ] || flags+=(--target-dir "fuzz/target-$sanitizer")
if [ "${FUZZ_TRACE_COMPARES:-1}" = 0 ]; then
  # Its own build too. For the numeric targets (pipeline_small): comparison tracing in
  # faer's loops was half of their time under ASan (60 executions per second with it).
  flags+=(--no-trace-compares --target-dir "fuzz/target-$sanitizer-notc")
fi
if [ "${FUZZ_MESH_ONLY:-0}" = 1 ]; then
  flags+=(--no-default-features)
  for t in "${targets[@]}"; do
    case " ${index_targets[*]} " in *" $t "*)
      echo "error: $t needs the index feature (unset FUZZ_MESH_ONLY)" >&2; exit 2 ;;
    esac
  done
fi
nice_n="${FUZZ_NICE:-15}"
what="sanitizer: $sanitizer"
[ "${FUZZ_MESH_ONLY:-0}" = 1 ] && what+=", mesh targets only"
echo "== building the fuzz targets (nightly, $what)"
nice -n "$nice_n" cargo +nightly fuzz build "${flags[@]}" || exit 3 # 3: no build (1: findings)

mkdir -p fuzz/logs
failed=()
printf '%-18s %12s %8s %8s %10s %s\n' target executions exec/s cov ft corpus >fuzz/logs/summary.txt
for t in "${targets[@]}"; do
  mkdir -p "fuzz/corpus/$t" "fuzz/artifacts/$t"
  args=(-max_total_time="$time_s" -rss_limit_mb=2048 -malloc_limit_mb="$(malloc_mb_for "$t")" -timeout=10
        -max_len="$(max_len_for "$t")" -print_final_stats=1 -artifact_prefix="fuzz/artifacts/$t/")
  d="$(dict_for "$t")"
  [ -n "$d" ] && args+=(-dict="$d")
  if [ "${FUZZ_JOBS:-1}" -gt 1 ]; then
    args+=(-fork="$FUZZ_JOBS")
  fi
  log="fuzz/logs/$t.log"
  echo "== $t for ${time_s}s (log: $log)"
  ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1}" \
    nice -n "$nice_n" cargo +nightly fuzz run "${flags[@]}" "$t" "fuzz/corpus/$t" "fuzz/seeds/$t" \
      -- "${args[@]}" >"$log" 2>&1
  rc=$?
  execs="$(grep -o 'stat::number_of_executed_units: *[0-9]*' "$log" | tail -1 | grep -o '[0-9]*$')"
  rate="$(grep -o 'stat::average_exec_per_sec: *[0-9]*' "$log" | tail -1 | grep -o '[0-9]*$')"
  last="$(grep -E '^#[0-9]+' "$log" | tail -1)"
  cov="$(sed -n 's/.* cov: \([0-9]*\).*/\1/p' <<<"$last")"
  ft="$(sed -n 's/.* ft: \([0-9]*\).*/\1/p' <<<"$last")"
  corp="$(sed -n 's/.* corp: \([0-9]*\/[0-9a-zA-Z]*\).*/\1/p' <<<"$last")"
  if [ -z "$execs" ]; then # -fork mode prints no final stats: take the last status line.
    execs="$(sed -n 's/^#\([0-9]*\).*/\1/p' <<<"$last")"
  fi
  printf '%-18s %12s %8s %8s %10s %s\n' "$t" "${execs:-?}" "${rate:-?}" "${cov:-?}" "${ft:-?}" "${corp:-?}" \
    | tee -a fuzz/logs/summary.txt
  if [ $rc -ne 0 ]; then
    echo "   FAILED (exit $rc): $(grep -m1 -E 'ERROR|panicked|SUMMARY|out-of-memory|timeout' "$log")"
    ls "fuzz/artifacts/$t" | sed 's/^/   artifact: /'
    failed+=("$t")
  fi
done
echo "== summary (fuzz/logs/summary.txt)"
cat fuzz/logs/summary.txt
if [ ${#failed[@]} -gt 0 ]; then
  echo "error: fuzz targets failed: ${failed[*]}" >&2
  exit 1
fi

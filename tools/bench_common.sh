# Shared by the benchmark scripts (tools/bench_*.sh), sourced after they cd to the repository root.

timed() {  # timed LOG COMMAND...: runs it, keeps its output in LOG, writes "seconds peak-KB" to LOG.time
  local log=$1; shift
  if [ -x /usr/bin/time ]; then /usr/bin/time -f "%e %M" -o "$log.time" "$@" > "$log" 2>&1
  else local t0=$SECONDS; "$@" > "$log" 2>&1; echo "$((SECONDS - t0)) 0" > "$log.time"; fi
}

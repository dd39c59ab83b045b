#!/usr/bin/env bash
# Nightly regression job: run a suite, compare it with the committed baseline, keep the last N runs.
#
#   scripts/nightly.sh [--suite nightly] [--keep 14] [--out results/nightly] [--baseline FILE]
#                      [--executor local|ray] [--workers N]
#
# Exit code: that of `hsb suite ... --baseline` (0 within tolerance or better, 1 on a regression, a
# missing episode or a new error, 2 on bad input). For cron:
#   30 2 * * *  cd /path/to/humanoid-slam-bench && scripts/nightly.sh >> results/nightly.log 2>&1
set -euo pipefail

suite=nightly
keep=14
out=results/nightly
baseline=
executor=local
workers=$(nproc 2>/dev/null || echo 2)
while [[ $# -gt 0 ]]; do
  case "$1" in
    --suite) suite=$2; shift 2 ;;
    --keep) keep=$2; shift 2 ;;
    --out) out=$2; shift 2 ;;
    --baseline) baseline=$2; shift 2 ;;
    --executor) executor=$2; shift 2 ;;
    --workers) workers=$2; shift 2 ;;
    -h|--help) sed -n '2,10p' "$0"; exit 0 ;;
    *) echo "nightly.sh: error: unknown argument $1" >&2; exit 2 ;;
  esac
done
if ! [[ "$keep" =~ ^[1-9][0-9]*$ ]]; then echo "nightly.sh: error: --keep must be a positive integer" >&2; exit 2; fi

cd "$(dirname "$0")/.."
export MUJOCO_GL="${MUJOCO_GL:-egl}" PYOPENGL_PLATFORM="${PYOPENGL_PLATFORM:-egl}" OPENBLAS_NUM_THREADS=1
hsb=(.venv/bin/python -m harness.cli)
mkdir -p "$(dirname "$out")"
baseline=${baseline:-results/baselines/$suite/summary.json}

rc=0
if [[ -f "$baseline" ]]; then
  "${hsb[@]}" suite "$suite" --executor "$executor" --workers "$workers" --out "$out" --baseline "$baseline" \
    | tee "$out.compare.txt" || rc=$?
else
  echo "nightly.sh: no baseline at $baseline: running without a comparison" >&2
  "${hsb[@]}" suite "$suite" --executor "$executor" --workers "$workers" --out "$out" || rc=$?
fi
if [[ -d "$out/latest" ]]; then cp "$out.compare.txt" "$out/latest/compare.txt" 2>/dev/null || true; fi

# keep the newest $keep run folders (names are UTC timestamps, so they sort by age); `latest` stays
mapfile -t runs < <(find "$out" -mindepth 1 -maxdepth 1 -type d -name '20*' -printf '%f\n' | sort -r)
for old in "${runs[@]:$keep}"; do rm -rf -- "${out:?}/$old"; done
exit "$rc"

#!/usr/bin/env bash
# Re-creates reports/study/ (the report of the default study) from a clean checkout.
# About 7 minutes on a 2-core machine with lavapipe; the intermediate folders go to $WORK.
set -euo pipefail
cd "$(dirname "$0")/../.."
WORK="${WORK:-target/report-work}"
rm -rf "$WORK"
T="cargo run --release --quiet --"
$T study paper-fig15-study --out "$WORK/study"
$T sensitivity paper-fig15-study --samples 1024 --out "$WORK/sensitivity"
$T mistuning paper-fig15 --out "$WORK/mistuning-dual"
$T mistuning paper-fig14 --out "$WORK/mistuning-single"
$T fleet scenarios/fleet-example.csv --out "$WORK/fleet"
$T reliability paper-fig15-study --limit elem_coupling_max_torque_rating --backend cpu --out "$WORK/reliability"
rm -rf reports/study/*.png reports/study/report.md reports/study/*_assessment.md
$T report "$WORK/study" "$WORK/sensitivity" "$WORK/mistuning-dual" "$WORK/mistuning-single" "$WORK/fleet" "$WORK/reliability" --out reports/study

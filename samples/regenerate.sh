#!/usr/bin/env bash
# Rewrite every sample's expected table from the current fk. Run it only after
# a change whose new output you have checked: tests/test_cli.py compares the
# tables with fk's output and, independently, with a root-to-joint product.
set -euo pipefail
cd "$(dirname "$0")"
FK=${FK:-../.venv/bin/fk}
for name in arm4 planar2 humanoid; do
  angles=$(ls "$name/$name".angles.*)
  "$FK" pose "$name/$name.json" -a "$angles" -o "$name/$name.expected.csv"
done

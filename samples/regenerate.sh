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
# Golden plots (compared with OpenImageIO in tests/test_plot.py), and the README's images.
"$FK" plot arm4/arm4.json -a arm4/arm4.angles.csv --view side --trace tip2,tip3 --size 480x360 -o arm4/arm4.plot.png -q
"$FK" plot planar2/planar2.json -a planar2/planar2.angles.json --grid --size 480x360 -o planar2/planar2.plot.png -q
"$FK" plot humanoid/humanoid.json --set l_shoulder=0,0,-45 --view front,side,top --size 640x360 -o humanoid/humanoid.plot.png -q
mkdir -p ../docs
"$FK" plot humanoid/humanoid.json --set l_shoulder=0,0,-45 --set r_elbow=60 --set l_hip=0,-30,0 --set l_knee=45 --view front,side,top --size 960x420 -o ../docs/humanoid.png -q
"$FK" plot arm4/arm4.json -a arm4/arm4.angles.csv --view side --trace tip2,tip3 --size 640x480 -o ../docs/arm4-trace.png -q

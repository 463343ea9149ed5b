#!/usr/bin/env bash
# Seeds for the libFuzzer targets: the bundled data, the GDAL test TIFFs and
# the regression corpus of the `cargo test` fuzzers, into fuzz/corpus/TARGET/.
set -euo pipefail
cd "$(dirname "$0")/.."
c=fuzz/corpus
mkdir -p $c/png_jpeg $c/tiff $c/route_csv $c/flight_csv $c/scenario $c/base
cp data/aerial/*.jpg crates/terranav/tests/data/fuzz/bombs/*.png crates/terranav/tests/data/fuzz/bombs/*.jpg $c/png_jpeg/
cp crates/terranav/tests/data/gis/*.tif crates/terranav/tests/data/fuzz/geotiff/*.tif crates/terranav/tests/data/fuzz/bombs/*.tif $c/tiff/
cp data/routes/*.csv $c/route_csv/
printf 'image,x_m,y_m,z_m,heading_deg\nf0.png,0,0,50,0\nf1.png,10,0,50,90\n' > $c/flight_csv/flight.csv
cp data/scenarios/*.toml $c/scenario/
# A small base: the one the fuzz tests build (written by them to their scratch folder).
ls /dev/shm/terranav-fuzz-*/*/seed.tnav 2>/dev/null | head -1 | xargs -r -I{} cp {} $c/base/seed.tnav

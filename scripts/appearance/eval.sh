#!/usr/bin/env bash
# Recognition under a change of appearance and of pose (issue 11): bases
# built from one image, query frames cut from a co-registered other band or
# sensor (`eval --query-map`), or from the same image with large heading and
# altitude errors; one `terranav eval` table per condition, every member,
# the ensemble and NCC on the same queries. Not part of scripts/test.sh.
#
# Usage: scripts/appearance/eval.sh [TRIALS] [SEED] [CONDITION...]
#   TRIALS   query frames per condition (default 1000)
#   conditions (default all): landsat-red landsat-nir rotterdam-red
#     rotterdam-green rotterdam-nir atlanta-pose10 atlanta-pose15
#     vegas-pose10 vegas-pose15 landsat-vis-red landsat-vis-green
#     rotterdam-ms-red rotterdam-ms-green rotterdam-ms-blue rotterdam-ms-nir
#     landsat-pose10 landsat-pose15 rotterdam-pose10 rotterdam-pose15 and
#     both changes at once: landsat-red-pose10 landsat-nir-pose10
#     rotterdam-red-pose10 rotterdam-nir-pose10; the other way round (panchromatic frames
#     against a multispectral base): rotterdam-pan-msgrey rotterdam-pan-msnir
#   negatives-CONDITION: CONDITION's frames cut at off-route places only
#     (`--negatives 1`; where the route covers the map, anywhere, each
#     searched with the checkpoints near it held out): the share of
#     off-route frames accepted. Not in the default list.
# Work files (band images, routes, bases) in target/appearance/.
# $TERRANAV overrides the binary (default: a release build of this tree).
set -euo pipefail
ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
cd "$ROOT"
TRIALS=${1:-1000}
SEED=${2:-1}
shift $(( $# > 2 ? 2 : $# ))
CONDITIONS=${*:-landsat-red landsat-nir rotterdam-red rotterdam-green rotterdam-nir atlanta-pose10 atlanta-pose15 vegas-pose10 vegas-pose15 landsat-vis-red landsat-vis-green rotterdam-ms-red rotterdam-ms-green rotterdam-ms-blue rotterdam-ms-nir landsat-pose10 landsat-pose15 rotterdam-pose10 rotterdam-pose15 landsat-red-pose10 landsat-nir-pose10 rotterdam-red-pose10 rotterdam-nir-pose10 rotterdam-pan-msgrey rotterdam-pan-msnir}
if [ -z "${TERRANAV:-}" ]; then
    cargo build --quiet --release --locked -p terranav-cli >&2
    TERRANAV="$ROOT/target/release/terranav"
fi
W=target/appearance
mkdir -p "$W"
if [ ! -f "$W/rotterdam_msgrey.tif" ]; then
    if [ ! -x .venv/bin/python ]; then python3 -m venv .venv; fi
    .venv/bin/pip install --quiet --disable-pip-version-check -r scripts/gis/requirements.txt
    .venv/bin/python scripts/appearance/make_pairs.py data/aerial "$W" >&2
fi
base() { # name map route spacing altitude min_separation
    [ -f "$W/$1.tnav" ] || "$TERRANAV" base build --map "$2" --route "$3" --spacing-m "$4" \
        --altitude-m "$5" --min-separation-m "$6" --out "$W/$1.tnav" >&2
}
run() { # title base map [eval args...]
    local title=$1 b=$2 map=$3
    shift 3
    if [ -n "$NEGATIVES_ONLY" ]; then # every trial a negative
        local args=()
        while [ $# -gt 0 ]; do
            if [ "$1" = --negatives ]; then shift 2; else args+=("$1"); shift; fi
        done
        set -- "${args[@]}" --negatives 1
        case $title in *"negatives)") title=${title% (*} ;; esac
        title="Off-route frames only: $title"
    fi
    echo "### $title"
    echo
    echo '```sh'
    echo "terranav eval --base $W/$b.tnav --map $map --trials $TRIALS --seed $SEED $*"
    echo '```'
    echo
    "$TERRANAV" eval --base "$W/$b.tnav" --map "$map" --trials "$TRIALS" --seed "$SEED" "$@"
    echo
}
for c in $CONDITIONS; do
    NEGATIVES_ONLY=
    case $c in negatives-*) NEGATIVES_ONLY=1; c=${c#negatives-} ;; esac
    case $c in
    landsat-*)
        base landsat_grey "$W/landsat_grey.tif" "$W/landsat_route.csv" 2000 1500 1800
        base landsat_vis "$W/landsat_vis.tif" "$W/landsat_route.csv" 2000 1500 1800 ;;
    rotterdam-ms-*)
        base rotterdam_msgrey "$W/rotterdam_msgrey.tif" "$W/rotterdam_route.csv" 25 30 22 ;;
    rotterdam-pan-msgrey)
        base rotterdam_msgrey "$W/rotterdam_msgrey.tif" "$W/rotterdam_route.csv" 25 30 22 ;;
    rotterdam-pan-msnir)
        base rotterdam_msnir "$W/rotterdam_nir.tif" "$W/rotterdam_route.csv" 25 30 22 ;;
    rotterdam-*)
        base rotterdam_pan "$W/rotterdam_pan.tif" "$W/rotterdam_route.csv" 25 30 22 ;;
    atlanta-*)
        base atlanta data/aerial/spacenet_atlanta_pan_0.5m.tif data/routes/atlanta_lawnmower.csv 30 50 27 ;;
    vegas-*)
        base vegas data/aerial/spacenet_vegas_pan_0.3m.tif data/routes/vegas_lawnmower.csv 30 50 27 ;;
    esac
    case $c in
    landsat-red) run "Landsat 7, red-band frames, reference the grey of the composite" landsat_grey \
        "$W/landsat_grey.tif" --query-map "$W/landsat_red.tif" ;;
    landsat-nir) run "Landsat 7, near-infrared frames, visible reference (mean of red and green)" landsat_vis \
        "$W/landsat_vis.tif" --query-map "$W/landsat_nir.tif" ;;
    rotterdam-red|rotterdam-green|rotterdam-nir)
        run "Rotterdam, ${c#rotterdam-} frames (WorldView-2 multispectral, 1 m), panchromatic reference (0.5 m)" \
            rotterdam_pan "$W/rotterdam_pan.tif" --query-map "$W/rotterdam_${c#rotterdam-}.tif" --negatives 0 ;;
    landsat-vis-red|landsat-vis-green)
        run "Landsat 7, ${c#landsat-vis-}-band frames, visible reference (mean of red and green)" landsat_vis \
            "$W/landsat_vis.tif" --query-map "$W/landsat_${c#landsat-vis-}.tif" ;;
    rotterdam-ms-red|rotterdam-ms-green|rotterdam-ms-blue|rotterdam-ms-nir)
        run "Rotterdam, ${c#rotterdam-ms-} frames, reference the visible grey of the same multispectral image (1 m)" \
            rotterdam_msgrey "$W/rotterdam_msgrey.tif" --query-map "$W/rotterdam_${c#rotterdam-ms-}.tif" --negatives 0 ;;
    landsat-pose10|landsat-pose15)
        p=${c#landsat-pose}
        run "Landsat 7, the grey of the composite, heading ±$p°, altitude ±$p %" landsat_grey \
            "$W/landsat_grey.tif" --heading-err-deg "$p" --scale-err "0.$p" ;;
    rotterdam-pose10|rotterdam-pose15)
        p=${c#rotterdam-pose}
        run "Rotterdam panchromatic, heading ±$p°, altitude ±$p % (no negatives)" rotterdam_pan \
            "$W/rotterdam_pan.tif" --heading-err-deg "$p" --scale-err "0.$p" --negatives 0 ;;
    landsat-red-pose10) run "Landsat 7, red-band frames, reference the grey of the composite, heading ±10°, altitude ±10 %" \
        landsat_grey "$W/landsat_grey.tif" --query-map "$W/landsat_red.tif" --heading-err-deg 10 --scale-err 0.1 ;;
    landsat-nir-pose10) run "Landsat 7, near-infrared frames, visible reference, heading ±10°, altitude ±10 %" \
        landsat_vis "$W/landsat_vis.tif" --query-map "$W/landsat_nir.tif" --heading-err-deg 10 --scale-err 0.1 ;;
    rotterdam-red-pose10|rotterdam-nir-pose10)
        b=${c#rotterdam-}; b=${b%-pose10}
        run "Rotterdam, $b frames (multispectral, 1 m), panchromatic reference, heading ±10°, altitude ±10 %" \
            rotterdam_pan "$W/rotterdam_pan.tif" --query-map "$W/rotterdam_$b.tif" --heading-err-deg 10 \
            --scale-err 0.1 --negatives 0 ;;
    rotterdam-pan-msgrey) run "Rotterdam, panchromatic frames (0.5 m), reference the visible grey of the multispectral image (1 m)" \
        rotterdam_msgrey "$W/rotterdam_msgrey.tif" --query-map "$W/rotterdam_pan.tif" --negatives 0 ;;
    rotterdam-pan-msnir) run "Rotterdam, panchromatic frames (0.5 m), reference the multispectral near-infrared band (1 m)" \
        rotterdam_msnir "$W/rotterdam_nir.tif" --query-map "$W/rotterdam_pan.tif" --negatives 0 ;;
    atlanta-pose10) run "Atlanta, heading ±10°, altitude ±10 %" atlanta data/aerial/spacenet_atlanta_pan_0.5m.tif \
        --heading-err-deg 10 --scale-err 0.1 ;;
    atlanta-pose15) run "Atlanta, heading ±15°, altitude ±15 %" atlanta data/aerial/spacenet_atlanta_pan_0.5m.tif \
        --heading-err-deg 15 --scale-err 0.15 ;;
    vegas-pose10) run "Las Vegas, heading ±10°, altitude ±10 % (the route covers the map: no negatives)" vegas \
        data/aerial/spacenet_vegas_pan_0.3m.tif --heading-err-deg 10 --scale-err 0.1 --negatives 0 ;;
    vegas-pose15) run "Las Vegas, heading ±15°, altitude ±15 % (no negatives)" vegas \
        data/aerial/spacenet_vegas_pan_0.3m.tif --heading-err-deg 15 --scale-err 0.15 --negatives 0 ;;
    *) echo "unknown condition $c" >&2; exit 2 ;;
    esac
done

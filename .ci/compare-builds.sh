#!/usr/bin/env bash
# Two builds of deferred-phong, the same results to the digit? For a change that must not
# change behaviour (a refactor, a shader split): renders a corpus of scene x knob cases with
# both binaries and compares the EXR images byte for byte, then `check --json` on a smaller
# corpus and `stress --json`, with the timing fields left out. Not part of CI (minutes on two
# cores); docs/measurements.md names the runs made with it.
#
#   bash .ci/compare-builds.sh OLD_BINARY NEW_BINARY [WORK_DIR]
#
# Build the old binary from a worktree of the old commit (`git worktree add ../old COMMIT &&
# cd ../old && cargo build`), or copy target/debug/deferred-phong aside before the change.
# DP_ADDED_KEYS=a,b: report keys the new build added (a new knob's column) are left out of
# both sides' reports, so an added field is not counted as changed behaviour.
set -uo pipefail
old=$1
new=$2
work=${3:-$(mktemp -d)}
cd "$(dirname "$0")/.."
mkdir -p "$work/scenes"

# Scenes whose plan folds a shininess (integer, odd, 0, 1, 2^16, fractional) under both
# specular models: the unrolled squaring and BLINN_SQUARED paths.
for sh in 32 33 1 0 65536 7.5; do
    for spec in blinn phong; do
        cat > "$work/scenes/s-$sh-$spec.toml" <<EOF
[render]
width = 64
height = 48
specular = "$spec"
[camera]
position = [0, 1.5, 4]
target = [0, 0.3, 0]
up = [0, 1, 0]
fov_deg = 50
[[material]]
name = "m"
ka = 0.1
kd = [0.6, 0.5, 0.4]
ks = 0.7
shininess = $sh
[[light]]
type = "point"
position = [-2, 3, 2]
diffuse = [0.9, 0.8, 0.7]
specular = 1.0
attenuation = [0.01, 0.05, 1.0]
[[light]]
type = "spot"
position = [0, 4, 0]
direction = [0, -1, 0]
cutoff_deg = 30
exponent = 5
diffuse = 0.6
specular = 0.5
[[object]]
primitive = "sphere"
material = "m"
translate = [0, 0.5, 0]
[[object]]
primitive = "plane"
material = "m"
scale = 3
shading = "gouraud"
EOF
    done
done

render_sets=(
    "" "--set culling=tiled" "--set culling=clustered" "--set precision=f64"
    "--set precision=f16" "--set pow=squaring" "--set pow=exp2" "--set pow=builtin"
    "--set normals=oct8 --set positions=depth --set hdr=f16"
    "--set culling=tiled --set precision=f64"
    "--set culling=tiled --set light_error=0.001 --set far_field=true --set light_tree=true"
    "--set culling=clustered --set precision=f16 --set light_error=0.01"
    "--set specular=phong --set tile=16"
    "--set culling=tiled --set far_field=false --set light_error=0.001"
)
scenes=("" tests/scenes/all_features.toml benches/scenes/many-lights-down-10k.toml "$work"/scenes/*.toml)
images=0
differ=0
i=0
for scene in "${scenes[@]}"; do
    for set in "${render_sets[@]}"; do
        i=$((i + 1))
        for which in old new; do
            bin=$old
            [ $which = new ] && bin=$new
            # shellcheck disable=SC2086
            "$bin" render $scene $set --width 96 --height 64 --out "$work/$which-$i.exr" -q \
                2> "$work/$which-$i.err"
            echo $? > "$work/$which-$i.rc"
        done
        images=$((images + 1))
        if ! cmp -s "$work/old-$i.rc" "$work/new-$i.rc" ||
            { [ -f "$work/old-$i.exr" ] && ! cmp -s "$work/old-$i.exr" "$work/new-$i.exr"; }; then
            echo "render differs: ${scene:-built-in} $set"
            differ=$((differ + 1))
        fi
    done
done
echo "render: $((images - differ)) of $images cases the same byte for byte"

# check and stress reports, timings left out.
strip='import json,os,sys
added = [k for k in os.environ.get("DP_ADDED_KEYS", "").split(",") if k]
def s(o):
    if isinstance(o, dict):
        return {k: s(v) for k, v in o.items()
                if not any(t in k for t in ("ms", "time", "gpu", "device", "cache"))
                and k not in added}
    if isinstance(o, list):
        return [s(x) for x in o]
    return o
print(json.dumps(s(json.load(open(sys.argv[1]))), sort_keys=True))'
check_sets=("" "--set culling=tiled" "--set precision=f64" "--set precision=f16"
    "--set pow=squaring" "--set specular=phong" "--set culling=tiled --set light_error=0.001"
    "--set culling=clustered --set light_error=0.01 --set light_tree=true")
checks=0
cdiffer=0
for scene in "" tests/scenes/all_features.toml benches/scenes/many-lights-down-10k.toml; do
    for set in "${check_sets[@]}"; do
        checks=$((checks + 1))
        for which in old new; do
            bin=$old
            [ $which = new ] && bin=$new
            # shellcheck disable=SC2086
            "$bin" check $scene $set --width 96 --height 64 --json -q > "$work/$which-c$checks.json" 2>/dev/null
            python3 -c "$strip" "$work/$which-c$checks.json" > "$work/$which-c$checks.txt" 2>/dev/null
        done
        if ! cmp -s "$work/old-c$checks.txt" "$work/new-c$checks.txt"; then
            echo "check differs: ${scene:-built-in} $set"
            cdiffer=$((cdiffer + 1))
        fi
    done
done
echo "check: $((checks - cdiffer)) of $checks reports the same"
"$old" stress --json -q > "$work/old-stress.json" 2>/dev/null
"$new" stress --json -q > "$work/new-stress.json" 2>/dev/null
drop_ms='s/"[a-z_]*ms[a-z_]*": *[0-9.e+-]*//g'
for k in ${DP_ADDED_KEYS//,/ }; do
    drop_ms="$drop_ms; s/\"$k\": *\"[a-z0-9_]*\",\?//g"
done
if diff <(sed "$drop_ms" "$work/old-stress.json") <(sed "$drop_ms" "$work/new-stress.json") > /dev/null; then
    echo "stress: the same ($(wc -l < "$work/new-stress.json") cases)"
else
    echo "stress differs"
    cdiffer=$((cdiffer + 1))
fi
[ $differ -eq 0 ] && [ $cdiffer -eq 0 ]

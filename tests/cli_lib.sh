# What the command-line tests share (source it after `set -euo pipefail`): a scratch folder $out,
# removed on exit; fail MESSAGE; run COMMAND... (its output to $out/log, shown when it fails);
# two_object_scenes BINARY MESH IMAGES SEED DIR.
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
run() { "$@" >"$out/log" 2>&1 || { cat "$out/log"; fail "exit status of: $*"; }; }
# A synthetic dataset of two objects of one mesh (ids 1 and 2), both in every 320x240 image, with
# an occluder: overlaps, occlusion and depth maps in a few seconds.
two_object_scenes() {
  run "$1" synth --mesh "$2" --obj-id 1 --mesh "$2" --obj-id 2 --per-image 2 --occluders 1 \
    --images "$3" --width 320 --height 240 --seed "$4" --out "$5"
}

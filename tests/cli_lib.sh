# What the command-line tests share (source it after `set -euo pipefail`): a scratch folder $out,
# removed on exit; fail MESSAGE; run COMMAND... (its output to $out/log, shown when it fails).
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }
run() { "$@" >"$out/log" 2>&1 || { cat "$out/log"; fail "exit status of: $*"; }; }

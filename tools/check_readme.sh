#!/usr/bin/env bash
# Runs the commands of README.md as a user would, after its two commands (tools/demo.sh has
# written out/demo; the build is in build/): every ```sh block but the first (the two commands
# themselves), in order, from the repository root, each block stopping at its first failing
# command. Blocks that use $LMO run only when LMO names the BOP LM-O dataset; they are reported
# skipped otherwise.
#   tools/check_readme.sh            # the blocks that need no dataset
#   LMO=data/lmo tools/check_readme.sh
set -euo pipefail
cd "$(dirname "$0")/.."
[ -d out/demo/data ] && [ -x build/tools/posefree ] ||
  { echo "check_readme: run the README's first command (tools/demo.sh) first" >&2; exit 2; }
blocks=$(mktemp -d)
trap 'rm -rf "$blocks"' EXIT
python3 - "$blocks" <<'PY'
import os, re, sys
text = open("README.md").read()
for i, block in enumerate(re.findall(r"```sh\n(.*?)```", text, re.S)):
    if i > 0:
        open(os.path.join(sys.argv[1], f"{i:02d}.sh"), "w").write(block)
PY
ran=0 skipped=0
for f in "$blocks"/*.sh; do
  if grep -q '\$LMO' "$f" && [ -z "${LMO:-}" ]; then
    echo "check_readme: block $(basename "$f" .sh) needs \$LMO: skipped"; skipped=$((skipped + 1)); continue
  fi
  echo "check_readme: block $(basename "$f" .sh)"
  if ! bash -euo pipefail "$f" >"$f.log" 2>&1; then
    echo "check_readme: block $(basename "$f" .sh) failed:" >&2; cat "$f" >&2; tail -20 "$f.log" >&2; exit 1
  fi
  ran=$((ran + 1))
done
echo "check_readme: $ran blocks ran, $skipped skipped"

#!/usr/bin/env bash
# Downloads and unpacks a BOP dataset (base archive, object models, BOP19 test images) for users
# with internet access, as the tests and README commands expect it: DIR/NAME/{models,test,...}.
#
#   tools/get_data.sh NAME [DIR]      NAME: lm, lmo, ycbv (any BOP core dataset name works the
#                                     same way: tless, tudl, icbin, itodd, hb); DIR: default data/
#   tools/get_data.sh lmo             then: tools/build.sh -DPOSEFREE_LMO_DIR=$PWD/data/lmo
#
# Set POSEFREE_TEST_SPLIT=test_all for all test images instead of the BOP19 subset.
#
# Sources: the BOP benchmark's Hugging Face datasets (bop-benchmark/NAME), with the BOP server
# (bop.felk.cvut.cz) as the fallback. Resumable: an interrupted download continues where it
# stopped (curl -C -), and an archive already checked is not fetched again. Checked: the SHA-256
# of each archive against the one Hugging Face publishes for it (its X-Linked-Etag header), where
# the source gives one, and the zip's own CRCs (unzip -t) always.
set -euo pipefail

usage() { sed -n '2,9p' "$0" | sed 's/^# \{0,1\}//'; }
die() { echo "get_data: $1" >&2; exit "${2:-1}"; }

case "${1:-}" in
  -h|--help) usage; exit 0 ;;
  "") usage >&2; exit 2 ;;
esac
name=$1
dir=${2:-data}
[[ "$name" =~ ^[a-z0-9]+$ ]] || die "dataset name '$name' is not a BOP dataset name (lm, lmo, ycbv, ...)" 2
for tool in curl unzip sha256sum; do
  command -v "$tool" >/dev/null || die "$tool is missing (apt-get install curl unzip coreutils)"
done
split=${POSEFREE_TEST_SPLIT:-test_bop19}
mirrors=("https://huggingface.co/datasets/bop-benchmark/$name/resolve/main"
         "https://bop.felk.cvut.cz/media/data/bop_datasets")
mkdir -p "$dir/downloads"

# The SHA-256 that Hugging Face states for a file it stores in LFS, or nothing.
published_sha256() {
  curl -sIL --max-time 30 "$1" | tr -d '\r' |
    sed -n 's/^[Xx]-[Ll]inked-[Ee]tag: *"\{0,1\}\([0-9a-f]\{64\}\)"\{0,1\}$/\1/p' | head -1
}

fetch() {  # fetch FILE: downloads FILE into $dir/downloads, checked, unless done before
  local file=$1 archive="$dir/downloads/$1" stamp="$dir/downloads/$1.ok"
  if [ -f "$stamp" ] && [ -f "$archive" ]; then
    echo "get_data: $file already downloaded and checked"
    return 0
  fi
  for mirror in "${mirrors[@]}"; do
    local url="$mirror/$file"
    echo "get_data: $url"
    # A complete archive left by a run stopped before its check is not fetched again; a partial
    # one (no zip directory yet) is resumed (-C -). --fail makes an HTTP error a non-zero status.
    if ! { [ -f "$archive" ] && unzip -tq "$archive" >/dev/null 2>&1; } &&
       ! curl --fail --location --retry 3 --continue-at - --progress-bar -o "$archive" "$url"; then
      echo "get_data: $url failed; trying the next source" >&2
      continue
    fi
    local expected actual
    expected=$(published_sha256 "$url" || true)
    if [ -n "$expected" ]; then
      actual=$(sha256sum "$archive" | cut -d' ' -f1)
      if [ "$actual" != "$expected" ]; then
        rm -f "$archive"
        die "$file: SHA-256 $actual, but $url states $expected; the download was removed, run again"
      fi
      echo "get_data: $file: SHA-256 matches the published $expected"
    else
      echo "get_data: $file: no published SHA-256 at this source; checking the zip's CRCs only"
    fi
    unzip -tq "$archive" >/dev/null || { rm -f "$archive"; die "$file: the zip is damaged; removed, run again"; }
    echo "${expected:-crc}" >"$stamp"
    return 0
  done
  die "$file: no source could deliver it (offline? see the URLs above)"
}

# The base archive unpacks to NAME/; the others unpack inside it (the BOP layout).
fetch "${name}_base.zip"
fetch "${name}_models.zip"
fetch "${name}_${split}.zip"
unzip -oq "$dir/downloads/${name}_base.zip" -d "$dir"
unzip -oq "$dir/downloads/${name}_models.zip" -d "$dir/$name"
unzip -oq "$dir/downloads/${name}_${split}.zip" -d "$dir/$name"
[ -d "$dir/$name/models" ] || die "$dir/$name/models is missing after unpacking: not the BOP layout"
echo "get_data: $name is in $dir/$name (archives kept in $dir/downloads; delete them to save space)"
echo "get_data: point the tests at it with tools/build.sh -DPOSEFREE_LMO_DIR=$(cd "$dir/$name" && pwd) (for lmo)"

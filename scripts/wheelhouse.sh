#!/usr/bin/env bash
# Every pinned dependency of vrmpo as wheels in DIR, for a host without internet (an air-gapped cluster node,
# a GPU box), and vrmpo's own wheel beside them.
#   scripts/wheelhouse.sh DIR [--python 3.12] [--extras cuda12,test] [--platform manylinux_2_28_x86_64]
# --python: the offline host's Python (default: this one's); --extras: extras to include (default: none);
# --platform: its platform tag (default: x86-64 Linux, manylinux 2014 to 2.28). Then, on that host:
#   pip install --no-index --find-links DIR "vrmpo[cuda12]"      (or plain vrmpo, or the extras you fetched)
set -euo pipefail
usage="usage: scripts/wheelhouse.sh DIR [--python X.Y] [--extras a,b] [--platform TAG]"
dir=${1:?$usage}; shift
python=$(python3 -c 'import sys; print(f"{sys.version_info[0]}.{sys.version_info[1]}")')
extras="" platforms=()
while (($#)); do
  case $1 in
    --python) python=${2:?$usage}; shift 2 ;;
    --extras) extras="[${2:?$usage}]"; shift 2 ;;
    --platform) platforms+=(--platform "${2:?$usage}"); shift 2 ;;
    *) echo "$usage" >&2; exit 2 ;;
  esac
done
((${#platforms[@]})) || for tag in manylinux_2_28_x86_64 manylinux_2_27_x86_64 manylinux_2_17_x86_64 \
                                   manylinux2014_x86_64; do platforms+=(--platform "$tag"); done
root=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "$dir"
# vrmpo itself, and hydra's parser, which is published only as a source distribution: both pure Python
python3 -m pip wheel -q --no-deps -w "$dir" "$root" antlr4-python3-runtime==4.9.3
python3 -m pip download -q -d "$dir" --find-links "$dir" --only-binary=:all: --python-version "$python" \
  --implementation cp "${platforms[@]}" "$root$extras"
echo "$(ls "$dir" | wc -l) wheels in $dir for Python $python; install offline with:"
echo "  pip install --no-index --find-links $dir \"vrmpo$extras\""

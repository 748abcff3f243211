#!/usr/bin/env bash
# The interop suite in one command: build what is missing (interop/build.sh, cached in
# interop/.cache), then run the interop tests. Extra arguments go to pytest.
#   PYTHON: the interpreter with comshift[flight,test] installed (default python3)
set -euo pipefail
HERE="$(cd "$(dirname "$0")" && pwd)"
PY="${PYTHON:-python3}"
t0=$(date +%s)
PYTHON="$PY" "$HERE/build.sh"
t1=$(date +%s)
cd "$HERE/.."
"$PY" -c 'import importlib.metadata as m, comshift; print("[interop] comshift", comshift.__file__, "; cyclonedds", m.version("cyclonedds"), "(tested: 11.0.1)")'
set +e
nice -n 10 "$PY" -m pytest -p no:cacheprovider -m interop -vv -rxs "$HERE/tests" "$@"
rc=$?
set -e
t2=$(date +%s)
echo "[interop] build step $((t1 - t0)) s, tests $((t2 - t1)) s; versions: $(tr '\n' ';' < "${INTEROP_CACHE:-$HERE/.cache}/VERSIONS")"
for f in "${INTEROP_CACHE:-$HERE/.cache}"/results-*.json; do
    [ -f "$f" ] && echo "[interop] $(basename "$f"): $(tr -d ' \n' < "$f")"
done
exit $rc

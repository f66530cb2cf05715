#!/usr/bin/env bash
# Rewrites README.md's parameter list from the node's one parameter table
# (`smoke_seg_node --params-markdown`), between its two markers. Needs the built node
# (make test-build). tests/integration/node_params.rs checks the two are equal.
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
node=${SMOKE_SEG_NODE:-target/debug/smoke_seg_node}
[ -x "$node" ] || { echo "readme_params.sh: $node is missing: run make test-build" >&2; exit 1; }
table="$("$node" --params-markdown)"
python3 - "$table" <<'PY'
import sys
begin, end = "<!-- parameters: smoke_seg_node --params-markdown -->\n", "<!-- end of parameters -->"
text = open("README.md").read()
i = text.index(begin) + len(begin)
j = text.index(end, i)
open("README.md", "w").write(text[:i] + sys.argv[1] + "\n" + text[j:])
PY
echo "README.md: parameter list regenerated"

#!/usr/bin/env bash
# Fails when a lower layer includes a higher one: engine/ <- fields/ <- tools/ (never the reverse).
set -euo pipefail
root="${1:-$(dirname "$0")/..}"
cd "$root"
bad=0
if grep -rnE '#include "(fields|tools)/' engine shaders; then echo "engine/ or shaders/ include fields/ or tools/"; bad=1; fi
if grep -rnE '#include "tools/' fields; then echo "fields/ includes tools/"; bad=1; fi
if grep -rnwiE 'relationship|RelationshipStore|QueryRole|predicate' engine shaders; then echo "engine/ names relationships"; bad=1; fi
[ "$bad" -eq 0 ] && echo "layering ok: engine <- fields <- tools"
exit "$bad"

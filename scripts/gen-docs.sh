#!/usr/bin/env bash
# Regenerates the field table in docs/scenario.md from the code (`rcvs scenario --print-docs`).
# A test (Scenario.FieldsMarkdownEqualsTheTableInDocsScenarioMd) fails when they drift apart.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${RCVS_BIN:-build/release/rcvs}
table=$("$bin" scenario --print-docs)
/usr/bin/python3 - "$table" <<'PY'
import re, sys
table = sys.argv[1]
p = "docs/scenario.md"
s = open(p).read()
begin = s.index("<!-- BEGIN FIELDS")
begin = s.index("\n", begin) + 1
end = s.index("<!-- END FIELDS -->")
s = s[:begin] + table.rstrip("\n") + "\n" + s[end:]
open(p, "w").write(s)
PY
echo "docs/scenario.md: field table regenerated"

#!/usr/bin/env bash
# scripts/setup --check against lists made here (nothing is installed or removed): a package whose
# check fails is named, with the check and its error, and setup exits 1; one whose check passes
# is not named; a list where every check passes exits 0 and prints nothing.
set -euo pipefail
setup="$1/scripts/setup"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

cat >"$tmp/broken.txt" <<'LIST'
# Debian's interpreter is there, the module is not; sh is there and works.
python3   /usr/bin/python3 -c 'import fogrig_no_such_module'
dash      sh -c true
LIST
rc=0
"$setup" --check "$tmp/broken.txt" 2>"$tmp/err" || rc=$?
cat "$tmp/err"
[ "$rc" -eq 1 ] || fail "exit $rc, want 1"
grep -q "^setup: python3: .*import fogrig_no_such_module.* fails: ModuleNotFoundError" "$tmp/err" \
  || fail "the failing check is not named with its error"
grep -q "missing or not working: python3 (" "$tmp/err" || fail "the summary does not name python3"
! grep -q dash "$tmp/err" || fail "a package whose check passes is named"

cat >"$tmp/good.txt" <<'LIST'
dash      sh -c true
python3   /usr/bin/python3 -c 'import sqlite3'
LIST
rc=0
"$setup" --check "$tmp/good.txt" 2>"$tmp/err" || rc=$?
[ "$rc" -eq 0 ] || fail "exit $rc on a list whose checks pass: $(cat "$tmp/err")"
[ ! -s "$tmp/err" ] || fail "output on a list whose checks pass: $(cat "$tmp/err")"
echo "setup --check: ok"

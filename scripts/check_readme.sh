#!/usr/bin/env bash
# Runs the commands of README.md as written (issue 28: "every command in the README runs
# as written").
#   scripts/check_readme.sh [README]        (default README.md; VSL_BIN overrides build/vsl)
# From every fenced ```sh block of the README it takes, in order:
#   - each command line that starts with build/vsl (a trailing "\" joins the next line):
#     it is run from the repository root, with every /tmp/ path moved into a fresh
#     temporary directory;
#   - a line whose trailing comment contains "(long)" (training, SUMO, or needing a run
#     trained above) is not run; `build/vsl <subcommand...> --help` is run instead, so the
#     subcommand must exist;
#   - a line whose trailing comment contains "(setup)" (e.g. the awk that writes an input
#     file) is run as it is, /tmp/ moved likewise;
#   - every other line (scripts/main_job.sh, scripts/test.sh, ...) is skipped.
# Stops at the first failure, naming the README line and the exit status.
set -euo pipefail
cd "$(dirname "$0")/.."
readme="${1:-README.md}"
bin="${VSL_BIN:-build/vsl}"
if [ ! -f "$readme" ]; then
  echo "check_readme: $readme not found" >&2
  exit 2
fi
if [ ! -x "$bin" ]; then
  echo "check_readme: $bin not found or not executable: build first (scripts/setup.sh) or set VSL_BIN" >&2
  exit 2
fi
tmp=$(mktemp -d "${TMPDIR:-/tmp}/check_readme.XXXXXX")
trap 'rm -rf "$tmp"' EXIT

# Prints "LINE<TAB>COMMAND" for every command of the ```sh blocks, continuations joined.
extract() {
  awk '
    /^```sh[[:space:]]*$/ { inblock = 1; next }
    /^```/ { if (inblock && cmd != "") { print start "\t" cmd; cmd = "" } inblock = 0; next }
    inblock {
      line = $0
      if (cmd == "") start = NR
      if (line ~ /\\[[:space:]]*$/) {
        sub(/\\[[:space:]]*$/, "", line)
        cmd = cmd line " "
        next
      }
      cmd = cmd line
      print start "\t" cmd
      cmd = ""
    }
  ' "$1"
}

ran=0
helped=0
while IFS=$'\t' read -r lineno cmd; do
  # The trailing comment (after " # "), if any, and the command without it.
  comment=""
  body="$cmd"
  case "$cmd" in
    *" # "*) comment="${cmd#* # }"; body="${cmd%% # *}" ;;
  esac
  body="${body%"${body##*[![:space:]]}"}"   # strip trailing blanks
  case "$comment" in
    *"(setup)"*)
      run="${body//\/tmp\//$tmp/}"
      echo "check_readme: line $lineno: $run"
      if ! bash -c "$run"; then
        echo "check_readme: FAILED at $readme:$lineno (setup): $body" >&2
        exit 1
      fi
      continue ;;
  esac
  case "$body" in
    build/vsl\ *) ;;
    *) continue ;;
  esac
  rest="${body#build/vsl }"
  case "$comment" in
    *"(long)"*)
      # The subcommand words up to the first option, then --help.
      sub=""
      for w in $rest; do
        case "$w" in -*) break ;; esac
        sub="$sub $w"
      done
      echo "check_readme: line $lineno: (long) $bin$sub --help"
      # shellcheck disable=SC2086
      if ! "$bin" $sub --help >/dev/null; then
        echo "check_readme: FAILED at $readme:$lineno: '$bin$sub --help' (the subcommand of: $body)" >&2
        exit 1
      fi
      helped=$((helped + 1))
      continue ;;
  esac
  run="$bin ${rest//\/tmp\//$tmp/}"
  echo "check_readme: line $lineno: $run"
  status=0
  t0=$(date +%s.%N)
  # eval: the README's quoting ('output.run_dir="x"') is the shell's, as a user types it.
  (eval "$run") >"$tmp/out.txt" 2>&1 || status=$?
  echo "check_readme: line $lineno: exit $status, $(awk -v a="$t0" -v b="$(date +%s.%N)" 'BEGIN{printf "%.1f", b - a}') s"
  if [ "$status" -ne 0 ]; then
    tail -n 20 "$tmp/out.txt" >&2
    echo "check_readme: FAILED at $readme:$lineno (exit $status): $body" >&2
    exit 1
  fi
  ran=$((ran + 1))
done < <(extract "$readme")
echo "check_readme: $readme: $ran commands ran, $helped long ones checked with --help"

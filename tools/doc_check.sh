#!/usr/bin/env bash
# The documentation check: README.md and docs/*.md.
#
#   tools/doc_check.sh [-v]       (-v: name every link, command run and command checked;
#                                  FLQR_BIN=/path/to/fuzzy-lqr-sitl to use another binary)
#
# 1. Links. Every relative Markdown link or image, [text](path) or
#    [text](path#anchor) or [text](#anchor), outside code, must name a file or
#    folder that exists (relative to the file that links), and an anchor must
#    match a heading of the target Markdown file. Anchors are GitHub's: the
#    heading's text in lower case, every character other than a letter, digit,
#    space, '-' or '_' removed, each space turned into '-'; a repeated heading
#    gets -1, -2, ... Links with a scheme (https:, mailto:) are not followed.
#
# 2. Commands run. Every line of a fenced block whose info string is exactly
#    `sh` ("```sh") is a command: a trailing '\' continues it on the next line,
#    '#' outside quotes starts a comment, blank lines are skipped. The name
#    fuzzy-lqr-sitl is $FLQR_BIN (default: target/release/fuzzy-lqr-sitl of
#    this repository), put first on PATH under that name. Each command runs as
#    `timeout 60 bash -c COMMAND` and must exit 0; a command that would start
#    the service (`serve`, or no subcommand) fails the check without running.
#    Where: every `sh` block gets a fresh temporary folder (mktemp -d), which is
#    the commands' working directory and is exported as $TMP; it holds
#    symbolic links to the repository's config/, docs/, tests/ and tools/, so
#    an example reads repository files by the same relative paths it would use
#    from the repository root (tests/data/explore/...), while whatever it
#    writes stays in the temporary folder, which is removed afterwards (write
#    through "$TMP/..." to say so). $REPO is the repository root (absolute),
#    for anything else.
#    So only what is quick and needs nothing else goes into `sh`: never
#    `serve` (it runs until stopped), nothing that needs a network peer,
#    Docker or a display, nothing that takes minutes.
#
# 3. Commands checked. Blocks tagged `console` or `text` (or untagged) are not
#    run; but every invocation of fuzzy-lqr-sitl in them, and in inline code
#    that starts with "fuzzy-lqr-sitl " (`cargo run --release -- ARGS` counts
#    as fuzzy-lqr-sitl ARGS), must name a real subcommand (and nested
#    subcommand, e.g. `campaign merge`), and every long flag it shows must be
#    listed by `$FLQR_BIN [SUBCOMMAND...] --help` (flags before the subcommand
#    by the top-level --help). Words in capitals or <angle brackets> are
#    placeholders.
#
# Every failure is printed as FILE:LINE: what. The last line is
#   doc check: N links, M commands run, K commands checked
# and the exit status is 1 if anything failed.
set -euo pipefail

VERBOSE=0
case "${1:-}" in
  -v|--verbose) VERBOSE=1 ;;
  "") ;;
  *) echo "usage: tools/doc_check.sh [-v]" >&2; exit 2 ;;
esac
say() { if [ "$VERBOSE" = 1 ]; then echo "$*"; fi; }

REPO="$(cd "$(dirname "$0")/.." && pwd)"
export REPO
# a FLQR_BIN given relative is relative to where the check was started; the default to the repo
if [ -n "${FLQR_BIN:-}" ]; then
  case "$FLQR_BIN" in
    /*) ;;
    *) FLQR_BIN="$PWD/$FLQR_BIN" ;;
  esac
else
  FLQR_BIN="$REPO/target/release/fuzzy-lqr-sitl"
fi
cd "$REPO"
if [ ! -x "$FLQR_BIN" ]; then
  echo "doc check: $FLQR_BIN is not an executable (build it, or set FLQR_BIN)" >&2
  exit 1
fi
export FLQR_BIN

DOCS=(README.md)
for f in docs/*.md; do DOCS+=("$f"); done

WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT
mkdir -p "$WORK/bin"
ln -s "$FLQR_BIN" "$WORK/bin/fuzzy-lqr-sitl"

failures=0
fail() { # FILE LINE MESSAGE
  echo "$1:$2: $3" >&2
  failures=$((failures + 1))
}

# ---------------------------------------------------------------------------
# Markdown scanner. For each file prints tab-separated records:
#   HEAD  file  anchor                 (one per heading, GitHub style)
#   LINK  file  line  target           (relative link or image target)
#   RUN   file  line  block  command   (a logical line of a ```sh block)
#   CHECK file  line  command          (a logical line of a console/text
#                                       block, or an inline code span, that
#                                       mentions fuzzy-lqr-sitl or cargo run)
scan() {
  awk '
    function strip_comment(s,    i, c, q, out) {
      q = ""; out = ""
      for (i = 1; i <= length(s); i++) {
        c = substr(s, i, 1)
        if (q != "") { if (c == q) q = ""; out = out c; continue }
        if (c == "\047" || c == "\"") { q = c; out = out c; continue }
        if (c == "#" && (i == 1 || substr(s, i - 1, 1) ~ /[ \t]/)) break
        out = out c
      }
      sub(/[ \t]+$/, "", out)
      return out
    }
    function anchor(h,    a, n) {
      a = tolower(h)
      gsub(/[^a-z0-9 _-]/, "", a)
      gsub(/ /, "-", a)
      n = seen[FILENAME SUBSEP a]++
      return n ? a "-" n : a
    }
    function is_invocation(s) {
      return s ~ /(^|[ \t\/("])fuzzy-lqr-sitl([ \t]|$)/ || s ~ /(^|[ \t(])cargo[ \t]+run([ \t]|$)/
    }
    FNR == 1 { infence = 0; pending = ""; block = 0 }
    {
      line = $0
      if (infence) {
        if (line ~ /^[ \t]*(```|~~~)[ \t]*$/) { infence = 0; pending = ""; next }
        body = line
        if (indent > 0 && substr(body, 1, indent) ~ /^[ \t]*$/) body = substr(body, indent + 1)
        if (kind == "") next
        if (kind == "check") sub(/^[ \t]*\$[ \t]+/, "", body)
        body = strip_comment(body)
        if (pending == "") { if (body ~ /^[ \t]*$/) next; startline = FNR }
        if (body ~ /\\$/) { sub(/\\$/, "", body); pending = pending body " "; next }
        cmd = pending body; pending = ""
        sub(/^[ \t]+/, "", cmd)
        if (cmd == "") next
        if (kind == "run") printf "RUN\t%s\t%d\t%d\t%s\n", FILENAME, startline, block, cmd
        else if (is_invocation(cmd)) printf "CHECK\t%s\t%d\t%s\n", FILENAME, startline, cmd
        next
      }
      if (match(line, /^[ \t]*(```|~~~)/)) {
        infence = 1; block++
        indent = RLENGTH - 3
        info = substr(line, RSTART + RLENGTH)
        gsub(/^[ \t]+|[ \t]+$/, "", info)
        if (info == "sh") kind = "run"
        else if (info == "console" || info == "text" || info == "") kind = "check"
        else kind = ""
        next
      }
      if (line ~ /^#+[ \t]/) {
        h = line
        sub(/^#+[ \t]+/, "", h); sub(/[ \t]+#+[ \t]*$/, "", h); sub(/[ \t]+$/, "", h)
        printf "HEAD\t%s\t%s\n", FILENAME, anchor(h)
      }
      rest = line
      while (match(rest, /<a [^>]*(name|id)="[^"]+"/)) {
        a = substr(rest, RSTART, RLENGTH); sub(/.*(name|id)="/, "", a); sub(/"$/, "", a)
        printf "HEAD\t%s\t%s\n", FILENAME, a
        rest = substr(rest, RSTART + RLENGTH)
      }
      # inline code: commands to check, then blanked so links inside it are not links
      text = ""; rest = line
      while (match(rest, /`[^`]+`/)) {
        span = substr(rest, RSTART + 1, RLENGTH - 2)
        if (span ~ /^fuzzy-lqr-sitl +[^ ]/ || span ~ /^cargo run --release( |$)/)
          printf "CHECK\t%s\t%d\t%s\n", FILENAME, FNR, span
        text = text substr(rest, 1, RSTART - 1) "``"
        rest = substr(rest, RSTART + RLENGTH)
      }
      text = text rest
      while (match(text, /\]\([^)]*\)/)) {
        target = substr(text, RSTART + 2, RLENGTH - 3)
        text = substr(text, RSTART + RLENGTH)
        sub(/^[ \t]*</, "", target); sub(/>[ \t]*$/, "", target)
        sub(/[ \t]+"[^"]*"[ \t]*$/, "", target)
        if (target ~ /^[a-zA-Z][a-zA-Z0-9+.-]*:/) continue
        printf "LINK\t%s\t%d\t%s\n", FILENAME, FNR, target
      }
    }
  ' "$@"
}

scan "${DOCS[@]}" > "$WORK/records"

# anchors: "file#anchor" per line; files outside DOCS are scanned when linked
declare -A ANCHORS=() SCANNED=()
add_anchors() { # records file
  local kind file a
  while IFS=$'\t' read -r kind file a; do
    ANCHORS["$file#$a"]=1
  done < <(grep '^HEAD' "$1" || true)
}
add_anchors "$WORK/records"
for f in "${DOCS[@]}"; do SCANNED["$f"]=1; done

norm() { # path relative to REPO, with .. and . resolved
  local p
  p="$(realpath -m --relative-to="$REPO" "$REPO/$1")"
  printf '%s' "$p"
}

# ---------------------------------------------------------------- 1. links
links=0
while IFS=$'\t' read -r _ file line target; do
  links=$((links + 1))
  say "link  $file:$line: $target"
  path="${target%%#*}"
  anc=""
  [[ "$target" == *"#"* ]] && anc="${target#*#}"
  if [ -z "$path" ]; then
    dest="$file"
  else
    dest="$(norm "$(dirname "$file")/$path")"
    if [ ! -e "$REPO/$dest" ]; then
      fail "$file" "$line" "broken link ($target): $dest does not exist"
      continue
    fi
  fi
  if [ -n "$anc" ]; then
    if [[ "$dest" != *.md ]]; then
      fail "$file" "$line" "anchor on a file that is not Markdown ($target)"
      continue
    fi
    if [ -z "${SCANNED[$dest]:-}" ]; then
      scan "$dest" | grep '^HEAD' > "$WORK/extra" || true
      add_anchors "$WORK/extra"
      SCANNED["$dest"]=1
    fi
    if [ -z "${ANCHORS[$dest#$anc]:-}" ]; then
      fail "$file" "$line" "broken anchor ($target): no heading of $dest has the anchor #$anc"
    fi
  fi
done < <(grep '^LINK' "$WORK/records" || true)

# ------------------------------------------------------- the binary's --help
declare -A HELP_FLAGS=() HELP_CMDS=()
help_of() { # key words... : fills HELP_FLAGS[key], HELP_CMDS[key]; 1 if no such command
  local key="$1" out
  shift
  if [ -n "${HELP_FLAGS[$key]+x}" ]; then return 0; fi
  if ! out="$(timeout 60 "$FLQR_BIN" "$@" --help 2>&1)"; then
    return 1
  fi
  HELP_FLAGS["$key"]=" $(printf '%s\n' "$out" | grep -oE '^[[:space:]]+(-[A-Za-z], )?--[a-z0-9-]+' \
    | grep -oE -- '--[a-z0-9-]+' | tr '\n' ' ')"
  HELP_CMDS["$key"]=" $(printf '%s\n' "$out" | awk '/^Commands:/ {c = 1; next} c && /^[^ ]/ {c = 0} c && NF {print $1}' \
    | tr '\n' ' ')"
}
help_of top || { echo "doc check: $FLQR_BIN --help failed" >&2; exit 1; }

# check_invocation FILE LINE COMMAND: every fuzzy-lqr-sitl invocation in it
check_invocation() {
  local file="$1" line="$2" cmd="$3" words=() i n w tok start
  read -ra words <<< "$cmd"
  n=${#words[@]}
  i=0
  while [ "$i" -lt "$n" ]; do
    w="${words[$i]}"
    start=-1
    if [[ "$w" == fuzzy-lqr-sitl || ( "$w" == */fuzzy-lqr-sitl && "$w" != *=* ) ]]; then
      start=$((i + 1))
    elif [ "$w" = cargo ] && [ "${words[$((i + 1))]:-}" = run ]; then
      start=$n
      local j=$((i + 2))
      while [ "$j" -lt "$n" ]; do
        case "${words[$j]}" in
          --) start=$((j + 1)); break ;;
          '|'|'||'|'&&'|';'|'&') break ;;
        esac
        j=$((j + 1))
      done
    fi
    if [ "$start" -ge 0 ]; then
      checked=$((checked + 1))
      say "check $file:$line: $cmd"
      local args=()
      i=$start
      while [ "$i" -lt "$n" ]; do
        tok="${words[$i]}"
        case "$tok" in
          '|'|'||'|'&&'|';'|'&'|'>'*|'2>'*|'<'|')') break ;;
        esac
        args+=("$tok")
        i=$((i + 1))
      done
      check_args "$file" "$line" "${args[@]+"${args[@]}"}"
    else
      i=$((i + 1))
    fi
  done
}

# check_args FILE LINE ARGS...: the subcommand path and long flags of one invocation
check_args() {
  local file="$1" line="$2"
  shift 2
  local key=top path=() skip=0 expect_cmd=1 tok flag
  for tok in "$@"; do
    # [--flag, [COMMAND], ARG..., (x): bracket and ellipsis decorations of a synopsis
    tok="${tok#[}"; tok="${tok#(}"
    tok="${tok%...}"; tok="${tok%]}"; tok="${tok%)}"; tok="${tok%]}"
    if [ "$skip" = 1 ]; then skip=0; continue; fi
    case "$tok" in
      --)
        break ;;
      --*)
        flag="${tok%%=*}"
        # before the subcommand only the top-level options stand, and a subcommand may follow
        [ "$key" = top ] || expect_cmd=0
        if [[ "${HELP_FLAGS[$key]}" != *" $flag "* ]]; then
          fail "$file" "$line" "fuzzy-lqr-sitl ${path[*]+${path[*]} }$flag: no such flag (not in \`fuzzy-lqr-sitl ${path[*]+${path[*]} }--help\`)"
        fi
        # a global option's value may look like a subcommand: skip it
        if [[ "$tok" != *=* && ( "$flag" == --config || "$flag" == --set || "$flag" == --log ) ]]; then
          skip=1
        fi
        ;;
      -*)
        [ "$key" = top ] || expect_cmd=0 ;;
      *)
        if [ "$expect_cmd" = 1 ] && [[ "$tok" =~ ^[a-z][a-z0-9-]*$ ]] && [ -n "${HELP_CMDS[$key]// /}" ]; then
          if [[ "${HELP_CMDS[$key]}" == *" $tok "* ]]; then
            path+=("$tok")
            key="${path[*]}"
            if ! help_of "$key" "${path[@]}"; then
              fail "$file" "$line" "fuzzy-lqr-sitl ${path[*]} --help fails"
              return
            fi
            continue
          fi
          if [ "$key" = top ]; then
            fail "$file" "$line" "fuzzy-lqr-sitl $tok: no such subcommand (not in \`fuzzy-lqr-sitl --help\`)"
            return
          fi
        fi
        # a positional argument, a value or a placeholder: no subcommand after it
        expect_cmd=0
        ;;
    esac
  done
}

# ------------------------------------------------------------ 3. checked
checked=0
while IFS=$'\t' read -r _ file line cmd; do
  check_invocation "$file" "$line" "$cmd"
done < <(grep '^CHECK' "$WORK/records" || true)

# --------------------------------------------------------------- 2. run
# runs_serve COMMAND: 0 if it starts the service (`serve`, or no subcommand), which never ends
runs_serve() {
  local words=() i n w
  read -ra words <<< "$1"
  n=${#words[@]}
  for ((i = 0; i < n; i++)); do
    w="${words[$i]}"
    [[ "$w" == fuzzy-lqr-sitl || ( "$w" == */fuzzy-lqr-sitl && "$w" != *=* ) ]] || continue
    local j=$((i + 1)) sub=""
    while [ "$j" -lt "$n" ]; do
      case "${words[$j]}" in
        --config|--set|--log) j=$((j + 2)) ;;
        --config=*|--set=*|--log=*) j=$((j + 1)) ;;
        serve) sub=serve; break ;;
        '|'|'||'|'&&'|';'|'&') sub=serve; break ;;
        *) break ;;
      esac
    done
    [ "$j" -ge "$n" ] && sub=serve
    [ "$sub" = serve ] || continue
    # `serve --help` (or -h, --version) ends at once
    for ((j = i + 1; j < n; j++)); do
      case "${words[$j]}" in
        --help|-h|--version|-V) continue 2 ;;
        '|'|'||'|'&&'|';'|'&') break ;;
      esac
    done
    return 0
  done
  return 1
}

ran=0
lastblock=""
blocktmp=""
while IFS=$'\t' read -r _ file line block cmd; do
  if [ "$file#$block" != "$lastblock" ]; then
    if [ -n "$blocktmp" ]; then rm -rf "$blocktmp"; fi
    blocktmp="$(mktemp -d "$WORK/block.XXXXXX")"
    for d in config docs tests tools; do ln -s "$REPO/$d" "$blocktmp/$d"; done
    lastblock="$file#$block"
  fi
  if runs_serve "$cmd"; then
    fail "$file" "$line" "\`$cmd\` starts the service, which runs until stopped: tag the block \`console\`"
    continue
  fi
  ran=$((ran + 1))
  say "run   $file:$line: $cmd"
  log="$WORK/run.log"
  rc=0
  (cd "$blocktmp" && TMP="$blocktmp" PATH="$WORK/bin:$PATH" timeout -k 5 60 bash -c "$cmd") \
    > "$log" 2>&1 < /dev/null || rc=$?
  if [ "$rc" != 0 ]; then
    if [ "$rc" = 124 ]; then what="timed out after 60 s"; else what="exit $rc"; fi
    fail "$file" "$line" "\`$cmd\`: $what"
    tail -n 5 "$log" | sed 's/^/    /' >&2
  fi
done < <(grep '^RUN' "$WORK/records" || true)
if [ -n "$blocktmp" ]; then rm -rf "$blocktmp"; fi

echo "doc check: $links links, $ran commands run, $checked commands checked"
if [ "$failures" -gt 0 ]; then
  echo "doc check: $failures failure(s)" >&2
  exit 1
fi

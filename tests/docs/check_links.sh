#!/bin/bash
# README.md is at most 200 lines, and every relative link of README.md, CONTRIBUTING.md,
# CHANGELOG.md and docs/**/*.md names a file or folder that exists; a link to a heading
# (file.md#anchor or #anchor) names a heading of that file (GitHub's anchors: lower case,
# ASCII punctuation dropped, spaces as hyphens).
# Usage: check_links.sh REPO_ROOT
set -u
root=${1:?usage: check_links.sh REPO_ROOT}
cd "$root" || exit 2
status=0
lines=$(wc -l < README.md)
if [ "$lines" -gt 200 ]; then
  echo "README.md has $lines lines, more than 200"
  status=1
fi
checked=0
# The anchors of a Markdown file's headings, one per line (fenced code is skipped).
anchors() {
  awk '/^```/ { code = !code; next } !code && /^#+ / { sub(/^#+ +/, ""); print }' "$1" |
    tr 'A-Z' 'a-z' | sed 's/[][!"#$%&'"'"'()*+,./:;<=>?@\\^`{|}~]//g; s/ /-/g'
}
while IFS= read -r md; do
  dir=$(dirname "$md")
  # Inline links [text](target), one per line; code spans are not links.
  while IFS= read -r target; do
    target=${target%% *}              # [text](file "title")
    case $target in
      http://* | https://* | mailto:*) continue ;;
    esac
    anchor=
    case $target in *'#'*) anchor=${target#*#} ;; esac
    file=${target%%#*}
    checked=$((checked + 1))
    if [ -z "$file" ]; then
      path=$md                        # #anchor: a heading of this file
    else
      path=$dir/$file
    fi
    if [ ! -e "$path" ]; then
      echo "$md: link to $target: no such file"
      status=1
    elif [ -n "$anchor" ] && [ "${path##*.}" = md ] && ! anchors "$path" | grep -qxF -- "$anchor"; then
      echo "$md: link to $target: no heading with that anchor in $path"
      status=1
    fi
  done < <(sed 's/`[^`]*`//g' "$md" | grep -o '\]([^)]*)' | sed 's/^](//; s/)$//')
done < <(ls README.md CONTRIBUTING.md CHANGELOG.md 2>/dev/null; find docs -name '*.md' | sort)
echo "checked $checked relative links"
exit $status

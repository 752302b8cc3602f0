#!/bin/bash
# README.md is at most 200 lines, and every relative link of README.md, CONTRIBUTING.md,
# CHANGELOG.md and docs/**/*.md names a file or folder that exists.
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
while IFS= read -r md; do
  dir=$(dirname "$md")
  # Inline links [text](target), one per line; code spans are not links.
  while IFS= read -r target; do
    target=${target%%#*}              # a file's anchor: only the file is checked
    target=${target%% *}              # [text](file "title")
    [ -z "$target" ] && continue      # a pure anchor (#section)
    case $target in
      http://* | https://* | mailto:*) continue ;;
    esac
    checked=$((checked + 1))
    if [ ! -e "$dir/$target" ]; then
      echo "$md: link to $target: no such file"
      status=1
    fi
  done < <(sed 's/`[^`]*`//g' "$md" | grep -o '\]([^)]*)' | sed 's/^](//; s/)$//')
done < <(ls README.md CONTRIBUTING.md CHANGELOG.md 2>/dev/null; find docs -name '*.md' | sort)
echo "checked $checked relative links"
exit $status

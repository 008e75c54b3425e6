#!/usr/bin/env bash
# Style: every C++ source tracked by git is formatted with the committed .clang-format.
set -euo pipefail
cd "$1"
command -v clang-format > /dev/null || { echo "clang-format not installed"; exit 1; }
files=$(git ls-files '*.cpp' '*.hpp' '*.h' 2>/dev/null || find . -name '*.cpp' -o -name '*.hpp')
clang-format --dry-run --Werror $files
echo "$(echo "$files" | wc -l) files formatted"

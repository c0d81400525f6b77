#!/usr/bin/env bash
# Grade a class: from submissions to scores, feedback HTML and a grades CSV, with nbgrader.
#
#   scripts/grade-class.sh SOURCE... [-- ASSIGNMENT...]
#
# Each SOURCE is either
#   - a folder laid out as nbgrader's submitted/ is: <student>/<assignment>/<assignment>.ipynb, or
#   - a zip downloaded from a learning platform: Canvas's or Moodle's download of an assignment's
#     submissions, filed through the course's roster (make roster), or files named
#     <student>_<anything>_<assignment>.ipynb (see the collector in nbgrader_config.py).
# The ASSIGNMENTs (default: all of them) are autograded, feedback is written to feedback/ and every
# score to grades.csv. Run from anywhere; it works in the course directory (this repository).
set -euo pipefail

# The one autograding step (it takes an assignment id or a glob); the rest stays as it is.
AUTOGRADE=(nbgrader autograde --force)

sources=()
assignments=()
while [ $# -gt 0 ]; do
    if [ "$1" = "--" ]; then
        shift
        assignments=("$@")
        break
    fi
    if [ ! -e "$1" ]; then
        echo "no such folder or zip: $1" >&2
        exit 2
    fi
    # Sources are resolved from where the script was called, before moving to the course.
    sources+=("$(cd "$(dirname "$1")" && pwd)/$(basename "$1")")
    shift
done
if [ ${#sources[@]} -eq 0 ]; then
    sed -n '3,12p' "$0" | sed 's/^# \{0,1\}//'
    exit 2
fi

cd "$(dirname "$0")/.."
# nbgrader starts alembic and the kernel from PATH, so the environment's bin comes first.
if [ -d .venv/bin ]; then
    export PATH="$PWD/.venv/bin:$PATH"
fi
# Every assignment, in course order, as the grader's slices list them.
mapfile -t ALL < <(python -c \
    'from pendlab_grader.assignments import ASSIGNMENTS; print("\n".join(ASSIGNMENTS))')
if [ ${#ALL[@]} -eq 0 ]; then
    echo "cannot list the course's assignments: is the grader (pendlab_grader) installed?" >&2
    exit 2
fi
[ ${#assignments[@]} -gt 0 ] || assignments=("${ALL[@]}")

in_gradebook() {
    python - "$1" <<'EOF'
import sqlite3, sys
from pathlib import Path

if not Path("gradebook.db").exists():
    sys.exit(1)
with sqlite3.connect("gradebook.db") as db:
    found = db.execute("SELECT 1 FROM assignment WHERE name = ?", (sys.argv[1],)).fetchone()
sys.exit(0 if found else 1)
EOF
}

echo "== collecting submissions"
for source in "${sources[@]}"; do
    if [ -d "$source" ]; then
        mkdir -p submitted
        cp -Rp "$source"/. submitted/
    elif [ "${source##*.}" = "zip" ]; then
        listing=$(python - "$source" <<'EOF'
import sys, zipfile

print(*zipfile.ZipFile(sys.argv[1]).namelist(), sep="\n")
EOF
)
        for id in "${assignments[@]}"; do
            # <id>.ipynb after "_" (Canvas, the course's names) or "/" (Moodle's folders), or a
            # copy of it handed in again (Canvas's "-1", a browser's " (1)").
            if grep -qE "(^|[_/])$id(-[0-9]+| \([0-9]+\))?\.ipynb$" <<<"$listing"; then
                mkdir -p "downloaded/$id/archive"
                cp "$source" "downloaded/$id/archive/"
                nbgrader zip_collect --force --strict "$id"
            fi
        done
    else
        echo "not a folder or a zip: $source" >&2
        exit 2
    fi
done

# nbgrader takes a submission's time from its timestamp.txt; a folder handed in without one gets
# the time its notebook was last written, so that grades.csv has a time for every submission.
python - <<'EOF'
import datetime
from pathlib import Path

for folder in Path("submitted").glob("*/*"):
    notebooks = list(folder.glob("*.ipynb"))
    stamp = folder / "timestamp.txt"
    if notebooks and not stamp.exists():
        written = max(notebook.stat().st_mtime for notebook in notebooks)
        when = datetime.datetime.fromtimestamp(written, datetime.timezone.utc)
        stamp.write_text(when.strftime("%Y-%m-%d %H:%M:%S.%f %Z"))
EOF

echo "== autograding"
targets=()
for id in "${assignments[@]}"; do
    # autograde needs the assignment's source cells in the gradebook.
    in_gradebook "$id" || nbgrader generate_assignment --force "$id"
    if ls submitted/*/"$id"/"$id".ipynb >/dev/null 2>&1; then
        targets+=("$id")
    else
        echo "$id: no submissions"
    fi
done
if [ ${#targets[@]} -eq ${#ALL[@]} ]; then
    targets=("[0-9][0-9]-*")  # one nbgrader run for the whole course
fi
for target in "${targets[@]}"; do
    "${AUTOGRADE[@]}" "$target"
done

echo "== feedback"
for target in "${targets[@]}"; do
    nbgrader generate_feedback --force "$target"
done

nbgrader export --to grades.csv
echo "== scores in grades.csv, feedback in feedback/<student>/<assignment>/"

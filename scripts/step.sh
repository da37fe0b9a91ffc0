# Sourced by the run scripts (scripts/ffpm_runs.sh, ffpm_v2_runs.sh, fig1c_runs.sh, ...); step
# needs $LOGS.
# step NAME CMD...: runs CMD, logs its output to $LOGS/NAME.log and its wall time to walltimes.tsv.
step() {
    local name=$1
    shift
    echo "== $name: $*" >&2
    local t0 t1
    t0=$(date +%s.%N)
    "$@" >"$LOGS/$name.log" 2>&1
    t1=$(date +%s.%N)
    printf '%s\t%.1f\t%s\n' "$name" "$(echo "$t1 - $t0" | bc)" "$*" >>"$LOGS/walltimes.tsv"
}

# into FILE CMD...: CMD's standard output into FILE, renamed into place only when CMD succeeds,
# so a failed run leaves the old FILE whole.
into() {
    local file=$1 rc=0
    shift
    "$@" >"$file.tmp" || rc=$?
    if [ "$rc" -ne 0 ]; then
        rm -f "$file.tmp"
        return "$rc"
    fi
    mv "$file.tmp" "$file"
}

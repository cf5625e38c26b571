#!/usr/bin/env bash
# study.sh: `make study`: error against run time of bin/stf render (spp, step, k, both transmittance
# modes), the paper's claims (a)-(d) in numbers, eq. 3 against the analytic integral and the
# dynamics' convergence. Writes out/study/{error_vs_time.csv,error_vs_time_plume.csv,error_vs_time.png,summary.md}.
# usage: scripts/study.sh [--quick]   (--quick: lower resolution and spp, under 3 minutes on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/.."

QUICK=0
case "${1:-}" in
    --quick) QUICK=1 ;;
    "") ;;
    -h|--help) sed -n 2,5p "$0"; exit 0 ;;
    *) echo "study.sh: unknown option '$1' (try --help)" >&2; exit 2 ;;
esac

STF=bin/stf
STUDY=bin/stf-study
for b in "$STF" "$STUDY"; do
    [ -x "$b" ] || { echo "study.sh: $b is missing; run make first" >&2; exit 1; }
done

OUT=out/study
IMG=$OUT/img
rm -rf "$IMG"
mkdir -p "$IMG"

FRAME=48
if [ "$QUICK" = 1 ]; then
    W=64; H=48; REF_SPP=256; ANA_REF_SPP=128; DENSE_SPP=64; CLAIM_SPP=16; SWEEP_SPP=16
    SPPS="1 2 4 8 16 32 64 128"
else
    W=128; H=96; REF_SPP=1024; ANA_REF_SPP=512; DENSE_SPP=256; CLAIM_SPP=64; SWEEP_SPP=64
    SPPS="1 2 4 8 16 32 64 128 256"
fi
REF_STEP=0.02
# The plume rectangle, as fractions of the frame (read off the default frame 48): x in
# [0.40, 0.68), y in [0.15, 0.72) from the top.
RX0=$((W * 40 / 100)); RX1=$((W * 68 / 100)); RY0=$((H * 15 / 100)); RY1=$((H * 72 / 100))
REGION="$RX0,$RY0,$RX1,$RY1"
# The dense reference for claims (b)-(d): 8x the rate, k scaled by 8 so that the kNN radius is
# the same, rp scaled by 1/sqrt(8) so that eq. 3's optical depth per unit of gas is the same.
DENSE="--set gas.rate=240 --set gas.k=64 --set gas.rp=0.035355339 --set gas.history=1"
COMMON=(--set image.width=$W --set image.height=$H --set image.exr_half=0)

T_START=$(date +%s)
JOBS=2

# render NAME FRAMES ARGS...: bin/stf render into $IMG/NAME_%04d.exr; its stderr into NAME.log.
render() {
    local name=$1 frames=$2
    shift 2
    "$STF" render --frames "$frames" --out "$IMG/${name}_%04d.exr" "${COMMON[@]}" "$@" \
        2>"$IMG/$name.log" || { echo "study.sh: render $name failed:" >&2; cat "$IMG/$name.log" >&2; return 1; }
}
# Runs its arguments in the background, at most $JOBS at a time.
spawn() {
    while [ "$(jobs -rp | wc -l)" -ge "$JOBS" ]; do wait -n; done
    "$@" &
}
# Sum of the seconds that bin/stf printed for NAME's frames.
secs() { awk '/^frame [0-9]+:/ {s += $3} END {printf "%.4f", s}' "$IMG/$1.log"; }
img() { echo "$IMG/${1}_$(printf %04d "${2:-$FRAME}").exr"; }
kv() { tr ' ' '\n' | awk -F= -v k="$1" '$1 == k {print $2}'; }

echo "study: ${W}x${H}, quick=$QUICK, frame $FRAME, plume region $REGION (x0,y0,x1,y1)"

# ---- Renders: the slowest first so that the pool stays full. ----
F=$FRAME-$FRAME
spawn render ref_cyl_a $F --set render.spp=$((REF_SPP / 2)) --set render.step=$REF_STEP --set render.seed=1001
spawn render ref_cyl_b $F --set render.spp=$((REF_SPP / 2)) --set render.step=$REF_STEP --set render.seed=1002
spawn render ref_ana_a $F --set render.spp=$((ANA_REF_SPP / 2)) --set render.step=$REF_STEP --set render.seed=1001 --set render.transmittance=analytic
spawn render ref_ana_b $F --set render.spp=$((ANA_REF_SPP / 2)) --set render.step=$REF_STEP --set render.seed=1002 --set render.transmittance=analytic
spawn render dense_a $F $DENSE --set render.spp=$((DENSE_SPP / 2)) --set render.seed=1001
spawn render dense_b $F $DENSE --set render.spp=$((DENSE_SPP / 2)) --set render.seed=1002
spawn render ref_same_a $F --set render.spp=$((REF_SPP / 2)) --set render.seed=1001
spawn render ref_same_b $F --set render.spp=$((REF_SPP / 2)) --set render.seed=1002
# Paired with ref_ana_a (same seed, so common random numbers): analytic mode at the sweeps' step.
spawn render ana_same_a $F --set render.spp=$((ANA_REF_SPP / 2)) --set render.seed=1001 --set render.transmittance=analytic
spawn sh -c "$STUDY dyn > $OUT/dyn.txt"
spawn sh -c "$STUDY grid > $OUT/grid.txt"
spawn sh -c "$STUDY eq3 > $OUT/eq3.txt"
for n in $SPPS; do
    spawn render spp_$n $F --set render.spp=$n
    spawn render spp_analytic_$n $F --set render.spp=$n --set render.transmittance=analytic
done
for st in 0.32 0.16 0.08 0.04 0.02; do spawn render step_$st $F --set render.spp=$SWEEP_SPP --set render.step=$st; done
for k in 1 2 4 8 16 32 64; do spawn render k_$k $F --set render.spp=$SWEEP_SPP --set gas.k=$k; done
# Claims (b)-(d): rate 30 (tens of particles per second), history 1 against 5.
spawn render seq_h1 41-48 --set render.spp=$CLAIM_SPP --set gas.history=1
spawn render seq_h5 41-48 --set render.spp=$CLAIM_SPP --set gas.history=5
spawn render noise_h1 $F --set render.spp=$CLAIM_SPP --set gas.history=1 --set render.seed=2
spawn render noise_h5 $F --set render.spp=$CLAIM_SPP --set gas.history=5 --set render.seed=2
for r in 30 45 60 90 120 180 240; do
    k=$(( (8 * r + 15) / 30 ))
    rp=$(awk -v r=$r 'BEGIN {printf "%.6f", 0.1 * sqrt(30 / r)}')
    spawn render rate_h1_$r $F --set render.spp=$CLAIM_SPP --set gas.history=1 --set gas.rate=$r --set gas.k=$k --set gas.rp=$rp
done
wait
T_RENDER=$(date +%s)

"$STUDY" mean "$(img ref_cyl)" "$(img ref_cyl_a)" "$(img ref_cyl_b)"
"$STUDY" mean "$(img ref_ana)" "$(img ref_ana_a)" "$(img ref_ana_b)"
"$STUDY" mean "$(img dense)" "$(img dense_a)" "$(img dense_b)"
"$STUDY" mean "$(img ref_same)" "$(img ref_same_a)" "$(img ref_same_b)"

# ---- Metrics ----
CSV=$OUT/error_vs_time.csv
PCSV=$OUT/error_vs_time_plume.csv
echo "sweep,value,seconds,rmse,rel_l1,psnr" >"$CSV"
echo "sweep,value,seconds,rmse,rel_l1,psnr" >"$PCSV"
# row SWEEP VALUE NAME REFNAME: one line in each CSV.
row() {
    local line
    line=$("$STUDY" compare "$(img "$4")" "$(img "$3")" --region "$REGION")
    local s; s=$(secs "$3")
    echo "$1,$2,$s,$(echo "$line" | kv rmse),$(echo "$line" | kv rel_l1),$(echo "$line" | kv psnr)" >>"$CSV"
    echo "$1,$2,$s,$(echo "$line" | kv region_rmse),$(echo "$line" | kv region_rel_l1),$(echo "$line" | kv region_psnr)" >>"$PCSV"
}
for n in $SPPS; do row spp $n spp_$n ref_cyl; done
for n in $SPPS; do row spp_samestep $n spp_$n ref_same; done
for n in $SPPS; do row spp_analytic $n spp_analytic_$n ref_ana; done
for st in 0.32 0.16 0.08 0.04 0.02; do row step $st step_$st ref_cyl; done
for k in 1 2 4 8 16 32 64; do row k $k k_$k ref_cyl; done
for r in 30 45 60 90 120 180 240; do row rate_h1 $r rate_h1_$r dense; done
row history_h1 30 seq_h1 dense
row history_h5 30 seq_h5 dense

# The history sequences' CSV rows above take frame 48 but the whole sequence's seconds: redo
# their seconds as the frame-48 time only.
fix_secs() { awk '/^frame 48:/ {print $3}' "$IMG/$1.log"; }
for c in "$CSV" "$PCSV"; do
    awk -F, -v s1="$(fix_secs seq_h1)" -v s5="$(fix_secs seq_h5)" 'BEGIN {OFS=","}
        $1 == "history_h1" {$3 = s1} $1 == "history_h5" {$3 = s5} {print}' "$c" >"$c.tmp" && mv "$c.tmp" "$c"
done

# ---- Fits and ratios ----
# slope SWEEP FILE: least-squares slope of log rmse on log seconds (and on log value).
slope() {
    awk -F, -v sw="$1" -v col="$3" '$1 == sw && $4 > 0 {x = log($col); y = log($4); n++; sx += x; sy += y; sxx += x * x; sxy += x * y}
        END {if (n > 1) printf "%.3f", (n * sxy - sx * sy) / (n * sxx - sx * sx); else printf "nan"}' "$2"
}
# slope over the spp range [lo, hi] only
slope_range() {
    awk -F, -v sw="$1" -v lo="$3" -v hi="$4" '$1 == sw && $2 >= lo && $2 <= hi && $4 > 0 {x = log($3); y = log($4); n++; sx += x; sy += y; sxx += x * x; sxy += x * y}
        END {if (n > 1) printf "%.3f", (n * sxy - sx * sy) / (n * sxx - sx * sx); else printf "nan"}' "$2"
}
SL_SPP=$(slope spp "$CSV" 3); SL_SPP_N=$(slope spp "$CSV" 2)
SL_SAME=$(slope spp_samestep "$CSV" 3); SL_SAME_N=$(slope spp_samestep "$CSV" 2)
SL_ANA=$(slope spp_analytic "$CSV" 3)
SL_SPP_LO=$(slope_range spp "$CSV" 1 16); SL_SPP_HI=$(slope_range spp "$CSV" 16 256)
SL_SAME_LO=$(slope_range spp_samestep "$CSV" 1 16); SL_SAME_HI=$(slope_range spp_samestep "$CSV" 16 256)
SL_PLUME=$(slope spp "$PCSV" 3); SL_PLUME_SAME=$(slope spp_samestep "$PCSV" 3)
# Cost ratio analytic / cylinder at equal spp, per spp and as the ratio of the summed times.
COST=$(for n in $SPPS; do echo "$n $(secs spp_$n) $(secs spp_analytic_$n)"; done |
       awk '{printf "%s:%.2f ", $1, $3 / $2; a += $3; c += $2} END {printf "total:%.2f", a / c}')
MODEL_DIFF=$("$STUDY" compare "$(img ref_cyl)" "$(img ref_ana)" --region "$REGION")
STEP_BIAS=$("$STUDY" compare "$(img ref_cyl)" "$(img ref_same)" --region "$REGION")
ANA_STEP_BIAS=$("$STUDY" compare "$(img ref_ana_a)" "$(img ana_same_a)" --region "$REGION")
REF_NOISE=$("$STUDY" compare "$(img ref_cyl_a)" "$(img ref_cyl_b)" --region "$REGION")

# Claim (b): flicker over frames 41-48, whole frame and plume; the noise floor is the same
# statistic between two seeds of one frame.
seq_files() { for f in 41 42 43 44 45 46 47 48; do img "$1" $f; done; }
FL_H1=$("$STUDY" flicker $(seq_files seq_h1) | kv flicker)
FL_H5=$("$STUDY" flicker $(seq_files seq_h5) | kv flicker)
FLP_H1=$("$STUDY" flicker --region "$REGION" $(seq_files seq_h1) | kv flicker)
FLP_H5=$("$STUDY" flicker --region "$REGION" $(seq_files seq_h5) | kv flicker)
NF_H1=$("$STUDY" flicker "$(img seq_h1)" "$(img noise_h1)" | kv flicker)
NF_H5=$("$STUDY" flicker "$(img seq_h5)" "$(img noise_h5)" | kv flicker)
NFP_H1=$("$STUDY" flicker --region "$REGION" "$(img seq_h1)" "$(img noise_h1)" | kv flicker)
NFP_H5=$("$STUDY" flicker --region "$REGION" "$(img seq_h5)" "$(img noise_h5)" | kv flicker)
BL_H1=$(awk -F, '$1 == "history_h1" {print $4}' "$PCSV")
BL_H5=$(awk -F, '$1 == "history_h5" {print $4}' "$PCSV")
BLW_H1=$(awk -F, '$1 == "history_h1" {print $4}' "$CSV")
BLW_H5=$(awk -F, '$1 == "history_h5" {print $4}' "$CSV")
# Claim (c): time per frame, history 5 / history 1, at equal spp (the 8-frame sequences).
TR_SEQ=$(awk '/^frame/ {s += $3} END {printf "%.4f", s / 8}' "$IMG/seq_h5.log")
TR_SEQ1=$(awk '/^frame/ {s += $3} END {printf "%.4f", s / 8}' "$IMG/seq_h1.log")
TRATIO=$(awk -v a="$TR_SEQ" -v b="$TR_SEQ1" 'BEGIN {printf "%.3f", a / b}')
PART_H1=$(awk '/^frame 48:/ {print $7}' "$IMG/seq_h1.log")
PART_H5=$(awk '/^frame 48:/ {print $7}' "$IMG/seq_h5.log")
# Claim (d): the rate at which history 1's plume error falls to history 5's (log-log
# interpolation between the bracketing rates).
RATE_MATCH=$(awk -F, -v e5="$BL_H5" 'BEGIN {n = 0} $1 == "rate_h1" {r[n] = $2; e[n] = $4; n++}
    END {
        if (e[0] <= e5) {print "<=" r[0]; exit}
        for (i = 1; i < n; i++) if (e[i] <= e5) {
            t = (log(e[i - 1]) - log(e5)) / (log(e[i - 1]) - log(e[i]));
            printf "%.0f", exp(log(r[i - 1]) + t * (log(r[i]) - log(r[i - 1]))); exit }
        print ">" r[n - 1] }' "$PCSV")

# ---- Plot ----
PNG=$OUT/error_vs_time.png
TERM_PNG=png
gnuplot -e 'set terminal' 2>&1 | grep -q pngcairo && TERM_PNG=pngcairo
gnuplot <<EOF
set terminal $TERM_PNG size 900,600
set output "$PNG"
set datafile separator ","
set termoption noenhanced
set logscale xy
set xlabel "render time of frame $FRAME (s)"
set ylabel "RMSE against the reference (whole frame, linear RGB)"
set title "error against run time, ${W}x${H}" . ($QUICK ? " (quick)" : "")
set key outside right
set grid
sweeps = "spp spp_samestep spp_analytic step k rate_h1"
plot for [s in sweeps] "$CSV" using (strcol(1) eq s ? \$3 : NaN):4 with linespoints title s
EOF

T_END=$(date +%s)

# ---- Summary ----
SUM=$OUT/summary.md
{
echo "# Study: error against run time and the paper's claims"
echo
echo "Produced by \`scripts/study.sh$([ "$QUICK" = 1 ] && echo " --quick")\` (\`make study\` runs the full mode) in $((T_END - T_START)) s wall time ($((T_RENDER - T_START)) s of renders, $JOBS at a time, on $(nproc) cores). Image ${W}x${H}, frame $FRAME of the default teepee scene."
echo
echo "## Settings"
echo
echo "- **Reference** (\`ref_cyl\`): render.spp $REF_SPP (the mean of two renders of $((REF_SPP / 2)) spp with render.seed 1001 and 1002, so that it shares no random numbers with the sweeps, which use seed 1), render.step $REF_STEP, eq. 3 (cylinder) transmittance, everything else default. The random numbers are keyed on (seed, frame, pixel, sample), so a same-seed reference would share its first samples with every sweep point and bias the error down."
echo "- **Same-step reference** (\`ref_same\`): as above at the sweeps' default render.step 0.08, to isolate the Monte Carlo error (sweep \`spp_samestep\`)."
echo "- **Analytic reference** (\`ref_ana\`): render.transmittance=analytic, spp $ANA_REF_SPP (seeds 1001+1002), step $REF_STEP; the \`spp_analytic\` sweep is measured against it, because the two modes converge to different images."
echo "- **Dense reference** for claims (b)-(d) (\`dense\`): gas.rate 240 (8x the default 30), gas.k 64 (8x, so the kNN radius stays the same), gas.rp 0.0354 (1/sqrt 8, so eq. 3's optical depth per unit of gas stays the same), gas.history 1, spp $DENSE_SPP (seeds 1001+1002)."
echo "- **Plume region**: pixels x in [$RX0, $RX1), y in [$RY0, $RY1) (40-68% of the width, 15-72% of the height from the top), around the smoke column above the teepee."
echo "- Sweeps: spp $SPPS (step 0.08); render.step 0.32 ... 0.02 and gas.k 1 ... 64 at spp $SWEEP_SPP. Times are the seconds bin/stf render prints for the frame (render only, single-threaded, two renders running at once)."
echo "- PSNR uses peak 1.0 on linear RGB; rel_l1 = sum |img - ref| / sum |ref| over RGB."
echo
echo "## Error against time (whole frame): out/study/error_vs_time.csv"
echo
echo '```'
column -t -s, "$CSV"
echo '```'
echo
echo "## Error against time (plume region): out/study/error_vs_time_plume.csv"
echo
echo '```'
column -t -s, "$PCSV"
echo '```'
echo
echo "![error against time](error_vs_time.png)"
echo
echo "## Slopes of log RMSE against log time"
echo
echo "| sweep | whole frame, all spp | spp 1-16 | spp 16-256 | against log spp | plume |"
echo "|---|---|---|---|---|---|"
echo "| spp vs ref_cyl (step 0.02) | $SL_SPP | $SL_SPP_LO | $SL_SPP_HI | $SL_SPP_N | $SL_PLUME |"
echo "| spp_samestep vs ref_same (step 0.08) | $SL_SAME | $SL_SAME_LO | $SL_SAME_HI | $SL_SAME_N | $SL_PLUME_SAME |"
echo "| spp_analytic vs ref_ana | $SL_ANA | | | | |"
echo
echo "- Step bias, cylinder mode (ref_same against ref_cyl: step 0.08 against 0.02, same seeds, so common random numbers): $STEP_BIAS"
echo "- Step bias, analytic mode (ana_same_a against ref_ana_a: step 0.08 against 0.02, seed 1001, $((ANA_REF_SPP / 2)) spp each): $ANA_STEP_BIAS"
echo "- Reference noise (its two halves against each other; the reference's own RMSE is about half of this): $REF_NOISE"
echo "- Model difference at reference quality (analytic against eq. 3): $MODEL_DIFF"
echo "- Cost ratio analytic / cylinder at equal spp (per spp, and summed): $COST"
echo
echo "## Claim (a): particle map against grids (\`bin/stf-study grid\`)"
echo
echo '```'
grep '^#' "$OUT/grid.txt"
grep -v '^#' "$OUT/grid.txt" | cut -d, -f2- | column -t -s,
echo '```'
echo
echo "## Claims (b)-(d): history 1 against 5 at gas.rate 30, spp $CLAIM_SPP"
echo
echo "| quantity | history 1 | history 5 |"
echo "|---|---|---|"
echo "| particles in the frame-48 map | $PART_H1 | $PART_H5 |"
echo "| (b) flicker, frames 41-48, whole frame | $FL_H1 | $FL_H5 |"
echo "| (b) flicker, plume | $FLP_H1 | $FLP_H5 |"
echo "| (b) Monte Carlo floor of that statistic (two seeds, one frame), whole / plume | $NF_H1 / $NFP_H1 | $NF_H5 / $NFP_H5 |"
echo "| (b) blobbiness: RMSE against the dense reference, whole frame | $BLW_H1 | $BLW_H5 |"
echo "| (b) blobbiness: RMSE against the dense reference, plume | $BL_H1 | $BL_H5 |"
echo "| (c) mean seconds per frame (frames 41-48) | $TR_SEQ1 | $TR_SEQ |"
echo
echo "- (c) time ratio history 5 / history 1 at equal spp: **$TRATIO**"
echo "- (d) gas.rate that history 1 needs for the plume RMSE of history 5 at rate 30 (k and rp scaled with the rate as in the dense reference; log-log interpolation of the rate_h1 rows): **$RATE_MATCH**"
echo
echo "## Eq. 3 against the analytic transmittance (\`bin/stf-study eq3\`)"
echo
echo '```'
grep '^#' "$OUT/eq3.txt"
grep -v '^#' "$OUT/eq3.txt" | cut -d, -f2- | column -t -s,
echo '```'
echo
echo "## Dynamics: trajectory error against dt (\`bin/stf-study dyn\`)"
echo
echo '```'
grep '^#' "$OUT/dyn.txt"
grep -v '^#' "$OUT/dyn.txt" | grep -v '^dyn_fit' | cut -d, -f2- | column -t -s,
grep '^dyn_fit' "$OUT/dyn.txt"
echo '```'
} >"$SUM"

column -t -s, "$CSV"
echo
echo "spp slope of log RMSE on log seconds: $SL_SPP (vs step-0.02 reference; spp 1-16: $SL_SPP_LO, 16-256: $SL_SPP_HI)"
echo "spp slope against the same-step reference: $SL_SAME (spp 1-16: $SL_SAME_LO, 16-256: $SL_SAME_HI)"
echo "analytic spp slope: $SL_ANA; cost ratio analytic/cylinder: $COST"
echo "flicker h1=$FL_H1 h5=$FL_H5 (plume $FLP_H1 / $FLP_H5); blobbiness plume h1=$BL_H1 h5=$BL_H5; time ratio h5/h1=$TRATIO; rate match=$RATE_MATCH"
grep '^dyn_fit' "$OUT/dyn.txt"
echo "wrote $CSV $PCSV $PNG $SUM in $((T_END - T_START)) s"

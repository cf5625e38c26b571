#!/usr/bin/env bash
# study.sh: `make study`: error against run time of bin/stf render (spp, step, k, both transmittance
# modes), the bias and cost of each shortcut against the exact path, the paper's claims (a)-(d) in
# numbers, eq. 3 against the analytic integral and the dynamics' convergence. Times are CPU seconds of each frame (bin/stf-study render, bin/stf render's
# loop), so that other processes do not change them. Writes out/study/{error_vs_time.csv,
# error_vs_time_plume.csv,error_vs_time.png,summary.md}.
# usage: scripts/study.sh [--quick]   (--quick: lower resolution and spp, ~70 CPU seconds)
set -euo pipefail
cd "$(dirname "$0")/.."

QUICK=0
case "${1:-}" in
    --quick) QUICK=1 ;;
    "") ;;
    -h|--help) awk 'NR > 1 && !/^#/ {exit} NR > 1 {sub(/^# ?/, ""); print}' "$0"; exit 0 ;;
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
# Step values stay at or below the march's clamp (below), so that each is the step rendered.
if [ "$QUICK" = 1 ]; then
    W=64; H=48; REF_SPP=256; CYL_REF_SPP=256; DENSE_SPP=32; CLAIM_SPP=16; SWEEP_SPP=16
    SPPS="1 2 4 8 16 32 64"; CYL_SPPS="1 2 4 8 16 32 64"
    STEPS="0.28 0.14 0.04 0.02"; KS="1 2 4 8 16 32 64"; RATES="30 60 120 180"; DYN_REF_DT=4e-5
else
    W=128; H=96; REF_SPP=1024; CYL_REF_SPP=1024; DENSE_SPP=256; CLAIM_SPP=64; SWEEP_SPP=64
    SPPS="1 2 4 8 16 32 64 128 256"; CYL_SPPS=$SPPS
    STEPS="0.28 0.2 0.14 0.1 0.08 0.04 0.02"; KS="1 2 4 8 16 32 64"; RATES="30 45 60 90 120 180"
    DYN_REF_DT=1e-5
fi
REPS=3
REF_STEP=0.02
# worker/render.c marches at min(step, max(1 / sqrt(gas.k2), step / 8)): a render.step above
# one kernel width 1 / sqrt(k2) (0.289 at the default k2 = 12) renders at that clamp instead.
K2=$("$STF" scene | awk -F' *= *' '/^\[/ {sec = $0} sec == "[gas]" && $1 == "k2" {print $2}')
STEP_CLAMP=$(awk -v k2="$K2" 'BEGIN {printf "%.4f", 1 / sqrt(k2)}')
# The exact path: every shortcut off (render.knn_cutoff, render.light_cache, and the march's
# early stop render.min_transmittance).
EXACT="--set render.knn_cutoff=0 --set render.light_cache=off --set render.min_transmittance=0"
CYL="--set render.transmittance=cylinder"
for st in $STEPS; do
    awk -v s="$st" -v c="$STEP_CLAMP" 'BEGIN {exit !(s <= c)}' ||
        { echo "study.sh: render.step $st is above the clamp $STEP_CLAMP" >&2; exit 1; }
done
# The plume rectangle, as fractions of the frame (read off the default frame 48): x in
# [0.40, 0.68), y in [0.15, 0.72) from the top.
RX0=$((W * 40 / 100)); RX1=$((W * 68 / 100)); RY0=$((H * 15 / 100)); RY1=$((H * 72 / 100))
REGION="$RX0,$RY0,$RX1,$RY1"
# The dense reference for claims (b)-(d): 8x the rate, k scaled by 8 so that the kNN radius is
# the same, rp scaled by 1/sqrt(8) so that eq. 3's optical depth per unit of gas is the same.
# It keeps dynamics.seed, which keys the curl-noise flow as well as the births: another seed is
# another plume, whose difference swamps the blobbiness. The rate sweep stops below 240, so that
# no point has the reference's particles (births are keyed on (seed, id) at time id / rate).
DENSE="--set gas.rate=240 --set gas.k=64 --set gas.rp=0.035355339 --set gas.history=1"
COMMON=(--set image.width=$W --set image.height=$H --set image.exr_half=0)

T_START=$(date +%s)
JOBS=2

# batch LOG "NAME FRAMES ARGS..."...: bin/stf render's loop (bin/stf-study render, which prints
# each frame's CPU seconds and image path) for every NAME into $IMG/NAME_%04d.exr, in one process
# (a start-up costs more than a small render); its output into $IMG/LOG.log.
batch() {
    local log=$1 spec name frames rest args=()
    shift
    for spec in "$@"; do
        read -r name frames rest <<<"$spec"
        [ ${#args[@]} -eq 0 ] || args+=(--next)
        # shellcheck disable=SC2206 # rest is --set k=v words without spaces
        args+=(--frames "$frames" --out "$IMG/${name}_%04d.exr" "${COMMON[@]}" $rest)
    done
    "$STUDY" render "${args[@]}" >"$IMG/$log.log" 2>&1 ||
        { echo "study.sh: render batch $log failed:" >&2; cat "$IMG/$log.log" >&2; return 1; }
}
# render NAME FRAMES ARGS...: a batch of one.
render() { local name=$1; shift; batch "$name" "$name $*"; }
# Runs its arguments in the background, at most $JOBS at a time.
spawn() {
    while [ "$(jobs -rp | wc -l)" -ge "$JOBS" ]; do wait -n; done
    "$@" &
}
# lines NAME: the "frame N: ..." lines of render NAME, from whichever log holds them.
lines() {
    local p="$IMG/${1}_"
    cat "$IMG"/*.log | awk -v p="$p" '/^frame [0-9]+:/ && index($NF, p) == 1 && substr($NF, length(p) + 1) ~ /^[0-9]+\.exr$/'
}
# alias_of NAME SRC: NAME is the same render as SRC (identical settings): its images and times.
alias_of() {
    local f
    for f in $(lines "$2" | awk '{sub(":", "", $2); print $2}'); do
        ln -sf "$(basename "$(img "$2" "$f")")" "$(img "$1" "$f")"
    done
    lines "$2" | sed "s|$IMG/${2}_|$IMG/${1}_|" >"$IMG/alias_$1.log"
}
# Sum of the CPU seconds of NAME's frames.
secs() { lines "$1" | awk '{s += $3} END {printf "%.4f", s}'; }
img() { echo "$IMG/${1}_$(printf %04d "${2:-$FRAME}").exr"; }
kv() { tr ' ' '\n' | awk -F= -v k="$1" '$1 == k {print $2}'; }

echo "study: ${W}x${H}, quick=$QUICK, frame $FRAME, plume region $REGION (x0,y0,x1,y1)"

# ---- Renders: the slowest first so that the pool stays full. ----
F=$FRAME-$FRAME
spawn render ref_a $F --set render.spp=$((REF_SPP / 2)) --set render.step=$REF_STEP --set render.seed=1001 $EXACT
spawn render ref_b $F --set render.spp=$((REF_SPP / 2)) --set render.step=$REF_STEP --set render.seed=1002 $EXACT
spawn render ref_cyl_a $F --set render.spp=$((CYL_REF_SPP / 2)) --set render.step=$REF_STEP --set render.seed=1001 $CYL $EXACT
spawn render ref_cyl_b $F --set render.spp=$((CYL_REF_SPP / 2)) --set render.step=$REF_STEP --set render.seed=1002 $CYL $EXACT
spawn batch dense "dense_a $F $DENSE --set render.spp=$((DENSE_SPP / 2)) --set render.seed=1001" \
    "dense_b $F $DENSE --set render.spp=$((DENSE_SPP / 2)) --set render.seed=1002"
spawn batch ref_same "ref_same_a $F --set render.spp=$((REF_SPP / 2)) --set render.seed=1001" \
    "ref_same_b $F --set render.spp=$((REF_SPP / 2)) --set render.seed=1002"
# The cylinder sweep's own settings at high spp, for stf:error against the measured error.
spawn batch ref_cyl_same "ref_cyl_same_a $F --set render.spp=$((CYL_REF_SPP / 2)) --set render.seed=1001 $CYL" \
    "ref_cyl_same_b $F --set render.spp=$((CYL_REF_SPP / 2)) --set render.seed=1002 $CYL"
# Paired with ref_cyl_a (same seed, so common random numbers): cylinder mode at the sweeps' step.
spawn render cyl_same_a $F --set render.spp=$((CYL_REF_SPP / 2)) --set render.seed=1001 $CYL $EXACT
# The shortcuts, each alone, all of them, and the default (ref_same_a), against the exact path
# at the sweeps' step, all with seed 1001 (common random numbers: the differences are the
# shortcuts' bias).
spawn batch shortcuts "sc_exact_a $F --set render.spp=$((REF_SPP / 2)) --set render.seed=1001 $EXACT" \
    "sc_cut_a $F --set render.spp=$((REF_SPP / 2)) --set render.seed=1001 --set render.light_cache=off --set render.min_transmittance=0" \
    "sc_cache_a $F --set render.spp=$((REF_SPP / 2)) --set render.seed=1001 --set render.knn_cutoff=0 --set render.light_cache=on --set render.min_transmittance=0" \
    "sc_mint_a $F --set render.spp=$((REF_SPP / 2)) --set render.seed=1001 --set render.knn_cutoff=0 --set render.light_cache=off" \
    "sc_both_a $F --set render.spp=$((REF_SPP / 2)) --set render.seed=1001 --set render.light_cache=on"
spawn sh -c "$STUDY dyn --ref-dt $DYN_REF_DT > $OUT/dyn.txt"
spawn sh -c "$STUDY grid > $OUT/grid.txt"
spawn sh -c "$STUDY eq3 > $OUT/eq3.txt"
# Each sweep is one batch process.
specs=(); for n in $SPPS; do specs+=("spp_$n $F --set render.spp=$n"); done
spawn batch sweep_spp "${specs[@]}"
specs=(); for n in $CYL_SPPS; do specs+=("spp_cylinder_$n $F --set render.spp=$n $CYL"); done
spawn batch sweep_cylinder "${specs[@]}"
# The default step and k (8) at spp $SWEEP_SPP are the spp sweep's render of that spp.
DEF_STEP=$("$STF" scene | awk -F' *= *' '/^\[/ {sec = $0} sec == "[render]" && $1 == "step" {print $2}'); DEF_K=8
DEF_RATE=$("$STF" scene | awk -F' *= *' '/^\[/ {sec = $0} sec == "[gas]" && $1 == "rate" {print $2}')
case " $STEPS " in *" $DEF_STEP "*) ;; *) echo "study.sh: STEPS must hold the default render.step $DEF_STEP" >&2; exit 1 ;; esac
case " $SPPS " in *" $SWEEP_SPP "*) ;; *) echo "study.sh: SWEEP_SPP must be in SPPS" >&2; exit 1 ;; esac
specs=(); for st in $STEPS; do [ "$st" = "$DEF_STEP" ] || specs+=("step_$st $F --set render.spp=$SWEEP_SPP --set render.step=$st"); done
spawn batch sweep_step "${specs[@]}"
specs=(); for k in $KS; do [ "$k" = "$DEF_K" ] || specs+=("k_$k $F --set render.spp=$SWEEP_SPP --set gas.k=$k"); done
spawn batch sweep_k "${specs[@]}"
# Claims (b)-(d): rate 30 (tens of particles per second), history 1 against 5. The sequences
# run $REPS times, history 1 and 5 alternating, for the spread of claim (c)'s time ratio.
for i in $(seq 1 $REPS); do
    spawn render seq_h1_$i 41-48 --set render.spp=$CLAIM_SPP --set gas.history=1
    spawn render seq_h5_$i 41-48 --set render.spp=$CLAIM_SPP --set gas.history=5
done
spawn batch noise "noise_h1 $F --set render.spp=$CLAIM_SPP --set gas.history=1 --set render.seed=2" \
    "noise_h5 $F --set render.spp=$CLAIM_SPP --set gas.history=5 --set render.seed=2"
specs=()
for r in $RATES; do
    k=$(( (8 * r + 15) / 30 ))
    rp=$(awk -v r=$r 'BEGIN {printf "%.6f", 0.1 * sqrt(30 / r)}')
    specs+=("rate_h1_$r $F --set render.spp=$CLAIM_SPP --set gas.history=1 --set gas.rate=$r --set gas.k=$k --set gas.rp=$rp")
done
spawn batch sweep_rate "${specs[@]}"
wait
T_RENDER=$(date +%s)
for st in $STEPS; do if [ "$st" = "$DEF_STEP" ]; then alias_of step_$st spp_$SWEEP_SPP; fi; done
for k in $KS; do if [ "$k" = "$DEF_K" ]; then alias_of k_$k spp_$SWEEP_SPP; fi; done
alias_of seq_h1 seq_h1_1
alias_of seq_h5 seq_h5_1

"$STUDY" mean "$(img ref)" "$(img ref_a)" "$(img ref_b)"
"$STUDY" mean "$(img ref_cyl)" "$(img ref_cyl_a)" "$(img ref_cyl_b)"
"$STUDY" mean "$(img dense)" "$(img dense_a)" "$(img dense_b)"
"$STUDY" mean "$(img ref_same)" "$(img ref_same_a)" "$(img ref_same_b)"
"$STUDY" mean "$(img ref_cyl_same)" "$(img ref_cyl_same_a)" "$(img ref_cyl_same_b)"

# ---- Metrics ----
CSV=$OUT/error_vs_time.csv
PCSV=$OUT/error_vs_time_plume.csv
echo "sweep,value,seconds,rmse,rel_l1,psnr" >"$CSV"
echo "sweep,value,seconds,rmse,rel_l1,psnr" >"$PCSV"
# rows REFNAME SWEEP VALUE NAME [VALUE NAME]...: one line per image in each CSV, from one
# bin/stf-study compare against REFNAME.
rows() {
    local ref=$1 sw=$2
    shift 2
    local vals=() names=() files=()
    while [ $# -ge 2 ]; do vals+=("$1"); names+=("$2"); files+=("$(img "$2")"); shift 2; done
    local i=0 line s
    while IFS= read -r line; do
        s=$(secs "${names[$i]}")
        echo "$sw,${vals[$i]},$s,$(echo "$line" | kv rmse),$(echo "$line" | kv rel_l1),$(echo "$line" | kv psnr)" >>"$CSV"
        echo "$sw,${vals[$i]},$s,$(echo "$line" | kv region_rmse),$(echo "$line" | kv region_rel_l1),$(echo "$line" | kv region_psnr)" >>"$PCSV"
        i=$((i + 1))
    done < <("$STUDY" compare "$(img "$ref")" "${files[@]}" --region "$REGION")
}
pairs() { local p=$1; shift; for v in "$@"; do echo "$v ${p}_$v"; done; }
rows ref spp $(pairs spp $SPPS)
rows ref_same spp_samestep $(pairs spp $SPPS)
rows ref_cyl spp_cylinder $(pairs spp_cylinder $CYL_SPPS)
rows ref step $(pairs step $STEPS)
rows ref k $(pairs k $KS)
rows dense rate_h1 $(pairs rate_h1 $RATES)
rows dense history_h1 30 seq_h1
rows dense history_h5 30 seq_h5

# The history sequences' CSV rows above take frame 48 but the whole sequence's seconds: redo
# their seconds as the frame-48 time only.
fix_secs() { lines "$1" | awk '$2 == "48:" {print $3}'; }
for c in "$CSV" "$PCSV"; do
    awk -F, -v s1="$(fix_secs seq_h1)" -v s5="$(fix_secs seq_h5)" 'BEGIN {OFS=","}
        $1 == "history_h1" {$3 = s1} $1 == "history_h5" {$3 = s5} {print}' "$c" >"$c.tmp" && mv "$c.tmp" "$c"
done

# ---- Fits and ratios ----
# fit SWEEP FILE XCOL NOISE LO HI: least-squares slope of log rmse on log column XCOL (3 = seconds,
# 2 = value) over the rows with LO <= value <= HI, and the value range actually used. NOISE = 0:
# the raw rmse; NOISE > 0: the reference's own RMSE taken out, sqrt(rmse^2 - NOISE^2), over the
# rows whose rmse exceeds 2 NOISE only (below that the correction is mostly noise itself).
fit() {
    awk -F, -v sw="$1" -v col="$3" -v nz="$4" -v lo="$5" -v hi="$6" '
        $1 == sw && $2 >= lo && $2 <= hi && $4 > 2 * nz {
            y = nz > 0 ? 0.5 * log($4 * $4 - nz * nz) : log($4); x = log($col)
            n++; sx += x; sy += y; sxx += x * x; sxy += x * y
            if (n == 1) a = $2; b = $2 }
        END {if (n > 1) printf "%.3f (%s %g-%g, %d points)", (n * sxy - sx * sy) / (n * sxx - sx * sx), (sw == "step" ? "step" : "spp"), a, b, n
             else printf "nan (fewer than 2 points)"}' "$2"
}
# noise A B: the whole-frame and plume RMSE of the mean of the independent renders A and B
# against its limit, RMSE(A, B) / 2 (the difference has twice the variance of either half, the
# mean half of that).
noise() {
    local line; line=$("$STUDY" compare "$(img "$1")" "$(img "$2")" --region "$REGION")
    echo "$line" | kv rmse | awk '{printf "%.6g ", $1 / 2}'
    echo "$line" | kv region_rmse | awk '{printf "%.6g", $1 / 2}'
}
read -r NZ_REF NZP_REF <<<"$(noise ref_a ref_b)"
read -r NZ_SAME NZP_SAME <<<"$(noise ref_same_a ref_same_b)"
read -r NZ_CYL _ <<<"$(noise ref_cyl_a ref_cyl_b)"
read -r NZ_DENSE NZP_DENSE <<<"$(noise dense_a dense_b)"
BIG=1e9
SL_SPP=$(fit spp "$CSV" 3 0 0 $BIG); SL_SPP_N=$(fit spp "$CSV" 2 0 0 $BIG)
SL_SAME=$(fit spp_samestep "$CSV" 3 0 0 $BIG); SL_SAME_N=$(fit spp_samestep "$CSV" 2 0 0 $BIG)
SL_CYL=$(fit spp_cylinder "$CSV" 3 0 0 $BIG)
SL_SPP_LO=$(fit spp "$CSV" 3 0 1 16); SL_SPP_HI=$(fit spp "$CSV" 3 0 16 $BIG)
SL_SAME_LO=$(fit spp_samestep "$CSV" 3 0 1 16); SL_SAME_HI=$(fit spp_samestep "$CSV" 3 0 16 $BIG)
SL_PLUME=$(fit spp "$PCSV" 3 0 0 $BIG); SL_PLUME_SAME=$(fit spp_samestep "$PCSV" 3 0 0 $BIG)
# The same fits on the noise-corrected rmse.
C_SPP=$(fit spp "$CSV" 3 "$NZ_REF" 0 $BIG); C_SPP_N=$(fit spp "$CSV" 2 "$NZ_REF" 0 $BIG)
C_SAME=$(fit spp_samestep "$CSV" 3 "$NZ_SAME" 0 $BIG); C_SAME_N=$(fit spp_samestep "$CSV" 2 "$NZ_SAME" 0 $BIG)
C_CYL=$(fit spp_cylinder "$CSV" 3 "$NZ_CYL" 0 $BIG)
C_SPP_LO=$(fit spp "$CSV" 3 "$NZ_REF" 1 16); C_SPP_HI=$(fit spp "$CSV" 3 "$NZ_REF" 16 $BIG)
C_SAME_LO=$(fit spp_samestep "$CSV" 3 "$NZ_SAME" 1 16); C_SAME_HI=$(fit spp_samestep "$CSV" 3 "$NZ_SAME" 16 $BIG)
C_SAME_N_LO=$(fit spp_samestep "$CSV" 2 "$NZ_SAME" 1 16); C_SAME_N_HI=$(fit spp_samestep "$CSV" 2 "$NZ_SAME" 16 $BIG)
C_PLUME=$(fit spp "$PCSV" 3 "$NZP_REF" 0 $BIG); C_PLUME_SAME=$(fit spp_samestep "$PCSV" 3 "$NZP_SAME" 0 $BIG)
# ---- The error estimate (stf:error) against the measured error, and adaptive sampling ----
# est NAME: the frame's stf:error, as its log line has it.
est() { lines "$1" | awk '$2 == "'"$FRAME"':" {for (i = 1; i < NF; i++) if ($i == "error") {sub(",", "", $(i + 1)); print $(i + 1)}}'; }
read -r NZ_CYLS _ <<<"$(noise ref_cyl_same_a ref_cyl_same_b)"
ECSV=$OUT/error_estimate.csv
echo "mode,spp,seconds,estimate,measured,measured_less_reference,ratio" >"$ECSV"
# est_rows MODE REF NOISE PREFIX SPPS...: each spp's stf:error against its RMSE from REF (less
# the reference's own noise), one compare for the sweep.
est_rows() {
    local mode=$1 ref=$2 nz=$3 pre=$4 i=0 line names=()
    shift 4
    for n in "$@"; do names+=("$(img "${pre}$n")"); done
    local spps=("$@")
    while IFS= read -r line; do
        local n=${spps[$i]} m; m=$(echo "$line" | kv rmse)
        awk -v mode="$mode" -v n="$n" -v s="$(secs "${pre}$n")" -v e="$(est "${pre}$n")" -v m="$m" -v z="$nz" 'BEGIN {
            c = m * m - z * z; c = c > 0 ? sqrt(c) : 0
            printf "%s,%s,%s,%s,%s,%.4g,%.3f\n", mode, n, s, e, m, c, (c > 0 ? e / c : 0)}' >>"$ECSV"
        i=$((i + 1))
    done < <("$STUDY" compare "$(img "$ref")" "${names[@]}")
}
est_rows analytic ref_same "$NZ_SAME" spp_ $SPPS
est_rows cylinder ref_cyl_same "$NZ_CYLS" spp_cylinder_ $CYL_SPPS
EST_RANGE=$(awk -F, 'NR > 1 && $7 > 0 {r = $7; if (lo == "" || r < lo) lo = r; if (hi == "" || r > hi) hi = r} END {printf "%.3f-%.3f", lo, hi}' "$ECSV")
# Adaptive sampling aimed at the measured error of uniform spp 4, 8, 16 and 32 (against
# ref_same, less its noise): each point's target, stf:error, measured error and CPU time, and
# the CPU time uniform sampling takes for that measured error (log-log between the spp rows).
ATARGETS=$(awk -F, '$1 == "analytic" && ($2 == 4 || $2 == 8 || $2 == 16 || $2 == 32) {printf "%s ", $6}' "$ECSV")
specs=(); for t in $ATARGETS; do specs+=("adaptive_$t $F --set render.target_error=$t"); done
batch adaptive "${specs[@]}"
ACSV=$OUT/adaptive.csv
echo "target,seconds,estimate,measured,measured_less_reference,samples_per_pixel,uniform_seconds_at_that_error,time_ratio" >"$ACSV"
for t in $ATARGETS; do
    m=$("$STUDY" compare "$(img ref_same)" "$(img adaptive_$t)" | kv rmse)
    spp=$(lines adaptive_$t | awk '{for (i = 1; i < NF; i++) if ($i == "samples") print $(i - 1)}')
    awk -F, -v t="$t" -v s="$(secs adaptive_$t)" -v e="$(est adaptive_$t)" -v m="$m" -v z="$NZ_SAME" \
        -v spp="$spp" -v px=$((W * H)) '
        $1 == "analytic" {n++; x[n] = $6; y[n] = $3}
        END {c = m * m - z * z; c = c > 0 ? sqrt(c) : 0
             u = ""; for (i = 1; i < n; i++) if (x[i] >= c && x[i + 1] <= c && x[i] > x[i + 1]) {
                 f = log(c / x[i]) / log(x[i + 1] / x[i]); u = exp(log(y[i]) + f * (log(y[i + 1]) - log(y[i]))) }
             printf "%s,%s,%s,%s,%.4g,%.2f,%s,%s\n", t, s, e, m, c, spp / px, (u == "" ? "" : sprintf("%.4f", u)), (u == "" ? "" : sprintf("%.3f", s / u))}' "$ECSV" >>"$ACSV"
    echo "adaptive,$t,$(secs adaptive_$t),$m,," >>"$CSV"
done

# corr_table SWEEP NOISE: value, raw rmse and noise-corrected rmse of a sweep's whole-frame rows.
corr_table() {
    awk -F, -v sw="$1" -v nz="$2" 'BEGIN {print "spp,seconds,rmse,rmse_corrected,used_in_fit"}
        $1 == sw {c = $4 * $4 - nz * nz; printf "%s,%s,%s,%.4g,%s\n", $2, $3, $4, (c > 0 ? sqrt(c) : 0), ($4 > 2 * nz ? "yes" : "no")}' "$CSV"
}
# Cost ratio analytic (the default) / cylinder at equal spp, per spp and as the ratio of the
# summed times.
COST=$(for n in $CYL_SPPS; do echo "$n $(secs spp_cylinder_$n) $(secs spp_$n)"; done |
       awk '{printf "%s:%.2f ", $1, $3 / $2; a += $3; c += $2} END {printf "total:%.2f", a / c}')
MODEL_DIFF=$("$STUDY" compare "$(img ref_cyl)" "$(img ref)" --region "$REGION")
STEP_BIAS=$("$STUDY" compare "$(img ref_a)" "$(img sc_exact_a)" --region "$REGION")
CYL_STEP_BIAS=$("$STUDY" compare "$(img ref_cyl_a)" "$(img cyl_same_a)" --region "$REGION")
# Each shortcut's bias (against the exact path with the same random numbers) and its CPU time
# relative to the exact path's.
SC_TABLE=$(for sc in sc_cut_a sc_cache_a sc_mint_a sc_both_a ref_same_a; do
    line=$("$STUDY" compare "$(img sc_exact_a)" "$(img $sc)" --region "$REGION")
    echo "$sc $(echo "$line" | kv rmse) $(echo "$line" | kv region_rmse) $(secs $sc) $(secs sc_exact_a)"
done | awk 'BEGIN {n["sc_cut_a"] = "render.knn_cutoff"; n["sc_cache_a"] = "render.light_cache"; n["sc_mint_a"] = "render.min_transmittance (0.001)"; n["sc_both_a"] = "all three"; n["ref_same_a"] = "the default (light_cache auto)"}
    {printf "| %s | %s | %s | %s | %s | %.3f |\n", n[$1], $2, $3, $4, $5, $4 / $5}')
SC_BOTH=$("$STUDY" compare "$(img sc_exact_a)" "$(img ref_same_a)" --region "$REGION")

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
# Claim (c): CPU time per frame, history 5 / history 1, at equal spp (the 8-frame sequences):
# each repeat's ratio, then their median and range.
per_frame() { lines "$1" | awk '{s += $3; n++} END {printf "%.4f", s / n}'; }
TR_SEQ1=$(per_frame seq_h1_1); TR_SEQ=$(per_frame seq_h5_1)
TR_ALL=$(for i in $(seq 1 $REPS); do awk -v a="$(per_frame seq_h5_$i)" -v b="$(per_frame seq_h1_$i)" 'BEGIN {printf "%.3f\n", a / b}'; done | sort -g)
TRATIO=$(echo "$TR_ALL" | awk '{v[NR] = $1} END {printf "%.3f", NR % 2 ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2}')
TR_MIN=$(echo "$TR_ALL" | head -1); TR_MAX=$(echo "$TR_ALL" | tail -1)
TR_LIST=$(echo $TR_ALL)
# The least disturbed estimate: each frame's fastest repeat, summed, history 5 over history 1
# (CPU time still grows a little when other processes share the caches).
min_sum() { for i in $(seq 1 $REPS); do lines "$1_$i"; done | awk '{f = $2; if (!(f in m) || $3 < m[f]) m[f] = $3} END {for (f in m) s += m[f]; printf "%.4f", s}'; }
TR_MIN_RATIO=$(awk -v a="$(min_sum seq_h5)" -v b="$(min_sum seq_h1)" 'BEGIN {printf "%.3f", a / b}')
PART_H1=$(lines seq_h1 | awk '$2 == "48:" {print $9}')
PART_H5=$(lines seq_h5 | awk '$2 == "48:" {print $9}')
# Claim (d): the rate at which history 1's plume error falls to history 5's (log-log
# interpolation between the bracketing rates).
RATE_MATCH=$(awk -F, -v e5="$BL_H5" 'BEGIN {n = 0} $1 == "rate_h1" {r[n] = $2; e[n] = $4; n++}
    END {
        if (e[0] <= e5) {print "<=" r[0]; exit}
        for (i = 1; i < n; i++) if (e[i] <= e5) {
            t = (log(e[i - 1]) - log(e5)) / (log(e[i - 1]) - log(e[i]));
            printf "%.0f", exp(log(r[i - 1]) + t * (log(r[i]) - log(r[i - 1]))); exit }
        print ">" r[n - 1] }' "$PCSV")

# ---- Headline: CPU time to a given error for the default frame at its real size ----
# The error model: rmse(spp)^2 = bias^2 + (c * spp^s)^2, where bias is the default's (ref_same,
# the default settings at high spp, against ref, the exact path at step $REF_STEP, with both
# references' own noise taken out) and
# c, s the least-squares fit of the noise-corrected spp_samestep RMSE on log spp (pure Monte
# Carlo error). The time model: t(spp) = a + b * spp at the study's size, fitted over the spp
# sweep; at the real size the per-sample part scales with the pixel count and the fixed part
# (dynamics and particle map) does not: t_real = a + b * spp * P_real / P_study.
REAL_W=$("$STF" scene | awk -F' *= *' '/^\[/ {sec = $0} sec == "[image]" && $1 == "width" {print $2}')
REAL_H=$("$STF" scene | awk -F' *= *' '/^\[/ {sec = $0} sec == "[image]" && $1 == "height" {print $2}')
REAL_SPP=$("$STF" scene | awk -F' *= *' '/^\[/ {sec = $0} sec == "[render]" && $1 == "spp" {print $2}')
BIAS=$("$STUDY" compare "$(img ref)" "$(img ref_same)" | kv rmse |
    awk -v a="$NZ_REF" -v b="$NZ_SAME" '{c = $1 * $1 - a * a - b * b; printf "%.4g", (c > 0 ? sqrt(c) : 0)}')
read -r MC_C MC_S MC_N <<<"$(awk -F, -v nz="$NZ_SAME" '
    $1 == "spp_samestep" && $4 > 2 * nz {
        x = log($2); y = 0.5 * log($4 * $4 - nz * nz); n++; sx += x; sy += y; sxx += x * x; sxy += x * y }
    END {s = (n * sxy - sx * sy) / (n * sxx - sx * sx); printf "%.6g %.4f %d", exp((sy - s * sx) / n), s, n}' "$CSV")"
read -r T_A T_B <<<"$(awk -F, '$1 == "spp" {x = $2; y = $3; n++; sx += x; sy += y; sxx += x * x; sxy += x * y}
    END {b = (n * sxy - sx * sy) / (n * sxx - sx * sx); printf "%.6g %.6g", (sy - b * sx) / n, b}' "$CSV")"
PIX_SCALE=$(awk -v a="$REAL_W" -v b="$REAL_H" -v c="$W" -v d="$H" 'BEGIN {printf "%.4g", a * b / (c * d)}')
# headline_row LABEL RMSE: spp needed and CPU seconds at the study's and the real size.
headline_row() {
    awk -v label="$1" -v e="$2" -v bias="$BIAS" -v c="$MC_C" -v s="$MC_S" -v a="$T_A" -v b="$T_B" \
        -v k="$PIX_SCALE" 'BEGIN {
        psnr = -20 * log(e) / log(10)
        if (e <= bias) { printf "| %s | %.4g | %.1f | not reachable with the default settings (their bias is %.4g): lower render.step, shortcuts off | | |\n", label, e, psnr, bias; exit }
        spp = exp(log(sqrt(e * e - bias * bias) / c) / s)
        spp = spp <= 1 ? 1 : (spp == int(spp) ? spp : int(spp) + 1)   # whole samples, rounded up
        printf "| %s | %.4g | %.1f | %d | %.3g | %.3g |\n", label, e, psnr, spp, a + b * spp, a + b * spp * k }'
}
HEADLINE=$(
    for e in 0.04 0.02 0.01 0.005; do headline_row "RMSE $e" "$e"; done
    for p in 30 35 40; do headline_row "PSNR $p dB" "$(awk -v p=$p 'BEGIN {printf "%.6g", exp(-p / 20 * log(10))}')"; done)
# The fits need at least two points each: a NaN or Inf here is a bug, not a result.
case "$HEADLINE $MC_C $MC_S $T_A $T_B" in
    *nan*|*inf*|*NaN*|*Inf*) echo "study.sh: the headline fit failed: c=$MC_C s=$MC_S a=$T_A b=$T_B" >&2; exit 1 ;;
esac
DEF_RMSE=$(awk -v bias="$BIAS" -v c="$MC_C" -v s="$MC_S" -v n="$REAL_SPP" 'BEGIN {m = c * exp(s * log(n)); printf "%.4g", sqrt(bias * bias + m * m)}')
DEF_T=$(awk -v a="$T_A" -v b="$T_B" -v n="$REAL_SPP" -v k="$PIX_SCALE" 'BEGIN {printf "%.3g", a + b * n * k}')

# ---- Plot ----
PNG=$OUT/error_vs_time.png
TERM_PNG=png
gnuplot -e 'set terminal' 2>&1 | grep -q pngcairo && TERM_PNG=pngcairo
# Four panels, each point labelled with its spp, step, k or rate: the top row the sweeps that
# trade CPU time for error (spp in both transmittance modes; render.step), the bottom row the
# biases against their own parameter (gas.k; the particle rate), so no two kinds share axes.
gnuplot <<EOF
set terminal $TERM_PNG size 1400,1100
set output "$PNG"
set datafile separator ","
set termoption noenhanced
set multiplot layout 2,2 title "frame $FRAME, ${W}x${H}" . ($QUICK ? " (quick)" : "") . ": RMSE against the reference, whole frame, linear RGB"
set logscale xy
set grid
set key top right
set ylabel "RMSE"
sel(s) = strcol(1) eq s
set title "time sweep: spp (labels: spp)"
set key top right Left reverse
set offsets 0, 0, graph 0.35, 0   # room above the points for the key, whatever the times
set xlabel "render CPU time of frame $FRAME (s)"
plot "$CSV" using (sel("spp") ? \$3 : NaN):4 with linespoints lw 2 pt 7 lc rgb "#1f77b4" title "vs the exact reference (step $REF_STEP)", \
     "" using (sel("spp") ? \$3 : NaN):4:2 with labels offset 0,1.1 tc rgb "#1f77b4" notitle, \
     "" using (sel("spp_samestep") ? \$3 : NaN):4 with linespoints lw 2 dt 2 pt 5 lc rgb "#ff7f0e" title "vs the default at step $DEF_STEP (Monte Carlo part)", \
     "" using (sel("spp_samestep") ? \$3 : NaN):4:2 with labels offset 0,-1.1 tc rgb "#ff7f0e" notitle, \
     "" using (sel("spp_cylinder") ? \$3 : NaN):4 with linespoints lw 2 pt 9 lc rgb "#2ca02c" title "cylinder mode (eq. 3), vs its exact reference", \
     "" using (sel("spp_cylinder") ? \$3 : NaN):4:2 with labels offset -1.8,0 tc rgb "#2ca02c" notitle, \
     "" using (sel("adaptive") ? \$3 : NaN):4 with linespoints lw 2 pt 3 lc rgb "#e377c2" title "adaptive (render.target_error), vs the default at high spp", \
     "$ACSV" every ::1 using 2:4:(sprintf("target %.2g, stf:error %.2g, measured %.2g", \$1, \$3, \$4)) with labels left offset 1.2,-0.8 tc rgb "#e377c2" notitle
set title "time sweep: render.step at spp $SWEEP_SPP (labels: step)"
set key top right
set offsets graph 0.05, graph 0.15, 0, 0
plot "$CSV" using (sel("step") ? \$3 : NaN):4 with linespoints lw 2 pt 11 lc rgb "#d62728" title "render.step, vs the exact step-$REF_STEP reference", \
     "" using (sel("step") ? \$3 : NaN):4:2 with labels left rotate by 45 offset 0.6,0.6 tc rgb "#d62728" notitle
set title "bias: gas.k at spp $SWEEP_SPP (labels: k)"
set offsets graph 0.05, graph 0.05, 0, 0
set xlabel "gas.k (the kNN count; default $DEF_K)"
plot "$CSV" using (sel("k") ? \$2 : NaN):4 with linespoints lw 2 pt 13 lc rgb "#9467bd" title "gas.k, vs the exact step-$REF_STEP reference", \
     "" using (sel("k") ? \$2 : NaN):4:2 with labels offset 0,1.1 tc rgb "#9467bd" notitle
set title "bias: gas.rate, history 1, spp $CLAIM_SPP (labels: rate)"
set xlabel "gas.rate (particles emitted per second; default $DEF_RATE)"
plot "$CSV" using (sel("rate_h1") ? \$2 : NaN):4 with linespoints lw 2 pt 15 lc rgb "#8c564b" title "gas.rate, vs the dense reference", \
     "" using (sel("rate_h1") ? \$2 : NaN):4:2 with labels offset 0,1.1 tc rgb "#8c564b" notitle
unset multiplot
EOF
T_END=$(date +%s)
# CPU seconds (user + sys) of every process this script waited for, the start-ups included.
times >"$OUT/times.txt"
CPU_ALL=$(tail -1 "$OUT/times.txt" | awk '{split($1, u, /[ms]/); split($2, y, /[ms]/); printf "%.1f", 60 * u[1] + u[2] + 60 * y[1] + y[2]}')

# ---- Summary ----
SUM=$OUT/summary.md
{
echo "# Study: error against run time and the paper's claims"
echo
echo "## Headline: CPU time per frame for a given error, the default frame at ${REAL_W}x${REAL_H}"
echo
echo "| target | RMSE | PSNR (dB) | spp needed | CPU s per frame at ${W}x${H} (measured size) | CPU s per frame at ${REAL_W}x${REAL_H} (extrapolated) |"
echo "|---|---|---|---|---|---|"
echo "$HEADLINE"
echo
echo "The default scene renders at spp $REAL_SPP: predicted RMSE $DEF_RMSE, $DEF_T CPU s per frame at ${REAL_W}x${REAL_H} (CPU seconds: the sum over render threads, so the wall time with N threads is about this over N)."
echo
echo "How the table is made, from this run's sweeps (frame $FRAME of the default scene with its default settings: render.step $DEF_STEP, the default transmittance mode and shortcuts):"
echo
echo "- **Error**: rmse(spp)^2 = bias^2 + (c spp^s)^2. The bias is the default settings', $BIAS$([ "$BIAS" = 0 ] && echo ", i.e. below the two references' own noise at this size") (ref_same, the default at high spp, against ref, the exact path at step $REF_STEP, both references' own noise taken out); no spp removes it, so a target at or below it needs a smaller render.step or the shortcuts off. c = $MC_C and s = $MC_S are the least-squares fit of the noise-corrected spp_samestep RMSE on log spp ($MC_N points). The per-pixel error at a given spp is taken as independent of the resolution; at ${REAL_W}x${REAL_H} a pixel covers $PIX_SCALE times less of the image, so edges average less within a pixel and the real error can be somewhat higher."
echo "- **Time**: t(spp) = a + b spp, fitted over the spp sweep at ${W}x${H}: a = $T_A s and b = $T_B s per spp. a is the frame's cost as a one-frame job: the dynamics from the simulation's start to frame $FRAME and the particle map, neither of which depends on the image size (in a job of consecutive frames the dynamics run once, so its later frames cost less than a). At ${REAL_W}x${REAL_H} the per-sample part scales with the pixel count ($PIX_SCALE x): t = a + b spp $PIX_SCALE. Times are CPU seconds (see Settings)."
echo
echo "Produced by \`scripts/study.sh$([ "$QUICK" = 1 ] && echo " --quick")\` (\`make study\` runs the full mode) in $((T_END - T_START)) s wall time ($((T_RENDER - T_START)) s of renders, $JOBS at a time, on $(nproc) cores; $CPU_ALL CPU seconds, user + sys, of all processes). Image ${W}x${H}, frame $FRAME of the default teepee scene."
echo
echo "## Settings"
echo
echo "- **Reference** (\`ref\`): the exact path of the default (analytic) mode, every shortcut off (render.knn_cutoff=0, render.light_cache=off, render.min_transmittance=0), render.spp $REF_SPP (the mean of two renders of $((REF_SPP / 2)) spp with render.seed 1001 and 1002, so that it shares no random numbers with the sweeps, which use seed 1), render.step $REF_STEP, everything else default. The random numbers are keyed on (seed, frame, pixel, sample), so a same-seed reference would share its first samples with every sweep point and bias the error down."
echo "- **Same-step reference** (\`ref_same\`): the default itself (shortcuts on) at the sweeps' render.step $DEF_STEP, to isolate the Monte Carlo error (sweep \`spp_samestep\`)."
echo "- **Cylinder reference** (\`ref_cyl\`): render.transmittance=cylinder (the paper's eq. 3), exact path, spp $CYL_REF_SPP (seeds 1001+1002), step $REF_STEP; the \`spp_cylinder\` sweep (shortcuts on, as the default) is measured against it, because the two modes converge to different images."
echo "- **Dense reference** for claims (b)-(d) (\`dense\`): gas.rate 240 (8x the default 30), gas.k 64 (8x, so the kNN radius stays the same), gas.rp 0.0354 (1/sqrt 8, so eq. 3's optical depth per unit of gas stays the same), gas.history 1, spp $DENSE_SPP (seeds 1001+1002; its own Monte Carlo RMSE is $NZ_DENSE whole frame, $NZP_DENSE plume). It keeps dynamics.seed 7, the seed of the flow (curl noise) as well as of the births, because another seed is another plume: with dynamics.seed 1001/1002 every rate_h1 point, rate 240 included, was 0.095-0.102 from it in the plume, the difference of the plumes, not blobbiness. The rate sweep stops at ${RATES##* }, so that no point shares the reference's particles: births are keyed on (seed, id) at time id / rate, so other rates place their particles independently in the same flow."
echo "- **Plume region**: pixels x in [$RX0, $RX1), y in [$RY0, $RY1) (40-68% of the width, 15-72% of the height from the top), around the smoke column above the teepee."
echo "- Sweeps: spp $SPPS (step $DEF_STEP; cylinder: $CYL_SPPS); render.step $STEPS and gas.k $KS at spp $SWEEP_SPP (step $DEF_STEP and k 8 there are the spp sweep's spp-$SWEEP_SPP render). worker/render.c marches at min(step, max(1 / sqrt(gas.k2), step / 8)), and 1 / sqrt(12) = $STEP_CLAMP: every step above it would render at $STEP_CLAMP, so the sweep stays at or below it and each step listed is the step rendered."
echo "- **Times** are the CPU seconds (user + sys) of the frame: dynamics, particle map and tiles, as bin/stf render's frame time, measured by \`bin/stf-study render\` (bin/stf render's frame loop, bit-identical images) with CLOCK_PROCESS_CPUTIME_ID. The render runs on one thread (bin/stf-study render's default --threads 1; the process's 4 library threads stay at 0 CPU ticks), so CPU time is the work whatever else runs; wall time depended on contention ($JOBS renders at a time, plus other load). The process start-up (~0.4 CPU s loading ~260 shared libraries, which would swamp a 0.03 s render) and the EXR write are left out."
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
echo "Top: the time sweeps, error against CPU time (spp in both modes; render.step at spp $SWEEP_SPP). Bottom: the biases against their own parameter (gas.k; gas.rate at history 1 against the dense reference). The spp line against the exact reference and the spp_samestep line against the default at high spp lie on each other when the default's bias is below the references' noise (bias $BIAS here): then all of the error at each spp is Monte Carlo error."
echo
echo "## Slopes of log RMSE against log time"
echo
echo "Raw: log RMSE against the reference. Noise-corrected: the reference's own RMSE n taken out, sqrt(rmse^2 - n^2), fitted only over the points with rmse > 2n; each cell names the spp range it used. n = RMSE(half a, half b) / 2, the RMSE of the mean of two independent halves."
echo
echo "- Reference noise n, whole frame / plume: ref $NZ_REF / $NZP_REF; ref_same $NZ_SAME / $NZP_SAME; ref_cyl $NZ_CYL (whole frame)"
echo
echo "| sweep | fit | whole frame, all spp | spp 1-16 | spp >= 16 | against log spp | plume |"
echo "|---|---|---|---|---|---|---|"
echo "| spp vs ref (exact, step $REF_STEP) | raw | $SL_SPP | $SL_SPP_LO | $SL_SPP_HI | $SL_SPP_N | $SL_PLUME |"
echo "| spp vs ref (exact, step $REF_STEP) | noise-corrected | $C_SPP | $C_SPP_LO | $C_SPP_HI | $C_SPP_N | $C_PLUME |"
echo "| spp_samestep vs ref_same (step $DEF_STEP) | raw | $SL_SAME | $SL_SAME_LO | $SL_SAME_HI | $SL_SAME_N | $SL_PLUME_SAME |"
echo "| spp_samestep vs ref_same (step $DEF_STEP) | noise-corrected | $C_SAME | $C_SAME_LO | $C_SAME_HI | $C_SAME_N | $C_PLUME_SAME |"
echo "| spp_samestep, against log spp | noise-corrected | $C_SAME_N | $C_SAME_N_LO | $C_SAME_N_HI | | |"
echo "| spp_cylinder vs ref_cyl | raw | $SL_CYL | | | | |"
echo "| spp_cylinder vs ref_cyl | noise-corrected | $C_CYL | | | | |"
echo
# verdict SLOPE: how a fitted slope stands against plain Monte Carlo's -0.5.
verdict() {
    awk -v v="${1%% *}" 'BEGIN {if (v != v + 0) print "not measurable"; else if (v < -0.6) print "steeper than -0.5"; else if (v > -0.4) print "flatter than -0.5"; else print "near -0.5"}'
}
echo "- **Does -0.5 appear once the reference noise is taken out?** Against log spp (pure Monte Carlo error, spp_samestep): $C_SAME_N_LO at low spp and $C_SAME_N_HI at high spp, i.e. $(verdict "$C_SAME_N_HI") at the top of the range. A slope steeper than -0.5 is what stratified sampling gives (render.c takes one scrambled Sobol sequence a pixel, stratified over pixel area and time), so it is not a defect; removing the reference noise makes the slopes steeper, not closer to -0.5. Against log CPU seconds the slopes are steeper still, because a frame has a fixed cost (dynamics and particle map: spp 1 takes $(secs spp_1) s, spp 2 $(secs spp_2) s)."
echo
echo "Noise-corrected whole-frame RMSE, spp_samestep (pure Monte Carlo error: same step as its reference):"
echo
echo '```'
corr_table spp_samestep "$NZ_SAME" | column -t -s,
echo '```'
echo
echo "Same for spp against the step-0.02 reference (includes the step bias below, which no spp removes):"
echo
echo '```'
corr_table spp "$NZ_REF" | column -t -s,
echo '```'
echo
echo "- Step bias, analytic mode, exact path (sc_exact_a against ref_a: step $DEF_STEP against $REF_STEP, seed 1001, so common random numbers, $((REF_SPP / 2)) spp each): $STEP_BIAS"
echo "- Step bias, cylinder mode (cyl_same_a against ref_cyl_a: step $DEF_STEP against $REF_STEP, seed 1001, $((CYL_REF_SPP / 2)) spp each): $CYL_STEP_BIAS"
echo
echo "## The error estimate (stf:error) against the measured error: out/study/error_estimate.csv"
echo
echo "Each frame's stf:error (the estimate from its own samples: for each group of 4 pixels of a row, the less of its pixels' halves and their scatter about a line; the scatter alone at spp 1) against its RMSE from a reference with the same settings (analytic: ref_same; cylinder: ref_cyl_same, $CYL_REF_SPP spp, seeds 1001+1002), less the reference's own noise. Ratio = estimate / that; the goal is within 1.5x. Range over every row: $EST_RANGE."
echo
echo '```'
column -t -s, "$ECSV"
echo '```'
echo
echo "## Adaptive sampling: out/study/adaptive.csv"
echo
echo "render.target_error set to the measured error of uniform spp 4, 8, 16 and 32 (the estimate table's analytic rows): each frame's target, its CPU seconds, stf:error, measured error against ref_same (raw, and less its noise), samples per pixel on average, and the CPU seconds uniform sampling needs for the same measured error (log-log between the spp rows) with the ratio. The adaptive points are the pink line of the top-left panel of the plot, each labelled with its target, stf:error and measured error."
echo
echo '```'
column -t -s, "$ACSV"
echo '```'
echo
echo "## Shortcuts: bias against the exact path, and CPU time"
echo
echo "Each shortcut against the exact path (all off: knn_cutoff 0, light_cache off, min_transmittance 0) at step $DEF_STEP, $((REF_SPP / 2)) spp, seed 1001 for both, so the difference is the shortcut's bias, not noise. For scale: the reference's own noise is $NZ_REF (whole frame), and the default at spp $SWEEP_SPP is $(awk -F, -v n=$SWEEP_SPP '$1 == "spp" && $2 == n {print $4}' "$CSV") from the reference."
echo
echo "| shortcut | bias, RMSE whole frame | bias, RMSE plume | CPU s | CPU s, exact path | time / exact |"
echo "|---|---|---|---|---|---|"
echo "$SC_TABLE"
echo "- Model difference at reference quality (analytic against eq. 3): $MODEL_DIFF"
echo "- Cost ratio analytic (the default) / cylinder at equal spp, shortcuts on in both (per spp, and summed): $COST"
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
echo "| (c) mean CPU seconds per frame (frames 41-48, repeat 1) | $TR_SEQ1 | $TR_SEQ |"
echo
echo "- (c) CPU time ratio history 5 / history 1 at equal spp: **$TRATIO** (median of $REPS repeats of the 8-frame sequences, history 1 and 5 alternating; range $TR_MIN-$TR_MAX; all: $TR_LIST). From each frame's fastest repeat: **$TR_MIN_RATIO**."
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
echo "reference noise (whole frame): ref $NZ_REF, ref_same $NZ_SAME, ref_cyl $NZ_CYL, dense $NZ_DENSE"
echo "spp slope of log RMSE on log CPU seconds, vs step-0.02 reference: raw $SL_SPP; spp 1-16 $SL_SPP_LO; spp >= 16 $SL_SPP_HI"
echo "    noise-corrected: $C_SPP; spp 1-16 $C_SPP_LO; spp >= 16 $C_SPP_HI"
echo "spp slope vs the same-step reference: raw $SL_SAME; spp 1-16 $SL_SAME_LO; spp >= 16 $SL_SAME_HI"
echo "    noise-corrected: $C_SAME; spp 1-16 $C_SAME_LO; spp >= 16 $C_SAME_HI"
echo "    noise-corrected, against log spp: $C_SAME_N; spp 1-16 $C_SAME_N_LO; spp >= 16 $C_SAME_N_HI"
echo "cylinder spp slope: raw $SL_CYL, noise-corrected $C_CYL; cost ratio analytic/cylinder: $COST"
echo "shortcuts (bias rmse whole, plume, CPU s, exact CPU s, ratio):"
echo "$SC_TABLE"
echo "flicker h1=$FL_H1 h5=$FL_H5 (plume $FLP_H1 / $FLP_H5); blobbiness plume h1=$BL_H1 h5=$BL_H5; CPU time ratio h5/h1=$TRATIO (median; range $TR_MIN-$TR_MAX over $REPS repeats; fastest repeat per frame $TR_MIN_RATIO); rate match=$RATE_MATCH"
grep '^dyn_fit' "$OUT/dyn.txt"
echo "headline (${REAL_W}x${REAL_H}, extrapolated): default spp $REAL_SPP -> RMSE $DEF_RMSE in $DEF_T CPU s per frame"
echo "wrote $CSV $PCSV $PNG $SUM in $((T_END - T_START)) s wall, $CPU_ALL s user+sys"

#!/bin/sh
# Runs the hdtorque-sim experiments behind docs/results.md and makes its plots.
#   tools/results.sh [BUILD_DIR]      (default: build)  -> out/results/*.csv|json, docs/img/*.png
# Needs /usr/bin/python3 with Debian's python3-matplotlib and python3-numpy.
set -eu
cd "$(dirname "$0")/.."
BUILD=${1:-build}
SIM="$BUILD/bin/hdtorque-sim"
OUT=out/results
mkdir -p "$OUT" docs/img
[ -x "$SIM" ] || { echo "results.sh: $SIM not found (build the hdtorque-sim target first)" >&2; exit 2; }

run() {  # name, then hdtorque-sim arguments
  name=$1; shift
  echo "== $name: hdtorque-sim $*" >&2
  "$SIM" "$@" --out "$OUT/$name.csv" --summary-json "$OUT/$name.json" --quiet
}
Q=config/scenarios/quasi_constant.yaml
V=config/scenarios/variable_speed.yaml
M=config/scenarios/plant_mismatch.yaml
STEP=config/scenarios/reference_step.yaml

# Fig. 6: open loop vs IMC, locked output.
run fig6_open_loop --scenario $STEP --controller open_loop --duration 0.3
run fig6_imc       --scenario $STEP --controller imc --duration 0.3
# Fig. 9: IMC alone, wc = 200 and 600 rad/s.
run fig9_imc_wc200 --scenario $Q --controller imc --duration 3
run fig9_imc_wc600 --scenario $Q --controller imc --wc 600 --duration 3
# Fig. 10: conventional AFC, g2 = 3.5 and 6.5 (guard off to show what the gain itself does).
run fig10_conv_g3p5 --scenario $Q --controller conventional_afc --afc-gain 3.5 --duration 3
run fig10_conv_g6p5 --scenario $Q --controller conventional_afc --afc-gain 6.5 --duration 3 --guard off
run fig10_conv_g6p5_guard --scenario $Q --controller conventional_afc --afc-gain 6.5 --duration 3
# Fig. 11: DOB-AFC g = 100 (paper's IMC), and with the input-disturbance IMC.
run fig11_dob_g100 --scenario $Q --controller dob_afc --afc-gain 100 --duration 3
run fig11_dob_g100_h2only --scenario $Q --controller dob_afc --afc-gain 100 --harmonics 2 --duration 3
run ours_dob_inputdist --scenario $Q --controller dob_afc --imc input_disturbance --wc 300 --duration 3
# 0.1024 ms, the paper's sample period.
run ts01_dob --scenario $Q --controller dob_afc --period 0.0001024 --duration 3
run ts01_conv --scenario $Q --controller conventional_afc --period 0.0001024 --duration 3
# Fig. 12: eq. 14, variable speed.
run fig12_imc --scenario $V --controller imc
run fig12_dob --scenario $V --controller dob_afc
run fig12_conv --scenario $V --controller conventional_afc
# Loop delay and gain limits (section 3 of the design).
run limit_dob_g200 --scenario $Q --controller dob_afc --afc-gain 200 --guard off --duration 3
run limit_dob_g200_guard --scenario $Q --controller dob_afc --afc-gain 200 --duration 3
run limit_delay2_nopa --scenario $Q --controller dob_afc --loop-delay 2 --phase-advance off --predict-angle off --guard off --duration 3
run limit_delay2_pa --scenario $Q --controller dob_afc --loop-delay 2 --duration 3
# Plant mismatch: first resonance +-30 %.
run mismatch_p30_dob --scenario $M --controller dob_afc
run mismatch_p30_dob_inputdist --scenario $M --controller dob_afc --imc input_disturbance --wc 300
run mismatch_m30_dob --scenario $M --controller dob_afc --resonance-scale 0.7
run mismatch_m30_dob_g30 --scenario $M --controller dob_afc --resonance-scale 0.7 --afc-gain 30
run mismatch_m30_conv --scenario $M --controller conventional_afc --resonance-scale 0.7
# Adaptation safety (docs/reliability.md): spike burst, stuck torque sensor, stuck encoder.
run faults_dob --scenario config/scenarios/sensor_faults.yaml --controller dob_afc
# Speed range 0.5-40 rps with a heavy load (speed held), phase advance on and off.
for v in 0.5 2 5 11.4 20 30 40; do
  f="$OUT/speed_$v.yaml"
  sed "s/initial_speed_rps: 11.4/initial_speed_rps: $v/; s/inertia_kg_m2: 10.0/inertia_kg_m2: 1000.0/" $Q > "$f"
  d=$(/usr/bin/python3 -c "print(max(1.5, 12.0 / $v))")
  run "speed_${v}_pa_on" --scenario "$f" --controller dob_afc --duration "$d" --guard off
  run "speed_${v}_pa_off" --scenario "$f" --controller dob_afc --duration "$d" --guard off --phase-advance off --predict-angle off
done
# Claim 3: aperiodic +-1.2 Nm reference steps after convergence (heavy load, ideal sensor).
for m in dob_afc conventional_afc; do
  base="$OUT/steps_base.yaml"; stepped="$OUT/steps_on.yaml"
  sed "s/inertia_kg_m2: 10.0/inertia_kg_m2: 1000.0\n  sensor: {noise_std_nm: 0, adc_bits: 0}/" $Q > "$base"
  sed "s/  gear_ratio: 50\$/  gear_ratio: 50\n  steps: [[1.0, 1.2], [1.13, -1.2], [1.31, 1.2], [1.38, 0.0], [1.6, -1.2], [1.77, 0.0]]/" "$base" > "$stepped"
  run "steps_${m}_without" --scenario "$base" --controller $m --duration 2 --no-baseline
  run "steps_${m}_with" --scenario "$stepped" --controller $m --duration 2 --no-baseline
done

# Speed sweep 2 -> 30 -> 2 rps through the first resonance (h2 crosses it at 16.3 rps, h4 at 8.1).
SW=config/scenarios/speed_sweep.yaml
run sweep_dob --scenario $SW --controller dob_afc --no-baseline
run sweep_imc --scenario $SW --controller imc --no-baseline
/usr/bin/python3 tools/plot_sweep.py --afc "$OUT/sweep_dob.csv" --imc "$OUT/sweep_imc.csv" --out "$OUT" \
  --png docs/img/speed_sweep.png

# The gear as it is across load and speed (docs/results.md): gravity 0 / 17.7 / 35.4 Nm (the
# reference compensates it), 1 - 30 rps held by a 1000 kg m^2 load, the AFC switched on at motor
# revolution 5, at least 25 revolutions per run; the nominal design and the commissioned one.
# Both metrics: the half-revolution windows (reduction_db) and one fit over the last quarter
# (steady_*, true torque), and the rms of what is not locked to the angle.
for design in real_gear real_gear_commissioned; do
  f="$OUT/${design}_held.yaml"
  sed "s/inertia_kg_m2: 10.0/inertia_kg_m2: 1000.0/" "config/scenarios/$design.yaml" > "$f"
  grep -q "inertia_kg_m2: 1000.0" "$f" || { echo "results.sh: no load inertia line in $design.yaml" >&2; exit 1; }
  for g in 0 17.7 35.4; do for v in 1 5.7 11.4 20 30; do
    d=$(/usr/bin/python3 -c "print(max(6.0, 25.0 / $v))")
    run "${design}_g${g}_v${v}" --scenario "$f" --controller dob_afc --gravity "$g" --initial-speed "$v" \
      --switch-on-rev 5 --duration "$d"
  done; done
  /usr/bin/python3 - "$OUT" "$design" <<'PY'
import json, sys
out, design = sys.argv[1], sys.argv[2]
print(f"{design}: | gravity [Nm] | speed [rps] | h2 windows / steady true [dB] | h4 windows / steady true [dB] | rest rms IMC -> AFC [Nm] | guard events |")
for g in ("0", "17.7", "35.4"):
    for v in ("1", "5.7", "11.4", "20", "30"):
        d = json.load(open(f"{out}/{design}_g{g}_v{v}.json"))
        h = {x["order"]: x for x in d["harmonics"]}
        cell = lambda o: "%.1f / %.1f" % (h[o]["reduction_db"], h[o]["steady_reduction_db_true_torque"])
        s = d["steady"]
        print(f"| {g} | {v} | {cell(2)} | {cell(4)} | {s['baseline_rest_rms_nm_true_torque']:.2f} -> {s['rest_rms_nm_true_torque']:.2f} | {d['run']['guard_events']} |")
PY
done

/usr/bin/python3 tools/plot_results.py "$OUT" docs/img

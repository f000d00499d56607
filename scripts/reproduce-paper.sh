#!/usr/bin/env bash
# Runs every study of sweeps/paper/ and draws the figures of docs/REPRODUCTION.md.
#
#   scripts/reproduce-paper.sh            full specs -> results/paper/NAME, figures -> docs/figures/
#   scripts/reproduce-paper.sh --quick    sweeps/paper/quick -> results/paper-quick/, figures there
#   scripts/reproduce-paper.sh [--quick] --profile paper
#                                         the same specs under sweeps/profiles/paper.toml ->
#                                         results/paper-paper/ (figures -> docs/figures/paper/)
#                                         or results/paper-quick-paper/
#
# Then it scores the paper's claims (scripts/score-paper.py, when polars is installed) into
# RESULTS/score.md and .json, and for the full specs into docs/scores/(defaults|PROFILE).md.
#
# An existing study directory is resumed: finished jobs are skipped, an interrupted run
# continues, and a spec edited since the run is refused (delete its directory). Needs `cargo build --release` first.
set -euo pipefail
cd "$(dirname "$0")/.."
B=${GEARSWEEP:-target/release/gearsweep}
[ -x "$B" ] || { echo "error: $B not found: run cargo build --release first" >&2; exit 2; }

QUICK=; PROFILE=
while [ $# -gt 0 ]; do
  case "$1" in
    --quick) QUICK=1 ;;
    --profile)
      [ $# -ge 2 ] || { echo "error: --profile needs a name (sweeps/profiles/NAME.toml)" >&2; exit 2; }
      PROFILE=$2; shift ;;
    *) echo "error: unknown argument $1; allowed: --quick, --profile NAME" >&2; exit 2 ;;
  esac
  shift
done
if [ -n "$PROFILE" ] && [ ! -f "sweeps/profiles/$PROFILE.toml" ]; then
  echo "error: --profile $PROFILE: no sweeps/profiles/$PROFILE.toml; profiles: $(ls sweeps/profiles 2>/dev/null | sed 's/\.toml$//' | tr '\n' ' ')" >&2
  exit 2
fi
if [ -n "$QUICK" ]; then
  SPECS=sweeps/paper/quick; RES=results/paper-quick${PROFILE:+-$PROFILE}; FIG=$RES/figures
else
  SPECS=sweeps/paper; RES=results/paper${PROFILE:+-$PROFILE}; FIG=docs/figures${PROFILE:+/$PROFILE}
fi
PROF_ARGS=()
[ -n "$PROFILE" ] && PROF_ARGS=(--profile "$PROFILE")
SIZE=${SIZE:-800x540}
mkdir -p "$FIG"

for spec in "$SPECS"/*.toml; do
  n=$(basename "$spec" .toml)
  if [ -d "$RES/$n" ]; then
    # skips finished jobs; refuses (exit 2) if the spec changed since: delete the directory
    "$B" run "$spec" --out "$RES/$n" --resume --quiet "${PROF_ARGS[@]}"
  else
    "$B" run "$spec" --out "$RES/$n" --quiet "${PROF_ARGS[@]}"
  fi
done

p() { # p RESULTS-NAME FIGURE-FILE ARGS...
  local d=$1 f=$2; shift 2
  "$B" plot "$RES/$d" --out "$FIG/$f" --size "$SIZE" "$@"
}

p fig02_bifurcation fig02a_bifurcation.png --kind bifurcation
p fig02_bifurcation fig02b_spectrum3d.png --kind spectrum3d
p system_i_D fig03_05a_backlash.png --kind backlash
for v in "" _avg100; do
  p system_i_D$v fig03_05c_mesh_force$v.png --kind mesh
  p system_i_D$v fig06_flash_temperature$v.png --kind mesh --y flash_K
  p system_i_D$v fig07_stiffness$v.png --kind mesh --y stiffness
  p system_i_D$v fig09_initial_wear$v.png --kind wear
done
for D in 1.43 1.5 1.6; do
  p system_i_D fig03_05b_phase_D$D.png --kind phase --select D=$D
  p fig10_12_system_iii_D fig10_12a_phase_D$D.png --kind phase --select D=$D
  p fig10_12_system_iii_D fig10_12c_timeseries_D$D.png --kind timeseries --select D=$D
done
p fig10_12_system_iii_D fig10_12b_poincare.png --kind poincare
p fig13_15_wear_rounds fig13_dynamic_wear.png --kind wear --x round
p fig13_15_wear_rounds fig13_wear_profile_rounds.png --kind wear --select round=75 \
  --title "fig13_15_wear_rounds: dynamic wear along the path of contact after round 75"
p fig13_15_wear_rounds fig14_15_rounds_075_100.png --kind phase --select k=0..25 --title "fig13_15_wear_rounds: rounds 75-100"
p fig13_15_wear_rounds fig14_15_rounds_100_125.png --kind phase --select k=25..50 --title "fig13_15_wear_rounds: rounds 100-125"
p fig13_15_wear_rounds fig14_15_rounds_125_150.png --kind phase --select k=50..75 --title "fig13_15_wear_rounds: rounds 125-150"
p fig16_flash_speed fig16_flash_vs_speed.png --kind lines --y flash_at_mean_force_K
p fig16_flash_speed_avg100 fig16_flash_vs_speed_avg100.png --kind lines --y flash_at_mean_force_K
p fig17_poincare_mu_m fig17_poincare_mu_m.png --kind poincare
p fig18_rms_mu_m fig18_rms_mu_m.png --kind lines --y rms_xh
for z in 0.01 0.05 0.1; do
  p fig19_22_damping fig19_21_bifurcation_zeta$z.png --kind bifurcation --select zeta=$z
done
p fig19_22_damping fig22_poincare_omega2.5.png --kind poincare --select Omega=2.5
# Issue 13: state maps (the motion of every grid point)
p fig19_22_damping fig19_21_motion_map.png --kind map --x Omega --y zeta
p map_omega_D map_omega_D_motion.png --kind map --x Omega --y D
p map_omega_D map_omega_D_lyapunov.png --kind map --x Omega --y D --color top_lyapunov
p map_omega_D_refined map_omega_D_refined_motion.png --kind map --x Omega --y D

for v in "" _avg100; do
  "$B" plot "$RES/table1_mean_force$v" --kind table --y mean_force_N --transpose --out "$FIG/table1_mean_force$v.md"
  "$B" plot "$RES/system_i_D$v" --kind table --y wear_initial_max_um --out "$FIG/fig09_initial_wear$v.md"
  "$B" plot "$RES/system_i_D$v" --kind table --y mean_force_N --out "$FIG/fig03_05_mean_force$v.md"
done
"$B" plot "$RES/fig18_rms_mu_m" --kind table --y rms_xh --out "$FIG/fig18_rms_mu_m.md"
# Issue 13: up- and down-sweeps (hysteresis) and a basin map
p hysteresis_omega hysteresis_omega_bifurcation.png --kind bifurcation
p hysteresis_omega hysteresis_omega_rms.png --kind lines --y rms_xh
p basin_xh_dxh basin_xh_dxh_attractor.png --kind map --x x0_xh --y x0_dxh --color attractor
p basin_xh_dxh basin_xh_dxh_motion.png --kind map --x x0_xh --y x0_dxh
echo "figures in $FIG"

# The paper's claims, scored from these results (docs/scores/ for the full specs).
PY=${PYTHON:-python3}
if "$PY" -c "import polars" 2>/dev/null; then
  GEARSWEEP=$B "$PY" scripts/score-paper.py "$RES" --json "$RES/score.json" > "$RES/score.md"
  if [ -z "$QUICK" ]; then
    cp "$RES/score.md" "docs/scores/${PROFILE:-defaults}.md"
    cp "$RES/score.json" "docs/scores/${PROFILE:-defaults}.json"
  fi
  tail -1 "$RES/score.md"
else
  echo "scorecard skipped: $PY has no polars (pip install polars; or set PYTHON)"
fi

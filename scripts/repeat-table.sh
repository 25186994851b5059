#!/usr/bin/env bash
# The localization tables of the README (issue 6, points 4 and 5), on the simulator:
#   per world (structured RAS6, offroad RAS3, corridor RAS6): a nominal teach (run 0), and repeats
#   at 0 m, +1 m, -1 m lateral offset and oscillating 1 m across the path (runs 1-4); the teach
#   made into three maps (similarity submaps, distance submaps 1.5 m / 30 deg, one global map
#   fused from every frame by the teach odometry, cut around vertices every 10 m); every repeat
#   localized against every map with the same DRL (`drtr repeat`). Takes about 20 minutes.
# Usage: scripts/repeat-table.sh [OUT_DIR] (default /tmp/drtr-repeat-table); needs a Release build
# (bash scripts/run-tests.sh, or cmake --build build/release). Prints the two tables (markdown).
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
drtr="${DRTR:-$here/build/release/examples/drtr}"
out="${1:-/tmp/drtr-repeat-table}"
[ -x "$drtr" ] || { echo "no drtr program at $drtr: build first (bash scripts/run-tests.sh)" >&2; exit 1; }
mkdir -p "$out"
seed="${SEED:-1}"

run() { echo "+ drtr $*" >&2; "$drtr" "$@" > /dev/null; }

for spec in "structured ras6 0" "offroad ras3 160" "corridor ras6 0"; do
  read -r world sensor duration <<< "$spec"
  w="$out/$world"
  mkdir -p "$w"
  sim=(--world "$world" --seed "$seed" --sensor "$sensor" --duration "$duration" --no-figure)
  [ -f "$w/teach/simulation.json" ] || run simulate "${sim[@]}" --run 0 --out "$w/teach"
  [ -f "$w/r0/simulation.json" ] || run simulate "${sim[@]}" --run 1 --out "$w/r0"
  [ -f "$w/r+1/simulation.json" ] || run simulate "${sim[@]}" --run 2 --offset 1 --out "$w/r+1"
  [ -f "$w/r-1/simulation.json" ] || run simulate "${sim[@]}" --run 3 --offset -1 --out "$w/r-1"
  [ -f "$w/rosc/simulation.json" ] || run simulate "${sim[@]}" --run 4 --oscillate 1,40 --out "$w/rosc"
  for policy in similarity distance global; do
    [ -f "$w/map-$policy/manifest.json" ] || run teach "$w/teach" --map "$w/map-$policy" --policy "$policy" \
      --report "$w/teach-$policy.json" --no-figure
    for r in r0 r+1 r-1 rosc; do
      [ -f "$w/$r-$policy.json" ] || run repeat "$w/$r" --map "$w/map-$policy" --out "$w/$r-$policy.txt" \
        --report "$w/$r-$policy.json" --no-figure
    done
  done
done

python3 - "$out" <<'PY'
import json, math, sys, os
out = sys.argv[1]
worlds = [("structured", "RAS6"), ("offroad", "RAS3"), ("corridor", "RAS6")]
repeats = [("r0", "0 m"), ("r+1", "+1 m"), ("r-1", "-1 m"), ("rosc", "oscillating 1 m")]
def load(p):
    with open(p) as f: return json.load(f)
def pooled(world, policy):
    lon = lat = yaw = 0.0; n = 0; fails = 0; frames = 0; offs = []; laterr = []; loc_ms = []
    for r, _ in repeats:
        j = load(os.path.join(out, world, f"{r}-{policy}.json"))
        e = j["errors"]["per_frame"]
        n += len(e["lateral_m"]); fails += j["failures"]; frames += j["frames"]
        lon += sum(x * x for x in e["longitudinal_m"]); lat += sum(x * x for x in e["lateral_m"])
        yaw += sum(x * x for x in e["yaw_deg"]); offs += e["offset_lateral_m"]; laterr += e["lateral_m"]
        loc_ms.append(j["timing"]["live_image"]["mean_ms"] + j["timing"]["localize"]["mean_ms"])
    mo, me = sum(offs) / len(offs), sum(laterr) / len(laterr)
    cov = sum((a - mo) * (b - me) for a, b in zip(offs, laterr))
    va = sum((a - mo) ** 2 for a in offs); vb = sum((b - me) ** 2 for b in laterr)
    corr = cov / math.sqrt(va * vb) if va > 0 and vb > 0 else float("nan")
    slope = cov / va if va > 0 else float("nan")  # lateral error per metre of lateral offset
    return dict(lon=math.sqrt(lon / n), lat=math.sqrt(lat / n), yaw=math.sqrt(yaw / n), fails=fails, frames=frames,
                corr=corr, slope=slope, ms=sum(loc_ms) / len(loc_ms))
print("Table 1: similarity submaps, per repeat (RMS longitudinal / lateral [cm], yaw [deg], failures of frames)\n")
print("| world, sensor | " + " | ".join(name for _, name in repeats) + " | lateral error vs offset (pooled) |")
print("|---|" + "---|" * (len(repeats) + 1))
for world, sensor in worlds:
    cells = []
    for r, _ in repeats:
        j = load(os.path.join(out, world, f"{r}-similarity.json")); e = j["errors"]
        cells.append(f"{100*e['rms_longitudinal_m']:.1f} / {100*e['rms_lateral_m']:.1f} cm, {e['rms_yaw_deg']:.3f} deg, {j['failures']}/{j['frames']}")
    p = pooled(world, "similarity")
    print(f"| {world}, {sensor} | " + " | ".join(cells) + f" | r = {p['corr']:+.2f}, {1000*p['slope']:+.1f} mm/m |")
print("\nTable 2: the same repeats (pooled) against three maps of the same teach, one DRL\n")
print("| world, sensor | map | submaps | bytes | RMS long [cm] | RMS lat [cm] | RMS yaw [deg] | failures | localization [ms/frame] |")
print("|---|---|---|---|---|---|---|---|---|")
for world, sensor in worlds:
    for policy in ("similarity", "distance", "global"):
        t = load(os.path.join(out, world, f"teach-{policy}.json")); p = pooled(world, policy)
        print(f"| {world}, {sensor} | {policy} | {t['submaps']} | {t['submap_bytes']} | {100*p['lon']:.2f} | {100*p['lat']:.2f} | {p['yaw']:.3f} | {p['fails']}/{p['frames']} | {p['ms']:.1f} |")
PY

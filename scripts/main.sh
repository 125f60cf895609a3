#!/usr/bin/env bash
# The main job: fly forest9_3d (9 UAVs through a forest to a goal, thesis Fig. 54-56) as it
# would fly for real -- one OS process per UAV over Zenoh, through the radio emulator, with
# the live dashboard -- then draw its figures into out/forest9_3d. Sets up .venv on first use.
# Extra arguments go to `swarm run` (e.g. --fidelity multirotor, --clock lockstep, --headless).
source "$(dirname "${BASH_SOURCE[0]}")/_venv.sh"
rc=0
swarm run forest9_3d --out out/forest9_3d "$@" || rc=$?
if [ -f out/forest9_3d/run.mcap ]; then
  swarm plot out/forest9_3d || true
fi
exit "$rc"

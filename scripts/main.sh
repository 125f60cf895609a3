#!/usr/bin/env bash
# The main job: fly forest9_3d (9 UAVs through a forest to a goal, thesis Fig. 54-56) as it
# would fly for real -- one OS process per UAV over Zenoh, through the radio emulator, with
# the live dashboard -- then draw its figures into out/forest9_3d. Sets up .venv on first use.
# Extra arguments go to `swarm run` (e.g. --fidelity multirotor, --clock lockstep, --headless,
# --foxglove for the live Foxglove view; a later --set overrides one below).
source "$(dirname "${BASH_SOURCE[0]}")/_venv.sh"
# The channel: not the ideal one of worlds/forest9_3d.toml (the thesis acceptance keeps that),
# but a short-range, lossy, slow radio, so the radio emulator is seen at work. This swarm is
# compact (median largest UAV distance 4.4 m, at most ~12 m when it splits round a tree), so
# the range is short too. Measured with `swarm sim` over seeds 1-10: ~22 % of the packets
# dropped (loss ~17 %, bursts ~5 %, range at the splits), every UAV at the goal, no collision
# (docs/radio.md, "The main job's channel"; tests/acceptance/test_main_job_channel.py).
channel=(
  --set 'radio.model="ramp"'                # distance-dependent loss:
  --set 'radio.range_m=8'                   #   nothing heard beyond 8 m,
  --set 'radio.loss.ramp_start_m=2'         #   loss-free up to 2 m, then rising linearly
  --set 'radio.loss.edge_p=0.7'             #   to 70 % at 8 m
  --set 'radio.loss.iid_p=0.02'             # 2 % lost at any distance
  --set 'radio.burst.bad_fraction=0.05'     # Gilbert-Elliott bursts: 5 % of a link's packets
  --set 'radio.burst.mean_burst_len=3'      #   in bad spells of 3 packets on average
  --set 'radio.delay.base_s=0.02'           # 20 ms latency
  --set 'radio.delay.jitter="normal"'       #   + N(0, 10 ms) jitter, cut at +-20 ms
  --set 'radio.delay.jitter_s=0.01'
)
rc=0
swarm run forest9_3d --out out/forest9_3d "${channel[@]}" "$@" || rc=$?
if [ -f out/forest9_3d/run.mcap ]; then
  swarm plot out/forest9_3d || true
fi
exit "$rc"

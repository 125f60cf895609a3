#!/usr/bin/env bash
# The main job: fly forest9_3d (9 UAVs through a forest to a goal, thesis Fig. 54-56) and draw
# its figures into out/forest9_3d. Sets up .venv on first use. Extra arguments go to `swarm sim`.
source "$(dirname "${BASH_SOURCE[0]}")/_venv.sh"
swarm sim forest9_3d --out out/forest9_3d --plot "$@"

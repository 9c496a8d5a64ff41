# Issue 19 A/B: (a) today's town mix = runs/ab_lab's first 4,000 frames (episodes 0-99 of the 16-entry mix, seed 51);
# (b) the same 16-entry mix with every even entry procedural (odd-position episodes identical to (a)'s), 100 x 40 frames.
. .venv/bin/activate
TB=procedural,suburb,procedural,mixed,procedural,tjunctions,procedural,twoway_village,procedural,figure8,procedural,highway,procedural,suburb,procedural,downtown
[ -f runs/ab19_raw_b/meta/info.json ] || php gen-data --towns $TB --episodes 100 --frames 40 --workers 1 --seed 51 --set focus_camera=true -o runs/ab19_raw_b --overwrite
[ -f runs/ab19_lab_b/meta/info.json ] || php label runs/ab19_raw_b -o runs/ab19_lab_b --overwrite

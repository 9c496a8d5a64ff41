# Issue 19 A/B, second budget (2026-12-21): both arms start from the same model (runs/long_D/best.pt: 3,400 steps
# on runs/ab_lab, the fixed mix, seed 51) and train 1,000 more steps on 8,000 new frames (seed 52):
# (a) the fixed 16-entry mix: the first 8,000 frames of runs/ab2_lab (episodes 0-199);
# (b) the same list with every even entry procedural (a fresh generated town per episode); its odd-position
#     episodes are (a)'s, so (b) swaps half of (a)'s episodes for generated towns.
# Side by side, one thread each; validated on 600 city frames at steps 500 and 1,000.
. .venv/bin/activate
TB=procedural,suburb,procedural,mixed,procedural,tjunctions,procedural,twoway_village,procedural,figure8,procedural,highway,procedural,suburb,procedural,downtown
[ -f runs/ab19f_raw_b/meta/info.json ] || php gen-data --towns $TB --episodes 200 --frames 40 --workers 2 --seed 52 --set focus_camera=true -o runs/ab19f_raw_b --overwrite
[ -f runs/ab19f_lab_b/meta/info.json ] || php label runs/ab19f_raw_b -o runs/ab19f_lab_b --overwrite
common="--val runs/abval_lab --preset small --set model.loss.signal=0.5 --set model.position=sine+ray --init runs/long_D/best.pt
  --steps 1000 --epoch-size 8000 --set val_frames=600 --batch-size 16 --lr 5e-4 --warmup-steps 100 --checkpoint-every 100
  --log-every 20 --workers 1 --seed 6"
php train runs/ab2_lab --limit 8000 $common -o runs/ab19f_a > runs/ab19f_a.log 2>&1 &
php train runs/ab19f_lab_b $common -o runs/ab19f_b > runs/ab19f_b.log 2>&1 &
wait
python benchmarks/ab_table.py a=runs/ab19f_a b=runs/ab19f_b > runs/ab19f_table.md

# Issue 18 item 5, the noise A/B (2026-12-21): arm (a) is runs/ab19f_a of docs/results/ab19f/run.sh (runs/long_D/best.pt
# trained 1,000 more steps on the first 8,000 frames of runs/ab2_lab: the fixed mix, seed 52, episodes 0-199).
# Arm (n): the same 200 episodes with steering noise on half of them (noise.share=0.5; the other half are bit for bit (a)'s),
# and the same training command.
. .venv/bin/activate
T=suburb,suburb,suburb,mixed,mixed,tjunctions,tjunctions,twoway_village,roundabout_town,figure8,countryside,highway,motorway,suburb,downtown,downtown
[ -f runs/abn2_raw/meta/info.json ] || php gen-data --towns $T --episodes 200 --frames 40 --workers 2 --seed 52 --set focus_camera=true --set noise.share=0.5 -o runs/abn2_raw --overwrite
[ -f runs/abn2_lab/meta/info.json ] || php label runs/abn2_raw -o runs/abn2_lab --overwrite
php train runs/abn2_lab --val runs/abval_lab --preset small --set model.loss.signal=0.5 --set model.position=sine+ray \
  --init runs/long_D/best.pt --steps 1000 --epoch-size 8000 --set val_frames=600 --batch-size 16 --lr 5e-4 \
  --warmup-steps 100 --checkpoint-every 100 --log-every 20 --workers 1 --seed 6 -o runs/abn2 > runs/abn2.log 2>&1
python benchmarks/ab_table.py a=runs/ab19f_a n=runs/abn2 > runs/abn2_table.md

# Closed loop (2026-12-22): each arm at its best step (500) on `short`, side by side, one torch thread each.
export OMP_NUM_THREADS=1
php eval --agent php --checkpoint runs/ab19f_a/best.pt --suite short --workers 1 -o runs/ev_noise_a &
php eval --agent php --checkpoint runs/abn2/best.pt --suite short --workers 1 -o runs/ev_noise_n &
wait

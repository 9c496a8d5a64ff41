# Issue 18: 24,000 more frames of the same 16-entry town mix under another seed (52), for the final run on 40,000 frames.
. .venv/bin/activate
php gen-data --towns suburb,suburb,suburb,mixed,mixed,tjunctions,tjunctions,twoway_village,roundabout_town,figure8,countryside,highway,motorway,suburb,downtown,downtown --episodes 600 --frames 40 --workers 2 --seed 52 --set focus_camera=true -o runs/ab2_raw
php label runs/ab2_raw -o runs/ab2_lab

# Issue 18, session 2026-12-21 (3): the shipped model's source run (runs/long_D/best.pt, 3,400 steps in all)
# continued 3,500 more steps with a fresh warm-up and cosine, on 40,000 frames: runs/ab_lab (16,000, seed 51)
# and runs/ab2_lab (24,000, the same town mix, seed 52); validated on 600 city frames.
. .venv/bin/activate
resume=""; [ -f runs/long_F/last.pt ] && resume="--resume"
php train runs/ab_lab runs/ab2_lab --val runs/abval_lab --preset small --set model.loss.signal=0.5 --set model.position=sine+ray \
  --init runs/long_D/best.pt --steps 3500 --epoch-size 8000 --set val_frames=600 --batch-size 16 --lr 5e-4 --warmup-steps 100 \
  --checkpoint-every 100 --log-every 20 --workers 2 --seed 5 $resume -o runs/long_F
python -m php_cli.model.shipped runs/long_F/best.pt models/php-small.pt

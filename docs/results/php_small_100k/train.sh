# Issue 18, session 2026-12-21 (4): bigger data again. 60,000 new frames (seed 53) of the 16-entry list with every
# even entry procedural (a fresh generated town per episode, issue 19), added to the 40,000 frames of long_F
# (runs/ab_lab + runs/ab2_lab) = 100,000 frames, kept as JPEG bytes (--image-cache jpeg). The shipped model
# (runs/long_F/best.pt) trained 5,000 more steps with a fresh warm-up and cosine; validated on 600 city frames.
. .venv/bin/activate
set -e
TB=procedural,suburb,procedural,mixed,procedural,tjunctions,procedural,twoway_village,procedural,figure8,procedural,highway,procedural,suburb,procedural,downtown
r=""; [ -d runs/ab3_raw ] && r="--resume"
[ -f runs/ab3_raw/meta/info.json ] || php gen-data --towns $TB --episodes 1500 --frames 40 --workers 2 --seed 53 --set focus_camera=true -o runs/ab3_raw $r
[ -f runs/ab3_lab/meta/info.json ] || php label runs/ab3_raw -o runs/ab3_lab
resume=""; [ -f runs/long_G/last.pt ] && resume="--resume"
php train runs/ab_lab runs/ab2_lab runs/ab3_lab --val runs/abval_lab --preset small --set model.loss.signal=0.5 --set model.position=sine+ray \
  --init runs/long_F/best.pt --steps 5000 --epoch-size 8000 --set val_frames=600 --batch-size 16 --lr 5e-4 --warmup-steps 100 \
  --checkpoint-every 100 --log-every 20 --workers 2 --seed 7 --image-cache jpeg $resume -o runs/long_G
php eval --open-loop runs/abval_lab --checkpoint runs/long_G/best.pt -o runs/ol_longG
php eval --agent php --checkpoint runs/long_G/best.pt --suite short --workers 2 -o runs/ev_longG_short
python -m php_cli.model.shipped runs/long_G/best.pt models/php-small.pt

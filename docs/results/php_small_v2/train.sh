# Issue 18, session 2026-12-21: arm D's recipe continued from the shipped model's source run (runs/ab_D/best.pt, 1,400 steps)
# for 4,000 more steps with a fresh warm-up and cosine, on the same 16,000 frames; validated on 600 city frames.
. .venv/bin/activate
resume=""; [ -f runs/long_D/last.pt ] && resume="--resume"
php train runs/ab_lab --val runs/abval_lab --preset small --set model.loss.signal=0.5 --set model.position=sine+ray \
  --init runs/ab_D/best.pt --steps 2000 --epoch-size 2400 --set val_frames=600 --batch-size 16 --lr 7e-4 --warmup-steps 100 \
  --checkpoint-every 100 --log-every 20 --workers 2 --seed 4 $resume -o runs/long_D

# Issue 19 A/B arms, one lever (the town mix), everything else the same: arm D's recipe (small, focus, sine+ray,
# signal 0.5), 4,000 frames, 500 steps, batch 16, seed 3, validated on 600 city frames. Usage: bash runs/ab19_train.sh a|b
. .venv/bin/activate
arm=$1
case $arm in a) data="runs/ab_lab --limit 4000";; b) data="runs/ab19_lab_b";; esac
resume=""; [ -f runs/ab19_$arm/last.pt ] && resume="--resume"
php train $data --val runs/abval_lab --preset small --set model.loss.signal=0.5 --set model.position=sine+ray \
  --steps 500 --epoch-size 4000 --set val_frames=600 --batch-size 16 --lr 7e-4 --warmup-steps 100 --checkpoint-every 100 \
  --log-every 20 --workers 1 --seed 3 $resume -o runs/ab19_$arm
